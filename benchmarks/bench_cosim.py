#!/usr/bin/env python3
"""Wall time of one closed-loop lap per engine, beside the QSS lap.

    python benchmarks/bench_cosim.py [--vehicle vehicles/rs8.toml]
                                     [--track ".../FSAE Michigan Endurance 2014.OLTra"]
                                     [--engines fmpy,libcosim,ecos] [--step 0.01] [--repeat 3] [--plots DIR]

Exports the SSP archive once (vehicle FMU built from ``--vehicle``), then runs it in each engine
and prints, per engine: the closed-loop lap time, its difference from the QSS flying lap, the
share of the distance within 2 % of the QSS speed, the largest grip use and the wall time of
the run (engine start to the last step; for ecos the whole subprocess, CSV writing included),
beside the wall time of the QSS lap itself (``qsslap.simulate``, default numerics, native); with
``--repeat N`` each engine runs N times and the min and median wall times are printed (goal: <= 2 s each).
ecos writes the CSV of the public outputs only (``--csvConfig``), and the CSV is read after the run, not
inside the measured time of the engine itself.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MICHIGAN = Path("/work/shared/reference/optimumlap/raw/FSAE Michigan Endurance 2014.OLTra")
if not MICHIGAN.exists():
    MICHIGAN = ROOT.parent / "shared" / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicle", default=str(ROOT / "vehicles" / "rs8.toml"))
    ap.add_argument("--track", default=str(MICHIGAN))
    ap.add_argument("--engines", default="fmpy,libcosim,ecos")
    ap.add_argument("--step", type=float, default=0.01)
    ap.add_argument("--plots", default=None, help="write the speed figure here")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)

    import qsslap
    from qsslap.cosim import export_ssp, run_ssp

    car, track = qsslap.load_vehicle(args.vehicle), qsslap.load_track(args.track)
    qsslap.simulate(car, track)  # warm the compiled kernels
    t0 = time.perf_counter()
    qss = qsslap.simulate(car, track)
    qss_wall = time.perf_counter() - t0
    print(f"{car.name} on {track.name}: QSS lap {qss.lap_time:.4f} s, wall {qss_wall:.3f} s (native)")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        info = export_ssp(args.vehicle, track, Path(tmp) / "lap.ssp", step_s=args.step)
        print(f"export (both FMUs built): {time.perf_counter() - t0:.1f} s")
        print(f"{'engine':<9} {'lap [s]':>12} {'vs QSS':>8} {'<=2 %':>7} {'grip max':>8} {'>1 [s]':>7} {'wall [s]':>9} "
              f"{'x QSS':>7} {'min [s]':>8} {'median':>8}")
        for engine in args.engines.split(","):
            runs = [run_ssp(info.path, engine) for _ in range(max(1, args.repeat))]
            walls = sorted(r.wall_time_s for r in runs)
            res = runs[0]
            results.append(res)
            k = res.kpis
            print(f"{engine:<9} {res.lap_time_s:>12.6f} {k['lap_time_delta_pct']:>7.3f}% "
                  f"{k['distance_within_2pct_pct']:>6.1f}% {k['grip_used_max']:>8.4f} {k['time_grip_above_1_s']:>7.2f} "
                  f"{res.wall_time_s:>9.2f} "
                  f"{res.wall_time_s / qss_wall:>7.0f} {walls[0]:>8.2f} {walls[len(walls) // 2]:>8.2f}", flush=True)
    if args.plots:
        from qsslap.cosim.plots import speed_figure

        speed_figure(results, args.plots, name="cosim_speed_bench")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # pythonfmu's native library can abort in its exit-time destructors
