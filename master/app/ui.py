"""The app's web side: a Starlette application serving one page (``page.html``, its script and
style inline: nothing comes from elsewhere) and a small JSON API over :mod:`qsslap.app.model`.

Only the user who started the app can use it (:mod:`.guard`): it answers to ``127.0.0.1:PORT`` and
``localhost:PORT`` only, every request needs the per-launch secret of the printed URL (then a cookie),
and a request from another origin is refused.  Bodies are read within stated limits, JSON within
bounds, and at most :data:`~.sessions.MAX_SESSIONS` sessions live, each freed after
:data:`~.sessions.IDLE_S` idle (:mod:`.sessions`).

Every browser tab opens its own :class:`~qsslap.app.model.Session` (``POST /api/session``), so two
tabs work independently; the tab's id goes in the query (``?id=``) of every later request, so it is
checked before a body is read.  Edits carry a sequence number: an edit older than the newest one the
tab sent is discarded before it runs, and its reply is ignored by the page.  Bad input never reaches
beyond the model: every error is a 4xx JSON reply naming the field (``{"ok": false, "errors":
{field: message}}``), never exception text or a server path; an unexpected error is a 500 with a
one-line message, its traceback on the server's stderr, the server going on.
"""

from __future__ import annotations

import secrets
import shutil
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

from qsslap_vehicle.errors import InputError

from . import guard, model
from .guard import MAX_JSON_BODY_BYTES, MAX_UPLOAD_BYTES, Refusal
from .sessions import IDLE_S, MAX_SEQ_AHEAD, MAX_SESSIONS, Sessions

PAGE = Path(__file__).with_name("page.html")
EVENTS = ("acceleration", "skidpad", "autocross", "endurance")
VEHICLE_SUFFIXES = (".toml", ".olveh")
TRACK_SUFFIXES = (".csv", ".oltra")


def create_app(cars: dict, texts: dict | None = None, tracks: dict | None = None, competition=None,
               track_files: dict | None = None, *, port: int, token: str | None = None, workdir=None,
               max_sessions: int = MAX_SESSIONS, idle_s: float = IDLE_S, clock=time.monotonic):
    """The Starlette app; ``cars`` label -> Vehicle (the first is the baseline), ``tracks`` event -> Track,
    ``track_files`` event -> {label: Track} offered in the track choice beside the bundled one.

    ``port``: the port it is served on (the Host and Origin it accepts); ``token``: the per-launch secret
    (default: a new one, ``app.state.token``); ``workdir``: its private folder (default: a new
    ``tempfile.mkdtemp``, mode 0700); ``app.state.close()`` frees the sessions and removes the folder.
    """
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.exceptions import HTTPException
    from starlette.middleware import Middleware
    from starlette.requests import ClientDisconnect, Request
    from starlette.responses import HTMLResponse, JSONResponse, Response
    from starlette.routing import Route

    token = token or secrets.token_urlsafe(32)
    workdir = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="qsslap-app-"))
    sessions = Sessions(workdir, max_sessions=max_sessions, idle_s=idle_s, clock=clock)
    shared = {e: dict((track_files or {}).get(e, {})) for e in EVENTS}
    for e, t in (tracks or {}).items():
        shared[e].setdefault(Path(str(t.source)).name, t)
    limits = dict(json_body_bytes=MAX_JSON_BODY_BYTES, upload_bytes=MAX_UPLOAD_BYTES, sessions=max_sessions,
                  idle_s=idle_s)

    def state(tab, comparison=True) -> dict:
        s = tab.session
        out = dict(cars=list(s.cars), baseline=s.baseline_label, working=s.working_label, values=s.values(),
                   tracks={e: (Path(str(s.tracks[e].source)).name if e in s.tracks else "bundled") for e in EVENTS},
                   track_choices={e: ["bundled"] + list(tab.offered[e]) for e in EVENTS})
        if comparison:
            out["comparison"] = s.comparison()
        return out

    def input_error(exc: InputError, field: str | None = None, name: str | None = None) -> Refusal:
        """A model's or reader's InputError as a 422 naming its field (``name``: the uploaded file's name,
        shown instead of the server's copy)."""
        key = field or model.base_key(exc.field) or "request"
        text = model.message(exc) if exc.field else str(exc.problem)
        if name is not None:
            text = f"{name}: {text}"
        text = guard.scrub(text, workdir, workdir.resolve())
        if text.startswith(f"{key}: "):
            text = text[len(key) + 2:]
        return Refusal(422, key, text)

    def endpoint(fn, limit=MAX_JSON_BODY_BYTES, json_body=True, needs_tab=True):
        """A route: the tab (from ``?id=``) found before the body is read, the body read within ``limit``
        and parsed as bounded JSON, ``fn(tab, doc, request)`` run in a worker thread; every failure a reply."""
        async def route(request: Request):
            try:
                tab = sessions.get(request.query_params.get("id")) if needs_tab else None
                body = await guard.read_body(request, limit) if request.method == "POST" else b""
                doc = guard.parse_json(body) if json_body else body
                if json_body and not isinstance(doc, dict):
                    raise Refusal(400, "body", f"must be a JSON object, got {type(doc).__name__}")
                out = await run_in_threadpool(fn, tab, doc, request)
                return out if isinstance(out, Response) else JSONResponse(out)
            except Refusal as exc:
                return exc.response(close=exc.status == 413)
            except InputError as exc:
                return input_error(exc).response(close=False)
            except ClientDisconnect:
                return Response(status_code=400)
            except Exception:  # noqa: BLE001 - a defect: one line to the page, the traceback to the terminal
                traceback.print_exc(file=sys.stderr)
                return JSONResponse({"ok": False, "errors": {"": "internal error (its traceback is on the "
                                                                 "terminal that runs qsslap app; please report it)"}},
                                    status_code=500)
        return route

    # -- routes

    async def page(request: Request):
        out = HTMLResponse(PAGE.read_text(encoding="utf-8"),
                           headers={"cache-control": "no-store", "x-frame-options": "DENY",
                                    "content-security-policy": "default-src 'self'; script-src 'unsafe-inline'; "
                                                               "style-src 'unsafe-inline'; frame-ancestors 'none'",
                                    "referrer-policy": "same-origin"})
        if "token" in request.query_params:
            # the printed URL (its secret checked by the guard): the secret becomes the page's cookie, and the
            # page takes it out of the address bar.  Served here, not redirected: a SameSite=Strict cookie is
            # not sent along a redirect of a navigation that began elsewhere (the start page is a file).
            out.set_cookie(guard.cookie_name(port), token, path="/", httponly=True, samesite="strict")
        return out

    def new_session(tab, doc, request):
        s = model.Session(cars, tracks=tracks, competition=competition, texts=dict(texts or {}))
        sid, tab = sessions.add(s, shared)
        return dict(id=sid, fields=model.editor_fields(), ok=True, limits=limits, **state(tab))

    def edit(tab, doc, request):
        _no_other_id(doc, request)
        seq = doc.get("seq", 0)
        if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0:
            raise Refusal(400, "seq", f"must be a whole number >= 0, got {guard.shown(seq)}")
        if seq > tab.latest + MAX_SEQ_AHEAD:
            raise Refusal(400, "seq", f"{seq} is more than {MAX_SEQ_AHEAD} ahead of the newest edit ({tab.latest})")
        changes = doc.get("changes") or {}
        if not isinstance(changes, dict):
            raise Refusal(400, "changes", f"must be an object of key: value, got {type(changes).__name__}")
        tab.latest = max(tab.latest, seq)
        with tab.lock:
            if seq < tab.latest:  # a newer edit arrived while this one waited: it is stale
                return dict(ok=False, stale=True, seq=seq, errors={})
            out = tab.session.edit(changes)
            out["seq"] = seq
            if not out["ok"] and not out.get("stale"):
                return JSONResponse(out, status_code=422)
            if out["ok"]:
                out.update(state(tab))
            return out

    def choose(tab, doc, request):
        _no_other_id(doc, request)
        baseline = _label(doc, "baseline")
        working = _label(doc, "working")
        event = doc.get("event")
        if "event" in doc and event not in EVENTS:
            raise Refusal(400, "event", f"must be one of {', '.join(EVENTS)}, got {guard.shown(event)}")
        track = _label(doc, "track") or "bundled"
        with tab.lock:
            s = tab.session
            if baseline is not None:
                s.set_baseline(baseline, working or baseline)
            if event is not None:
                if track != "bundled" and track not in tab.offered[event]:
                    raise Refusal(422, "track", f"no track {guard.shown(track)} for {event}")
                s.set_track(event, None if track == "bundled" else tab.offered[event][track])
            tab.latest += 1
            return dict(ok=True, errors={}, seq=tab.latest, **state(tab))

    def upload(tab, data, request):
        """A vehicle (``kind=vehicle``) or track (``kind=track&event=...``) file sent as the body."""
        q = request.query_params
        kind = q.get("kind", "vehicle")
        if kind not in ("vehicle", "track"):
            raise Refusal(400, "kind", f"must be vehicle or track, got {guard.shown(kind)}")
        event = q.get("event", "")
        if kind == "track" and event not in EVENTS:
            raise Refusal(400, "event", f"must be one of {', '.join(EVENTS)}, got {guard.shown(event)}")
        name = guard.check_name(q.get("name", ""), "name",
                                suffixes=TRACK_SUFFIXES if kind == "track" else VEHICLE_SUFFIXES)
        from ..io.outputs import write_bytes

        with tab.lock:
            key = f"{event}/{name}" if kind == "track" else f"vehicle/{name}"
            tab.reserve_upload(key, len(data))
            folder = tab.folder / (event if kind == "track" else "vehicles")
            folder.mkdir(mode=0o700, exist_ok=True)
            path = folder / name
            try:
                write_bytes(path, data, "upload")
                if kind == "track":
                    from qsslap.io.track_files import load_track

                    loaded = load_track(path)
                    tab.offered[event][name] = loaded
                    tab.session.set_track(event, loaded)
                else:
                    car, text = model.load_car(path)
                    label = tab.session.add_car(Path(name).stem, car, text)
                    tab.session.set_baseline(tab.session.baseline_label, label)
            except InputError as exc:
                _forget(tab, key, path)
                raise input_error(exc, "upload", name) from None
            except (OSError, UnicodeError, ValueError) as exc:  # a file the readers could not make sense of
                _forget(tab, key, path)
                traceback.print_exc(file=sys.stderr)
                raise Refusal(422, "upload", f"{name}: cannot be read as a {kind} file "
                                             f"({type(exc).__name__})") from None
            tab.latest += 1
            return dict(ok=True, errors={}, seq=tab.latest, **state(tab))

    def save(tab, doc, request):
        name = f"{tab.session.working.name or 'vehicle'}.toml".replace(" ", "_")
        return Response(tab.session.toml(), media_type="application/toml",
                        headers={"Content-Disposition": guard.content_disposition(name), "cache-control": "no-store"})

    def report(tab, doc, request):
        return Response(model.report_html(tab.session), media_type="text/html",
                        headers={"Content-Disposition": 'attachment; filename="comparison.html"',
                                 "cache-control": "no-store"})

    async def refused(request: Request, exc: HTTPException):
        return Refusal(exc.status_code, "path", f"{exc.detail} ({request.method} {request.url.path})").response(
            close=False)

    routes = [Route("/", page),
              Route("/api/session", endpoint(new_session, needs_tab=False), methods=["POST"]),
              Route("/api/edit", endpoint(edit), methods=["POST"]),
              Route("/api/choose", endpoint(choose), methods=["POST"]),
              Route("/api/upload", endpoint(upload, limit=MAX_UPLOAD_BYTES, json_body=False), methods=["POST"]),
              Route("/api/save", endpoint(save, json_body=False)),
              Route("/api/report", endpoint(report, json_body=False)),
              Route("/favicon.ico", lambda request: Response(status_code=204))]
    app = Starlette(routes=routes, exception_handlers={HTTPException: refused},
                    middleware=[Middleware(guard.Guard, port=port, token=token,
                                           limits={"/api/upload": MAX_UPLOAD_BYTES})])
    app.state.token = token
    app.state.port = port
    app.state.workdir = workdir
    app.state.sessions = sessions
    app.state.limits = limits

    def close():
        sessions.close()
        shutil.rmtree(workdir, ignore_errors=True)

    app.state.close = close
    return app


def _forget(tab, key: str, path: Path) -> None:
    """An upload refused: its file removed, its share of the session's budget given back."""
    tab.uploads.pop(key, None)
    path.unlink(missing_ok=True)


def _no_other_id(doc: dict, request) -> None:
    if "id" in doc and doc["id"] != request.query_params.get("id"):
        raise Refusal(400, "id", "differs from the session id of the query (?id=)")


def _label(doc: dict, key: str) -> str | None:
    value = doc.get(key)
    if value is None:
        return None
    if not isinstance(value, str):
        raise Refusal(400, key, f"must be a text, got {type(value).__name__}")
    if len(value) > guard.MAX_NAME_CHARS:
        raise Refusal(400, key, f"longer than {guard.MAX_NAME_CHARS} characters ({len(value)})")
    return value


def app_url(app) -> str:
    """The URL to open: the app's address with its secret."""
    return f"http://127.0.0.1:{app.state.port}/?token={app.state.token}"


def bind(port: int = 0):
    """A listening socket on 127.0.0.1 (``port`` 0: a free one)."""
    import socket

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", port))
    sock.listen(64)
    return sock


def redirect_page(url: str) -> str:
    """An HTML page that sends the browser on to ``url`` at once."""
    from html import escape

    url = escape(url, quote=True)
    return (f"<!doctype html><html><head><meta charset='utf-8'><meta http-equiv='refresh' content='0;url={url}'>"
            f"<title>qsslap app</title></head><body><p>Opening <a href='{url}'>qsslap app</a>...</p></body></html>\n")


def redirect_file(app) -> Path:
    """A page in the app's private folder that sends the browser on to :func:`app_url` (what is opened in
    the browser: the secret is then not on the browser's command line, which other users can read)."""
    from ..io.outputs import write_text

    return write_text(Path(app.state.workdir) / "open.html", redirect_page(app_url(app)), "the app's start page")


def serve(app, sock) -> None:
    """Serve ``app`` on ``sock`` until SIGINT or SIGTERM (or SIGHUP), expiring idle sessions meanwhile."""
    import signal

    import uvicorn

    config = uvicorn.Config(app, log_level="warning", lifespan="off")
    server = uvicorn.Server(config)
    stop = threading.Event()

    def sweep():
        while not stop.wait(min(60.0, app.state.sessions.idle_s / 4)):
            app.state.sessions.expire()

    sweeper = threading.Thread(target=sweep, name="qsslap-app-expiry", daemon=True)
    sweeper.start()
    previous = None
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "SIGHUP"):
        previous = signal.signal(signal.SIGHUP, lambda signum, frame: setattr(server, "should_exit", True))
    try:
        server.run(sockets=[sock])
    finally:
        stop.set()
        if previous is not None:
            signal.signal(signal.SIGHUP, previous)
