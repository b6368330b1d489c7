"""Benchmark: one converged closed lap of FSAE Michigan Endurance 2014 (ds = 0.25 m).

Prints the time of ``qsslap.simulate`` (native backend, compiled) and of a plain-Python
per-node loop of the same algorithm (the very same pass functions and physics, not compiled),
measured in the same run, and their ratio.

    python benchmarks/bench_lap.py [--vehicle vehicles/rs8.toml] [--repeat 20]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import qsslap
from qsslap.simulate import MAX_SWEEPS, TOL, make_backend
from qsslap.solver import passes
from qsslap_vehicle import envelope

ROOT = Path(__file__).resolve().parents[1]
TRACK = ROOT.parent / "shared" / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--vehicle", default=str(ROOT / "vehicles" / "rs8.toml"))
    ap.add_argument("--track", default=str(TRACK))
    ap.add_argument("--ds", type=float, default=0.25)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    car = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(args.track)
    mesh = track.mesh(args.ds)
    t0 = time.perf_counter()
    res = qsslap.simulate(car, track, ds=args.ds)  # compiles (or loads the cache)
    first = time.perf_counter() - t0
    caps = make_backend(car)
    p = caps.p

    def plain_python():
        vlim = passes.corner_limits(p, envelope.corner_speed_limit_mps, mesh.curvature_1pm, mesh.grade_rad)
        start = int(np.argmin(vlim[:-1]))
        v, _ = passes.profile_closed(p, envelope.accel_available_mps2, envelope.decel_available_mps2, mesh.s_m,
                                     mesh.cell_curvature_1pm, mesh.grade_rad, vlim, start, TOL, MAX_SWEEPS)
        return passes.step_times(mesh.s_m, v).sum()

    from qsslap.solver import native

    def native_solver():
        vlim = native.corner_limits(p, mesh.curvature_1pm, mesh.grade_rad)
        start = int(np.argmin(vlim[:-1]))
        v, _ = native.profile_closed(p, mesh.s_m, mesh.cell_curvature_1pm,
                                     mesh.grade_rad, vlim, start, TOL, MAX_SWEEPS)
        return native.step_times(mesh.s_m, v).sum()

    t_plain = plain_python()
    t_native = native_solver()
    assert abs(t_plain - res.lap_time) < 1e-9 * res.lap_time and abs(t_native - res.lap_time) < 1e-9 * res.lap_time
    sim_best, sim_med = best(lambda: qsslap.simulate(car, track, ds=args.ds), args.repeat)
    sol_best, sol_med = best(native_solver, args.repeat)
    py_best, py_med = best(plain_python, max(3, args.repeat // 5))
    print(f"track {track.name}: {track.length:.2f} m, ds {args.ds} m, {mesh.n} nodes; lap time {res.lap_time:.4f} s")
    print(f"first call (compile or load cache):       {first * 1e3:9.1f} ms")
    print(f"qsslap.simulate, native (whole result):   {sim_best * 1e3:9.2f} ms best, {sim_med * 1e3:.2f} ms median")
    print(f"  of which the three passes, compiled:    {sol_best * 1e3:9.2f} ms best, {sol_med * 1e3:.2f} ms median")
    print(f"plain-Python per-node loop, same code:    {py_best * 1e3:9.2f} ms best, {py_med * 1e3:.2f} ms median")
    print(f"speed-up simulate / plain loop:           {py_best / sim_best:9.1f} x")
    print(f"speed-up passes   / plain loop:           {py_best / sol_best:9.1f} x")


if __name__ == "__main__":
    main()
