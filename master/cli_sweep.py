"""``qsslap sweep`` and ``qsslap sensitivity`` (wired into ``qsslap.cli`` by ``register``).

    qsslap sweep VEHICLE TRACK|EVENT --param KEY=START:STOP:STEP ... -o OUT.csv|OUT.parquet
                 [--samples N --method random|lhs --seed S] [--workers N | --scheduler tcp://HOST:PORT]
    qsslap sensitivity VEHICLE EVENT... [--param KEY ...] [--step 1e-3] [--plot DIR] [--map KEY1,KEY2]
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from qsslap_vehicle.errors import InputError


def _add_common(p):
    p.add_argument("--ds", type=float, default=None, help="mesh spacing [m] (default 0.5; OptimumLap 0.25)")
    p.add_argument("--compat", choices=["optimumlap"], default=None, help="OptimumLap 1.0.5's numerics")
    p.add_argument("--backend", choices=["native", "fmu"], default="native", help="vehicle backend")
    p.add_argument("--fmu", default=None, help="FMU for --backend fmu (default dist/QSSVehicle.fmu)")
    p.add_argument("--competition", default=None, metavar="TOML",
                   help="competition data (competition.toml): adds points (events only)")
    p.add_argument("--staged", type=float, default=0.0, metavar="M", help="acceleration: staged distance [m]")
    p.add_argument("--laps", type=int, default=None, help="endurance: number of laps")
    p.add_argument("--start", choices=["standing", "rolling"], default=None, help="override the event's start")


def register(subparsers):
    sw = subparsers.add_parser("sweep", help="run a grid or a sample of setups, one row per setup (resumable)")
    sw.add_argument("vehicle", help="vehicle file (.toml or .OLVeh)")
    sw.add_argument("target", help="track file (.csv/.OLTra) or an event (acceleration, skidpad, autocross, endurance)")
    sw.add_argument("--param", "-p", action="append", default=[], metavar="KEY=SPEC",
                    help="KEY=START:STOP:STEP (grid, STOP included), KEY=a,b,c (list), KEY=LOW:HIGH (sampled)")
    sw.add_argument("--samples", type=int, default=None, help="number of samples of the LOW:HIGH ranges")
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
    _add_common(sw)
    sw.set_defaults(func=cmd_sweep)

    se = subparsers.add_parser("sensitivity", help="d(time)/d(param) and d(points)/d(param) at the baseline")
    se.add_argument("vehicle", help="vehicle file (.toml or .OLVeh)")
    se.add_argument("events", nargs="+", help="events: acceleration, skidpad, autocross, endurance")
    se.add_argument("--param", "-p", action="append", default=[], metavar="KEY",
                    help="a parameter (repeatable; default: mass, aero, grip, gearing, power)")
    se.add_argument("--step", type=float, default=1e-3, help="relative finite-difference step h (default 1e-3)")
    se.add_argument("--track", default=None, help="with one event: its track instead of the bundled one")
    se.add_argument("--plot", default=None, metavar="DIR", help="write time-vs-parameter PNGs into DIR")
    se.add_argument("--map", default=None, metavar="KEY1,KEY2", help="2-D map of the first event's time (PNG)")
    se.add_argument("--span", type=float, default=0.1, help="plots: +- this fraction around the baseline")
    se.add_argument("--points", type=int, default=11, help="plots: values per parameter")
    se.add_argument("--json", action="store_true", help="print the sensitivities as JSON")
    _add_common(se)
    se.set_defaults(func=cmd_sensitivity)


def _target_kw(args):
    return dict(ds=args.ds, compat=args.compat, backend=args.backend, fmu=_fmu_path(args),
                staged_m=args.staged, laps=args.laps, start=args.start)


def _fmu_path(args):
    if args.backend != "fmu":
        return args.fmu
    return args.fmu or str(Path("dist") / "QSSVehicle.fmu")


def _sha1(path):
    """Digest of a file's bytes: a restart over a changed vehicle or track file is refused."""
    import hashlib

    if path is None:
        return None
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def cmd_sweep(args) -> int:
    import qsslap
    from qsslap.events import EVENTS, default_track

    from .sweep import Sweep, Target, check_key, check_meta, check_ranges, parse_param, run_sweep, setup_table

    vehicle = qsslap.load_vehicle(args.vehicle)
    kw = _target_kw(args)
    if args.target in EVENTS:
        track = qsslap.load_track(args.track) if args.track else default_track(args.target)
        target = Target(track=track, event=args.target, competition=args.competition, kpis=args.kpis, **kw)
        if args.start_speed is not None:
            raise InputError("--start-speed", "start_speed", "applies to a track, not an event (use --start)")
    else:
        if args.track:
            raise InputError("--track", "track", "give --track only with an EVENT")
        if args.competition:
            raise InputError("--competition", "competition", "points need an EVENT, not a track")
        track = qsslap.load_track(args.target)
        target = Target(track=track, start_speed_mps=args.start_speed, kpis=args.kpis,
                        **{k: v for k, v in kw.items() if k in ("ds", "compat", "backend", "fmu")})
    specs = [parse_param(p) for p in args.param]
    for s in specs:
        check_key(s.key, vehicle)
    keys, table = setup_table(specs, args.samples, args.method, args.seed)
    check_ranges(vehicle, keys, table)
    if args.workers is not None and args.scheduler:
        raise InputError("--workers", "workers", "give --workers or --scheduler, not both")
    out = Path(args.output)
    options = {"ds": args.ds, "compat": args.compat, "backend": args.backend, "fmu": target.fmu,
               "kpis": args.kpis, "start_speed": args.start_speed, "staged": args.staged, "laps": args.laps,
               "start": args.start, "track": args.track, "competition": args.competition,
               "vehicle_sha1": _sha1(args.vehicle), "track_sha1": _sha1(args.track or (
                   None if args.target in EVENTS else args.target))}
    where = args.target if args.target in EVENTS else str(Path(args.target).resolve())
    sweep = Sweep(str(Path(args.vehicle).resolve()), where, list(args.param), args.samples, args.method, args.seed,
                  options)
    check_meta(out, sweep, overwrite=args.overwrite)
    runner = None
    if args.workers is not None or args.scheduler:
        from .distributed import DaskRunner

        runner = DaskRunner(workers=args.workers, scheduler=args.scheduler)
    t0 = time.perf_counter()
    try:
        counts = run_sweep(vehicle, target, keys, table, out, chunk=args.chunk, progress=args.progress,
                           runner=runner, threads=args.threads)
    finally:
        if runner is not None:
            runner.close()
    dt = time.perf_counter() - t0
    rate = counts["done"] / dt if dt > 0 and counts["done"] else math.nan
    print(f"{out}: {counts['total']} setups, {counts['skipped']} already there, {counts['done']} run "
          f"in {dt:.2f} s ({rate:.1f} setups/s)")
    return 0


def cmd_sensitivity(args) -> int:
    import qsslap

    from .sensitivity import format_study, plot_lines, plot_map, sensitivities, study_targets, to_records

    vehicle = qsslap.load_vehicle(args.vehicle)
    targets = study_targets(args.events, track=args.track, competition=args.competition, **_target_kw(args))
    keys = args.param or None
    study = sensitivities(vehicle, targets, keys, step=args.step)
    if args.json:
        print(json.dumps({"step": study.step, "rows": to_records(study)}))
    else:
        print(format_study(study))
    used = sorted({s.key for s in study.rows})
    if args.plot:
        files = plot_lines(vehicle, targets, [k for k in (keys or used)], args.plot, args.span, args.points)
        print(f"plots: {', '.join(str(f) for f in files)}", file=sys.stderr if args.json else sys.stdout)
    if args.map:
        parts = [k.strip() for k in args.map.split(",")]
        if len(parts) != 2:
            raise InputError("--map", "map", f"expected KEY1,KEY2, got {args.map!r}")
        event = next(iter(targets))
        out_dir = Path(args.plot or ".")
        out_dir.mkdir(parents=True, exist_ok=True)
        name = f"map_{event}_{parts[0]}_{parts[1]}".replace(".", "_").replace("[", "_").replace("]", "") + ".png"
        from .sweep import check_key

        for k in parts:
            check_key(k, vehicle)
        path = plot_map(vehicle, event, targets[event], parts[0], parts[1], out_dir / name, args.span, args.points)
        print(f"map: {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


def main(argv=None) -> int:
    """``python -m qsslap.cli_sweep sweep|sensitivity ...``: the same as through ``qsslap``."""
    from .cli import main as qsslap_main

    return qsslap_main(argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
