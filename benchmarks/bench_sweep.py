"""Sweep benchmark: 10 000 setups of the FSAE Michigan Endurance 2014 lap (ds = 0.25 m), native backend.

    python benchmarks/bench_sweep.py [--setups 10000] [--kpis time|full] [--threads N]

Runs a Latin-hypercube sweep of mass, grip, downforce, drag and frontal area through
``qsslap.sweep.run_sweep`` (the batched solver, rows written to a CSV as it goes) and prints
setups/s and ms per setup-lap beside the one-at-a-time rate of ``qsslap.simulate``.  Target:
<= 20 s for 10 000 setups on 2 cores (<= 2 ms per setup-lap).  The compile (or cache load) of
the numba functions is timed separately by a warm-up.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRACK = ROOT.parent / "shared" / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"
PARAMS = ["mass_kg=230:290", "tyre.mu_lat=1.4:1.9", "tyre.mu_long=1.4:1.9", "aero.lift_coefficient=1.5:3.5",
          "aero.drag_coefficient=1.2:2.6", "aero.frontal_area_m2=1.0:1.2"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setups", type=int, default=10_000)
    ap.add_argument("--kpis", choices=["time", "full"], default="time")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--one-at-a-time", type=int, default=40, help="setups for the one-at-a-time rate")
    ap.add_argument("--vehicle", default=str(ROOT / "vehicles" / "rs8.toml"))
    args = ap.parse_args(argv)
    if not TRACK.exists():
        print(f"skipped: {TRACK} is absent")
        return 0
    import numba

    import qsslap
    from qsslap.solver.batch import simulate_batch
    from qsslap.sweep import Target, parse_param, read_table, run_sweep, setup_table

    veh = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(TRACK)
    ds = 0.25
    n_nodes = track.mesh(ds).n
    keys, table = setup_table([parse_param(p) for p in PARAMS], samples=args.setups, method="lhs", seed=1)
    from qsslap.sweep import changes_for

    t0 = time.perf_counter()
    simulate_batch(veh, track, [changes_for(veh, keys, table[0])], ds=ds, kpis=args.kpis)
    qsslap.simulate(veh, track, ds=ds)
    warm = time.perf_counter() - t0

    n1 = min(args.one_at_a_time, len(table))
    t0 = time.perf_counter()
    ref = [qsslap.simulate(veh.replace(changes_for(veh, keys, table[i])), track, ds=ds).lap_time for i in range(n1)]
    one = (time.perf_counter() - t0) / n1

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.csv"
        t0 = time.perf_counter()
        run_sweep(veh, Target(track=track, ds=ds, kpis=args.kpis), keys, table, out, chunk=512,
                  threads=args.threads)
        wall = time.perf_counter() - t0
        df = read_table(out)
    assert len(df) == len(table) and df["setup"].is_unique
    assert df["lap_time_s"].tolist()[:n1] == ref, "batched lap times differ from qsslap.simulate"
    threads = args.threads or numba.get_num_threads()
    print(f"track: {track.name}, {track.length:.1f} m, ds {ds} m, {n_nodes} nodes; vehicle {veh.name}")
    print(f"cores: {os.cpu_count()}, numba threads: {threads}, kpis: {args.kpis}; warm-up (compile/cache) {warm:.1f} s")
    print(f"sweep (batched):   {len(table)} setups in {wall:.2f} s = {len(table) / wall:8.1f} setups/s, "
          f"{1e3 * wall / len(table):.3f} ms per setup-lap (target <= 2 ms, i.e. 10 000 in <= 20 s)")
    print(f"one at a time:     qsslap.simulate {1e3 * one:.3f} ms per setup-lap = {1 / one:8.1f} setups/s "
          f"(speed-up {one * len(table) / wall:.1f}x)")
    print("batched lap times == one-at-a-time lap times for the first", n1, "setups")
    return 0


if __name__ == "__main__":
    sys.exit(main())
