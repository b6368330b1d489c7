"""Everything the command line prints: KPI tables, the points table, track summaries, JSON.

Labels, display units and factors: the registry's (:mod:`qsslap.model.quantities`; a detail row:
:func:`qsslap.present.display.display`); numbers of 4 significant digits: :func:`qsslap.present.display.number`.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..model import quantities as Q
from ..model.quantities import FIRST_SCREEN, QUANTITIES, factor, heading
from ..present.display import display, number


def kpi_table(kpis: dict, title: str = "", skip=()) -> str:
    """One KPI per line, in display units, under ``title`` (keys in ``skip`` left out)."""
    rows, seen = [], set()
    for k, v in kpis.items():
        if k in skip:
            continue
        label, text = display(k, v)
        if text.startswith("-") and text.strip("-0.") == "":
            text = text[1:]  # never "-0.0000"
        if label not in seen:  # e.g. ay_max_mps2 and ay_max_g both show as "ay_max [g]"
            seen.add(label)
            rows.append((label, text))
    width = max(len(r[0]) for r in rows)
    lines = [title] if title else []
    lines += [f"  {label:<{width}}  {text:>14}" for label, text in rows]
    return "\n".join(lines)


def detail_skip(kpis: dict, electric: bool) -> set:
    """Rows of a per-event table that do not apply: internal counts, a lap time equal to the
    event time, battery rows of a combustion car, fuel rows of an electric one (the registry's ``scope``)."""
    skip = {q.name for q in QUANTITIES if q.scope in ("internal", "combustion" if electric else "electric")}
    lap, t = kpis.get("lap_time_s"), kpis.get("time_s")
    if lap is not None and t is not None and math.isclose(lap, t, rel_tol=1e-9):
        skip.add("lap_time_s")
    return skip


#: the first screen's rows (KPI names; labels, units and factors: the registry's, in its first-screen wording)
FIRST_SCREEN_ROWS = ("time_s", "laps", "v_avg_mps", "v_max_mps", "ay_max_mps2", "ax_max_mps2", "ax_min_mps2")
FIRST_SCREEN_ELECTRIC = ("battery_energy_J", "battery_used_pct")  #: battery_used_pct: where a capacity is given
FIRST_SCREEN_COMBUSTION = ("fuel_l",)


def _first_screen_rows(electric, with_capacity):
    """(label, KPI key, factor to the display unit) of the first screen's rows."""
    keys = list(FIRST_SCREEN_ROWS)
    if electric:
        keys += [k for k in FIRST_SCREEN_ELECTRIC if with_capacity or k != "battery_used_pct"]
    else:
        keys += FIRST_SCREEN_COMBUSTION
    keys.append("co2_kg")
    return [(heading(k, FIRST_SCREEN), k, factor(k, FIRST_SCREEN)) for k in keys]


def event_table(events: dict, electric: bool, score: dict | None = None, title: str = "",
                dnf: dict | None = None) -> str:
    """The first screen of ``qsslap event``: events as columns, a few rows in display units.

    ``events``: event -> KPIs (SI); ``score``: a ``points.score_car`` dict (adds the points rows);
    ``dnf``: event -> the laps covered, for the events the car does not finish (an electric car's
    empty battery): their time reads ``DNF`` and their laps ``covered of N``, not a finish time.
    Every number has 4 significant digits (:func:`number`); ``--json`` holds the same values in SI.
    """
    dnf = dnf or {}
    names = list(events)
    with_capacity = any("battery_used_pct" in k for k in events.values())
    rows = []
    for label, key, f in _first_screen_rows(electric, with_capacity):
        if not any(key in k for k in events.values()):
            continue
        if key == "laps":
            cells = [(f"{dnf[e]} of {int(k[key])}" if e in dnf else str(int(k[key]))) if key in k else ""
                     for e, k in events.items()]
        elif key == "time_s":
            cells = [("DNF" if e in dnf else number(k[key] * f)) if key in k else "" for e, k in events.items()]
        else:
            cells = [number(k[key] * f) if key in k else "" for k in events.values()]
        rows.append((label, cells))
    if score is not None:
        cells = [f"{number(score[e]['points'])} / {score[e]['max_points']:g}" if e in score else "" for e in names]
        rows.append(("points", cells))
    w0 = max(len(r[0]) for r in rows)
    widths = [max(len(n), *(len(r[1][i]) for r in rows)) for i, n in enumerate(names)]
    lines = [title] if title else []
    lines.append(f"  {'':<{w0}}  " + "  ".join(f"{n:>{w}}" for n, w in zip(names, widths)))
    lines += [f"  {lab:<{w0}}  " + "  ".join(f"{c:>{w}}" for c, w in zip(cells, widths)) for lab, cells in rows]
    if score is not None and "efficiency" in score:
        eff = score["efficiency"]
        lines.append(f"  {Q.label('efficiency_points')} {number(eff['points'])} / {eff['max_points']:g}; "
                     f"total {number(score['total'])} points ({score['rules'].upper()}, {score['competition']})")
    return "\n".join(lines)


def jsonable(x):
    """``x`` with non-finite floats as None (JSON has no NaN or Infinity)."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def to_json(x) -> str:
    """One line of strict JSON (non-finite floats as null)."""
    return json.dumps(jsonable(x))


def points_table(scores: dict) -> str:
    """``scores``: vehicle label -> score (``points.score_field``): events down, cars across."""
    from ..present.report import points_rows

    rows = points_rows(list(scores.values()))
    header = ["event", *scores]
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    first = next(iter(scores.values()))
    lines = [f"points ({first['rules'].upper()}, competition: {first['competition']})"]
    for r in [header, *rows]:
        lines.append("  " + "  ".join(str(x).ljust(w) if i == 0 else str(x).rjust(w)
                                      for i, (x, w) in enumerate(zip(r, widths))))
    return "\n".join(lines)


def track_summary(track) -> str:
    """A few lines describing a track: length, closure, stations, tightest radius."""
    from ..present.track_plots import track_line

    s, k, _, _ = track_line(track)
    kmax = float(np.nanmax(np.abs(k))) if len(k) else 0.0
    lines = [f"{track.name}: {'closed lap' if track.closed else 'open run'}, length {track.length:.3f} m"]
    if track.segments:
        lines.append(f"  {len(track.segments)} segments")
    else:
        lines.append(f"  {len(track.station_s_m)} stations, spacing {np.median(np.diff(track.station_s_m)):.3g} m")
    lines.append(f"  tightest radius {1 / kmax:.2f} m" if kmax > 0 else "  straight")
    if len(k) > 1:
        turning = float(np.sum(0.5 * (k[1:] + k[:-1]) * np.diff(s)))
        lines.append(f"  total turning {math.degrees(turning):.1f} deg")
    meta = track.meta
    if "kind" in meta:
        lines.append(f"  imported from {meta['kind']} data, filter {meta.get('smooth_m', 0):g} m")
    sk = meta.get("skidpad")
    if sk:
        lines.append(f"  skid pad: {sk['circle']} circle, fitted centre-line radius {sk['radius_m']:.3f} m")
    return "\n".join(lines)


def sweep_summary(counts) -> str:
    """The line ``qsslap sweep`` ends with (``counts``: :class:`qsslap.sweeps.SweepCounts`)."""
    text = f"{counts.output}: {counts.total} setups, {counts.skipped} already there, {counts.done} run"
    if not counts.done:
        return text + " (nothing left to run)"
    return text + f" in {counts.elapsed_s:.2f} s ({counts.setups_per_s:.1f} setups/s)"
