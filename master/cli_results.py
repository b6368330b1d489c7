"""The ``points`` and ``report`` commands, and :func:`write_plots` for ``--plots DIR``.

    qsslap points VEHICLE... [--competition FILE] [--rules fsae|fsg] [--track EVENT=PATH]
                  [--start EVENT=standing|rolling] [--ds M] [--json]
    qsslap report VEHICLE... -o DIR [same options]

``register(subparsers)`` adds both commands (``qsslap.cli.PLUGINS``).
"""

from __future__ import annotations

import json

from qsslap_vehicle.errors import InputError

from .plots import write_plots  # noqa: F401  (re-exported for the run/event/compare --plots option)

EVENT_NAMES = ("acceleration", "skidpad", "autocross", "endurance")


def _pairs(items, what, choices=None):
    out = {}
    for item in items or ():
        event, sep, value = item.partition("=")
        if not sep or event not in EVENT_NAMES or not value:
            raise InputError(f"--{what}", what, f"expected EVENT=VALUE with EVENT one of {', '.join(EVENT_NAMES)}, "
                                                f"got {item!r}")
        if choices and value not in choices:
            raise InputError(f"--{what}", what, f"{event}: expected one of {', '.join(choices)}, got {value!r}")
        out[event] = value
    return out


def _add_common(p):
    p.add_argument("vehicles", nargs="+", metavar="VEHICLE", help="vehicle files (.toml or .OLVeh)")
    p.add_argument("--competition", metavar="FILE", default=None,
                   help="competition data (competition.toml: fastest times, CO2, laps-score table, EF_max); "
                        "default: the best of the cars given")
    p.add_argument("--rules", choices=["fsae", "fsg"], default=None,
                   help="scoring rules (default: the competition file's, else fsae)")
    p.add_argument("--track", action="append", metavar="EVENT=PATH", help="track for an event (repeatable)")
    p.add_argument("--start", action="append", metavar="EVENT=standing|rolling", help="start of an event")
    p.add_argument("--ds", type=float, default=None, help="mesh spacing [m] (default 0.5)")


def register(subparsers) -> None:
    pts = subparsers.add_parser("points", help="FSAE (or FSG) points of the cars over the four events")
    _add_common(pts)
    pts.add_argument("--json", action="store_true", help="print the points as JSON")
    pts.set_defaults(func=cmd_points)
    rep = subparsers.add_parser("report", help="one self-contained HTML page (and Markdown) of all four events")
    _add_common(rep)
    rep.add_argument("-o", "--output", required=True, metavar="DIR", help="directory for report.html/.md")
    rep.set_defaults(func=cmd_report)


def _competition(args):
    from .points import Competition, load_competition

    return load_competition(args.competition) if args.competition else Competition()


def cmd_points(args) -> int:
    from qsslap_vehicle.vehicle import load_vehicle

    from .events import EVENTS, run_event
    from .points import score_field

    comp = _competition(args)
    tracks = _pairs(args.track, "track")
    starts = _pairs(args.start, "start", ("standing", "rolling"))
    cars = [load_vehicle(path) for path in args.vehicles]
    res = [{e: run_event(e, car, tracks.get(e), ds=args.ds, start=starts.get(e)) for e in EVENTS} for car in cars]
    scores = score_field(res, comp, args.rules, [bool(car["engine.electric"]) for car in cars])
    out = dict(zip(args.vehicles, scores))
    if args.json:
        print(json.dumps(out))
        return 0
    from .report import points_rows

    rows = points_rows(list(out.values()))
    header = ["event", *args.vehicles]
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    first = next(iter(out.values()))
    print(f"points ({first['rules'].upper()}, competition: {first['competition']})")
    for r in [header, *rows]:
        print("  " + "  ".join(str(x).ljust(w) if i == 0 else str(x).rjust(w) for i, (x, w) in
                               enumerate(zip(r, widths))))
    return 0


def cmd_report(args) -> int:
    from .report import build_report

    html_path, md_path, _ = build_report(args.vehicles, args.output, tracks=_pairs(args.track, "track"),
                                         starts=_pairs(args.start, "start", ("standing", "rolling")),
                                         ds=args.ds, competition=_competition(args), rules=args.rules)
    print(f"wrote {html_path} and {md_path}")
    return 0
