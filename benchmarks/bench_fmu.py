#!/usr/bin/env python3
"""Time one converged closed lap through the FMU backend and the native one, in the same run.

    python benchmarks/bench_fmu.py [--fmu MASTER.fmu] [--public dist/QSSVehicle.fmu] [--vehicle vehicles/rs8.toml]
                                   [--track ".../FSAE Michigan Endurance 2014.OLTra"] [--ds 0.25] [--repeat 5]

``--fmu``: the master's own FMU (default: the one ``backend="fmu"`` uses, profile "master", built into the
cache on first use); ``--public``: also walk a shipped (public) FMU, which has no batch block, through its
scalar capability queries (default: build one into a temporary folder; ``--public none`` skips it).

The lap: the periodic flying lap of the default numerics (``qsslap.simulate``), mesh spacing
``--ds``.  Printed per backend: the best of ``--repeat`` runs of the whole ``simulate`` (the
passes and the result channels) by CPU time of this process, with its wall clock; every timed
FMU run gets a fresh instance (no answer cached from an earlier run; loading and
initialising are not counted).  For the FMU also: the FMI calls per query (set -> get where the
FMU declares feedthrough, set -> doStep -> get otherwise) and the calls of one whole lap, the
split into corner limits, the forward/backward passes and the channels, and the channels
answered through the ``batch.*`` block against the same channels one query at a time (set ->
get, no doStep).  Target: the FMU lap in at most 0.1 s of CPU time.  The machine's load
matters: compare CPU times where it is shared.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MICHIGAN_NAME = "FSAE Michigan Endurance 2014.OLTra"
MICHIGAN = ROOT.parent / "shared" / "reference" / "optimumlap" / "raw" / MICHIGAN_NAME
if not MICHIGAN.is_file():  # a git worktree: the shared data beside the main checkout
    MICHIGAN = Path("/work/shared/reference/optimumlap/raw") / MICHIGAN_NAME


class Counting:
    """Counts the FMI calls (set, doStep, get) and queries of an FMUVehicle by wrapping its C functions."""

    def __init__(self, caps):
        self.calls = {"fmi2SetReal": 0, "fmi2DoStep": 0, "fmi2GetReal": 0, "fmi2GetInteger": 0}
        self.queries = 0
        for attr, name in (("_c_set", "fmi2SetReal"), ("_c_step", "fmi2DoStep"), ("_c_get", "fmi2GetReal"),
                           ("_c_get_int", "fmi2GetInteger")):
            setattr(caps, attr, self._wrap(getattr(caps, attr), name))
        ask = caps._ask

        def counted(*args, **kw):
            self.queries += 1
            return ask(*args, **kw)

        caps._ask = counted

    def _wrap(self, f, name):
        def call(*args):
            self.calls[name] += 1
            return f(*args)

        return call


def timed(f, repeat):
    """(CPU [s], wall [s], result) of the run with the least CPU time over ``repeat`` calls of ``f()``."""
    best = None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = f()
        c, w = time.process_time() - c0, time.perf_counter() - w0
        if best is None or c < best[0]:
            best = (c, w, out)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", type=Path, default=None)
    ap.add_argument("--public", default=None)
    ap.add_argument("--vehicle", type=Path, default=ROOT / "vehicles" / "rs8.toml")
    ap.add_argument("--track", type=Path, default=MICHIGAN)
    ap.add_argument("--ds", type=float, default=0.25)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    if args.fmu is None:
        from qsslap.fmu.backend import resolve_fmu_path

        args.fmu = resolve_fmu_path()
    public_tmp = None
    if args.public is None:
        import tempfile

        from qsslap.fmu.build import build

        public_tmp = tempfile.TemporaryDirectory()
        args.public = build(args.vehicle, Path(public_tmp.name) / "QSSVehicle.fmu")
    elif args.public == "none":
        args.public = None
    for what, path in (("FMU", args.fmu), ("vehicle", args.vehicle), ("track", args.track)):
        if not path.is_file():
            hint = " (python build_fmu.py)" if what == "FMU" else ""
            print(f"bench_fmu: {what} {path} not found{hint}", file=sys.stderr)
            return 1

    import numpy as np

    import qsslap
    from qsslap.fmu.backend import FMUVehicle
    from qsslap.simulation.simulate import make_backend
    from qsslap.solver import passes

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

    def fmu_lap(batch=True, fmu_path=None):
        caps = make_backend(vehicle, "fmu", fmu_path or args.fmu)
        if not batch:
            caps._batch_size = 0
        result = qsslap.simulate(vehicle, track, ds=args.ds, caps=caps)
        caps.close()
        return result

    fmu = timed(fmu_lap, args.repeat)
    fmu_scalar = timed(lambda: fmu_lap(batch=False), max(1, args.repeat // 2))
    public = timed(lambda: fmu_lap(fmu_path=args.public), max(1, args.repeat // 2)) if args.public else None

    caps = make_backend(vehicle, "fmu", args.fmu)  # one counted lap (not timed)
    counter = Counting(caps)
    counted = qsslap.simulate(vehicle, track, ds=args.ds, caps=caps)
    per_query = caps.fmi_calls_per_query
    caps.close()

    def fmu_profile():
        """CPU [s] of (corner limits one query per node, corner limits batched, forward/backward passes)."""
        caps = FMUVehicle(args.fmu, vehicle.without_overrides())
        t0 = time.process_time()
        vlim = passes.corner_limits(caps.p, caps.corner, mesh.curvature_1pm, mesh.grade_rad)
        t1 = time.process_time()
        start = int(np.argmin(vlim[:-1]))
        passes.profile_closed(caps.p, caps.accel, caps.decel, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad,
                              vlim, start, 1e-12, 200)
        t2 = time.process_time()
        caps.close()
        caps = FMUVehicle(args.fmu, vehicle.without_overrides())
        t3 = time.process_time()
        caps.corner_many(mesh.curvature_1pm, mesh.grade_rad)
        t4 = time.process_time()
        caps.close()
        return t1 - t0, t4 - t3, t2 - t1

    corner_s, corner_many_s, passes_s = min(fmu_profile() for _ in range(args.repeat))
    for run in (fmu[2], fmu_scalar[2], counted) + ((public[2],) if public else ()):
        assert abs(run.lap_time / native[2].lap_time - 1.0) < 1e-9, (run.lap_time, native[2].lap_time)
        same = all(np.array_equal(run.channels[c].to_numpy(), native[2].channels[c].to_numpy())
                   for c in ("v_mps", "t_s") if c in run.channels)
        print(f"bit-identical to native (v_mps, t_s): {same}")
    n_corners = len(set(zip(mesh.curvature_1pm.tolist(), mesh.grade_rad.tolist())))
    calls = counter.calls
    total = sum(calls.values())

    print(f"lap time {native[2].lap_time:.6f} s (both backends; {native[2].kpis['sweeps']} sweep(s))")
    print(f"native: {native[0]:8.4f} s CPU, {native[1]:8.4f} s wall  (whole simulate)")
    print(f"FMU:    {fmu[0]:8.4f} s CPU, {fmu[1]:8.4f} s wall  (the master's own FMU, whole simulate; "
          "target <= 0.1 s CPU)")
    if public:
        print(f"public: {public[0]:8.4f} s CPU, {public[1]:8.4f} s wall  (the shipped FMU through its scalar "
              "capability queries, no batch block)")
    print(f"        of which {corner_many_s:.4f} s corner limits ({n_corners} distinct curvatures through "
          f"corner_many; {corner_s:.4f} s one query each), {passes_s:.4f} s forward/backward passes, "
          f"{fmu[0] - corner_many_s - passes_s:.4f} s the channels")
    how = 'set -> get, feedthrough' if per_query == 2 else 'set -> doStep -> get'
    print(f"        FMI calls per query: {per_query} ({how}); "
          f"one lap: {counter.queries} scalar queries, {total} FMI calls ("
          + ", ".join(f"{n} {k}" for k, n in calls.items()) + ")")
    print(f"        {1e6 * passes_s / max(counter.queries - 1, 1):.1f} us CPU per query in the passes; "
          f"load + initialise {init_s:.3f} s wall (not counted)")
    print(f"batch block: the lap with the channels one query at a time (set -> get) {fmu_scalar[0]:.4f} s CPU "
          f"against {fmu[0]:.4f} s with batch.* ({fmu_scalar[0] - fmu[0]:+.4f} s)")
    print(f"ratio FMU/native: {fmu[0] / max(native[0], 1e-9):.0f} (CPU), {fmu[1] / native[1]:.0f} (wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
