"""``qsslap report``: one self-contained HTML page (and its Markdown twin) of all four events of the cars."""

from __future__ import annotations

from . import options


def register(subparsers):
    rep = subparsers.add_parser("report", help="one self-contained HTML page (and Markdown) of all four events")
    options.add_scoring(rep)
    rep.add_argument("-o", "--output", required=True, metavar="DIR", help="directory for report.html/.md")
    rep.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from ..io.outputs import check_destination
    from ..present.report import build_report

    inputs = [*args.vehicles, args.competition, *(p for p in options.track_pairs(args).values())]
    check_destination(args.output, inputs, kind="dir")
    html_path, md_path, _ = build_report(args.vehicles, args.output, tracks=options.track_pairs(args),
                                         starts=options.start_pairs(args), ds=args.ds,
                                         competition=options.competition(args), rules=args.rules,
                                         labels=options.labels(args.vehicles, args.label),
                                         overwrite=True)  # -o DIR: a re-run replaces the report
    print(f"wrote {html_path} and {md_path}")
    return 0
