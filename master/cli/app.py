"""``qsslap app``: the local web app (needs the ``app`` extra: ``pip install "qsslap[app]"``)."""

from __future__ import annotations

from pathlib import Path

from . import options
from .errors import usage_error


def register(subparsers):
    p = subparsers.add_parser("app", help="local web app: edit a working copy of a car against its baseline")
    p.add_argument("vehicles", nargs="*", metavar="VEHICLE",
                   help="vehicle files (.toml or .OLVeh); the first is the baseline (default: the bundled cars)")
    p.add_argument("--track", action="append", default=[], metavar="EVENT=PATH",
                   help="track file for an event (.csv or .OLTra), repeatable")
    options.add_competition(p)
    p.add_argument("--port", type=int, default=0, metavar="N", help="port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="do not open the page in a browser")
    p.set_defaults(func=cmd_app)


def cmd_app(args) -> int:
    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401

        from ..app import ui
    except ImportError as exc:
        raise usage_error("app", f"needs the app extra ({exc.name} is missing): pip install \"qsslap[app]\"") from None
    from qsslap.io.track_files import load_track

    from ..app import model
    from ..points import load_competition

    if not 0 <= args.port <= 65535:
        raise usage_error("--port", f"must be 0 .. 65535, got {args.port}")
    paths = [Path(p) for p in args.vehicles] or model.bundled_vehicle_files()
    cars, texts = {}, {}
    for path in paths:
        car, text = model.load_car(path)
        label = path.name
        cars[label], texts[label] = car, text
    tracks = {e: load_track(p) for e, p in options.track_pairs(args).items()}
    comp = load_competition(args.competition) if args.competition else None
    app = ui.create_app(cars, texts, tracks, comp)
    try:
        sock = ui.bind(args.port)
    except OSError as exc:
        raise usage_error("--port", f"cannot listen on 127.0.0.1:{args.port} ({exc.strerror})") from None
    url = f"http://127.0.0.1:{sock.getsockname()[1]}/"
    print(f"qsslap app: {url}  (Ctrl-C stops it)", flush=True)
    if not args.no_browser:
        import webbrowser

        webbrowser.open(url)
    ui.serve(app, sock)
    return 0
