"""``qsslap sensitivity``: d(time)/d(param) and d(points)/d(param) at the baseline
(:mod:`qsslap.sweeps.sensitivity`)."""

from __future__ import annotations

import sys
from pathlib import Path

from . import options
from .errors import usage_error
from .format import to_json


def register(subparsers):
    se = subparsers.add_parser("sensitivity", help="d(time)/d(param) and d(points)/d(param) at the baseline")
    options.add_vehicle(se)
    se.add_argument("events", nargs="+", help="events: acceleration, skidpad, autocross, endurance")
    se.add_argument("--param", "-p", action="append", default=[], metavar="KEY",
                    help="a parameter (repeatable; default: mass, aero, grip, gearing, power)")
    se.add_argument("--step", type=float, default=1e-3, help="relative finite-difference step h (default 1e-3)")
    se.add_argument("--track", default=None, help="with one event: its track instead of the bundled one")
    se.add_argument("--plot", default=None, metavar="DIR", help="write time-vs-parameter PNGs into DIR")
    se.add_argument("--map", default=None, metavar="KEY1,KEY2",
                    help="2-D maps (PNG) of every event asked for: its time, and its points where a competition "
                         "is given")
    se.add_argument("--span", type=float, default=0.1, help="plots: +- this fraction around the baseline")
    se.add_argument("--values", type=int, default=11, metavar="N", help="plots: values per parameter (default 11)")
    options.add_json(se)
    options.add_study(se)
    se.set_defaults(func=cmd_sensitivity)


def cmd_sensitivity(args) -> int:
    from qsslap_vehicle.vehicle import load_vehicle

    from ..analysis.warnings import Caveat, format_block, track_caveats, vehicle_caveats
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
        warnings += [Caveat("points_at_cap", n, e).to_dict() for e, n in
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
