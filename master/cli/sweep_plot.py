"""``qsslap sweep-plot OUT.csv|OUT.parquet --plots DIR``: pictures of a finished (or partial) sweep.

One parameter: the target against it; two: a heat map with the best setup marked; more:
main-effects panels.  Prints the best setup per target (lowest time, highest points) with its
change against the baseline (the vehicle of ``OUT.sweep.json``, run once on the sweep's target).
"""

from __future__ import annotations

from pathlib import Path

from . import options
from .format import to_json


def register(subparsers):
    """Add the ``sweep-plot`` command to the ``qsslap`` sub-parsers."""
    p = subparsers.add_parser("sweep-plot", help="plot a sweep's results and print its best setup",
                              description="Figures of a sweep table and its best setup against the baseline.")
    p.add_argument("table", metavar="OUT", help="the sweep's output (.csv or .parquet)")
    options.add_plots(p, help="write the figures (PNG and SVG) into DIR")
    p.add_argument("--target", default=None, metavar="COLUMN",
                   help="column to plot (default: the time, time_s or lap_time_s; also e.g. points)")
    p.add_argument("--no-baseline", action="store_true",
                   help="do not run the baseline vehicle (no change against it in the best-setup line)")
    options.add_json(p)
    p.set_defaults(func=cmd_sweep_plot)
    return p


def cmd_sweep_plot(args) -> int:
    from qsslap_vehicle.errors import ArgumentError, InputError

    from ..sweeps import read_table
    from ..sweeps.plots import HIGHER_IS_BETTER, best_setup, format_best, plot_sweep, sweep_baseline, sweep_layout
    from .errors import usage_error

    path = Path(args.table)
    if not path.exists():
        raise InputError(path, None, "no such file")
    table = read_table(path)
    try:
        params, time_col = sweep_layout(table)
    except ArgumentError as exc:
        raise InputError(path, None, exc.problem) from None
    target = args.target or time_col
    if target not in table.columns:
        raise usage_error("--target", f"{target!r} is not a column of {path}")
    baseline = None if args.no_baseline else sweep_baseline(path)
    targets = [target] if args.target else [time_col] + [c for c in HIGHER_IS_BETTER if c in table.columns]
    bests = [best_setup(table, params, t, baseline) for t in targets]
    written = plot_sweep(table, params, target, args.plots, stem=path.stem, overwrite=True) if args.plots else []
    if args.json:
        print(to_json({"best": bests, "written": [str(p) for p in written]}))
        return 0
    print(f"{path}: {len(table)} setups over {', '.join(params)}")
    for b in bests:
        print(format_best(b))
    for p in written:
        print(f"  wrote {p}")
    return 0
