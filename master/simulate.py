"""``simulate()``: mesh the track, run the three passes on a backend, build the result.

The orchestration is thin: the physics is in :mod:`qsslap_vehicle`, the passes in
:mod:`.solver.passes`, the channels and KPIs in :mod:`.results`.
"""

from __future__ import annotations

import numpy as np

from qsslap_vehicle.errors import ArgumentError, InputError

from .results import Result, build_result
from .track import Mesh, Track, mesh_optimumlap

DEFAULT_DS_M = 0.5  #: default mesh spacing of the default numerics [m]
OPTIMUMLAP_DS_M = 0.25  #: OptimumLap 1.0.5's spacing on its endurance tracks [m]
OPTIMUMLAP_START_MPS = 1.0  #: OptimumLap starts open tracks at 1 m/s
TOL = 1e-12
MAX_SWEEPS = 200


def make_backend(vehicle, backend="native", fmu=None, compat=None):
    """The capability object for ``vehicle`` on ``backend`` ("native" or "fmu")."""
    if backend == "native":
        from .solver.native import NativeVehicle

        v = vehicle if compat == "optimumlap" else vehicle.without_overrides()
        return NativeVehicle(v.params())
    if backend == "fmu":
        from .solver.fmu import FMUVehicle

        return FMUVehicle(fmu, vehicle, compat=compat)
    raise ArgumentError("backend", f"unknown backend {backend!r} (expected native or fmu)")


def simulate(vehicle, track: Track, *, ds=None, compat=None, backend="native", fmu=None,
             start_speed_mps=None, end_speed_mps=None, caps=None) -> Result:
    """Simulate one lap (closed track: the periodic flying lap) or one run (open track).

    ``ds`` [m] mesh spacing (default 0.5 m; 0.25 m with ``compat="optimumlap"``);
    ``compat="optimumlap"`` reproduces OptimumLap 1.0.5's numerics and uses the shift speeds
    and top speed stored in an ``.OLVeh``; ``start_speed_mps`` enters an open track at that
    speed (default: standing start, 0 m/s; OptimumLap: 1 m/s) or, given for a closed track,
    runs it as one lap from that speed instead of the periodic lap; ``end_speed_mps`` caps the
    speed at the end of such a run (default numerics only; e.g. the first lap of endurance
    brakes into the flying laps).
    """
    if compat not in (None, "optimumlap"):
        raise ArgumentError("compat", f"unknown numerics {compat!r} (expected optimumlap)")
    if caps is None:
        caps = make_backend(vehicle, backend, fmu, compat)
    if compat == "optimumlap":
        ds = OPTIMUMLAP_DS_M if ds is None else ds
        mesh = mesh_optimumlap(track, ds)
        if end_speed_mps is not None:
            raise InputError("end_speed_mps", "end_speed_mps", "not available with compat='optimumlap'")
        return _run_optimumlap(caps, vehicle, track, mesh, start_speed_mps)
    ds = DEFAULT_DS_M if ds is None else ds
    mesh = track.mesh(ds)
    return _run_default(caps, vehicle, track, mesh, start_speed_mps, end_speed_mps)


def _solver(caps):
    """The pass functions for ``caps``: compiled for the native backend, plain Python otherwise."""
    if caps.backend == "native":
        from .solver import native

        return native
    from .solver.native import PythonSolver

    return PythonSolver(caps)


def _run_default(caps, vehicle, track, mesh: Mesh, start_speed_mps, end_speed_mps=None):
    s = _solver(caps)
    vlim = s.corner_limits(caps.p, mesh.curvature_1pm, mesh.grade_rad)
    if mesh.closed and start_speed_mps is None:
        start = int(np.argmin(vlim[:-1]))
        v, sweeps = s.profile_closed(caps.p, mesh.s_m, mesh.cell_curvature_1pm,
                                     mesh.grade_rad, vlim, start, TOL, MAX_SWEEPS)
    else:
        v0 = 0.0 if start_speed_mps is None else float(start_speed_mps)
        v_end = np.inf if end_speed_mps is None else float(end_speed_mps)
        if not (v0 >= 0.0 and v_end >= 0.0):
            raise InputError("start_speed_mps", "start_speed_mps", "speeds must be >= 0 m/s")
        v = s.profile_open(caps.p, mesh.s_m, mesh.cell_curvature_1pm,
                           mesh.grade_rad, vlim, v0, v_end)
        sweeps = 1
    dt = s.step_times(mesh.s_m, v)
    if not np.all(np.isfinite(dt)):
        raise InputError(vehicle.source, None, "the car cannot move on this track (speed stays 0)")
    return build_result(caps, vehicle, track, mesh, v, vlim, dt, compat=None, sweeps=sweeps)


def _run_optimumlap(caps, vehicle, track, mesh: Mesh, start_speed_mps):
    s = _solver(caps)
    vlim = s.corner_limits(caps.p, mesh.curvature_1pm, mesh.grade_rad)
    v0 = OPTIMUMLAP_START_MPS if start_speed_mps is None else float(start_speed_mps)
    if v0 <= 0:
        raise ArgumentError("start_speed_mps", "OptimumLap's numerics cannot start from 0 m/s")
    v, lowered, sweeps = s.profile_optimumlap(caps.p, mesh.s_m, mesh.curvature_1pm,
                                              mesh.straight, mesh.grade_rad, vlim, mesh.closed, v0,
                                              TOL, MAX_SWEEPS)
    dt = optimumlap_step_times(mesh.s_m, v, lowered)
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
