"""``qsslap compare VEHICLE VEHICLE... [--events ...] [--json] [--track EVENT=PATH] [--start EVENT=rolling|standing]``

The seed paper's tables (vehicle KPIs, shift speeds, top speed by resistive force, event KPIs)
side by side for any number of cars.  Wired into :mod:`qsslap.cli` through ``PLUGINS``.
"""

from __future__ import annotations

import json
import math

from qsslap_vehicle.errors import InputError


def register(subparsers):
    """Add the ``compare`` command to the ``qsslap`` sub-parsers."""
    p = subparsers.add_parser("compare", help="the paper's tables side by side for several cars")
    p.add_argument("vehicles", nargs="+", metavar="VEHICLE", help="vehicle files (.toml or OptimumLap .OLVeh)")
    p.add_argument("--events", default=None,
                   help="comma-separated events (default: those with a bundled or given track); 'none' for none")
    p.add_argument("--track", action="append", default=[], metavar="EVENT=PATH", help="track file for an event")
    p.add_argument("--start", action="append", default=[], metavar="EVENT=rolling|standing",
                   help="start of an event (rolling = periodic flying lap of a closed track)")
    p.add_argument("--compat", choices=["optimumlap"], default=None, help="OptimumLap 1.0.5's numerics")
    p.add_argument("--ds", type=float, default=None, help="mesh spacing [m]")
    p.add_argument("--json", action="store_true", help="print SI results as one JSON object")
    p.add_argument("--plots", metavar="DIR", default=None, help="write the figures of every event (PNG and SVG)")
    p.set_defaults(func=cmd_compare)
    return p


def _pairs(items, flag, allowed=None):
    out = {}
    for item in items:
        event, sep, value = item.partition("=")
        if not sep or not event or not value:
            raise InputError(flag, flag, f"expected EVENT=VALUE, got {item!r}")
        if allowed is not None and value not in allowed:
            raise InputError(flag, event, f"must be one of {', '.join(allowed)}, got {value!r}")
        out[event] = value
    return out


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def cmd_compare(args) -> int:
    from qsslap import load_vehicle

    from .compare import compare, format_tables

    tracks = _pairs(args.track, "--track")
    starts = _pairs(args.start, "--start", ("standing", "rolling"))
    events = None
    if args.events is not None:
        events = [] if args.events.strip() == "none" else [e.strip() for e in args.events.split(",") if e.strip()]
    if args.ds is not None and not (math.isfinite(args.ds) and args.ds > 0):
        raise InputError("--ds", "ds", f"must be > 0 m, got {args.ds!r}")
    cars = [load_vehicle(v) for v in args.vehicles]
    runs = {} if args.plots else None
    data = compare(cars, events, tracks, starts, compat=args.compat, ds=args.ds, results=runs)
    if args.plots:
        from pathlib import Path

        from .plots import write_plots

        labels = [Path(v).name for v in args.vehicles]
        for event, results in runs.items():
            write_plots(results, args.plots, vehicles=cars, labels=labels, prefix=f"{event}_")
    if args.json:
        print(json.dumps(_jsonable(data)))
    else:
        print(format_tables(data))
    return 0
