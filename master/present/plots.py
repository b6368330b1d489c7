"""Figures of the seed paper (SAE 2016-36-0164, Figs. 3-8) and the g-g diagram, with matplotlib.

Every function draws one figure, writes it as PNG and SVG (``save_as`` = a path without suffix,
or None to only draw; ``formats`` to choose; by the one writer, :func:`qsslap.io.outputs.save_figures`, an
existing file replaced only with ``overwrite=True``) and returns the data it drew, read back from the plotted
artists:
``{label: {column: array}}`` (column names are the result's channel names where they are
channels), so a test can check the figure shows the result's channels.

Vehicle figures take :class:`qsslap.Vehicle` objects, run figures take
:class:`qsslap.Result` objects; ``labels`` name them in the legends (the CLI passes
:func:`qsslap.analysis.labels.vehicle_labels`).  Axes are in display units (rpm, N.m, kW, km/h, m, g).
Car ``i`` has colour ``C{i}`` in every figure; every multi-car figure shares its axes and its
colour scale across the cars.

:func:`write_vehicle_plots` writes the vehicle figures (once per set of cars),
:func:`write_plots` the figures of one event's runs; :func:`event_figures` decides which
figures an event gets (nothing empty: no lateral plots on a track without corners, no
ay-vs-radius plot without two corner radii, the delta plots only for two cars or more).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from qsslap_vehicle.constants import G_MPS2  # noqa: E402
from qsslap_vehicle.units import MPS2_TO_G, MPS_TO_KMH, RADPS_TO_RPM, W_TO_KW  # noqa: E402

from ..io.outputs import check_new, make_dir, save_figures  # noqa: E402
from ..model import quantities as Q  # noqa: E402

#: the image formats every figure is written in, by default
FORMATS = ("png", "svg")
DPI = 120
#: readable when printed: no text below 8 pt
STYLE = {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
         "xtick.labelsize": 9, "ytick.labelsize": 9, "lines.linewidth": 1.4,
         "svg.fonttype": "none"}  # SVG text stays text (searchable, editable)
matplotlib.rcParams.update(STYLE)


def _labels(items, labels):
    if labels is None:
        return [getattr(x, "vehicle_name", None) or getattr(x, "name", None) or f"car {i + 1}"
                for i, x in enumerate(items)]
    if len(labels) != len(items):
        raise ValueError(f"{len(labels)} labels for {len(items)} items")
    return list(labels)


def _list(x):
    return list(x) if isinstance(x, (list, tuple)) else [x]


def figure_paths(save_as, formats=FORMATS) -> list[Path]:
    """The files a figure saved as ``save_as`` is written to: ``save_as``.png, .svg (``formats``)."""
    base = Path(save_as)
    return [base.with_name(base.name + "." + ext) for ext in formats]


def save(fig, save_as, formats=FORMATS, *, overwrite=False) -> list[Path]:
    """Write ``fig`` as ``save_as``.png and .svg (``formats``) by the one writer
    (:func:`qsslap.io.outputs.save_figures`); close it.  Returns the paths.  An existing file is replaced only
    with ``overwrite=True`` (else an InputError naming it, and nothing written)."""
    paths = []
    try:
        if save_as is not None:
            make_dir(Path(save_as).parent)
            paths = save_figures(fig, figure_paths(save_as, formats), replace=overwrite, dpi=DPI)
    finally:
        plt.close(fig)
    return paths


def _xy(line):
    return np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)


# ----------------------------------------------------------------------------- vehicle figures

def engine_curve(vehicle, n=200):
    """(rpm, torque [N.m], power [W]) of the full-throttle curve up to the rev limit (power cap applied)."""
    from qsslap_vehicle.powertrain import engine_torque_Nm, shaft_power_limit_W

    p = vehicle.without_overrides().params()
    lo = min(float(p.engine_speed_radps[0]), p.rev_limit_radps)
    omega = np.linspace(max(lo, 1e-6), p.rev_limit_radps, n)
    torque = np.asarray(engine_torque_Nm(p, omega), dtype=float)
    torque = np.minimum(torque, shaft_power_limit_W(p) / omega)
    return omega * RADPS_TO_RPM, torque, torque * omega


def plot_engine(vehicles, save_as=None, labels=None, formats=FORMATS, overwrite=False):
    """Fig. 3: full-throttle engine torque and power against engine speed (rpm, N.m, kW).

    Parameters
    ----------
    vehicles : qsslap.Vehicle or list of qsslap.Vehicle
        The cars (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        What was drawn, read back from the figure: ``{label: {engine_speed_rpm, torque_Nm, power_W}}``.
    """
    vehicles = _list(vehicles)
    fig, ax1 = plt.subplots(figsize=(7, 4.5), layout="constrained")
    ax2 = ax1.twinx()
    out = {}
    for i, (veh, lab) in enumerate(zip(vehicles, _labels(vehicles, labels))):
        rpm, tq, pw = engine_curve(veh)
        c = f"C{i}"
        lt, = ax1.plot(rpm, tq, color=c, label=f"{lab} torque")
        lp, = ax2.plot(rpm, pw * W_TO_KW, color=c, ls="--", label=f"{lab} power")
        out[lab] = {"engine_speed_rpm": _xy(lt)[0], "torque_Nm": _xy(lt)[1], "power_W": _xy(lp)[1] / W_TO_KW}
    ax1.set_xlabel(Q.axis_label("engine_speed_radps"))
    ax1.set_ylabel(f"{Q.axis_label('torque_Nm')} (solid)")
    ax2.set_ylabel(f"{Q.axis_label('power_W')} (dashed)")
    ax1.grid(alpha=0.3)
    h1, l1 = ax1.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax1.legend(h1 + h2, l1 + l2, loc="lower center")
    ax1.set_title("Full-throttle engine torque and power")
    save(fig, save_as, formats, overwrite=overwrite)
    return out


def tractive_curves(vehicle, n=200):
    """(speeds [m/s], [force per gear [N]], resistance [N]) from 0 to the top speed, flat road."""
    from qsslap_vehicle.envelope import resistance_N
    from qsslap_vehicle.powertrain import engine_force_in_gear_N, rev_limit_speed_mps

    p = vehicle.without_overrides().params()
    v_top = float(rev_limit_speed_mps(p, len(p.gear_ratios) - 1))
    v = np.linspace(0.0, v_top, n)
    forces = []
    for g in range(len(p.gear_ratios)):
        vg = v[v <= rev_limit_speed_mps(p, g) * (1 + 1e-12)]
        forces.append((vg, np.asarray(engine_force_in_gear_N(p, vg, g), dtype=float) * np.ones_like(vg)))
    return v, forces, np.asarray(resistance_N(p, v, 0.0), dtype=float) * np.ones_like(v)


def plot_tractive_force(vehicles, save_as=None, labels=None, formats=FORMATS, overwrite=False):
    """Fig. 4: full-throttle tractive force per gear and the resistive force (drag + rolling) against speed.

    Parameters
    ----------
    vehicles : qsslap.Vehicle or list of qsslap.Vehicle
        The cars (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {"gear_N": {v_mps, force_N}, ..., "resistance": {v_mps, force_N}}}`` [m/s, N].
    """
    vehicles = _list(vehicles)
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    out = {}
    styles = ("-", "--", ":", "-.")
    for i, (veh, lab) in enumerate(zip(vehicles, _labels(vehicles, labels))):
        v, forces, res = tractive_curves(veh)
        d = {}
        ls = styles[i % len(styles)]
        for g, (vg, f) in enumerate(forces):
            line, = ax.plot(vg * MPS_TO_KMH, f, ls=ls, color=f"C{g}", label=f"{lab} gear {g + 1}")
            x, y = _xy(line)
            d[f"gear_{g + 1}"] = {"v_mps": x / MPS_TO_KMH, "force_N": y}
        line, = ax.plot(v * MPS_TO_KMH, res, ls=ls, color="k", label=f"{lab} resistance")
        x, y = _xy(line)
        d["resistance"] = {"v_mps": x / MPS_TO_KMH, "force_N": y}
        out[lab] = d
    ax.set_xlabel(Q.axis_label("v_mps"))
    ax.set_ylabel("force at the wheels [N]")
    ax.grid(alpha=0.3)
    ax.legend(ncol=2, fontsize=8)
    ax.set_title("Tractive force per gear and resistive force")
    save(fig, save_as, formats, overwrite=overwrite)
    return out


# ----------------------------------------------------------------------------- run figures

def track_xy(s_m, curvature_1pm, step_curvature_1pm=None):
    """Track coordinates [m] from heading = integral of curvature ds, starting at (0, 0) heading +x.

    With ``step_curvature_1pm`` (the mesh's curvature of each step, n - 1 values) every step is
    an exact arc (heading +k ds, chord at the mid heading), so a closed lap of arcs closes;
    otherwise the node curvatures are integrated by the trapezoid rule.
    """
    s = np.asarray(s_m, dtype=float)
    h = np.diff(s)
    if step_curvature_1pm is not None:
        kc = np.asarray(step_curvature_1pm, dtype=float)
    else:
        k = np.asarray(curvature_1pm, dtype=float)
        kc = 0.5 * (k[1:] + k[:-1])
    psi = np.concatenate(([0.0], np.cumsum(kc * h)))
    psi_mid = 0.5 * (psi[1:] + psi[:-1])
    chord = h * np.sinc(kc * h / (2.0 * np.pi))  # 2 sin(k h / 2) / k
    x = np.concatenate(([0.0], np.cumsum(np.cos(psi_mid) * chord)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(psi_mid) * chord)))
    return x, y


def result_xy(result):
    """(x, y) [m] of a result's nodes (the mesh's exact arcs where the result carries its mesh)."""
    ch = result.channels
    mesh = result.info.get("mesh")
    step_k = getattr(mesh, "cell_curvature_1pm", None)
    if step_k is not None and len(step_k) != len(ch) - 1:
        step_k = None
    return track_xy(ch["s_m"], ch["curvature_1pm"], step_k)


def has_corners(result) -> bool:
    """Whether the run's track has any curvature (lateral figures mean something)."""
    return bool(np.any(result.channels["curvature_1pm"].to_numpy() != 0.0))


def corner_radii(result) -> np.ndarray:
    """The distinct corner radii [m] of a run's track (rounded to mm)."""
    r, _ = _radius(result.channels)
    return np.unique(np.round(r, 3))


def tracks_match(results, rel=1e-6) -> bool:
    """Whether every run is on the same track (same name and length), so distances line up."""
    results = _list(results)
    s0 = float(results[0].channels["s_m"].iloc[-1])
    return all(r.track_name == results[0].track_name
               and abs(float(r.channels["s_m"].iloc[-1]) - s0) <= rel * max(abs(s0), 1.0) for r in results)


def _check_same_track(results):
    from qsslap_vehicle.errors import ArgumentError

    if not tracks_match(results):
        desc = ", ".join(f"{r.track_name} ({float(r.channels['s_m'].iloc[-1]):.3f} m)" for r in results)
        raise ArgumentError("results", f"the runs are on different tracks ({desc}); distances cannot be compared")


def _speed_scatter(ax, x, y, v_kmh, vmin, vmax, cmap="viridis", norm=None, adjustable="datalim"):
    kw = {"norm": norm} if norm is not None else {"vmin": vmin, "vmax": vmax}
    ax.plot(x, y, color="0.85", lw=4, zorder=0, solid_capstyle="round")  # the line under the nodes
    sc = ax.scatter(x, y, c=v_kmh, s=7, cmap=cmap, rasterized=True, zorder=2, **kw)  # SVG: dots as one image
    ax.plot([x[0]], [y[0]], "r>", ms=8, label="start")
    ax.set_aspect("equal", adjustable=adjustable)
    ax.set_xlabel("x [m]")
    return sc


def plot_track_maps(results, save_as=None, labels=None, formats=FORMATS, clim_kmh=None, overwrite=False):
    """Fig. 5 for every car: track maps coloured by speed, side by side, on one shared colour scale.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car, on the same track (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    clim_kmh : tuple of float, optional
        The colour scale's limits [km/h] (default: the cars' lowest and highest speeds).
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {x_m, y_m, v_mps}}`` and ``"_clim_kmh": (low, high)`` (the scale's limits, km/h).
    """
    results = _list(results)
    labs = _labels(results, labels)
    if clim_kmh is None:
        vs = np.concatenate([r.channels["v_mps"].to_numpy() for r in results]) * MPS_TO_KMH
        clim_kmh = (float(np.floor(vs.min())), float(np.ceil(vs.max())))
    n = len(results)
    fig, axes = plt.subplots(1, n, figsize=(min(5.0 * n + 1.2, 16), 5.0), layout="constrained", squeeze=False,
                             sharex=True, sharey=True)
    out = {}
    sc = None
    for ax, res, lab in zip(axes[0], results, labs):
        x, y = result_xy(res)
        sc = _speed_scatter(ax, x, y, res.channels["v_mps"].to_numpy() * MPS_TO_KMH, *clim_kmh,
                            adjustable="box" if n > 1 else "datalim")
        ax.set_title(lab)
        off = sc.get_offsets()
        out[lab] = {"x_m": np.asarray(off[:, 0], dtype=float), "y_m": np.asarray(off[:, 1], dtype=float),
                    "v_mps": np.asarray(sc.get_array(), dtype=float) / MPS_TO_KMH}
    axes[0][0].set_ylabel("y [m]")
    axes[0][0].legend(loc="best")
    cb = fig.colorbar(sc, ax=list(axes[0]), shrink=0.85)
    cb.set_label(Q.axis_label("v_mps"))
    fig.suptitle(f"Speed on the track: {results[0].track_name}")
    out["_clim_kmh"] = tuple(float(c) for c in sc.get_clim())
    save(fig, save_as, formats, overwrite=overwrite)
    return out


def plot_track_map(result, save_as=None, label=None, formats=FORMATS, clim_kmh=None, overwrite=False):
    """Fig. 5: the track map of one car coloured by speed.

    Parameters
    ----------
    result : qsslap.Result
        The run.
    save_as : str or os.PathLike, optional
        The file path without suffix (``.png``, ``.svg``); None: only drawn.
    label : str, optional
        The car's name (default: its name).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    clim_kmh : tuple of float, optional
        The colour scale's limits [km/h] (a scale shared with other maps).
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {x_m, y_m, v_mps}}``.
    """
    lab = label or result.vehicle_name
    out = plot_track_maps([result], save_as, [lab], formats, clim_kmh, overwrite=overwrite)
    return {lab: out[lab]}


def speed_difference(base, other):
    """(s [m], other's speed - base's speed [m/s]) at the base run's nodes (same track)."""
    _check_same_track([base, other])
    s0 = base.channels["s_m"].to_numpy()
    v1 = np.interp(s0, other.channels["s_m"].to_numpy(), other.channels["v_mps"].to_numpy())
    return s0, v1 - base.channels["v_mps"].to_numpy()


def plot_track_map_delta(base, other, save_as=None, labels=None, formats=FORMATS, overwrite=False):
    """The track map coloured by the speed difference of two cars (``other - base``), diverging, on a symmetric scale.

    Parameters
    ----------
    base : qsslap.Result
        The reference car's run.
    other : qsslap.Result
        The other car's run, on the same track.
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``x_m``, ``y_m`` [m], ``dv_mps`` [m/s] and ``_clim_kmh`` (the scale's limits, km/h).

    Raises
    ------
    qsslap.ArgumentError
        Runs on different tracks (``results``).
    """
    from matplotlib.colors import TwoSlopeNorm

    la, lb = _labels([base, other], labels)
    _, dv = speed_difference(base, other)
    x, y = result_xy(base)
    lim = max(float(np.max(np.abs(dv))) * MPS_TO_KMH, 0.5)
    fig, ax = plt.subplots(figsize=(6.8, 5.5), layout="constrained")
    sc = _speed_scatter(ax, x, y, dv * MPS_TO_KMH, None, None, cmap="RdBu_r",
                        norm=TwoSlopeNorm(0.0, -lim, lim))
    ax.set_ylabel("y [m]")
    ax.legend(loc="best")
    cb = fig.colorbar(sc, ax=ax, shrink=0.85)
    cb.set_label(f"{Q.label('v_mps')} {lb} - {la} [{Q.display_unit('v_mps')}]\n(red: {lb} faster)")
    ax.set_title(f"Where {lb} is faster than {la}: {base.track_name}")
    off = sc.get_offsets()
    out = {"x_m": np.asarray(off[:, 0], dtype=float), "y_m": np.asarray(off[:, 1], dtype=float),
           "dv_mps": np.asarray(sc.get_array(), dtype=float) / MPS_TO_KMH,
           "_clim_kmh": tuple(float(c) for c in sc.get_clim())}
    save(fig, save_as, formats, overwrite=overwrite)
    return out


def _overlay(results, labels, save_as, xcol, ycol, xlabel, ylabel, title, fx=1.0, fy=1.0, style="-",
             formats=FORMATS, overwrite=False):
    results = _list(results)
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    out = {}
    for i, (res, lab) in enumerate(zip(results, _labels(results, labels))):
        ch = res.channels
        x, y = ch[xcol].to_numpy(), ch[ycol].to_numpy()
        line, = ax.plot(x * fx, y * fy, style, ms=3, color=f"C{i}", label=lab)
        xd, yd = _xy(line)
        out[lab] = {"x": xd / fx, ycol: yd / fy}
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    save(fig, save_as, formats, overwrite=overwrite)
    return out


def plot_speed(results, save_as=None, labels=None, formats=FORMATS, overwrite=False):
    """Fig. 6: speed against distance, the cars overlaid.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car, on the same track (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {s_m, v_mps}}``.
    """
    out = _overlay(results, labels, save_as, "s_m", "v_mps", Q.axis_label("s_m"), Q.axis_label("v_mps"),
                   f"Speed vs distance: {_list(results)[0].track_name}", fy=MPS_TO_KMH, formats=formats,
                   overwrite=overwrite)
    return {k: {"s_m": d["x"], "v_mps": d["v_mps"]} for k, d in out.items()}


def plot_lateral(results, save_as=None, labels=None, formats=FORMATS, overwrite=False):
    """Fig. 7: lateral acceleration against distance, the cars overlaid.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car, on the same track (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {s_m, ay_mps2}}``.
    """
    out = _overlay(results, labels, save_as, "s_m", "ay_mps2", Q.axis_label("s_m"), Q.axis_label("ay_mps2"),
                   f"Lateral acceleration vs distance: {_list(results)[0].track_name}", fy=MPS2_TO_G,
                   formats=formats, overwrite=overwrite)
    return {k: {"s_m": d["x"], "ay_mps2": d["ay_mps2"]} for k, d in out.items()}


def time_difference(base, other):
    """(s [m], other's time - base's time [s]) on the base run's nodes, times interpolated in distance."""
    _check_same_track([base, other])
    s0 = base.channels["s_m"].to_numpy()
    t1 = np.interp(s0, other.channels["s_m"].to_numpy(), other.channels["t_s"].to_numpy())
    return s0, t1 - base.channels["t_s"].to_numpy()


def plot_delta_time(results, save_as=None, labels=None, formats=FORMATS, overwrite=False):
    """Time of every car behind the first against distance (> 0: slower than the first car).

    The cars' times are interpolated on the first car's distance grid; runs on different tracks
    are refused.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car (at least two), on the same track (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {s_m, delta_t_s}}`` for the cars after the first [m, s].

    Raises
    ------
    qsslap.ArgumentError
        Fewer than two runs, or runs on different tracks (``results``).
    """
    results = _list(results)
    labs = _labels(results, labels)
    if len(results) < 2:
        from qsslap_vehicle.errors import ArgumentError

        raise ArgumentError("results", "a delta-time plot needs two runs or more")
    _check_same_track(results)
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    ax.axhline(0.0, color="C0", lw=1.0, label=f"{labs[0]} (reference)")
    out = {}
    for i, (res, lab) in enumerate(zip(results[1:], labs[1:]), start=1):
        s, dt = time_difference(results[0], res)
        line, = ax.plot(s, dt, color=f"C{i}", label=f"{lab} - {labs[0]}")
        xd, yd = _xy(line)
        out[lab] = {"s_m": xd, "delta_t_s": yd}
    ax.set_xlabel(Q.axis_label("s_m"))
    ax.set_ylabel(f"time behind {labs[0]} [s]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"Where the time goes (> 0: slower than {labs[0]}): {results[0].track_name}")
    save(fig, save_as, formats, overwrite=overwrite)
    return out


#: rows of :func:`plot_traces`: (channel(s), axis label, display factor)
TRACE_ROWS = (
    (("v_mps",), Q.axis_label("v_mps", sep="\n"), Q.factor("v_mps")),
    (("gear",), Q.axis_label("gear"), Q.factor("gear")),
    (("engine_speed_radps",), Q.axis_label("engine_speed_radps", sep="\n"), Q.factor("engine_speed_radps")),
    (("throttle", "brake"), f"{Q.label('throttle')} (-)\n{Q.label('brake')} (--)", 1.0),
    (("ax_mps2",), Q.axis_label("ax_mps2", symbol=True), Q.factor("ax_mps2")),
    (("ay_mps2",), Q.axis_label("ay_mps2", symbol=True), Q.factor("ay_mps2")),
)


def plot_traces(results, save_as=None, labels=None, formats=FORMATS, lateral=None, overwrite=False):
    """Stacked traces on one distance axis: speed, gear, engine speed, throttle/brake, ax, ay.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car, on the same track (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    lateral : bool, optional
        Draw the ay row (default: where the track has corners).
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {s_m, v_mps, gear, engine_speed_radps, throttle, brake, ax_mps2[, ay_mps2]}}`` (SI).
    """
    results = _list(results)
    labs = _labels(results, labels)
    if lateral is None:
        lateral = any(has_corners(r) for r in results)
    rows = [r for r in TRACE_ROWS if lateral or r[0] != ("ay_mps2",)]
    h = 1.55 * len(rows) + 1.0
    fig, axes = plt.subplots(len(rows), 1, figsize=(8.5, h), sharex=True)
    # a fixed layout (constrained layout costs most of this figure's time with six axes)
    fig.subplots_adjust(left=0.11, right=0.98, top=1 - 0.45 / h, bottom=0.5 / h, hspace=0.12)
    out = {lab: {} for lab in labs}
    for ax, (cols, ylabel, f) in zip(axes, rows):
        for i, (res, lab) in enumerate(zip(results, labs)):
            ch = res.channels
            for col, ls in zip(cols, ("-", "--")):
                drawstyle = "steps-post" if col == "gear" else "default"
                line, = ax.plot(ch["s_m"].to_numpy(), ch[col].to_numpy() * f, ls=ls, color=f"C{i}",
                                drawstyle=drawstyle, label=lab if (ax is axes[0] and ls == "-") else None)
                x, y = _xy(line)
                out[lab]["s_m"] = x
                out[lab][col] = y / f
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[1].yaxis.get_major_locator().set_params(integer=True)
    axes[0].legend(loc="best", ncol=min(len(labs), 3))
    axes[-1].set_xlabel(Q.axis_label("s_m"))
    fig.suptitle(f"Traces: {results[0].track_name}")
    save(fig, save_as, formats, overwrite=overwrite)
    return out


def _radius(ch):
    k = ch["curvature_1pm"].to_numpy()
    mask = k != 0.0
    return 1.0 / np.abs(k[mask]), mask


def _plain_log_axis(axis):
    """Log axis with plain tick labels (6, 10, 20, not 6x10^0); minor labels at 2, 3, 5 per decade
    (every minor tick on an axis spanning less than a decade)."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    def plain(x, _pos=None):
        return f"{x:g}"

    def minor(x, _pos=None):
        if x <= 0:
            return ""
        lo, hi = sorted(axis.get_view_interval())
        if lo > 0 and hi / lo < 10.0:  # less than a decade: label every minor tick
            return f"{x:g}"
        m = x / 10 ** np.floor(np.log10(x) + 1e-9)
        return f"{x:g}" if round(m, 6) in (2.0, 3.0, 5.0) else ""

    axis.set_major_locator(LogLocator(base=10.0))
    axis.set_major_formatter(FuncFormatter(plain))
    axis.set_minor_locator(LogLocator(base=10.0, subs=(1.5, 2, 3, 4, 5, 6, 7, 8, 9)))
    axis.set_minor_formatter(FuncFormatter(minor))


def plot_ay_vs_radius(results, save_as=None, labels=None, formats=FORMATS, overwrite=False):
    """Fig. 8: lateral acceleration (magnitude) against corner radius, at every cornering node.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car, on the same track (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {radius_m, ay_abs_mps2}}``.
    """
    results = _list(results)
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    out = {}
    for i, (res, lab) in enumerate(zip(results, _labels(results, labels))):
        ch = res.channels
        r, mask = _radius(ch)
        ay = np.abs(ch["ay_mps2"].to_numpy()[mask])
        line, = ax.plot(r, ay * MPS2_TO_G, "o", ms=3, alpha=0.6, color=f"C{i}", label=lab)
        x, y = _xy(line)
        out[lab] = {"radius_m": x, "ay_abs_mps2": y * G_MPS2}
    ax.set_xscale("log")
    _plain_log_axis(ax.xaxis)
    ax.set_xlabel("corner radius [m]")
    ax.set_ylabel(f"|{Q.label('ay_mps2')}| [{Q.display_unit('ay_mps2')}]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(f"Lateral acceleration vs corner radius: {results[0].track_name}")
    save(fig, save_as, formats, overwrite=overwrite)
    return out


def gg_envelope(vehicle, v_mps, n=121):
    """The friction envelope (GGV slice) at speed ``v_mps`` on a flat road: (ay, ax) [m/s^2], closed.

    ay runs over the lateral limit (:func:`~qsslap_vehicle.tyre.lateral_limit_mps2`); at each ay
    (curvature ay / v^2) ax is the full-throttle acceleration
    (:func:`~qsslap_vehicle.envelope.accel_available_mps2`) on top and the full-braking
    deceleration (:func:`~qsslap_vehicle.envelope.decel_available_mps2`) below.
    """
    from qsslap_vehicle.envelope import accel_available_mps2, decel_available_mps2
    from qsslap_vehicle.tyre import lateral_limit_mps2

    p = vehicle.params()
    v = float(v_mps)
    ay_max = float(lateral_limit_mps2(p, v, 0.0))
    ay = ay_max * np.sin(np.linspace(-0.5 * np.pi, 0.5 * np.pi, n))
    vv = np.full_like(ay, v)
    k = ay / (v * v)
    zero = np.zeros_like(ay)
    up = np.asarray(accel_available_mps2(p, vv, k, zero), dtype=float)
    down = -np.asarray(decel_available_mps2(p, vv, k, zero), dtype=float)
    return np.concatenate([ay, ay[::-1], ay[:1]]), np.concatenate([up, down[::-1], up[:1]])


def envelope_speeds(results, n=3, step_kmh=10.0):
    """Up to ``n`` speeds [m/s] for the envelope slices: the 10/50/90 % quantiles of the first run's
    speeds at cornering nodes (all nodes without corners), rounded to ``step_kmh``, distinct."""
    ch = _list(results)[0].channels
    v = ch["v_mps"].to_numpy()
    corner = ch["curvature_1pm"].to_numpy() != 0.0
    v = v[corner] if corner.any() else v
    v = v[v > 1.0]
    if not v.size:
        return []
    qs = np.quantile(v, np.linspace(0.1, 0.9, n)) * MPS_TO_KMH
    kmh = sorted({max(step_kmh, float(np.round(q / step_kmh) * step_kmh)) for q in qs})
    return [k / MPS_TO_KMH for k in kmh]


def plot_gg(results, save_as=None, labels=None, formats=FORMATS, vehicles=None, speeds_mps=None,
            overwrite=False):
    """The g-g diagram: longitudinal against lateral acceleration at every node, over the cars'
    friction envelopes at a few speeds.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car, on the same track (car *i* drawn in colour ``C{i}``).
    save_as : str or os.PathLike, optional
        The file path without suffix: written as ``SAVE_AS.png`` and ``.svg`` (``formats``) by the one
        writer, its folder made; None: only drawn.
    labels : list of str, optional
        The cars' names in the legend (default: their names).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    vehicles : list of qsslap.Vehicle, optional
        The cars, in the order of ``results``: their envelopes (full throttle and full braking across
        the lateral limit) are drawn (none without).
    speeds_mps : sequence of float, optional
        The envelopes' speeds [m/s] (default: 1-3 speeds the runs cover).
    overwrite : bool, default False
        Replace existing files; else an existing one is refused, nothing written.

    Returns
    -------
    dict
        ``{label: {ay_mps2, ax_mps2, "envelope": {v_mps: {ay_mps2, ax_mps2}}}}``.
    """
    results = _list(results)
    labs = _labels(results, labels)
    vehicles = _list(vehicles) if vehicles is not None else []
    if speeds_mps is None:
        speeds_mps = envelope_speeds(results) if vehicles else []
    fig, ax = plt.subplots(figsize=(6.5, 6.0), layout="constrained")
    out = {lab: {} for lab in labs}
    styles = ("-", "--", ":", "-.")
    for i, (veh, lab) in enumerate(zip(vehicles, labs)):
        env = {}
        for j, v in enumerate(speeds_mps):
            ay, axx = gg_envelope(veh, v)
            line, = ax.plot(ay * MPS2_TO_G, axx * MPS2_TO_G, ls=styles[j % 4], color=f"C{i}", lw=1.1, alpha=0.8,
                            label=f"{lab} envelope {v * MPS_TO_KMH:.0f} km/h")
            x, y = _xy(line)
            env[float(v)] = {"ay_mps2": x * G_MPS2, "ax_mps2": y * G_MPS2}
        out[lab]["envelope"] = env
    for i, (res, lab) in enumerate(zip(results, labs)):
        ch = res.channels
        line, = ax.plot(ch["ay_mps2"] * MPS2_TO_G, ch["ax_mps2"] * MPS2_TO_G, "o", ms=3, color=f"C{i}",
                        alpha=0.5, mec="none", label=f"{lab} lap")
        x, y = _xy(line)
        out[lab].update({"ay_mps2": x * G_MPS2, "ax_mps2": y * G_MPS2})
    ax.axhline(0, color="0.5", lw=0.5)
    ax.axvline(0, color="0.5", lw=0.5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(Q.axis_label("ay_mps2"))
    ax.set_ylabel(Q.axis_label("ax_mps2"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower center", ncol=2 if len(labs) > 1 else 1)
    ax.set_title(f"g-g diagram: {results[0].track_name}")
    save(fig, save_as, formats, overwrite=overwrite)
    return out


# ----------------------------------------------------------------------------- which figures

VEHICLE_FIGURES = (("engine", "Engine torque and power vs engine speed", plot_engine),
                   ("tractive_force", "Tractive force per gear and resistive force vs speed", plot_tractive_force))


def write_vehicle_plots(vehicles, directory, labels=None, prefix="", formats=FORMATS, *, overwrite=False) -> list[Path]:
    """Write the vehicle figures (engine, tractive force) of a set of cars, once, into a folder.

    Parameters
    ----------
    vehicles : qsslap.Vehicle or list of qsslap.Vehicle
        The cars.
    directory : str or os.PathLike
        The folder (made if missing).
    labels : list of str, optional
        The cars' names in the legends.
    prefix : str, default ""
        Starts every file name.
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace figures already there (the command line does); else every file is checked first
        and an existing one refused, nothing written.

    Returns
    -------
    list of pathlib.Path
        The stems written (``DIR/PREFIXengine``, ``DIR/PREFIXtractive_force``; each as every format).
    """
    d = _plots_dir(directory)
    vehicles = _list(vehicles)
    stems = [d / f"{prefix}{name}" for name, _cap, _func in VEHICLE_FIGURES]
    if not overwrite:
        check_new([p for stem in stems for p in figure_paths(stem, formats)])
    for stem, (_name, _cap, func) in zip(stems, VEHICLE_FIGURES):
        func(vehicles, stem, labels, formats=formats, overwrite=overwrite)
    return stems


def event_figures(results, labels, vehicles=()):
    """The figures one event's runs get: ``[(name, caption, draw(save_as, formats, overwrite=False))]``.

    Speed and the stacked traces always; with two cars or more on the same track the delta
    time and the speed-difference maps against the first car; where the track has corners the
    g-g diagram (with the envelopes where ``vehicles`` are given); the shared-scale track maps
    where the track has corners and the speed varies along it (not on the skid pad); the
    ay-vs-radius plot where the track has two corner radii or more.
    """
    results = _list(results)
    labels = _labels(results, labels)
    vehicles = _list(vehicles) if vehicles else []
    corners = any(has_corners(r) for r in results)
    # a map of one colour says nothing: maps only where a car's speed varies along the lap (not the skid pad)
    varies = any(np.ptp(r.channels["v_mps"].to_numpy()) * MPS_TO_KMH > 1.0 for r in results)
    same = len(results) > 1 and tracks_match(results)
    figs = [("speed", "Speed vs distance",
             lambda p, f, o=False: plot_speed(results, p, labels, formats=f, overwrite=o))]
    if same:
        figs.append(("delta_time", f"Time behind {labels[0]} vs distance",
                     lambda p, f, o=False: plot_delta_time(results, p, labels, formats=f, overwrite=o)))
    figs.append(("traces", "Speed, gear, engine speed, throttle/brake, ax" + (", ay" if corners else ""),
                 lambda p, f, o=False: plot_traces(results, p, labels, formats=f, lateral=corners,
                                                   overwrite=o)))
    if corners:
        figs.append(("gg", "g-g diagram" + (" over the friction envelopes" if vehicles else ""),
                     lambda p, f, o=False: plot_gg(results, p, labels, formats=f, overwrite=o,
                                                   vehicles=vehicles if len(vehicles) == len(results) else None)))
        if len(np.unique(np.concatenate([corner_radii(r) for r in results]))) >= 2:
            figs.append(("ay_vs_radius", "Lateral acceleration vs corner radius",
                         lambda p, f, o=False: plot_ay_vs_radius(results, p, labels, formats=f, overwrite=o)))
    if corners and varies:
        figs.append(("track_map", "Track map coloured by speed (one scale for all cars)",
                     lambda p, f, o=False: plot_track_maps(results, p, labels, formats=f, overwrite=o)))
        if same:
            for i in range(1, len(results)):
                name = "track_map_delta" if len(results) == 2 else f"track_map_delta_{i + 1}"
                figs.append((name, f"Speed difference {labels[i]} - {labels[0]} on the track",
                             lambda p, f, o=False, i=i: plot_track_map_delta(
                                 results[0], results[i], p, [labels[0], labels[i]], formats=f, overwrite=o)))
    return figs


def _plots_dir(directory):
    return make_dir(directory)


def write_plots(results, directory, *, vehicles=(), labels=None, prefix="", vehicle_figures=True,
                formats=FORMATS, overwrite=False) -> list[Path]:
    """Write the figures of one event's runs (one Result per car, same track) into a folder.

    Which figures (README, "Commands"): speed and the stacked traces always; with two cars or
    more the delta time and the speed-difference maps against the first car; where the track
    has corners the g-g diagram and, where the speed varies, the shared-scale track maps; the
    ay-against-radius plot where the track has two corner radii or more.

    Parameters
    ----------
    results : qsslap.Result or list of qsslap.Result
        One run per car, on the same track.
    directory : str or os.PathLike
        The folder (made if missing).
    vehicles : sequence of qsslap.Vehicle, default ()
        The cars, in the order of ``results``: the g-g envelopes and, with ``vehicle_figures``,
        the engine and tractive-force figures.
    labels : list of str, optional
        The cars' names (default: their names).
    prefix : str, default ""
        Starts every file name (e.g. ``"endurance_"``).
    vehicle_figures : bool, default True
        Write the vehicle figures too (pass False when writing several events of the same cars, and
        call :func:`write_vehicle_plots` once).
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace figures already there (the command line does); else every file is checked before
        the first is drawn and an existing one refused, nothing written.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Examples
    --------
    >>> import qsslap
    >>> from qsslap.present.plots import write_plots
    >>> cars = [qsslap.load_vehicle(f"vehicles/{n}.toml") for n in ("rs8", "rs9")]
    >>> runs = [qsslap.run_event("endurance", car).result for car in cars]
    >>> write_plots(runs, "plots", vehicles=cars, prefix="endurance_")
    """
    results = _list(results)
    d = _plots_dir(directory)
    vehicles = _list(vehicles) if vehicles else []
    labels = _labels(results, labels) if results else (list(labels) if labels else None)
    figs = event_figures(results, labels, vehicles) if results else []
    with_vehicle = bool(vehicles and vehicle_figures)
    if not overwrite:
        names = [name for name, _cap, _f in VEHICLE_FIGURES] if with_vehicle else []
        check_new([p for name in names + [name for name, _cap, _d in figs]
                   for p in figure_paths(d / f"{prefix}{name}", formats)])
    written = []
    if with_vehicle:
        vl = labels if labels is not None and len(labels) == len(vehicles) else None
        written += write_vehicle_plots(vehicles, d, vl, prefix, formats, overwrite=overwrite)
    for name, _cap, draw in figs:
        draw(d / f"{prefix}{name}", formats, overwrite)
        written.append(d / f"{prefix}{name}")
    return [p for w in written for p in figure_paths(w, formats)]
