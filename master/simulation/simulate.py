"""``simulate()``: mesh the track, run the three passes on a backend, build the result.

The orchestration is thin: the physics is in :mod:`qsslap_vehicle`, the passes in
:mod:`qsslap.solver.passes`, the channels and KPIs in :mod:`.results`.
"""

from __future__ import annotations

import math

import numpy as np

from qsslap_vehicle.errors import ArgumentError, ArgumentTypeError, InputError
from qsslap_vehicle.units import MPS_TO_KMH
from qsslap_vehicle.vehicle import Vehicle

from ..model.track import Mesh, Track, mesh_optimumlap
from ..solver.contract import NATIVE, Backend, check_backend
from ..solver.passes import DEFAULT_DS_M, MAX_SWEEPS, OPTIMUMLAP_DS_M, OPTIMUMLAP_START_MPS, TOL
from .results import Result, build_result


def make_backend(vehicle, backend="native", fmu=None, compat=None) -> Backend:
    """The capability object (:class:`~qsslap.solver.contract.Backend`) for ``vehicle`` on ``backend``
    ("native" or "fmu"; ``fmu``: the FMU's path for "fmu")."""
    if backend == NATIVE:
        from ..solver.native import NativeVehicle

        v = vehicle if compat == "optimumlap" else vehicle.without_overrides()
        return NativeVehicle(v.params())
    if backend == "fmu":
        from ..fmu.backend import FMUVehicle

        return FMUVehicle(fmu, vehicle, compat=compat)
    raise ArgumentError("backend", f"unknown backend {backend!r} (expected native or fmu)")


def simulate(vehicle, track: Track, *, ds=None, compat=None, backend="native", fmu=None,
             start_speed_mps=None, end_speed_mps=None, caps: Backend | None = None) -> Result:
    """Simulate one lap of a closed track (the periodic flying lap) or one run of an open track.

    The track is meshed (:meth:`qsslap.Track.mesh`), the three passes run on the backend (corner
    speed limits, the forward acceleration pass, the backward braking pass) and the result is
    built: ``lap_time`` at once, ``kpis`` and ``channels`` on first access.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The car (`qsslap.load_vehicle`).
    track : qsslap.Track
        The track (`qsslap.load_track`, `qsslap.import_track`).
    ds : float, optional
        Mesh spacing [m]; default 0.5 m (0.25 m with ``compat="optimumlap"``).
    compat : {None, "optimumlap"}, optional
        ``"optimumlap"`` reproduces OptimumLap 1.0.5's numerics (its mesh, Euler steps in time,
        1 m/s start) and uses the shift speeds and top speed stored in an ``.OLVeh``.
    backend : {"native", "fmu"}, default "native"
        The vehicle model: compiled native physics, or the vehicle FMU walked through FMI.
    fmu : str or os.PathLike, optional
        The FMU of ``backend="fmu"`` (default: the user-cache FMU, built on first use).
    start_speed_mps : float, optional
        Speed [m/s] at which the run enters the track: an open track starts standing (0 m/s;
        OptimumLap's numerics: 1 m/s) unless given; given for a closed track, the track is run
        as one lap from that speed instead of the periodic lap. At most the car's top speed.
    end_speed_mps : float, optional
        Cap [m/s] on the speed at the end of such a run (e.g. the first lap of endurance brakes
        into the flying laps); default numerics only.
    caps : qsslap.solver.contract.Backend, optional
        A backend made already (`qsslap.simulation.simulate.make_backend`, or any object
        implementing the contract), used instead of ``backend`` and ``fmu``.

    Returns
    -------
    qsslap.Result
        ``lap_time`` [s], ``kpis`` (dict, SI, unit-suffixed keys), ``channels`` (one row per node).

    Raises
    ------
    qsslap.ArgumentError
        A bad argument, naming it (``ds: ...``, ``start_speed_mps: ...``).
    qsslap.InputError
        The car cannot move on this track (the resistance exceeds the drive force), or the FMU
        refuses the vehicle.

    Examples
    --------
    >>> import qsslap
    >>> car = qsslap.load_vehicle("vehicles/rs8.toml")
    >>> res = qsslap.simulate(car, qsslap.load_track("tracks/skidpad.csv"))
    >>> round(res.lap_time, 3), round(res.kpis["ay_max_g"], 2)
    (4.389, 1.91)
    """
    if not isinstance(vehicle, Vehicle):
        raise ArgumentTypeError("vehicle", f"must be a Vehicle (qsslap.load_vehicle(path)), got {_what(vehicle)}")
    if not isinstance(track, Track):
        raise ArgumentTypeError("track", f"must be a Track (qsslap.load_track(path)), got {_what(track)}")
    if compat is not None and not isinstance(compat, str):
        raise ArgumentTypeError("compat", f"must be None or 'optimumlap', got {_what(compat)}")
    if compat not in (None, "optimumlap"):
        raise ArgumentError("compat", f"unknown numerics {compat!r} (expected optimumlap)")
    if compat == "optimumlap" and getattr(vehicle, "values", {}).get("model", 0.0) != 0.0:
        raise ArgumentError("compat", 'the OptimumLap numerics are point-mass only: this car is model = '
                                      '"load_transfer" (run it without compat, or set model = "point_mass")')
    start_speed_mps = check_speed(start_speed_mps, "start_speed_mps")
    end_speed_mps = check_speed(end_speed_mps, "end_speed_mps")
    if caps is None:
        caps = make_backend(vehicle, backend, fmu, compat)
    else:
        check_backend(caps)
    if start_speed_mps is not None:
        check_start_speed(start_speed_mps, caps, vehicle)
    if compat == "optimumlap":
        ds = OPTIMUMLAP_DS_M if ds is None else ds
        mesh = mesh_optimumlap(track, ds)
        if end_speed_mps is not None:
            raise ArgumentError("end_speed_mps", "not available with compat='optimumlap'")
        return _run_optimumlap(caps, vehicle, track, mesh, start_speed_mps)
    ds = DEFAULT_DS_M if ds is None else ds
    mesh = track.mesh(ds)
    return _run_default(caps, vehicle, track, mesh, start_speed_mps, end_speed_mps)


def _what(x) -> str:
    """A short description of an argument of the wrong type: its type and, for a string, the value."""
    if isinstance(x, (str, bytes)):
        text = repr(x)
        return f"{type(x).__name__} {text if len(text) <= 60 else text[:57] + '...'}"
    return "None" if x is None else type(x).__name__


def check_speed(value, argument) -> float | None:
    """``value`` [m/s] as a float (None stays None) if it is a finite number >= 0, else an
    :class:`ArgumentError` (:class:`ArgumentTypeError` for a non-number) naming ``argument``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ArgumentTypeError(argument, f"must be a speed in m/s (a number), got {_what(value)}")
    try:
        value = float(value)
    except OverflowError:
        value = math.inf
    if not math.isfinite(value) or value < 0.0:
        raise ArgumentError(argument, f"must be a finite speed >= 0 m/s, got {value:g}")
    return value


#: a start speed may exceed the car's top speed by this fraction (and is then started at the top
#: speed): the top speed the commands print (km/h or m/s, 4 significant digits) rounds it by up to
#: 0.05 %, so a start speed copied from it passes; anything faster is a speed the car cannot reach
START_SPEED_TOLERANCE = 1e-3


def top_speed_mps(caps: Backend) -> float:
    """The highest speed [m/s] the passes let the car of ``caps`` reach: its corner limit on a flat
    straight (the top speed at the rev limit in top gear, or the stored one with
    ``compat="optimumlap"``; lower only where downforce would take all of the tyres' grip)."""
    return float(caps.corner_many(np.zeros(1), np.zeros(1))[0])


def check_start_speed(start_speed_mps, caps: Backend, vehicle) -> None:
    """Refuse (:class:`ArgumentError` ``start_speed_mps``) a start speed above the car's top speed
    (:func:`top_speed_mps`, with :data:`START_SPEED_TOLERANCE`): the passes would start the run at
    the top speed instead, silently."""
    top = top_speed_mps(caps)
    if start_speed_mps > top * (1.0 + START_SPEED_TOLERANCE):
        raise ArgumentError("start_speed_mps", f"{start_speed_mps:g} m/s is above the top speed of {vehicle.name}, "
                            f"{top:.4g} m/s ({top * MPS_TO_KMH:.4g} km/h): the car cannot enter the track that fast")


def _check_profile(vehicle, track, mesh: Mesh, v, dt):
    """The solved profile, or an :class:`InputError` naming the cause: no NaN/inf/negative speed or
    time reaches the result (the passes' arithmetic met values it cannot take)."""
    if np.any(np.diff(mesh.s_m) <= 0.0):
        raise InputError(track.source, None, "the mesh has a step of zero length (a segment shorter than round-off)")
    if np.all(v > 0.0) and np.all(np.isfinite(v)) and np.all(np.isfinite(dt)) and np.all(dt >= 0.0):
        return
    if not np.all(np.isfinite(v)) and not np.any(v <= 0.0):
        raise InputError(vehicle.source, None, "the speed profile is not finite on this track (the vehicle's values "
                                               "overflow the numerics)")
    raise InputError(vehicle.source, None, "the car cannot move on this track (its speed falls to 0: "
                                           "the resistance exceeds the drive force)")


def _solver(caps: Backend):
    """The pass functions for ``caps``: compiled for the native backend, plain Python otherwise."""
    if caps.backend == NATIVE:
        from ..solver import native

        return native
    from ..solver.python import PythonSolver

    return PythonSolver(caps)


def _run_default(caps, vehicle, track, mesh: Mesh, start_speed_mps, end_speed_mps=None):
    s = _solver(caps)
    vlim = s.corner_limits(caps.p, mesh.curvature_1pm, mesh.grade_rad)
    # the native passes keep their capability queries, which the KPI stage takes where it asks the same
    kept = (np.empty((4, mesh.n - 1)), np.empty((4, mesh.n - 1))) if caps.backend == NATIVE else None
    if mesh.closed and start_speed_mps is None:
        start = int(np.argmin(vlim[:-1]))
        args = (caps.p, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad, vlim, start, TOL, MAX_SWEEPS)
        v, sweeps = s.profile_closed_kept(*args, *kept) if kept else s.profile_closed(*args)
    else:
        v0 = 0.0 if start_speed_mps is None else float(start_speed_mps)
        v_end = np.inf if end_speed_mps is None else float(end_speed_mps)
        args = (caps.p, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad, vlim, v0, v_end)
        v = s.profile_open_kept(*args, *kept) if kept else s.profile_open(*args)
        sweeps = 1
    dt = s.step_times(mesh.s_m, v)
    if not np.all(np.isfinite(dt)):
        raise InputError(vehicle.source, None, "the car cannot move on this track (speed stays 0)")
    if not (np.all(np.isfinite(v)) and np.all(np.diff(mesh.s_m) > 0.0)):
        _check_profile(vehicle, track, mesh, np.where(v == 0.0, 1.0, v), dt)  # 0 m/s at a standing start is fine
    return build_result(caps, vehicle, track, mesh, v, vlim, dt, compat=None, sweeps=sweeps, queries=kept)


def _run_optimumlap(caps, vehicle, track, mesh: Mesh, start_speed_mps):
    s = _solver(caps)
    vlim = s.corner_limits(caps.p, mesh.curvature_1pm, mesh.grade_rad)
    v0 = OPTIMUMLAP_START_MPS if start_speed_mps is None else float(start_speed_mps)
    if v0 <= 0:
        raise ArgumentError("start_speed_mps", "OptimumLap's numerics cannot start from 0 m/s")
    top = vehicle.params().top_speed_mps  # compat uses the stored top speed where the file has one
    if top < v0:
        raise InputError(vehicle.source, "top_speed_mps",
                         f"the top speed {top:.6g} m/s is below the start speed of OptimumLap's numerics ({v0:g} m/s)")
    v, lowered, sweeps = s.profile_optimumlap(caps.p, mesh.s_m, mesh.curvature_1pm,
                                              mesh.straight, mesh.grade_rad, vlim, mesh.closed, v0,
                                              TOL, MAX_SWEEPS)
    # Euler in time divides by the speed: a car that cannot move shows as speeds falling through 0
    # (negative times and speeds), not as an infinite time as in the default numerics
    dt = optimumlap_step_times(mesh.s_m, v, lowered)
    _check_profile(vehicle, track, mesh, v, dt)
    return build_result(caps, vehicle, track, mesh, v, vlim, dt, compat="optimumlap", sweeps=sweeps,
                        lowered=lowered)


def optimumlap_step_times(s, v, lowered):
    """OptimumLap's time steps (MODEL.md "Solver" 6): dt = ds / v_i on driving steps,
    ds / v_(i+2) for steps whose end node the backward pass lowered, and ds / v_(i+1) for the
    first step after a braking zone."""
    n = len(s)
    h = np.diff(s)
    dt = h / v[:-1]
    for i in range(n - 1):
        if lowered[i + 1] and i + 2 < n:
            dt[i] = h[i] / v[i + 2]
        elif lowered[i] and not lowered[i + 1]:
            dt[i] = h[i] / v[i + 1]
    return dt
