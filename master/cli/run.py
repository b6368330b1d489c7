"""``qsslap run`` (one lap or run of a track) and ``qsslap event`` (an FSAE event, or all four)."""

from __future__ import annotations

from qsslap_vehicle.errors import InputError

from . import options
from .errors import usage_error
from .format import kpi_table, to_json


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

    ev = subparsers.add_parser("event", help="run an FSAE event (or all) on the bundled or a given track")
    ev.add_argument("event", choices=[*options.EVENT_NAMES, "all"])
    options.add_vehicle(ev)
    ev.add_argument("--track", default=None, help="track file instead of the bundled one")
    options.add_numerics(ev)
    options.add_json(ev)
    options.add_plots(ev)
    options.add_event_options(ev)
    ev.set_defaults(func=cmd_event)


def _write_plots(results, directory, vehicle, args, prefix="", vehicle_figures=True):
    from ..plots import write_plots

    labels = options.labels([args.vehicle], args.label, [vehicle])
    write_plots(results, directory, vehicles=[vehicle], labels=labels, prefix=prefix,
                vehicle_figures=vehicle_figures)


def cmd_run(args) -> int:
    import qsslap

    vehicle = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(args.track)
    res = qsslap.simulate(vehicle, track, ds=args.ds, compat=args.compat, backend=args.backend, fmu=args.fmu,
                          start_speed_mps=args.start_speed)
    if args.channels:
        try:
            res.to_csv(args.channels)
        except OSError as exc:
            raise InputError(args.channels, None, f"cannot write channels ({exc.strerror})") from None
    if args.plots:
        _write_plots([res], args.plots, vehicle, args)
    if args.json:
        print(to_json(res.kpis))
    else:
        numerics = "OptimumLap" if args.compat else "default"
        print(kpi_table(res.kpis, f"{vehicle.name} on {track.name} ({numerics} numerics, {args.backend})"))
    return 0


def cmd_event(args) -> int:
    import qsslap
    from qsslap.events import EVENTS, run_event

    vehicle = qsslap.load_vehicle(args.vehicle)
    names = EVENTS if args.event == "all" else (args.event,)
    if args.track and len(names) > 1:
        raise usage_error("--track", "give --track with a single event, not 'all'")
    out = {}
    for name in names:
        r = run_event(name, vehicle, args.track, ds=args.ds, compat=args.compat, backend=args.backend,
                      fmu=args.fmu, staged_m=args.staged, laps=args.laps, start=args.start)
        out[name] = r.kpis
        if args.plots:
            # the vehicle figures once, not once per event
            _write_plots([r.result], args.plots, vehicle, args, prefix=f"{name}_", vehicle_figures=name == names[0])
    if args.json:
        print(to_json(out if args.event == "all" else out[args.event]))
    else:
        for name, kpis in out.items():
            print(kpi_table(kpis, f"{name}: {vehicle.name}"))
            print()
    return 0
