"""``qsslap app``: the local web app (needs the ``app`` extra: ``pip install "qsslap[app]"``)."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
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

    from ..analysis.points import load_competition
    from ..app import model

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
    try:
        sock = ui.bind(args.port)
    except OSError as exc:
        raise usage_error("--port", f"cannot listen on 127.0.0.1:{args.port} ({exc.strerror})") from None
    with sock, _stopped_by_signals() as stopped:
        app = ui.create_app(cars, texts, tracks, comp, port=sock.getsockname()[1])
        try:
            url = ui.app_url(app)
            print(f"qsslap app: {url}  (Ctrl-C stops it)", flush=True)
            if not args.no_browser:
                import webbrowser

                webbrowser.open(ui.redirect_file(app).as_uri())
            ui.serve(app, sock)
        except _Stop:
            pass
        finally:
            for s in (signal.SIGINT, signal.SIGTERM):  # a second signal does not cut the clean-up short
                signal.signal(s, signal.SIG_IGN)
            app.state.close()  # the sessions and the app's folder (uploads), also after a signal
    if stopped:
        print(f"qsslap app: stopped ({stopped[0]})", file=sys.stderr)
    return 0


class _Stop(BaseException):
    """SIGINT or SIGTERM outside the server's own handling (before it started or after it stopped)."""


@contextlib.contextmanager
def _stopped_by_signals():
    """SIGINT, SIGTERM (and SIGHUP) stop the app cleanly (its folder removed, status 0): the server handles them while
    it runs and raises them again when it has shut down; here they end ``serve``.  Yields the list of the
    signals' names received."""
    names: list[str] = []

    def stop(signum, frame):
        names.append(signal.Signals(signum).name)
        raise _Stop

    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield names
        return
    stops = (signal.SIGINT, signal.SIGTERM) + ((signal.SIGHUP,) if hasattr(signal, "SIGHUP") else ())
    previous = {s: signal.signal(s, stop) for s in stops}
    try:
        yield names
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
