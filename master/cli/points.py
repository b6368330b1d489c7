"""``qsslap points``: FSAE (or FSG) points of the cars over the four events."""

from __future__ import annotations

from . import options
from .format import points_table, to_json


def register(subparsers):
    pts = subparsers.add_parser("points", help="FSAE (or FSG) points of the cars over the four events")
    options.add_scoring(pts)
    options.add_json(pts)
    pts.set_defaults(func=cmd_points)


def cmd_points(args) -> int:
    from qsslap_vehicle.vehicle import load_vehicle

    from ..analysis.points import score_field
    from ..analysis.warnings import car_caveats, format_block
    from ..simulation.events import EVENTS, run_event

    comp = options.competition(args)
    tracks = options.track_pairs(args)
    starts = options.start_pairs(args)
    cars = [load_vehicle(path) for path in args.vehicles]
    results = [{e: run_event(e, car, tracks.get(e), ds=args.ds, start=starts.get(e)) for e in EVENTS} for car in cars]
    scores = score_field(results, comp, args.rules, [bool(car["engine.electric"]) for car in cars])
    used = {e: tracks.get(e) for e in EVENTS}
    warnings = {label: car_caveats(car, res, score, comp, used)
                for label, car, res, score in zip(args.vehicles, cars, results, scores)}
    out = dict(zip(args.vehicles, scores))
    if args.json:
        doc = dict(out)
        doc["warnings"] = [{**c.to_dict(), "vehicle": label} for label, cs in warnings.items() for c in cs]
        print(to_json(doc))
        return 0
    print(points_table(dict(zip(options.labels(args.vehicles, args.label, cars), scores))))
    for label, cs in warnings.items():
        block = format_block(cs, label)
        if block:
            print(block)
    return 0
