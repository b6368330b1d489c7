#!/usr/bin/env python3
"""Time one converged closed lap through the FMU backend and the native one.

    python benchmarks/bench_fmu.py [--fmu dist/QSSVehicle.fmu] [--vehicle vehicles/rs8.toml]
                                   [--track ".../FSAE Michigan Endurance 2014.OLTra"] [--ds 0.25] [--repeat 3]

The lap: the periodic flying lap of the default numerics (``qsslap.simulate``), mesh spacing
``--ds``.  Printed per backend: the best of ``--repeat`` runs of the whole ``simulate`` (the
passes and the result channels), wall clock and CPU time of this process; for the FMU also
the split into the speed profile (the passes: corner limits, forward and backward sweeps)
and the channels (operating points and forces at every node), the number of set -> doStep ->
get queries and the time to load and initialise the FMU (excluded from the lap time; every
timed run gets a fresh instance, so no answer is cached from an earlier run).  Target: the
FMU lap in at most 1 s.  The machine's load matters: compare CPU times where it is shared.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MICHIGAN = ROOT.parent / "shared" / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"


class Counting:
    """Counts the FMU queries of an FMUVehicle by wrapping its ``_ask``."""

    def __init__(self, caps):
        self.n = 0
        ask = caps._ask

        def counted(*args, **kw):
            self.n += 1
            return ask(*args, **kw)

        caps._ask = counted


def timed(f, repeat):
    """(best wall [s], CPU of that run [s], result) over ``repeat`` calls of ``f()``."""
    best = None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = f()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        if best is None or w < best[0]:
            best = (w, c, out)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", type=Path, default=ROOT / "dist" / "QSSVehicle.fmu")
    ap.add_argument("--vehicle", type=Path, default=ROOT / "vehicles" / "rs8.toml")
    ap.add_argument("--track", type=Path, default=MICHIGAN)
    ap.add_argument("--ds", type=float, default=0.25)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    for what, path in (("FMU", args.fmu), ("vehicle", args.vehicle), ("track", args.track)):
        if not path.is_file():
            hint = " (python build_fmu.py)" if what == "FMU" else ""
            print(f"bench_fmu: {what} {path} not found{hint}", file=sys.stderr)
            return 1

    import numpy as np

    import qsslap
    from qsslap.simulate import make_backend
    from qsslap.solver import passes
    from qsslap.solver.fmu import FMUVehicle

    vehicle = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(args.track)
    if not track.closed:
        print(f"bench_fmu: {args.track} is not a closed track", file=sys.stderr)
        return 1
    mesh = track.mesh(args.ds)
    print(f"{track.name}: {track.length:.1f} m, {mesh.n} nodes at ds = {args.ds} m; vehicle {vehicle.name}")

    qsslap.simulate(vehicle, track, ds=args.ds)  # numba: compile (or load from cache) outside the timing
    native = timed(lambda: qsslap.simulate(vehicle, track, ds=args.ds), args.repeat)

    w0 = time.perf_counter()
    FMUVehicle(args.fmu, vehicle).close()
    init_s = time.perf_counter() - w0
    queries = []

    def fmu_lap():
        caps = make_backend(vehicle, "fmu", args.fmu)
        counter = Counting(caps)
        result = qsslap.simulate(vehicle, track, ds=args.ds, caps=caps)
        queries.append(counter.n)
        caps.close()
        return result

    fmu = timed(fmu_lap, args.repeat)

    def fmu_profile():
        """(corner limits one query per node, corner limits batched, forward/backward passes) [s]."""
        caps = FMUVehicle(args.fmu, vehicle.without_overrides())
        t0 = time.perf_counter()
        vlim = passes.corner_limits(caps.p, caps.corner, mesh.curvature_1pm, mesh.grade_rad)
        t1 = time.perf_counter()
        start = int(np.argmin(vlim[:-1]))
        passes.profile_closed(caps.p, caps.accel, caps.decel, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad,
                              vlim, start, 1e-12, 200)
        t2 = time.perf_counter()
        caps.close()
        caps = FMUVehicle(args.fmu, vehicle.without_overrides())
        t3 = time.perf_counter()
        caps.corner_many(mesh.curvature_1pm, mesh.grade_rad)
        t4 = time.perf_counter()
        caps.close()
        return t1 - t0, t4 - t3, t2 - t1

    corner_s, corner_many_s, passes_s = min(fmu_profile() for _ in range(args.repeat))
    assert abs(fmu[2].lap_time / native[2].lap_time - 1.0) < 1e-9, (fmu[2].lap_time, native[2].lap_time)
    n_corners = len(set(zip(mesh.curvature_1pm.tolist(), mesh.grade_rad.tolist())))

    print(f"lap time {native[2].lap_time:.6f} s (both backends; {native[2].kpis['sweeps']} sweep(s))")
    print(f"native: {native[0]:8.4f} s wall, {native[1]:8.4f} s CPU  (whole simulate)")
    print(f"FMU:    {fmu[0]:8.4f} s wall, {fmu[1]:8.4f} s CPU  (whole simulate; target <= 1 s)")
    print(f"        of which {corner_s:.4f} s corner limits ({n_corners} distinct curvatures, one query each; "
          f"{corner_many_s:.4f} s through corner_many), {passes_s:.4f} s forward/backward passes, "
          f"{fmu[0] - corner_s - passes_s:.4f} s the channels")
    print(f"        {queries[-1]} scalar queries ({1e6 * passes_s / max(queries[-1] - n_corners, 1):.1f} us each "
          f"in the passes); load + initialise {init_s:.3f} s (not counted)")
    print(f"ratio FMU/native: {fmu[0] / native[0]:.0f} (wall), {fmu[1] / max(native[1], 1e-9):.0f} (CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
