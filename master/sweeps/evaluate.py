"""What a sweep's setups run on and the rows they give: the one place both the local loop (:mod:`.run`) and the
Dask workers (:mod:`.dask`) evaluate setups.

:class:`Target` (a track or an FSAE event, the numerics and backend), :func:`evaluate_setup` (one setup, any
backend), :func:`evaluate_chunk` (a chunk of setups: batched on the native solver where it can be),
:func:`chunk_rows` (their table rows, with the warnings that hold for each setup) and :func:`add_points`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

from qsslap_vehicle.errors import InputError

from .store import ENVIRONMENT


def _batch():
    """The batched native solver (``qsslap.solver.batch``): the one place the sweeps import it."""
    from ..solver import batch

    return batch


@dataclass
class Target:
    """What each setup of a sweep runs: a track (`qsslap.simulate`) or an FSAE event (`qsslap.run_event`).

    Attributes
    ----------
    track : qsslap.Track, optional
        The track (None: the event's bundled track).
    event : str, optional
        An FSAE event name; None for a track run.
    ds : float, optional
        Mesh spacing [m] (None: the numerics' default).
    compat : {None, "optimumlap"}, optional
        OptimumLap 1.0.5's numerics.
    backend : {"native", "fmu"}, default "native"
        The vehicle model.
    fmu : str, optional
        The FMU file of ``backend="fmu"``.
    start_speed_mps : float, optional
        Start speed [m/s] of a track run (None: the track's natural start).
    staged_m : float, default 0.0
        Acceleration event: the distance [m] behind the start line the car starts.
    laps : int, optional
        Endurance: number of laps (None: ~22 km).
    start : {None, "standing", "rolling"}, optional
        Overrides an event's start.
    kpis : {"full", "time"}, default "full"
        Every KPI of a run, or the lap time only (track runs on the batched native solver only).
    competition : str, optional
        A competition file: the points of each event run (`qsslap.analysis.points`).
    """

    track: object = None  #: a Track (None: the event's bundled track)
    event: str | None = None
    ds: float | None = None
    compat: str | None = None
    backend: str = "native"
    fmu: str | None = None
    start_speed_mps: float | None = None  #: track runs
    staged_m: float = 0.0  #: events
    laps: int | None = None
    start: str | None = None
    kpis: str = "full"  #: full | time (track runs on the batched native solver only)
    competition: str | None = None  #: competition data for points (qsslap.analysis.points)

    @property
    def time_key(self):
        """The time column of the rows: ``"time_s"`` for an event, ``"lap_time_s"`` for a track."""
        return "time_s" if self.event else "lap_time_s"

    @property
    def batched(self):
        """True where the setups run on the batched native solver (a track, the native backend, default numerics)."""
        return self.event is None and self.backend == "native" and self.compat is None


def evaluate_setup(vehicle, target: Target) -> dict:
    """KPIs of one setup, one at a time (any backend, numerics or event); ``error`` on failure."""
    from ..simulation.events import run_event
    from ..simulation.simulate import simulate

    try:
        if target.event:
            r = run_event(target.event, vehicle, target.track, ds=target.ds, compat=target.compat,
                          backend=target.backend, fmu=target.fmu, staged_m=target.staged_m, laps=target.laps,
                          start=target.start)
            k = dict(r.kpis)
            if target.competition:
                add_points(target, r, k, bool(vehicle["engine.electric"]))
        else:
            res = simulate(vehicle, target.track, ds=target.ds, compat=target.compat, backend=target.backend,
                           fmu=target.fmu, start_speed_mps=target.start_speed_mps)
            k = dict(res.kpis)
            k["lap_time_s"] = res.lap_time
            if target.kpis == "time":
                k = {"lap_time_s": res.lap_time, "sweeps": k["sweeps"]}
    except InputError as exc:
        text = str(exc).replace("\n", " ")
        if _environment(exc, target):  # not the setup's fault: run again on resume
            text = ENVIRONMENT + text
        return {target.time_key: math.nan, "error": text}
    k["error"] = ""
    return k


def _environment(exc, target) -> bool:
    """An error of the environment (the competition or FMU file missing or unreadable), not of the setup."""
    files = {str(Path(f)) for f in (target.competition, target.fmu) if f is not None}
    return exc.source in files or str(Path(exc.source)) in files


def evaluate_chunk(vehicle, target: Target, keys, indices, rows, threads=None, builder=None) -> list[dict]:
    """Rows (dicts) of the setups ``indices`` with parameter values ``rows``."""
    from .spec import changes_for

    if target.batched:
        return chunk_rows(vehicle, target, keys, indices, rows,
                          _batch_job(vehicle, target, keys, rows, threads, builder).solve().results())
    kp = [evaluate_setup(vehicle.replace(changes_for(vehicle, keys, r)), target) for r in rows]
    return chunk_rows(vehicle, target, keys, indices, rows, kp)


def _batch_job(vehicle, target, keys, rows, threads, builder):
    """The chunk's :class:`qsslap.solver.batch.BatchJob`, prepared (not yet solved)."""
    from .spec import changes_for

    batch = _batch()
    builder = builder or batch.ParamsBuilder(vehicle)
    return batch.BatchJob.prepare(vehicle, target.track, [changes_for(vehicle, keys, r) for r in rows], ds=target.ds,
                                  start_speed_mps=target.start_speed_mps, kpis=target.kpis, threads=threads,
                                  builder=builder)


def chunk_rows(vehicle, target: Target, keys, indices, rows, kp) -> list[dict]:
    """The table rows of the setups ``indices`` (parameter values ``rows``) from their KPI dicts ``kp``."""
    base = _base_caveats(vehicle, target)
    out = []
    for i, r, k in zip(indices, rows, kp):
        row = {"setup": int(i)}
        row.update({key: float(x) for key, x in zip(keys, r)})
        row.update(k)
        row["warnings"] = setup_warnings(base, keys, r, row, vehicle)
        out.append(row)
    return out


def _base_caveats(vehicle, target):
    """The baseline's warnings that hold for every setup (qsslap.analysis.warnings): vehicle ranges, tracks."""
    from ..analysis.warnings import track_caveats, vehicle_caveats
    from ..simulation.events import DEFAULT_TRACKS

    found = list(vehicle_caveats(vehicle))
    if target.event and target.competition:
        src = getattr(target.track, "source", None)
        bundled = src is None or Path(str(src)).resolve() == DEFAULT_TRACKS[target.event].resolve()
        found += track_caveats(_competition(str(target.competition)), {target.event: None if bundled else src})
    return found


def setup_warnings(base, keys, values, row, vehicle) -> str:
    """A row's ``warnings`` cell: the codes (``;``-separated, empty: none) of :mod:`qsslap.analysis.warnings`
    that hold for this setup (its rules): parameters outside the validated ranges (the swept ones checked at
    their values), a track not the competition's, points at the cap, a battery over capacity."""
    from ..analysis.warnings import Caveat, codes, over_capacity, typical_problem

    swept = {k.split("[")[0] for k in keys}
    found = [c for c in base if not (c.code == "outside_validated" and c.subject in swept)]
    for key, x in zip(keys, values):
        if typical_problem(vehicle, key.split("[")[0], x):
            found.append(Caveat("outside_validated", key, key))
    if row.get("points_at_cap"):
        found.append(Caveat("points_at_cap", "", ""))
    if over_capacity(row) is not None:
        found.append(Caveat("battery_over_capacity", "", ""))
    return codes(found)


@functools.lru_cache(maxsize=8)
def _competition(path):
    from ..analysis import points

    return points.load_competition(path)


def add_points(target: Target, result, kpis: dict, electric=None):
    """``points`` (and ``efficiency_points`` for endurance) of an event result, with competition data;
    ``points_at_cap`` (1 or 0): the time is at or below the competition's fastest, so the event's
    time points sit at their maximum and no longer change with the setup."""
    from ..analysis import points
    from ..analysis.warnings import at_points_cap

    score = points.score_car({target.event: result}, _competition(str(target.competition)), electric=electric)
    ev = score[target.event]
    kpis["points"] = float(ev["points"])
    kpis["points_at_cap"] = int(at_points_cap(ev))
    if "efficiency" in score:
        kpis["efficiency_points"] = float(score["efficiency"]["points"])
