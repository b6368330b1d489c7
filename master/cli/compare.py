"""``qsslap compare VEHICLE VEHICLE...``: the seed paper's tables side by side for any number of cars."""

from __future__ import annotations

from . import options
from .format import to_json


def register(subparsers):
    p = subparsers.add_parser("compare", help="the paper's tables side by side for several cars")
    options.add_vehicles(p)
    p.add_argument("--events", default=None,
                   help="comma-separated events (default: those with a bundled or given track); 'none' for none")
    options.add_event_pairs(p)
    options.add_compat(p)
    options.add_ds(p)
    options.add_json(p)
    options.add_plots(p, help="write the figures of every event (PNG and SVG) to this directory")
    p.set_defaults(func=cmd_compare)


def _events(text):
    if text is None:
        return None
    if text.strip() == "none":
        return []
    return [e.strip() for e in text.split(",") if e.strip()]


def cmd_compare(args) -> int:
    from qsslap_vehicle.vehicle import load_vehicle

    from ..analysis.compare import compare, format_tables

    tracks = options.track_pairs(args)
    starts = options.start_pairs(args)
    events = _events(args.events)
    options.check_length(args.ds, "--ds")  # before any car is loaded
    if args.plots:
        from ..io.outputs import check_destination

        check_destination(args.plots, (*args.vehicles, *tracks.values()), kind="dir")
    cars = [load_vehicle(v) for v in args.vehicles]
    labels = options.labels(args.vehicles, args.label, cars)
    runs = {} if args.plots else None
    data = compare(cars, events, tracks, starts, compat=args.compat, ds=args.ds, results=runs)
    for car, label in zip(data["vehicles"], labels):
        car["label"] = label
    if args.plots:
        from ..present.plots import write_plots, write_vehicle_plots

        # the vehicle figures once for the set of cars, each event's overlays once per event
        write_vehicle_plots(cars, args.plots, labels, overwrite=True)  # --plots DIR: a re-run replaces them
        for event, results in runs.items():
            write_plots(results, args.plots, vehicles=cars, labels=labels, prefix=f"{event}_",
                        vehicle_figures=False, overwrite=True)
    if args.json:
        print(to_json(data))
    else:
        print(format_tables(data))
    return 0
