"""``qsslap sweep`` (setups over the canonical keys, resumable) and ``qsslap sensitivity``.

Both parse their arguments and call the library: :func:`qsslap.sweeps.sweep` and
:mod:`qsslap.sweeps.sensitivity`.
"""

from __future__ import annotations

import sys
from pathlib import Path

from . import options
from .errors import usage_error
from .format import sweep_summary, to_json


def _add_common(p):
    options.add_numerics(p)
    options.add_competition(p, default="no points (events only)")
    options.add_event_options(p)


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
    _add_common(sw)
    sw.set_defaults(func=cmd_sweep)

    se = subparsers.add_parser("sensitivity", help="d(time)/d(param) and d(points)/d(param) at the baseline")
    options.add_vehicle(se)
    se.add_argument("events", nargs="+", help="events: acceleration, skidpad, autocross, endurance")
    se.add_argument("--param", "-p", action="append", default=[], metavar="KEY",
                    help="a parameter (repeatable; default: mass, aero, grip, gearing, power)")
    se.add_argument("--step", type=float, default=1e-3, help="relative finite-difference step h (default 1e-3)")
    se.add_argument("--track", default=None, help="with one event: its track instead of the bundled one")
    se.add_argument("--plot", default=None, metavar="DIR", help="write time-vs-parameter PNGs into DIR")
    se.add_argument("--map", default=None, metavar="KEY1,KEY2", help="2-D map of the first event's time (PNG)")
    se.add_argument("--span", type=float, default=0.1, help="plots: +- this fraction around the baseline")
    se.add_argument("--values", type=int, default=11, metavar="N", help="plots: values per parameter (default 11)")
    options.add_json(se)
    _add_common(se)
    se.set_defaults(func=cmd_sensitivity)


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


def cmd_sensitivity(args) -> int:
    from qsslap_vehicle.vehicle import load_vehicle

    from ..analysis.warnings import format_block, track_caveats, vehicle_caveats
    from ..sweeps.run import default_fmu
    from ..sweeps.sensitivity import format_study, plot_lines, sensitivities, study_targets, to_records, write_maps

    map_keys = None
    if args.map:
        map_keys = [k.strip() for k in args.map.split(",")]
        if len(map_keys) != 2:
            raise usage_error("--map", f"expected KEY1,KEY2, got {args.map!r}")
    from ..io.outputs import check_destination

    for folder in {args.plot, "." if map_keys and not args.plot else None} - {None}:
        check_destination(folder, (args.vehicle, args.track, args.competition), kind="dir")
    vehicle = load_vehicle(args.vehicle)
    targets = study_targets(args.events, track=args.track, competition=args.competition, ds=args.ds,
                            compat=args.compat, backend=args.backend, fmu=default_fmu(args.backend, args.fmu),
                            staged_m=args.staged, laps=args.laps, start=args.start)
    keys = args.param or None
    study = sensitivities(vehicle, targets, keys, step=args.step)
    found = vehicle_caveats(vehicle)
    if args.competition:
        from ..analysis.points import load_competition

        found += track_caveats(load_competition(args.competition), {e: args.track for e in args.events})
    if args.json:
        warnings = [c.to_dict() for c in found]
        warnings += [{"code": "points_at_cap", "message": n, "subject": e} for e, n in
                     zip(study.capped, [n for n in study.notes if not n.startswith("total:")])]
        print(to_json({"step": study.step, "ranked_by": study.ranked_by, "notes": study.notes,
                       "rows": to_records(study), "warnings": warnings}))
    else:
        print(format_study(study))
        block = format_block(found)
        if block:
            print(block)
    notes = sys.stderr if args.json else sys.stdout
    if args.plot:
        used = sorted({s.key for s in study.rows})
        files = plot_lines(vehicle, targets, list(keys or used), args.plot, args.span, args.values, overwrite=True)
        print(f"plots: {', '.join(str(f) for f in files)}", file=notes)
    if map_keys:  # every event asked for: its time, and its points where they are not all at the cap
        paths, map_notes = write_maps(vehicle, targets, *map_keys, Path(args.plot or "."), args.span, args.values,
                                      overwrite=True)  # a re-run replaces its figures
        for path in paths:
            print(f"map: {path}", file=notes)
        for note in map_notes:
            print(f"note: {note}", file=notes)
    return 0
