"""Everything the command line prints: KPI tables, the points table, track summaries, JSON.

Display units only here (and in the report): :func:`qsslap.display.display`.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..display import DISPLAY, display  # noqa: F401  (DISPLAY: the suffix table, for readers)


def kpi_table(kpis: dict, title: str = "") -> str:
    """One KPI per line, in display units, under ``title``."""
    rows, seen = [], set()
    for k, v in kpis.items():
        label, text = display(k, v)
        if label not in seen:  # e.g. ay_max_mps2 and ay_max_g both show as "ay_max [g]"
            seen.add(label)
            rows.append((label, text))
    width = max(len(r[0]) for r in rows)
    lines = [title] if title else []
    lines += [f"  {label:<{width}}  {text:>14}" for label, text in rows]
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
    from ..report import points_rows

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
    from ..trackplots import track_line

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
    return (f"{counts.output}: {counts.total} setups, {counts.skipped} already there, {counts.done} run "
            f"in {counts.elapsed_s:.2f} s ({counts.setups_per_s:.1f} setups/s)")
