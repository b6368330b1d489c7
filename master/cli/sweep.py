"""``qsslap sweep``: setups over the canonical keys, one row per setup, resumable (:func:`qsslap.sweeps.sweep`)."""

from __future__ import annotations

from . import options
from .format import sweep_summary


def register(subparsers):
    sw = subparsers.add_parser("sweep", help="run a grid or a sample of setups, one row per setup (resumable)")
    options.add_vehicle(sw)
    sw.add_argument("target", help="track file (.csv/.OLTra) or an event (acceleration, skidpad, autocross, endurance)")
    sw.add_argument("--param", "-p", action="append", default=[], metavar="KEY=SPEC",
                    help="KEY=START:STOP:STEP (grid, STOP included), KEY=a,b,c (list), KEY=LOW:HIGH (sampled)")
    sw.add_argument("--samples", type=int, default=None, metavar="N",
                    help="number of samples of the LOW:HIGH ranges (refused without a range)")
    sw.add_argument("--method", choices=["random", "lhs"], default="random", help="sampling (default random)")
    sw.add_argument("--seed", type=int, default=0, help="seed of the sampling (default 0)")
    sw.add_argument("--output", "-o", required=True, help="output table: .csv or .parquet (resumed if it exists)")
    sw.add_argument("--overwrite", action="store_true", help="discard an existing output and start afresh")
    sw.add_argument("--track", default=None, help="with an EVENT: its track instead of the bundled one")
    sw.add_argument("--start-speed", type=float, default=None, metavar="MPS", help="track runs: entry speed [m/s]")
    sw.add_argument("--kpis", choices=["full", "time"], default="full",
                    help="full: every KPI; time: lap time only (fastest; batched native track runs)")
    sw.add_argument("--chunk", type=int, default=None, help="setups per chunk (one fsync / one task each)")
    sw.add_argument("--threads", type=int, default=None, help="numba threads of the batched solver")
    sw.add_argument("--workers", type=int, default=None, help="run on a local Dask cluster of N worker processes")
    sw.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="run on this Dask scheduler")
    sw.add_argument("--progress", action="store_true", default=None, help="show a progress bar (default: on a tty)")
    options.add_plots(sw, help="also write the sweep's figures (as sweep-plot does) to this directory")
    options.add_study(sw)
    sw.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from ..sweeps import sweep

    counts = sweep(args.vehicle, args.target, args.param, args.output, samples=args.samples, method=args.method,
                   seed=args.seed, overwrite=args.overwrite, track=args.track, start_speed_mps=args.start_speed,
                   competition=args.competition, ds=args.ds, compat=args.compat, backend=args.backend,
                   fmu=args.fmu, staged_m=args.staged, laps=args.laps, start=args.start, kpis=args.kpis,
                   chunk=args.chunk, threads=args.threads, workers=args.workers, scheduler=args.scheduler,
                   progress=args.progress)
    print(sweep_summary(counts))
    from ..sweeps.plots import after_sweep

    # the best setup per target against the baseline (and the figures: a re-run replaces them)
    print(after_sweep(args.output, args.plots, overwrite=True))
    return 0
