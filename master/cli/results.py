"""``qsslap points`` (FSAE / FSG points of the cars) and ``qsslap report`` (the HTML page)."""

from __future__ import annotations

from . import options
from .format import points_table, to_json


def _add_common(p):
    options.add_vehicles(p)
    options.add_competition(p, default="the best of the cars given")
    p.add_argument("--rules", choices=["fsae", "fsg"], default=None,
                   help="scoring rules (default: the competition file's, else fsae)")
    options.add_event_pairs(p)
    options.add_ds(p)


def register(subparsers):
    pts = subparsers.add_parser("points", help="FSAE (or FSG) points of the cars over the four events")
    _add_common(pts)
    options.add_json(pts)
    pts.set_defaults(func=cmd_points)
    rep = subparsers.add_parser("report", help="one self-contained HTML page (and Markdown) of all four events")
    _add_common(rep)
    rep.add_argument("-o", "--output", required=True, metavar="DIR", help="directory for report.html/.md")
    rep.set_defaults(func=cmd_report)


def _competition(args):
    from ..analysis.points import Competition, load_competition

    return load_competition(args.competition) if args.competition else Competition()


def cmd_points(args) -> int:
    from qsslap_vehicle.vehicle import load_vehicle

    from ..analysis.points import score_field
    from ..analysis.warnings import car_caveats, format_block
    from ..simulation.events import EVENTS, run_event

    comp = _competition(args)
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


def cmd_report(args) -> int:
    from ..io.outputs import check_destination
    from ..present.report import build_report

    inputs = [*args.vehicles, args.competition, *(p for p in options.track_pairs(args).values())]
    check_destination(args.output, inputs, kind="dir")
    html_path, md_path, _ = build_report(args.vehicles, args.output, tracks=options.track_pairs(args),
                                         starts=options.start_pairs(args), ds=args.ds,
                                         competition=_competition(args), rules=args.rules,
                                         labels=options.labels(args.vehicles, args.label),
                                         overwrite=True)  # -o DIR: a re-run replaces the report
    print(f"wrote {html_path} and {md_path}")
    return 0
