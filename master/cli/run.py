"""``qsslap run``: one lap (closed track) or one run (open track) of a vehicle."""

from __future__ import annotations

from ..io.outputs import check_destination
from . import options
from .format import detail_skip, kpi_table, to_json


def register(subparsers):
    run = subparsers.add_parser("run", help="simulate one lap (closed track) or run (open track)")
    options.add_vehicle(run)
    run.add_argument("track", help=options.TRACK_HELP)
    options.add_numerics(run)
    options.add_json(run)
    options.add_plots(run)
    run.add_argument("--channels", metavar="CSV", help="write the channels at every node to this CSV file")
    run.add_argument("--start-speed", type=float, default=None, metavar="MPS",
                     help="enter the track at this speed [m/s] (open: default 0; closed: one lap from it)")
    run.set_defaults(func=cmd_run)


def cmd_run(args) -> int:
    import qsslap

    inputs = (args.vehicle, args.track, args.fmu)
    if args.channels:
        check_destination(args.channels, inputs)
    if args.plots:
        check_destination(args.plots, inputs, kind="dir")
    vehicle = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(args.track)
    res = qsslap.simulate(vehicle, track, ds=args.ds, compat=args.compat, backend=args.backend, fmu=args.fmu,
                          start_speed_mps=args.start_speed)
    if args.plots:  # the files last, after every check and the run (channels last of all)
        options.write_plots([res], args.plots, vehicle, args)
    if args.channels:
        res.to_csv(args.channels, overwrite=True)  # --channels names the file to write
    from ..analysis.warnings import as_dicts, battery_caveats, format_block, vehicle_caveats

    warnings = vehicle_caveats(vehicle) + battery_caveats(res.kpis, track.name)
    if args.json:
        print(to_json({**res.kpis, "warnings": as_dicts(warnings)}))
    else:
        numerics = "OptimumLap" if args.compat else "default"
        print(kpi_table(res.kpis, f"{vehicle.name} on {track.name} ({numerics} numerics, {args.backend})",
                        skip=detail_skip(res.kpis, bool(vehicle["engine.electric"]))))
        block = format_block(warnings)
        if block:
            print(block)
    return 0
