"""The FSAE dynamic events as runs of :func:`qsslap.simulate`.

==============  ====================================================================
acceleration    75 m from rest at the start line (``staged_m=0.30``: from rest 0.30 m
                behind the line, timed from the line, as rule D.9 stages the car)
skidpad         a steady-state lap of the closed circle (centre-line radius 9.125 m)
autocross       one run of an open course from a standing start
endurance       a standing-start first lap, then flying laps to ~22 km; energy and fuel
                for the whole run
==============  ====================================================================

Each event works on the bundled track (``tracks/``) by default and takes any other track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qsslap_vehicle.errors import ArgumentError, InputError

from ..io.bundled import bundled_dir
from ..io.track_files import load_track
from ..model.quantities import ADDITIVE_KPIS
from ..model.track import Segment, Track
from .results import Result
from .simulate import make_backend, simulate

EVENTS = ("acceleration", "skidpad", "autocross", "endurance")
TRACKS_DIR = bundled_dir("tracks")
DEFAULT_TRACKS = {e: TRACKS_DIR / f"{e}.csv" for e in EVENTS}
ENDURANCE_DISTANCE_M = 22_000.0  #: FSAE D.12: about 22 km


@dataclass
class EventResult:
    """One event's outcome, as :func:`run_event` returns it.

    Attributes
    ----------
    event : str
        The event's name.
    kpis : dict
        The event's KPIs (SI, unit-suffixed keys, as `qsslap.Result.kpis`) with ``time_s`` [s], the
        event's time, and the event's own: ``ay_steady_mps2`` and ``gear_engaged`` (skid pad);
        ``staged_m`` and ``v_at_start_line_mps`` (a staged acceleration); ``laps``,
        ``first_lap_time_s``, ``lap_energy_J`` and ``lap_fuel_kg`` (endurance, whose energy and fuel
        KPIs are of the whole run).
    runs : dict
        Run name -> qsslap.Result: ``"lap"`` (the timed run; for endurance a flying lap) and, for
        endurance, ``"first_lap"`` (the standing-start lap).
    """

    event: str
    kpis: dict
    runs: dict = field(default_factory=dict)  #: name -> Result

    @property
    def result(self) -> Result:
        """The main run, a `qsslap.Result`: the one lap or run the event times (endurance: a flying lap)."""
        return self.runs["lap"]


def default_track(event):
    path = DEFAULT_TRACKS[event]
    if not path.exists():
        raise InputError(path, None, "bundled track is missing (give a track file)")
    return load_track(path)


def run_event(event, vehicle, track=None, *, ds=None, compat=None, backend="native", fmu=None,
              staged_m=0.0, laps=None, start=None) -> EventResult:
    """Run one FSAE event.

    * ``acceleration``: 75 m from rest at the start line (``staged_m``: from rest that far behind
      it, timed from the line);
    * ``skidpad``: the steady-state (periodic) lap of the circle; adds ``ay_steady_mps2`` [m/s^2]
      and ``gear_engaged``;
    * ``autocross``: one run of an open course from a standing start;
    * ``endurance``: a standing-start first lap, then flying laps to ~22 km: ``time_s`` is the
      whole run, ``lap_time_s`` one flying lap, energy and fuel for the whole run.

    Parameters
    ----------
    event : {"acceleration", "skidpad", "autocross", "endurance"}
        The event.
    vehicle : qsslap.Vehicle
        The car.
    track : qsslap.Track or str or os.PathLike, optional
        The track, or a track file; default the event's bundled track (``tracks/EVENT.csv``).
    ds : float, optional
        Mesh spacing [m] (default 0.5 m; 0.25 m with ``compat="optimumlap"``).
    compat : {None, "optimumlap"}, optional
        OptimumLap 1.0.5's numerics (as `qsslap.simulate`).
    backend : {"native", "fmu"}, default "native"
        The vehicle model.
    fmu : str or os.PathLike, optional
        The FMU of ``backend="fmu"`` (default: the user-cache FMU).
    staged_m : float, default 0.0
        Acceleration: the car starts this far [m] behind the start line and is timed from it
        (0.30 m is rule D.9's staging); adds ``staged_m`` and ``v_at_start_line_mps`` [m/s].
    laps : int, optional
        Endurance: number of laps (default: the whole number nearest 22 km / lap length, at least 1).
    start : {None, "standing", "rolling"}, optional
        Overrides the event's start: ``"rolling"`` runs a closed track as its periodic flying lap,
        ``"standing"`` starts it from rest.

    Returns
    -------
    EventResult
        ``kpis`` (SI, with ``time_s`` [s], the event's time) and the runs (``result``: the timed run).

    Raises
    ------
    qsslap.ArgumentError
        An unknown event or a bad argument, naming it.
    qsslap.InputError
        A track of the wrong kind (acceleration and autocross need an open track, skid pad and
        endurance a closed one), a missing bundled track, or a car that cannot move on it.

    Examples
    --------
    >>> import qsslap
    >>> ev = qsslap.run_event("acceleration", qsslap.load_vehicle("vehicles/rs8.toml"))
    >>> round(ev.kpis["time_s"], 3)
    4.635
    """
    _check_arguments(event, vehicle, track, staged_m, laps, start)
    if track is None:
        track = default_track(event)
    elif not isinstance(track, Track):
        track = load_track(track)
    caps = make_backend(vehicle, backend, fmu, compat)
    kw = dict(ds=ds, compat=compat, caps=caps)
    if event == "acceleration":
        return _acceleration(vehicle, track, staged_m, kw, start)
    if event == "skidpad":
        return _skidpad(vehicle, track, kw, start)
    if event == "autocross":
        return _single(event, vehicle, track, kw, start)
    return _endurance(vehicle, track, kw, laps, start)


def _number(value) -> bool:
    import numbers

    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _check_arguments(event, vehicle, track, staged_m, laps, start):
    """The arguments of :func:`run_event`, checked where the call enters: a wrong type or value is
    an ArgumentError naming the argument, not a TypeError from deep inside."""
    import os

    from qsslap_vehicle.errors import ArgumentTypeError
    from qsslap_vehicle.vehicle import Vehicle

    if not isinstance(event, str) or event not in EVENTS:
        raise ArgumentError("event", f"unknown event {event!r} (expected one of {', '.join(EVENTS)})")
    if not isinstance(vehicle, Vehicle):
        raise ArgumentTypeError("vehicle", f"must be a Vehicle (qsslap.load_vehicle), got {type(vehicle).__name__}")
    if track is not None and not isinstance(track, (Track, str, os.PathLike)):
        raise ArgumentTypeError("track", f"must be a Track, a track file path or None, got {type(track).__name__}")
    if not _number(staged_m):
        raise ArgumentTypeError("staged_m", f"must be a number of metres, got {type(staged_m).__name__} "
                                            f"{staged_m!r}")
    if laps is not None and not _number(laps):
        raise ArgumentTypeError("laps", f"must be a whole number >= 1, got {type(laps).__name__} {laps!r}")
    if laps is not None and not (math.isfinite(laps) and int(laps) == laps and laps >= 1):
        raise ArgumentError("laps", f"must be a whole number >= 1, got {laps!r}")
    if not (start is None or (isinstance(start, str) and start in ("standing", "rolling"))):
        raise ArgumentError("start", f"must be standing or rolling, got {start!r}")


def _start_speed(track, start):
    """start_speed_mps for simulate(): None = the track's natural start (open: standing)."""
    if start == "rolling":
        if not track.closed:
            raise InputError(track.source, "start", "a rolling start needs a closed track (its periodic lap)")
        return None
    if start == "standing" and track.closed:
        return 0.0
    return None


def _kpis(res: Result, **extra):
    k = dict(res.kpis)
    k["time_s"] = res.lap_time
    k.update(extra)
    return k


def _single(event, vehicle, track, kw, start):
    res = simulate(vehicle, track, start_speed_mps=_start_speed(track, start), **kw)
    return EventResult(event, _kpis(res), {"lap": res})


def _acceleration(vehicle, track, staged_m, kw, start):
    if track.closed:
        raise InputError(track.source, "closed", "the acceleration event needs an open track")
    if not (math.isfinite(staged_m) and staged_m >= 0):
        raise ArgumentError("staged_m", f"must be >= 0 m, got {staged_m!r}")
    if staged_m == 0.0 or kw.get("compat") == "optimumlap":
        return _single("acceleration", vehicle, track, kw, start)
    run_in = Segment(staged_m)
    if track.segments and track.segments[0].radius_m == 0.0:
        segs = (Segment(track.segments[0].length_m + staged_m),) + track.segments[1:]
    else:
        segs = (run_in,) + tuple(track.segments)
    staged = Track(track.name, False, segs, source=track.source)
    res = simulate(vehicle, staged, **kw)
    ch = res.channel_arrays()
    t_line = float(np.interp(staged_m, ch["s_m"], ch["t_s"]))
    v_line = float(np.interp(staged_m, ch["s_m"], ch["v_mps"]))
    k = _kpis(res, time_s=res.lap_time - t_line, lap_time_s=res.lap_time - t_line, staged_m=staged_m,
              v_at_start_line_mps=v_line)
    return EventResult("acceleration", k, {"lap": res})


def _skidpad(vehicle, track, kw, start):
    if not track.closed:
        raise InputError(track.source, "closed", "the skid pad event needs a closed track (one timed circle)")
    res = simulate(vehicle, track, start_speed_mps=_start_speed(track, start), **kw)
    k = _kpis(res)
    ch = res.channel_arrays()
    k["ay_steady_mps2"] = float(np.abs(ch["ay_mps2"]).mean())
    k["gear_engaged"] = int(np.bincount(ch["gear"]).argmax())
    return EventResult("skidpad", k, {"lap": res})


def _endurance(vehicle, track, kw, laps, start):
    if not track.closed:
        raise InputError(track.source, "closed", "the endurance event needs a closed track")
    n = laps if laps is not None else max(1, round(ENDURANCE_DISTANCE_M / track.length))
    if int(n) != n or n < 1:
        raise ArgumentError("laps", f"must be a whole number >= 1, got {laps!r}")
    n = int(n)
    flying = simulate(vehicle, track, **kw)
    if start == "rolling":
        first = flying
    elif kw.get("compat") == "optimumlap":
        first = simulate(vehicle, track, start_speed_mps=1.0, **kw)  # OptimumLap's open-track start
    else:
        # first lap from rest, braking into the line at the flying lap's speed there
        first = simulate(vehicle, track, start_speed_mps=0.0, end_speed_mps=float(flying.channel_arrays()["v_mps"][0]),
                         **kw)
    total_t = first.lap_time + (n - 1) * flying.lap_time
    fk, lk = first.kpis, flying.kpis
    k = dict(lk)
    k.update({key: fk[key] + (n - 1) * lk[key] for key in ADDITIVE_KPIS + ("gear_shifts",) if key in lk})
    k.update({
        "time_s": total_t,
        "lap_time_s": flying.lap_time,
        "first_lap_time_s": first.lap_time,
        "laps": n,
        "distance_m": n * track.length,
        "v_avg_mps": n * track.length / total_t,
        "v_min_mps": min(fk["v_min_mps"], lk["v_min_mps"]),
        "lap_energy_J": lk["energy_J"],
        "lap_fuel_kg": lk["fuel_kg"],
    })
    if "battery_used_pct" in lk and lk["battery_energy_J"]:  # the whole run's share of the battery
        k["battery_used_pct"] = lk["battery_used_pct"] * k["battery_energy_J"] / lk["battery_energy_J"]
    return EventResult("endurance", k, {"lap": flying, "first_lap": first})


def run_all(vehicle, tracks=None, **kw) -> dict:
    """All four FSAE events, each as :func:`run_event`.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The car.
    tracks : dict, optional
        Event name -> its track (a Track or a track file); an event not in it runs on its bundled track.
    **kw
        The keyword arguments of :func:`run_event` (``ds``, ``compat``, ``backend``, ``fmu``,
        ``staged_m``, ``laps``, ``start``), the same for every event.

    Returns
    -------
    dict
        Event name -> EventResult, in the order acceleration, skidpad, autocross, endurance.
    """
    tracks = tracks or {}
    return {e: run_event(e, vehicle, tracks.get(e), **kw) for e in EVENTS}
