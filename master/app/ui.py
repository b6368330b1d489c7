"""The app's web side: a Starlette application serving one page (``page.html``, its script and
style inline: nothing comes from elsewhere) and a small JSON API over :mod:`qsslap.app.model`.

Every browser tab opens its own :class:`~qsslap.app.model.Session` (``POST /api/session``), so two
tabs work independently.  Edits carry a sequence number: an edit older than the newest one the tab
sent is discarded before it runs, and its reply is ignored by the page.  Bad input never reaches
beyond the model: every error is a per-field message, and an unexpected one a 500 reply with its
text, the server going on.
"""

from __future__ import annotations

import json
import secrets
import tempfile
import threading
from pathlib import Path

from qsslap_vehicle.errors import InputError

from . import model

PAGE = Path(__file__).with_name("page.html")
EVENTS = ("acceleration", "skidpad", "autocross", "endurance")


class Tab:
    """One tab's session, with a lock (one run at a time) and the newest edit number seen."""

    def __init__(self, session: model.Session):
        self.session = session
        self.lock = threading.Lock()
        self.latest = 0


def create_app(cars: dict, texts: dict | None = None, tracks: dict | None = None, competition=None,
               track_files: dict | None = None):
    """The Starlette app; ``cars`` label -> Vehicle (the first is the baseline), ``tracks`` event -> Track,
    ``track_files`` event -> {label: Track} offered in the track choice beside the bundled one."""
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.requests import Request
    from starlette.responses import HTMLResponse, JSONResponse, Response
    from starlette.routing import Route

    tabs: dict[str, Tab] = {}
    upload_dir = tempfile.TemporaryDirectory(prefix="qsslap-app-")
    offered = {e: dict((track_files or {}).get(e, {})) for e in EVENTS}
    for e, t in (tracks or {}).items():
        offered[e].setdefault(Path(str(t.source)).name, t)

    def state(tab: Tab, comparison=True) -> dict:
        s = tab.session
        out = dict(cars=list(s.cars), baseline=s.baseline_label, working=s.working_label, values=s.values(),
                   tracks={e: (Path(str(s.tracks[e].source)).name if e in s.tracks else "bundled") for e in EVENTS},
                   track_choices={e: ["bundled"] + list(offered[e]) for e in EVENTS})
        if comparison:
            out["comparison"] = s.comparison()
        return out

    def tab_of(doc) -> Tab:
        tab = tabs.get(str(doc.get("id")))
        if tab is None:
            raise InputError("app", "session", "unknown session (reload the page)")
        return tab

    async def page(request: Request):
        return HTMLResponse(PAGE.read_text(encoding="utf-8"))

    def _json(fn):
        async def endpoint(request: Request):
            try:
                body = await request.body()
                doc = json.loads(body) if body else {}
                return JSONResponse(await run_in_threadpool(fn, doc, request))
            except InputError as exc:
                return JSONResponse({"ok": False, "errors": {model.base_key(exc.field) or "": model.message(exc)}})
            except Exception as exc:  # the server never dies on input
                return JSONResponse({"ok": False, "errors": {"": f"{type(exc).__name__}: {exc}"}}, status_code=500)
        return endpoint

    def new_session(doc, request):
        texts_ = dict(texts or {})
        s = model.Session(cars, tracks=tracks, competition=competition, texts=texts_)
        tid = secrets.token_hex(8)
        tabs[tid] = Tab(s)
        return dict(id=tid, fields=model.editor_fields(), ok=True, **state(tabs[tid]))

    def edit(doc, request):
        tab = tab_of(doc)
        seq = int(doc.get("seq", 0))
        tab.latest = max(tab.latest, seq)
        with tab.lock:
            if seq < tab.latest:  # a newer edit arrived while this one waited: it is stale
                return dict(ok=False, stale=True, seq=seq, errors={})
            out = tab.session.edit(doc.get("changes") or {})
            out["seq"] = seq
            if out["ok"]:
                out.update(state(tab))
            return out

    def choose(doc, request):
        tab = tab_of(doc)
        with tab.lock:
            s = tab.session
            if "baseline" in doc:
                s.set_baseline(doc["baseline"], doc.get("working") or doc["baseline"])
            if "event" in doc:
                name = doc.get("track") or "bundled"
                if name != "bundled" and name not in offered[doc["event"]]:
                    raise InputError("app", "track", f"no track {name!r} for {doc['event']}")
                s.set_track(doc["event"], None if name == "bundled" else offered[doc["event"]][name])
            tab.latest += 1
            return dict(ok=True, errors={}, seq=tab.latest, **state(tab))

    async def upload(request: Request):
        """A vehicle (``kind=vehicle``) or track (``kind=track&event=...``) file sent as the body."""
        try:
            tab = tab_of(dict(request.query_params))
            name = request.query_params.get("name", "upload")
            data = await request.body()

            def work():
                with tab.lock:
                    if request.query_params.get("kind") == "track":
                        from qsslap.io.track_files import load_track

                        event = request.query_params.get("event", "")
                        if event not in EVENTS:
                            raise InputError("app", "event", f"unknown event {event!r}")
                        path = Path(upload_dir.name) / Path(name).name
                        path.write_bytes(data)
                        offered[event][path.name] = load_track(path)
                        tab.session.set_track(event, offered[event][path.name])
                    else:
                        car, text = model.load_uploaded(name, data, upload_dir.name)
                        label = tab.session.add_car(Path(name).stem, car, text)
                        tab.session.set_baseline(tab.session.baseline_label, label)
                    tab.latest += 1
                    return dict(ok=True, errors={}, seq=tab.latest, **state(tab))
            return JSONResponse(await run_in_threadpool(work))
        except InputError as exc:
            return JSONResponse({"ok": False, "errors": {"upload": model.message(exc) if exc.field else str(exc)}})
        except Exception as exc:
            return JSONResponse({"ok": False, "errors": {"upload": f"{type(exc).__name__}: {exc}"}}, status_code=500)

    async def save(request: Request):
        tab = tab_of(dict(request.query_params))
        name = f"{tab.session.working.name or 'vehicle'}.toml".replace("/", "_").replace(" ", "_")
        return Response(tab.session.toml(), media_type="application/toml",
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})

    async def report(request: Request):
        tab = tab_of(dict(request.query_params))
        text = await run_in_threadpool(model.report_html, tab.session)
        return Response(text, media_type="text/html",
                        headers={"Content-Disposition": 'attachment; filename="comparison.html"'})

    routes = [Route("/", page), Route("/api/session", _json(new_session), methods=["POST"]),
              Route("/api/edit", _json(edit), methods=["POST"]), Route("/api/choose", _json(choose), methods=["POST"]),
              Route("/api/upload", upload, methods=["POST"]), Route("/api/save", save),
              Route("/api/report", report), Route("/favicon.ico", lambda request: Response(status_code=204))]
    app = Starlette(routes=routes)
    app.state.tabs = tabs
    app.state.upload_dir = upload_dir
    return app


def bind(port: int = 0):
    """A listening socket on 127.0.0.1 (``port`` 0: a free one)."""
    import socket

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", port))
    sock.listen(64)
    return sock


def serve(app, sock) -> None:
    """Serve ``app`` on ``sock`` until interrupted."""
    import uvicorn

    config = uvicorn.Config(app, log_level="warning", lifespan="off")
    uvicorn.Server(config).run(sockets=[sock])
