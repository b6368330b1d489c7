"""Sensitivities of event times (and points) to the vehicle's parameters, at the baseline.

Central differences: for a parameter with baseline x0 the runs are at x0 (1 +- h) (step
dx = h |x0|, ``h`` = 1e-3 by default, stated in the output); where x0 = 0 the step is
absolute, dx = h in the parameter's unit.  Each derivative is computed again with half the
step; the relative difference of the two is printed as ``check`` (a kink - a gear change, a
corner that becomes traction-limited - shows up there as a large value).  Where x0 (1 - h) is
outside the parameter's allowed range a forward difference is used instead.

Reported per parameter and event: d(time)/d(param) per unit of the parameter and per 1 % of
it (0.01 x0 d(time)/d(param); NaN where x0 = 0, a per-1 % effect is undefined there), and with
competition data d(points)/d(param) likewise.  Each event is ranked by the size of the effect
of 1 %: by points with competition data, but by time where the baseline's points sit at their
cap (the car is faster than the competition's fastest: every points derivative is 0 there),
which the study says in ``ranked_by`` and ``notes``.  With several events and competition data a
"total" row sums the points (never the seconds of different events).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qsslap_vehicle.errors import ArgumentError, InputError
from qsslap_vehicle.schema import BY_NAME

from ..model.quantities import heading
from .evaluate import Target, evaluate_chunk
from .spec import ParamError, changes_for, check_key

#: the relative finite-difference step h (absolute, in the parameter's unit, where x0 = 0)
DEFAULT_STEP = 1e-3
#: parameters of a default sensitivity study (those present and non-zero in the vehicle)
DEFAULT_KEYS = ("mass_kg", "aero.drag_coefficient", "aero.lift_coefficient", "aero.frontal_area_m2",
                "tyre.mu_long", "tyre.mu_lat", "tyre.radius_m", "drivetrain.final_drive_ratio",
                "drivetrain.efficiency", "scaling.power_factor", "engine.rev_limit_rpm")


@dataclass
class Sensitivity:
    """One parameter on one event (``event`` ``"total"``: the points summed over the events).

    Attributes
    ----------
    key : str
        The canonical key (or ``KEY[i]``).
    event : str
        The event, or ``"total"``.
    x0 : float
        The baseline value, in the vehicle file's unit of ``key`` (``unit``).
    dx : float
        Step of the difference, in that unit.
    scheme : {"central", "forward"}
        Central, or a second-order forward difference where x0 - dx is outside the key's range.
    time_s : float
        The event's time at the baseline [s] (NaN for ``"total"``).
    dt_dx : float
        d(time)/d(parameter) [s per unit].
    dt_pct : float
        The time change of 1 % of x0 [s] (NaN where x0 = 0).
    check : float
        Relative difference to the derivative with half the step: small where the time is smooth,
        large at a kink (a gear change, a corner that becomes traction-limited).
    points : float
        The event's points at the baseline (NaN without competition data).
    dp_dx : float
        d(points)/d(parameter) [points per unit].
    dp_pct : float
        The points change of 1 % of x0.
    unit : str
        The unit of ``key``.
    """

    key: str
    event: str
    x0: float
    dx: float  #: step of the central difference [unit of the parameter]
    scheme: str  #: "central" or "forward"
    time_s: float
    dt_dx: float  #: [s per unit]
    dt_pct: float  #: [s per 1 % of x0]
    check: float  #: |d(h) - d(h/2)| / max(|d(h)|, tiny): agreement with the half step
    points: float = math.nan
    dp_dx: float = math.nan
    dp_pct: float = math.nan
    unit: str = ""


@dataclass
class Study:
    """A sensitivity study, as :func:`sensitivities` returns it.

    Attributes
    ----------
    step : float
        The relative step h.
    events : list of str
        The events studied.
    rows : list of Sensitivity
        One per parameter and event (and ``"total"``), ranked within each event by the size of the
        1 % effect.
    ranked_by : dict
        Event -> ``"points"`` or ``"time"`` (by time where the points sit at their cap, or without
        competition data).
    notes : list of str
        Why a ranking is what it is.
    capped : list of str
        Events whose baseline points sit at the cap (the car beats the competition's fastest).
    """
    step: float
    events: list
    rows: list = field(default_factory=list)  #: Sensitivity, ranked
    ranked_by: dict = field(default_factory=dict)  #: event -> "time" | "points"
    notes: list = field(default_factory=list)  #: why a ranking is what it is
    capped: list = field(default_factory=list)  #: events whose baseline points sit at the cap


def _value(vehicle, key):
    import re

    m = re.match(r"^(.*)\[(\d+)\]$", key)
    if m:
        return float(vehicle.values[m.group(1)][int(m.group(2)) - 1])
    return float(vehicle.values[key])


def _allowed(vehicle, key, x):
    try:
        vehicle.replace(changes_for(vehicle, [key], [x]))
        return True
    except InputError:
        return False


def _unit(key):
    base = key.split("[")[0]
    return BY_NAME[base].unit


def default_keys(vehicle):
    """The parameters of a default study: those of :data:`DEFAULT_KEYS` present and non-zero in the car.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The car.

    Returns
    -------
    list of str
        Canonical keys.
    """
    return [k for k in DEFAULT_KEYS if k in vehicle.values and float(vehicle.values[k]) != 0.0]


def sensitivities(vehicle, targets: dict, keys=None, step=DEFAULT_STEP) -> Study:
    """Derivatives of event times (and points) with respect to vehicle parameters, at the baseline.

    Central differences at x0 (1 +- h) (absolute steps where x0 = 0; a second-order forward
    difference where x0 (1 - h) is outside the key's range), each computed again with h/2 as a
    check. Each event's rows are ranked by the 1 % effect on the points, or on the time where the
    points sit at their cap; with several events and competition data a ``"total"`` row sums the
    points (never the seconds of different events).

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The baseline car.
    targets : dict
        Event name -> `qsslap.sweeps.Target` (:func:`study_targets` makes them).
    keys : sequence of str, optional
        Canonical keys (or ``KEY[i]``); default :func:`default_keys`.
    step : float, default 1e-3
        The relative step h, between 0 and 0.5.

    Returns
    -------
    Study
        The ranked rows.

    Raises
    ------
    qsslap.ArgumentError
        A bad ``step``; `qsslap.sweeps.ParamError` for an unknown key or a step outside its range.
    qsslap.InputError
        A run that fails (a car that cannot move), naming the event and the key.

    Examples
    --------
    >>> import qsslap
    >>> from qsslap.sweeps.sensitivity import format_study, sensitivities, study_targets
    >>> car = qsslap.load_vehicle("vehicles/rs8.toml")
    >>> print(format_study(sensitivities(car, study_targets(["skidpad"]), ["mass_kg", "tyre.mu_lat"])))
    """
    if not (0 < step < 0.5):
        raise ArgumentError("step", f"must be between 0 and 0.5, got {step!r}")
    keys = list(keys) if keys else default_keys(vehicle)
    for k in keys:
        check_key(k, vehicle)
    plan = []  # (key, x0, dx, scheme, [x values: x0, +h, -h, +h/2, -h/2])
    for key in keys:
        x0 = _value(vehicle, key)
        dx = step * abs(x0) if x0 != 0.0 else step
        scheme = "central" if _allowed(vehicle, key, x0 - dx) else "forward"
        if scheme == "forward":
            xs = [x0, x0 + dx, x0 + 2 * dx, x0 + 0.5 * dx, x0 + dx]
        else:
            xs = [x0, x0 + dx, x0 - dx, x0 + 0.5 * dx, x0 - 0.5 * dx]
        for x in xs:
            if not _allowed(vehicle, key, x):
                raise ParamError(key, f"step to {x:g} is outside the parameter's range")
        plan.append((key, x0, dx, scheme, xs))
    study = Study(step, list(targets))
    per_event = {}
    for event, target in targets.items():
        time_key = target.time_key
        for key, x0, dx, scheme, xs in plan:
            rows = evaluate_chunk(vehicle, target, [key], np.arange(len(xs)), np.array(xs)[:, None])
            t = [r.get(time_key, math.nan) for r in rows]
            p = [r.get("points", math.nan) for r in rows]
            if rows[0].get("points_at_cap") and event not in study.capped:
                study.capped.append(event)
            bad = [r["error"] for r in rows if r.get("error")]
            if bad:
                raise InputError(event, key, bad[0])
            d, d_half = _derivs(t, dx, scheme)
            s = Sensitivity(key, event, x0, dx, scheme, t[0], d, _pct(d, x0), _check(d, d_half), unit=_unit(key))
            if target.competition:
                dp, _ = _derivs(p, dx, scheme)
                s.points, s.dp_dx, s.dp_pct = p[0], dp, _pct(dp, x0)
            per_event[(event, key)] = s
            study.rows.append(s)
    for event in targets:
        pts = any(not math.isnan(s.dp_dx) for s in study.rows if s.event == event)
        study.ranked_by[event] = "points" if pts and event not in study.capped else "time"
        if event in study.capped:
            study.notes.append(f"{event}: the baseline is faster than the competition's fastest, so its points sit "
                               "at the cap and every points derivative is 0: ranked by time")
    if len(targets) > 1 and all(not math.isnan(s.points) for s in study.rows):
        for key, x0, dx, scheme, _ in plan:
            parts = [per_event[(e, key)] for e in targets]
            tot = Sensitivity(key, "total", x0, dx, scheme, math.nan, math.nan, math.nan,
                              max(s.check for s in parts), unit=_unit(key))
            tot.points = sum(s.points for s in parts)
            tot.dp_dx = sum(s.dp_dx for s in parts)
            tot.dp_pct = sum(s.dp_pct for s in parts)
            study.rows.append(tot)
        study.ranked_by["total"] = "points"
        if study.capped:
            study.notes.append(f"total: points only; {', '.join(study.capped)} add 0 to its derivatives (at the cap)")

    def rank(s):
        by_time = study.ranked_by.get(s.event) == "time"
        v = s.dt_pct if by_time else s.dp_pct
        return (s.event, -abs(v) if not math.isnan(v) else math.inf)

    study.rows.sort(key=rank)
    return study


def _pct(d, x0):
    """The effect of 1 % of x0: undefined (NaN) at x0 = 0."""
    return d * 0.01 * x0 if x0 != 0.0 else math.nan


def _derivs(y, dx, scheme):
    if scheme == "central":
        d = (y[1] - y[2]) / (2 * dx)
        d_half = (y[3] - y[4]) / dx
    else:  # forward, second order: (-3 y0 + 4 y1 - y2) / (2 dx); half step: (y(dx/2) - y0) / (dx/2)
        d = (-3 * y[0] + 4 * y[1] - y[2]) / (2 * dx)
        d_half = (y[3] - y[0]) / (0.5 * dx)
    return d, d_half


def _check(d, d_half):
    scale = max(abs(d), abs(d_half))
    return 0.0 if scale == 0.0 else abs(d - d_half) / scale


def format_study(study: Study) -> str:
    """A study as the text ``qsslap sensitivity`` prints: per event, its rows ranked, then the notes.

    Parameters
    ----------
    study : Study
        What :func:`sensitivities` returned.

    Returns
    -------
    str
        The text.
    """
    lines = [f"finite differences: step h = {study.step:g} x |x0| (absolute h where x0 = 0); "
             f"check = relative difference to the half step"]
    has_pts = any(not math.isnan(s.dp_dx) for s in study.rows)
    for event in sorted({s.event for s in study.rows}, key=lambda e: (e == "total", e)):
        rows = [s for s in study.rows if s.event == event]
        lines.append("")
        head = f"{event}: " + ("" if math.isnan(rows[0].time_s) else f"time {rows[0].time_s:.4f} s, ")
        if has_pts:
            head += f"points {rows[0].points:.3f}, "
        lines.append(head + f"ranked by {study.ranked_by.get(event, 'time')}"
                     + (" (points at the cap)" if event in study.capped else ""))
        head = f"  {'rank':>4}  {'parameter':<34} {'x0':>12} {'dt/dx':>14} {'unit':>10} {'dt per 1%':>11}"
        if has_pts:
            head += f" {'dpts/dx':>12} {'dpts per 1%':>12}"
        head += f" {'check':>8}  scheme"
        lines.append(head)
        for i, s in enumerate(rows, 1):
            line = (f"  {i:>4}  {s.key:<34} {s.x0:>12.6g} {_num(s.dt_dx, '.6g'):>14} {'s/' + s.unit:>10} "
                    f"{_num(s.dt_pct, '.5f'):>9} s")
            if has_pts:
                line += f" {_num(s.dp_dx, '.6g'):>12} {_num(s.dp_pct, '.5f'):>12}"
            line += f" {s.check:>8.1e}  {s.scheme}"
            lines.append(line)
    if study.notes:
        lines += ["", "notes:", *(f"  - {n}" for n in study.notes)]
    return "\n".join(lines)


def _num(x, spec):
    if math.isnan(x):
        return "-"
    text = format(x, spec)
    return text[1:] if text.startswith("-") and text.strip("-0.") == "" else text


# ----------------------------------------------------------------------------- plots

def _span_values(vehicle, key, span, n):
    x0 = _value(vehicle, key)
    if x0 == 0.0:
        xs = np.linspace(0.0, span, n)
    else:
        xs = x0 * np.linspace(1 - span, 1 + span, n)
    return np.array([x for x in xs if _allowed(vehicle, key, x)])


def _lines_path(out_dir, key):
    return out_dir / f"sensitivity_{key.replace('[', '_').replace(']', '').replace('.', '_')}.png"


def plot_lines(vehicle, targets: dict, keys, out_dir, span=0.1, n=11, *, overwrite=False):
    """One figure per parameter: each event's time over x0 (1 +- span).

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The baseline car.
    targets : dict
        Event name -> `qsslap.sweeps.Target`.
    keys : sequence of str
        Canonical keys.
    out_dir : str or os.PathLike
        The folder (made if missing): ``sensitivity_KEY.png`` each.
    span : float, default 0.1
        The relative span around x0 (absolute where x0 = 0); values outside a key's range are left out.
    n : int, default 11
        Values per parameter.
    overwrite : bool, default False
        Replace figures already there (the command line does); else every file is checked before
        any work and an existing one refused.

    Returns
    -------
    list of pathlib.Path
        The files written (by the one writer).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.outputs import check_new, make_dir, save_figure

    out_dir = make_dir(out_dir)
    if not overwrite:
        check_new([_lines_path(out_dir, key) for key in keys])
    files = []
    for key in keys:
        xs = _span_values(vehicle, key, span, n)
        fig, axes = plt.subplots(len(targets), 1, figsize=(6, 2.6 * len(targets)), squeeze=False)
        for ax, (event, target) in zip(axes[:, 0], targets.items()):
            rows = evaluate_chunk(vehicle, target, [key], np.arange(len(xs)), xs[:, None])
            t = [r.get(target.time_key, math.nan) for r in rows]
            ax.plot(xs, t, "o-", ms=3)
            ax.axvline(_value(vehicle, key), color="0.6", lw=0.8)
            ax.set_ylabel(f"{event} {heading('time_s', si=True)}")
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel(f"{key} [{_unit(key)}]")
        fig.suptitle(f"{vehicle.name}: time vs {key}")
        fig.tight_layout()
        try:
            files.append(save_figure(fig, _lines_path(out_dir, key), replace=overwrite, dpi=110))
        finally:
            plt.close(fig)
    return files


def map_grid(vehicle, target, key_x, key_y, span=0.1, n=11):
    """An n x n grid of two parameters over x0 (1 +- span) each, evaluated.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The baseline car.
    target : qsslap.sweeps.Target
        What each setup runs.
    key_x, key_y : str
        The two canonical keys.
    span : float, default 0.1
        The relative span around each x0.
    n : int, default 11
        Values per parameter.

    Returns
    -------
    xs, ys : numpy.ndarray
        The values of ``key_x`` and ``key_y`` (in their units).
    rows : list of dict
        The sweep rows of the grid (`qsslap.sweeps.evaluate.evaluate_chunk`), y varying slowest.
    """
    xs = _span_values(vehicle, key_x, span, n)
    ys = _span_values(vehicle, key_y, span, n)
    grid = np.array([(x, y) for y in ys for x in xs])
    return xs, ys, evaluate_chunk(vehicle, target, [key_x, key_y], np.arange(len(grid)), grid)


def _draw_map(vehicle, event, key_x, key_y, xs, ys, z, label, path, fmt, overwrite=False):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.outputs import save_figure

    fig, ax = plt.subplots(figsize=(6, 4.8), layout="constrained")
    mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis")
    if np.nanmax(z) > np.nanmin(z):
        cs = ax.contour(xs, ys, z, colors="w", linewidths=0.6)
        ax.clabel(cs, fontsize=7, fmt=fmt)
    ax.plot([_value(vehicle, key_x)], [_value(vehicle, key_y)], "r+", ms=10)
    fig.colorbar(mesh, ax=ax, label=label)
    ax.set_xlabel(f"{key_x} [{_unit(key_x)}]")
    ax.set_ylabel(f"{key_y} [{_unit(key_y)}]")
    ax.set_title(f"{vehicle.name}: {event}")
    try:
        return save_figure(fig, path, replace=overwrite, dpi=110)
    finally:
        plt.close(fig)


def plot_map(vehicle, event, target, key_x, key_y, path, span=0.1, n=11, *, overwrite=False):
    """A 2-D map (colour and contours) of an event's time over two parameters, as a PNG.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The baseline car (marked on the map).
    event : str
        The event's name (the title).
    target : qsslap.sweeps.Target
        What each setup runs.
    key_x, key_y : str
        The two canonical keys.
    path : str or os.PathLike
        The PNG file.
    span : float, default 0.1
        The relative span around each x0.
    n : int, default 11
        Values per parameter.
    overwrite : bool, default False
        Replace an existing file; else it is refused before any work.

    Returns
    -------
    pathlib.Path
        The file written (by the one writer).
    """
    from ..io.outputs import check_new

    if not overwrite:
        check_new(path)
    xs, ys, rows = map_grid(vehicle, target, key_x, key_y, span, n)
    t = np.array([r.get(target.time_key, math.nan) for r in rows]).reshape(len(ys), len(xs))
    return _draw_map(vehicle, event, key_x, key_y, xs, ys, t, f"{event} {heading('time_s', si=True)}", path, "%.3f",
                     overwrite)


def _map_stem(event, key_x, key_y):
    return f"map_{event}_{key_x}_{key_y}".replace(".", "_").replace("[", "_").replace("]", "")


def write_maps(vehicle, targets: dict, key_x, key_y, out_dir, span=0.1, n=11, *, overwrite=False):
    """Maps over two parameters for every event: the time and, with competition data, the points.

    A points map is left out, with a note saying why, where every setup of the grid scores the
    same (the points sit at their cap, or at 0).

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The baseline car.
    targets : dict
        Event name -> `qsslap.sweeps.Target`.
    key_x, key_y : str
        The two canonical keys.
    out_dir : str or os.PathLike
        The folder (made if missing): ``map_EVENT_KEYX_KEYY.png`` and ``..._points.png``.
    span : float, default 0.1
        The relative span around each x0.
    n : int, default 11
        Values per parameter.
    overwrite : bool, default False
        Replace maps already there (the command line does); else every map this call could write
        is checked before any work and an existing one refused.

    Returns
    -------
    paths : list of pathlib.Path
        The files written (by the one writer).
    notes : list of str
        Why a points map is missing.
    """
    from ..io.outputs import check_new, make_dir

    for k in (key_x, key_y):
        check_key(k, vehicle)
    out_dir = make_dir(out_dir)
    if not overwrite:
        stems = [_map_stem(event, key_x, key_y) for event in targets]
        check_new([out_dir / f"{stem}{end}" for stem, target in zip(stems, targets.values())
                   for end in ((".png", "_points.png") if target.competition else (".png",))])
    paths, notes = [], []
    for event, target in targets.items():
        xs, ys, rows = map_grid(vehicle, target, key_x, key_y, span, n)
        stem = _map_stem(event, key_x, key_y)
        t = np.array([r.get(target.time_key, math.nan) for r in rows]).reshape(len(ys), len(xs))
        paths.append(_draw_map(vehicle, event, key_x, key_y, xs, ys, t, f"{event} {heading('time_s', si=True)}",
                               out_dir / f"{stem}.png", "%.3f", overwrite))
        if not target.competition:
            continue
        pts = np.array([r.get("points", math.nan) for r in rows], dtype=float).reshape(len(ys), len(xs))
        if not np.all(np.isfinite(pts)) or np.nanmax(pts) == np.nanmin(pts):
            value = np.nanmax(pts) if np.any(np.isfinite(pts)) else math.nan
            notes.append(f"{event}: no points map: every setup of the grid scores {value:g} points "
                         "(at the cap or at zero), so only the time map says which way to go")
            continue
        paths.append(_draw_map(vehicle, event, key_x, key_y, xs, ys, pts, f"{event} points",
                               out_dir / f"{stem}_points.png", "%.1f", overwrite))
    return paths, notes


def write_map(vehicle, targets: dict, key_x, key_y, out_dir, span=0.1, n=11, *, overwrite=False):
    """The time map of the first event of ``targets`` (:func:`write_maps` draws every event).

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The baseline car.
    targets : dict
        Event name -> `qsslap.sweeps.Target`; only the first is drawn.
    key_x, key_y : str
        The two canonical keys.
    out_dir : str or os.PathLike
        The folder (made if missing).
    span : float, default 0.1
        The relative span around each x0.
    n : int, default 11
        Values per parameter.
    overwrite : bool, default False
        As for :func:`write_maps`.

    Returns
    -------
    pathlib.Path
        The map written.
    """
    from dataclasses import replace

    event, target = next(iter(targets.items()))
    return write_maps(vehicle, {event: replace(target, competition=None)}, key_x, key_y, out_dir, span, n,
                      overwrite=overwrite)[0][0]


def study_targets(events, *, track=None, competition=None, **kw) -> dict:
    """The targets of a study: one `qsslap.sweeps.Target` per event.

    Parameters
    ----------
    events : sequence of str
        FSAE event names.
    track : qsslap.Track or str, optional
        A track (or its file) for a single event, instead of the bundled track.
    competition : str, optional
        A competition file: the points and their derivatives too.
    **kw
        More fields of `qsslap.sweeps.Target` (``ds``, ``compat``, ``backend``, ``fmu``,
        ``staged_m``, ``laps``, ``start``).

    Returns
    -------
    dict
        Event name -> Target.

    Raises
    ------
    qsslap.InputError
        An unknown event; `qsslap.ArgumentError` for a ``track`` given for several events.
    """
    from ..io.track_files import load_track
    from ..simulation.events import EVENTS, default_track

    targets = {}
    for e in events:
        if e not in EVENTS:
            raise InputError("event", "event", f"unknown event {e!r} (expected one of {', '.join(EVENTS)})")
        tr = default_track(e) if track is None else (load_track(track) if isinstance(track, (str, bytes)) else track)
        targets[e] = Target(track=tr, event=e, competition=competition, **kw)
    if track is not None and len(events) > 1:
        raise ArgumentError("track", "applies to a single event, not several")
    return targets


def to_records(study: Study) -> list[dict]:
    """A study's rows as dicts (the rows of ``qsslap sensitivity``'s JSON output).

    Parameters
    ----------
    study : Study
        What :func:`sensitivities` returned.

    Returns
    -------
    list of dict
        One per :class:`Sensitivity`, its attributes as keys.
    """
    from dataclasses import asdict

    return [asdict(s) for s in study.rows]
