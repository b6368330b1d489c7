"""Sweep benchmark: 10 000 setups of the FSAE Michigan Endurance 2014 lap (ds = 0.25 m), native backend.

    python benchmarks/bench_sweep.py [--setups 10000] [--kpis time|full] [--threads N] [--track PATH]
    python benchmarks/bench_sweep.py --user      # the user's 3-parameter sweep (see below)
    python benchmarks/bench_sweep.py --dask 2 --setups 1000000 [--ds 1.0] [--kpis full]   # streamed to Parquet

Default: a Latin-hypercube sweep of mass, grip, downforce, drag and frontal area (6 parameters)
through the sweeps module's ``run_sweep`` (the batched solver, rows written to a CSV as it
goes), with ``--kpis time`` (lap time only) or ``--kpis full`` (every KPI, computed in the
compiled batch).  ``--user``: the sweep

    qsslap sweep vehicles/rs8.toml MICHIGAN -p mass_kg=230:290 -p tyre.mu_lat=1.4:1.9
        -p aero.lift_coefficient=1.5:3.5 --samples 10000 --method lhs -o s.csv

with its default KPIs (full), chunk and seed, as the command runs it.  Prints wall and CPU time
(``time.process_time``: all threads of the process) for the whole sweep, per setup, and of the
batched solver alone (``simulate_batch`` on all setups, no CSV), beside the one-at-a-time rate
of ``qsslap.simulate(vehicle.replace(changes), track)`` (each replaced vehicle computes its
shift-speed crossover, as a user's loop would).
The compile (or cache load) of the numba functions is timed separately by a warm-up; the mesh
is built inside every timed call (``simulate_batch`` and ``simulate`` mesh the Track).
Targets: the user's sweep (full KPIs) <= 0.6 ms CPU per setup (10,000 setups <= 3 s wall on 2 cores),
``--kpis time`` <= 0.4 ms CPU per setup.

``--dask N``: the sweep (the user's parameters, ``--setups`` of them) on a local Dask cluster of N worker
processes, streamed to a Parquet output (part files, merged at the end a window at a time); prints the
peak resident memory (the kernel's high-water mark, VmHWM) of the client and of each worker against the
1 GB target, the CPU per setup of the workers, the client's CPU per row written (receiving the rows and
writing the part files) and the merge's time.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from qsslap import sweeps as sweeps_api  # the sweeps package
from qsslap.sweeps.spec import changes_for

ROOT = Path(__file__).resolve().parents[1]
TRACK = ROOT.parent / "shared" / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"
PARAMS = ["mass_kg=230:290", "tyre.mu_lat=1.4:1.9", "tyre.mu_long=1.4:1.9", "aero.lift_coefficient=1.5:3.5",
          "aero.drag_coefficient=1.2:2.6", "aero.frontal_area_m2=1.0:1.2"]
USER_PARAMS = ["mass_kg=230:290", "tyre.mu_lat=1.4:1.9", "aero.lift_coefficient=1.5:3.5"]


def timed(f):
    w0, c0 = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setups", type=int, default=10_000)
    ap.add_argument("--kpis", choices=["time", "full"], default=None, help="default: time (--user: full)")
    ap.add_argument("--user", action="store_true", help="the user's 3-parameter LHS sweep with the default KPIs")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--one-at-a-time", type=int, default=40, help="setups for the one-at-a-time rate")
    ap.add_argument("--vehicle", default=str(ROOT / "vehicles" / "rs8.toml"))
    ap.add_argument("--track", default=str(TRACK))
    ap.add_argument("--ds", type=float, default=0.25, help="mesh spacing [m]")
    ap.add_argument("--dask", type=int, default=None, metavar="N", help="a local Dask cluster of N workers")
    ap.add_argument("--chunk", type=int, default=None, help="setups per chunk (--dask; default: the sweep's)")
    args = ap.parse_args(argv)
    if args.dask:
        return bench_dask(args)
    kpis = args.kpis or ("full" if args.user else "time")
    track_path = Path(args.track)
    if not track_path.exists():
        print(f"skipped: {track_path} is absent (../shared holds the reference tracks; give --track)")
        return 0
    import numba

    import qsslap
    from qsslap.solver.batch import simulate_batch

    veh = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(track_path)
    ds = args.ds
    n_nodes = track.mesh(ds).n
    params, method, seed = (USER_PARAMS, "lhs", 0) if args.user else (PARAMS, "lhs", 1)
    keys, table = sweeps_api.setup_table([sweeps_api.parse_param(p) for p in params], samples=args.setups,
                                         method=method, seed=seed)
    changes = [changes_for(veh, keys, row) for row in table]

    _, warm, _ = timed(lambda: (simulate_batch(veh, track, changes[:2], ds=ds, kpis=kpis),
                                qsslap.simulate(veh, track, ds=ds).kpis))

    n1 = min(args.one_at_a_time, len(table))

    def one_at_a_time():
        runs = [qsslap.simulate(veh.replace(changes[i]), track, ds=ds) for i in range(n1)]
        return [r.kpis if kpis == "full" else r.lap_time for r in runs]

    ref, one_w, one_c = timed(one_at_a_time)
    batch, b_w, b_c = timed(lambda: simulate_batch(veh, track, changes, ds=ds, kpis=kpis, threads=args.threads))

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.csv"
        target = sweeps_api.Target(track=track, ds=ds, kpis=kpis)
        chunk = None if args.user else 512
        _, wall, cpu = timed(lambda: sweeps_api.run_sweep(veh, target, keys, table, out, chunk=chunk,
                                                          threads=args.threads))
        df = sweeps_api.read_table(out)
    assert len(df) == len(table) and df["setup"].is_unique
    if kpis == "full":
        for i in range(n1):
            want = dict(ref[i], lap_time_s=batch[i]["lap_time_s"], error="")
            assert batch[i] == want, f"setup {i}: batched KPIs differ from qsslap.simulate(...).kpis"
        ref_t = [batch[i]["lap_time_s"] for i in range(n1)]
    else:
        ref_t = ref
    assert df["lap_time_s"].tolist()[:n1] == ref_t, "swept lap times differ from qsslap.simulate"
    m = len(table)
    threads = args.threads or numba.get_num_threads()
    what = "the user's sweep (3 parameters, LHS, default KPIs)" if args.user else f"{len(params)} parameters, LHS"
    print(f"track: {track.name}, {track.length:.1f} m, ds {ds} m, {n_nodes} nodes; vehicle {veh.name}; {what}")
    print(f"cores: {os.cpu_count()}, numba threads: {threads}, kpis: {kpis}; warm-up (compile/cache) {warm:.1f} s")
    target_ms = {"time": 0.4, "full": 0.6}[kpis]
    print(f"sweep (run_sweep, CSV):    {m} setups in {wall:6.2f} s wall, {cpu:6.2f} s CPU = "
          f"{1e3 * wall / m:.3f} ms wall, {1e3 * cpu / m:.3f} ms CPU per setup (target <= {target_ms} ms CPU per "
          f"setup: {'met' if 1e3 * cpu / m <= target_ms else 'NOT met'}; <= {target_ms * m / 2e3:.1f} s wall on "
          f"2 cores: {'met' if wall <= target_ms * m / 2e3 else 'NOT met'})")
    print(f"batched solver alone:      {m} setups in {b_w:6.2f} s wall, {b_c:6.2f} s CPU = "
          f"{1e3 * b_w / m:.3f} ms wall, {1e3 * b_c / m:.3f} ms CPU per setup")
    attr = ".kpis" if kpis == "full" else ".lap_time"
    print(f"one at a time (replace + simulate{attr}): {1e3 * one_w / n1:.3f} ms wall, "
          f"{1e3 * one_c / n1:.3f} ms CPU per setup (sweep speed-up {one_w * m / n1 / wall:.1f}x wall)")
    print(f"checked: batched {'KPIs and ' if kpis == 'full' else ''}lap times == qsslap.simulate for the first "
          f"{n1} setups")
    return 0


def _peak_rss_mb():
    """This process's peak resident memory [MB]: the kernel's high-water mark (VmHWM, Linux)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _cpu_s():
    return time.process_time()


def bench_dask(args):
    """The user's sweep streamed to Parquet on a local cluster of ``args.dask`` workers (see the docstring)."""
    import numpy as np

    import qsslap
    from qsslap.sweeps import DaskRunner, store

    track_path = Path(args.track)
    if not track_path.exists():
        print(f"skipped: {track_path} is absent (../shared holds the reference tracks; give --track)")
        return 0
    kpis = args.kpis or "full"
    veh = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(track_path)
    keys, table = sweeps_api.setup_table([sweeps_api.parse_param(p) for p in USER_PARAMS], samples=args.setups,
                                         method="lhs", seed=0)
    target = sweeps_api.Target(track=track, ds=args.ds, kpis=kpis)
    write_s = [0.0, 0]
    real_write, real_finish = store.ParquetStore.write, store.ParquetStore.finish

    def write(self, rows):
        c0 = time.perf_counter()
        real_write(self, rows)
        write_s[0] += time.perf_counter() - c0
        write_s[1] += len(rows)

    merge_s = [0.0]

    def finish(self):
        c0 = time.perf_counter()
        real_finish(self)
        merge_s[0] = time.perf_counter() - c0

    store.ParquetStore.write, store.ParquetStore.finish = write, finish
    with tempfile.TemporaryDirectory() as tmp, DaskRunner(workers=args.dask) as runner:
        out = Path(tmp) / "big.parquet"
        c = runner.client
        warm = sweeps_api.Target(track=track, ds=args.ds, kpis=kpis)
        sweeps_api.run_sweep(veh, warm, keys, table[:4 * args.dask], Path(tmp) / "warm.parquet", chunk=2,
                             runner=runner)  # each worker loads the compiled loop
        cpu0 = c.run(_cpu_s)
        w0, c0 = time.perf_counter(), time.process_time()
        counts = sweeps_api.run_sweep(veh, target, keys, table, out, runner=runner, chunk=args.chunk)
        wall, client_cpu = time.perf_counter() - w0, time.process_time() - c0
        cpu1 = c.run(_cpu_s)
        worker_rss = c.run(_peak_rss_mb)
        size_mb = out.stat().st_size / 1e6
        import pyarrow.parquet as pq

        meta = pq.ParquetFile(out).metadata
        rows_out, groups = meta.num_rows, meta.num_row_groups
        setups = pq.read_table(out, columns=["setup"]).column("setup").to_numpy()
        assert np.array_equal(setups, np.arange(len(table))), "the table is not every setup once, in order"
    m = counts["done"]
    worker_cpu = sum(cpu1[w] - cpu0.get(w, 0.0) for w in cpu1 if w in cpu0)
    restarted = len(set(cpu1) ^ set(cpu0))
    client_rss = _peak_rss_mb()
    n_nodes = track.mesh(args.ds).n
    print(f"track: {track.name}, ds {args.ds} m, {n_nodes} nodes; the user's 3 parameters, LHS, kpis {kpis}; "
          f"{args.dask} Dask workers (one thread each) on {os.cpu_count()} cores, the client on the same machine; "
          f"chunks of {args.chunk or 256} setups")
    print(f"sweep streamed to Parquet: {m:,} setups in {wall:.1f} s wall ({m / wall:,.0f} setups/s); "
          f"{rows_out:,} rows in {groups} row groups, {size_mb:.0f} MB")
    print(f"workers: {worker_cpu:.1f} s CPU in all = {1e3 * worker_cpu / m:.3f} ms CPU per setup"
          + (f" ({restarted} worker(s) restarted: their CPU not counted)" if restarted else ""))
    print(f"client: {client_cpu:.1f} s CPU = {1e6 * client_cpu / m:.1f} us per row (receiving and writing); "
          f"part files {write_s[0]:.1f} s for {write_s[1]:,} rows = {write_s[1] / max(write_s[0], 1e-9):,.0f} rows/s "
          f"written; merge {merge_s[0]:.1f} s")
    peak = max(worker_rss.values())
    print(f"peak RSS (VmHWM): client {client_rss:.0f} MB (target <= 1024 MB: "
          f"{'met' if client_rss <= 1024 else 'NOT met'}); workers "
          + ", ".join(f"{v:.0f}" for v in worker_rss.values())
          + f" MB (target <= 1024 MB each: {'met' if peak <= 1024 else 'NOT met'})")
    print("checked: the table holds every setup once, in setup order")
    return 0


if __name__ == "__main__":
    sys.exit(main())
