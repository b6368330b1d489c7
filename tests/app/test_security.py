"""The app answers its own user only, reads bounded bodies, keeps bounded sessions, and refuses bad input
with a 4xx JSON message naming the field (in-process: the whole ASGI app, called as a server would)."""

from __future__ import annotations

import gc
import json
import os
import re
import stat
import weakref
from pathlib import Path

import pytest

pytest.importorskip("starlette")

from qsslap.app import guard, model, sessions, ui  # noqa: E402
from tests.app.asgi import call, chunks  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
RS8 = REPO / "vehicles" / "rs8.toml"
ENDURANCE = (REPO / "tracks" / "endurance.csv").read_bytes()
AUTOCROSS = (REPO / "tracks" / "autocross.csv").read_bytes()
ACCELERATION = (REPO / "tracks" / "acceleration.csv").read_bytes()
PORT = 8765  # the app is called in-process: nothing listens on it
GiB = 2**30
CHUNK = 64 * 2**10  # what a server hands the app at a time (uvicorn: at most its 64 KiB high-water mark)


class Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def make_app(**kw):
    car, text = model.load_car(RS8)
    return ui.create_app({"rs8.toml": car}, {"rs8.toml": text}, port=PORT, **kw)


@pytest.fixture(scope="module")
def app():
    app = make_app()
    yield app
    app.state.close()


@pytest.fixture(scope="module")
def sid(app):
    r = call(app, "POST", "/api/session", body=b"{}")
    assert r.status == 200, r.body
    return r.json()["id"]


def routes(sid):
    """Every route as (method, path, query, body): a request that would be served with the secret."""
    edit = json.dumps({"seq": 1, "changes": {"mass_kg": 250}}).encode()
    return [("GET", "/", {}, b""), ("POST", "/api/session", {}, b"{}"),
            ("POST", "/api/edit", {"id": sid}, edit),
            ("POST", "/api/choose", {"id": sid}, b'{"event": "endurance", "track": "bundled"}'),
            ("POST", "/api/upload", {"id": sid, "kind": "track", "event": "endurance", "name": "e.csv"}, ENDURANCE),
            ("GET", "/api/save", {"id": sid}, b""), ("GET", "/api/report", {"id": sid}, b"")]


def refused(reply, status, field):
    assert reply.status == status, (reply.status, reply.body[:300])
    doc = reply.json()
    assert doc["ok"] is False and list(doc["errors"]) == [field], doc
    assert doc["errors"][field].startswith(f"{field}: ")
    return doc["errors"][field]


# ----------------------------------------------------------------------------- who may talk to it

def test_foreign_host_is_refused_on_every_route(app, sid):
    before = len(app.state.sessions)
    for host in ("evil.example", f"evil.example:{PORT}", f"127.0.0.1:{PORT + 1}", f"localhost.evil:{PORT}", ""):
        for method, path, query, body in routes(sid):
            msg = refused(call(app, method, path, query=query, body=body, host=host), 403, "host")
            assert f"127.0.0.1:{PORT}" in msg
    assert len(app.state.sessions) == before
    for host in (f"127.0.0.1:{PORT}", f"localhost:{PORT}", f"LOCALHOST:{PORT}"):
        assert call(app, "GET", "/api/save", query={"id": sid}, host=host).status == 200


def test_foreign_origin_or_referer_is_refused_on_every_route(app, sid):
    before = len(app.state.sessions)
    for headers, field in (({"origin": "http://evil.example"}, "origin"), ({"origin": "null"}, "origin"),
                           ({"origin": f"http://127.0.0.1:{PORT + 1}"}, "origin"),
                           ({"origin": f"https://127.0.0.1:{PORT}"}, "origin"),
                           ({"referer": "http://evil.example/page.html"}, "referer"),
                           ({"referer": f"http://127.0.0.1:{PORT + 1}/"}, "referer"),
                           ({"sec-fetch-site": "same-site"}, "sec-fetch-site"),
                           ({"sec-fetch-site": "cross-site"}, "sec-fetch-site")):
        for method, path, query, body in routes(sid):
            if path == "/":
                continue  # the page itself without the query's token: refused for want of the cookie's check
            refused(call(app, method, path, query=query, body=body, headers=headers), 403, field)
    assert len(app.state.sessions) == before
    own = {"origin": f"http://127.0.0.1:{PORT}", "referer": f"http://127.0.0.1:{PORT}/",
           "sec-fetch-site": "same-origin"}
    assert call(app, "GET", "/api/report", query={"id": sid}, headers=own).status == 200


def test_missing_or_wrong_secret_is_refused_on_every_route(app, sid):
    before = len(app.state.sessions)
    wrong = app.state.token[:-1] + ("A" if app.state.token[-1] != "A" else "B")
    for auth in (None, wrong, "", "x" * 5000):
        for method, path, query, body in routes(sid):
            refused(call(app, method, path, query=query, body=body, auth=auth), 403, "token")
    for method, path, query, body in routes(sid):  # the secret in the query counts only for the printed URL
        if path != "/":
            refused(call(app, method, path, query=dict(query, token=app.state.token), body=body, auth=None),
                    403, "token")
    assert len(app.state.sessions) == before
    # a script's way: the secret in a header
    assert call(app, "GET", "/api/save", query={"id": sid}, auth="header").status == 200


def test_the_secret_is_compared_in_constant_time(app, sid, monkeypatch):
    seen = []
    real = guard.hmac.compare_digest
    monkeypatch.setattr(guard.hmac, "compare_digest", lambda a, b: seen.append((a, b)) or real(a, b))
    assert call(app, "GET", "/api/save", query={"id": sid}).status == 200
    assert (app.state.token.encode(), app.state.token.encode()) in seen


def test_the_printed_url_gives_the_page_an_httponly_strict_cookie(app):
    url = ui.app_url(app)
    assert url.startswith(f"http://127.0.0.1:{PORT}/?token=") and len(app.state.token) >= 40
    r = call(app, "GET", "/", query={"token": app.state.token}, auth=None,
             headers={"sec-fetch-site": "cross-site"})  # opened from the start page (a file) or the terminal
    assert r.status == 200 and b"<title>qsslap app</title>" in r.body
    cookie = r.header("set-cookie")
    assert cookie.startswith(f"{guard.cookie_name(PORT)}={app.state.token};")
    assert {"HttpOnly", "Path=/", "SameSite=strict"} <= {p.strip() for p in cookie.split(";")}
    page = call(app, "GET", "/")  # a reload, with the cookie
    assert page.status == 200 and b"<title>qsslap app</title>" in page.body
    assert "frame-ancestors 'none'" in page.header("content-security-policy")
    refused(call(app, "GET", "/", auth=None), 403, "token")
    refused(call(app, "GET", "/", query={"token": "nope"}, auth=None), 403, "token")
    start = ui.redirect_file(app)  # what the browser is given to open: the secret not on its command line
    assert start.parent == Path(app.state.workdir) and stat.S_IMODE(start.parent.stat().st_mode) == 0o700
    assert f"url={url}'" in start.read_text()


def test_the_app_folder_is_private_and_removed_on_close():
    app = make_app()
    folder = Path(app.state.workdir)
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700 and folder.stat().st_uid == os.getuid()
    sid = call(app, "POST", "/api/session", body=b"{}").json()["id"]
    assert call(app, "POST", "/api/upload", query={"id": sid, "kind": "track", "event": "endurance",
                                                   "name": "e.csv"}, body=ENDURANCE).status == 200
    assert any(folder.rglob("e.csv"))
    app.state.close()
    assert not folder.exists()


# ----------------------------------------------------------------------------- how much it reads

@pytest.mark.parametrize("path, query, limit", [
    ("/api/edit", {"seq": "1"}, guard.MAX_JSON_BODY_BYTES),
    ("/api/choose", {}, guard.MAX_JSON_BODY_BYTES),
    ("/api/session", None, guard.MAX_JSON_BODY_BYTES),
    ("/api/upload", {"kind": "track", "event": "endurance", "name": "big.csv"}, guard.MAX_UPLOAD_BYTES)])
def test_an_oversized_body_is_answered_413_having_read_at_most_the_limit_plus_64_kib(app, sid, path, query, limit):
    q = None if query is None else dict(query, id=sid)
    # streamed (no Content-Length): read while counting, stopped once past the limit
    r = call(app, "POST", path, query=q, body=chunks(GiB, CHUNK))
    refused(r, 413, "body")
    assert limit < r.pulled <= limit + 64 * 2**10, r.pulled
    assert r.header("connection") == "close"  # the rest is never read
    # declared: answered before a byte is read
    r = call(app, "POST", path, query=q, body=chunks(GiB, CHUNK), content_length=GiB)
    assert "1073741824 bytes" in refused(r, 413, "body") and r.pulled == 0
    # at the limit: read (and then judged on its content)
    fill = b"{}" + b" " * (limit - 2) if path != "/api/upload" else b"x" * limit
    r = call(app, "POST", path, query=q, body=fill)
    assert r.status != 413 and r.pulled == limit


def test_the_session_and_secret_are_checked_before_the_body_is_read(app, sid):
    for query, status, field in (({}, 400, "session"), ({"id": "nope"}, 404, "session")):
        for path in ("/api/edit", "/api/choose", "/api/upload"):
            r = call(app, "POST", path, query=query, body=chunks(GiB, CHUNK))
            refused(r, status, field)
            assert r.pulled == 0
    r = call(app, "POST", "/api/upload", query={"id": sid}, body=chunks(GiB, CHUNK), auth=None)
    refused(r, 403, "token")
    assert r.pulled == 0


def test_at_most_n_sessions_live_the_idle_longest_dropped_with_its_folder():
    clock = Clock()
    app = make_app(max_sessions=3, clock=clock)
    try:
        ids = []
        for _ in range(4):
            clock.now += 1
            ids.append(call(app, "POST", "/api/session", body=b"{}").json()["id"])
            if len(ids) == 2:  # the first is used again: the second is now the one idle longest
                clock.now += 1
                assert call(app, "GET", "/api/save", query={"id": ids[0]}).status == 200
        store = app.state.sessions
        assert len(store) == 3 and set(store.ids()) == {ids[0], ids[2], ids[3]}
        refused(call(app, "GET", "/api/save", query={"id": ids[1]}), 404, "session")
        assert len([p for p in Path(app.state.workdir).iterdir() if p.name.startswith("session-")]) == 3
    finally:
        app.state.close()


def test_an_idle_session_expires_freeing_its_memory_and_files():
    clock = Clock()
    app = make_app(idle_s=600.0, clock=clock)
    try:
        r = call(app, "POST", "/api/session", body=b"{}")
        old = r.json()["id"]
        tab = app.state.sessions.get(old)
        assert call(app, "POST", "/api/upload", query={"id": old, "kind": "track", "event": "endurance",
                                                       "name": "e.csv"}, body=ENDURANCE).status == 200
        folder, session = tab.folder, weakref.ref(tab.session)
        del tab
        assert any(folder.rglob("e.csv"))
        clock.now += 599.0  # used within T: kept
        assert call(app, "GET", "/api/save", query={"id": old}).status == 200
        new = call(app, "POST", "/api/session", body=b"{}").json()["id"]
        clock.now += 599.0
        assert call(app, "GET", "/api/save", query={"id": new}).status == 200  # keeps the new one alive
        clock.now += 2.0  # the old one: 601 s idle
        refused(call(app, "GET", "/api/save", query={"id": old}), 404, "session")
        gc.collect()
        assert not folder.exists() and session() is None  # nothing of it is kept
        assert app.state.sessions.ids() == [new]
        clock.now += 601.0
        assert app.state.sessions.expire() == [new] and len(app.state.sessions) == 0
    finally:
        app.state.close()


def test_uploads_belong_to_their_session():
    app = make_app()
    try:
        a, b, c = (call(app, "POST", "/api/session", body=b"{}").json()["id"] for _ in range(3))
        up = {"kind": "track", "event": "autocross", "name": "same.csv"}
        ra = call(app, "POST", "/api/upload", query=dict(up, id=a), body=AUTOCROSS).json()
        rb = call(app, "POST", "/api/upload", query=dict(up, id=b), body=ACCELERATION).json()
        assert ra["track_choices"]["autocross"] == rb["track_choices"]["autocross"] == ["bundled", "same.csv"]
        ta, tb = (app.state.sessions.get(x) for x in (a, b))
        assert ta.folder != tb.folder
        assert (ta.folder / "autocross" / "same.csv").read_bytes() == AUTOCROSS
        assert (tb.folder / "autocross" / "same.csv").read_bytes() == ACCELERATION
        length = {x: app.state.sessions.get(x).session.tracks["autocross"].length for x in (a, b)}
        assert length[a] > 5 * length[b]  # a's track is not b's (same name, another file)
        times = {x: {e["event"]: e["working_s"] for e in r["comparison"]["events"]} for x, r in ((a, ra), (b, rb))}
        assert times[a]["autocross"] > 5 * times[b]["autocross"]
        # the third tab sees neither, and cannot choose one
        rc = call(app, "POST", "/api/choose", query={"id": c}, body=b'{"event": "autocross", "track": "same.csv"}')
        refused(rc, 422, "track")
    finally:
        app.state.close()


def test_a_session_keeps_a_bounded_number_of_uploads(app):
    sid = call(app, "POST", "/api/session", body=b"{}").json()["id"]
    tab = app.state.sessions.get(sid)
    for i in range(sessions.MAX_SESSION_UPLOADS):
        tab.reserve_upload(f"x/{i}", 1)
    tab.reserve_upload("x/0", 1)  # the same name again replaces
    r = call(app, "POST", "/api/upload", query={"id": sid, "kind": "track", "event": "endurance", "name": "n.csv"},
             body=ENDURANCE)
    refused(r, 413, "upload")


def test_a_huge_seq_is_refused_and_the_tab_goes_on(app):
    sid = call(app, "POST", "/api/session", body=b"{}").json()["id"]
    for seq in (99999999999999999999999, 2**53, 10**12):
        r = call(app, "POST", "/api/edit", query={"id": sid},
                 body=b'{"seq": %d, "changes": {"mass_kg": 260}}' % seq)
        assert r.status == 400 and set(r.json()["errors"]) <= {"seq", "body"}
    r = call(app, "POST", "/api/edit", query={"id": sid}, body=b'{"seq": 1, "changes": {"mass_kg": 261}}')
    assert r.status == 200 and r.json()["ok"] and r.json()["values"]["mass_kg"] == 261.0


def test_control_characters_in_a_vehicle_name_give_a_safe_download(app):
    from qsslap import Vehicle

    sid = call(app, "POST", "/api/session", body=b"{}").json()["id"]
    text = RS8.read_text().replace('name = "', 'name = "evil\\r\\nSet-Cookie: x=1\\u0000 ', 1)
    assert 'name = "evil' in text
    r = call(app, "POST", "/api/upload", query={"id": sid, "kind": "vehicle", "name": "crlf.toml"},
             body=text.encode())
    assert "must be printable text" in refused(r, 422, "upload")  # the vehicle reader refuses the name
    # a name from the Python API is not read from a file: the download is safe all the same
    s = app.state.sessions.get(sid).session
    s.working = Vehicle.from_values("evil\r\nSet-Cookie: x=1\x00 ", s.working.values, s.working.source)
    r = call(app, "GET", "/api/save", query={"id": sid})
    assert r.status == 200
    disposition = r.header("content-disposition")
    assert not any(ord(ch) < 32 or ord(ch) == 127 for ch in disposition), disposition
    fallback = re.match(r'attachment; filename="([^"]*)"; filename\*=UTF-8\'\'(\S+)$', disposition)
    assert fallback and fallback.group(1).startswith("evilSet-Cookie__x_1_"), disposition
    assert re.fullmatch(r"[A-Za-z0-9._-]+", fallback.group(1)) and fallback.group(2).startswith("evilSet-Cookie%3A")
    assert r.header("set-cookie") is None


def test_content_disposition_keeps_unicode_in_filename_star():
    value = guard.content_disposition("Ölfass/../ \"x\"\n.toml")
    assert value == "attachment; filename=\"_lfass.._x.toml\"; filename*=UTF-8''%C3%96lfass..%20x.toml"


# ----------------------------------------------------------------------------- what it accepts

DEEP = b'{"seq": 1, "changes": ' + b"[" * 40 + b"]" * 40 + b"}"
BAD = [
    # (name, path, query (id added), body, status, field)
    ("not JSON", "/api/edit", {}, b"not json", 400, "body"),
    ("not UTF-8", "/api/edit", {}, b'{"seq": "\xff"}', 400, "body"),
    ("deep JSON", "/api/edit", {}, DEEP, 400, "body"),
    ("very deep JSON", "/api/edit", {}, b"[" * 200_000, 400, "body"),
    ("a list, not an object", "/api/edit", {}, b"[1, 2]", 400, "body"),
    ("huge integer", "/api/edit", {}, b'{"seq": 1, "changes": {"mass_kg": 1' + b"0" * 5000 + b"}}", 400, "body"),
    ("NaN", "/api/edit", {}, b'{"seq": 1, "changes": {"mass_kg": NaN}}', 400, "body"),
    ("1e999", "/api/edit", {}, b'{"seq": 1, "changes": {"mass_kg": 1e999}}', 400, "body"),
    ("long number", "/api/edit", {}, b'{"seq": 1, "changes": {"mass_kg": 1.' + b"1" * 100 + b"}}", 400, "body"),
    ("5,000-character string", "/api/edit", {}, b'{"seq": 1, "changes": {"mass_kg": "' + b"1" * 5000 + b'"}}',
     400, "changes.mass_kg"),
    ("seq a text", "/api/edit", {}, b'{"seq": "x"}', 400, "seq"),
    ("seq true", "/api/edit", {}, b'{"seq": true}', 400, "seq"),
    ("seq negative", "/api/edit", {}, b'{"seq": -1}', 400, "seq"),
    ("seq far ahead", "/api/edit", {}, b'{"seq": 1000000000}', 400, "seq"),
    ("changes a list", "/api/edit", {}, b'{"seq": 1, "changes": [1]}', 400, "changes"),
    ("another session's id", "/api/edit", {}, b'{"id": "other", "seq": 1}', 400, "id"),
    ("NUL in a value", "/api/edit", {}, b'{"seq": 1, "changes": {"mass_kg": "\\u0000"}}', 422, "mass_kg"),
    ("a value an object", "/api/edit", {}, b'{"seq": 1, "changes": {"mass_kg": {"a": 1}}}', 422, "mass_kg"),
    ("an unknown key", "/api/edit", {}, b'{"seq": 1, "changes": {"nope": 1}}', 422, "nope"),
    ("a long table", "/api/edit", {}, json.dumps({"seq": 1, "changes": {"drivetrain.gear_ratios": [2.0] * 1000}})
     .encode(), 422, "drivetrain.gear_ratios"),
    ("'..' as a track name", "/api/choose", {}, b'{"event": "endurance", "track": ".."}', 422, "track"),
    ("an unknown event", "/api/choose", {}, b'{"event": "drag race"}', 400, "event"),
    ("an event a list", "/api/choose", {}, b'{"event": []}', 400, "event"),
    ("NUL as a car", "/api/choose", {}, b'{"baseline": "\\u0000"}', 422, "baseline"),
    ("an unknown working car", "/api/choose", {}, b'{"baseline": "rs8.toml", "working": "x"}', 422, "working"),
    ("a 5,000-character car", "/api/choose", {}, b'{"baseline": "' + b"a" * 5000 + b'"}', 400, "baseline"),
    ("a car a number", "/api/choose", {}, b'{"baseline": 3}', 400, "baseline"),
    ("NUL in a file name", "/api/upload", {"kind": "track", "event": "endurance", "name": "a\x00.csv"}, ENDURANCE,
     400, "name"),
    ("CR/LF in a file name", "/api/upload", {"kind": "vehicle", "name": "a\r\n.toml"}, b"", 400, "name"),
    ("a 5,000-character file name", "/api/upload", {"kind": "vehicle", "name": "a" * 5000 + ".toml"}, b"",
     400, "name"),
    ("'..' as a track file", "/api/upload", {"kind": "track", "event": "endurance", "name": ".."}, ENDURANCE,
     400, "name"),
    ("a path as a track file", "/api/upload", {"kind": "track", "event": "endurance", "name": "../../x.csv"},
     ENDURANCE, 400, "name"),
    ("no file name", "/api/upload", {"kind": "vehicle"}, b"", 400, "name"),
    ("an unknown file type", "/api/upload", {"kind": "vehicle", "name": "x.txt"}, b"hello", 422, "name"),
    ("an unknown kind", "/api/upload", {"kind": "sound", "name": "x.toml"}, b"", 400, "kind"),
    ("a track without event", "/api/upload", {"kind": "track", "name": "x.csv"}, ENDURANCE, 400, "event"),
    ("a track that is not one", "/api/upload", {"kind": "track", "event": "endurance", "name": "x.csv"},
     b"hello\x00\xff", 422, "upload"),
    ("a vehicle that is not TOML", "/api/upload", {"kind": "vehicle", "name": "x.toml"}, b"[[[", 422, "upload"),
    ("a vehicle with a bad value", "/api/upload", {"kind": "vehicle", "name": "x.toml"},
     RS8.read_bytes().replace(b"mass_kg = ", b"mass_kg = -", 1), 422, "upload"),
    ("an OLVeh that is not one", "/api/upload", {"kind": "vehicle", "name": "x.OLVeh"}, b"\x00" * 100, 422, "upload"),
]


@pytest.mark.parametrize("name, path, query, body, status, field", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_a_4xx_json_message_naming_the_field_without_server_paths(app, sid, name, path, query, body,
                                                                                status, field):
    r = call(app, "POST", path, query=dict(query, id=sid), body=body)
    msg = refused(r, status, field)
    folder = str(app.state.workdir)
    for text in (msg, r.body.decode("utf-8", "replace")):
        assert folder not in text and "/tmp" not in text and "Traceback" not in text and "site-packages" not in text
    assert len(msg) < 400, msg


def test_an_uploaded_file_is_named_as_the_user_sent_it_and_a_refused_one_not_kept(app, sid):
    r = call(app, "POST", "/api/upload", query={"id": sid, "kind": "vehicle", "name": "mine.toml"},
             body=RS8.read_bytes().replace(b"mass_kg = ", b"mass_kg = -", 1))
    msg = refused(r, 422, "upload")
    assert msg.startswith("upload: mine.toml: mass_kg: must be > 0"), msg
    tab = app.state.sessions.get(sid)
    assert not list(tab.folder.rglob("mine.toml")) and "vehicle/mine.toml" not in tab.uploads


@pytest.mark.parametrize("method, path, status", [("GET", "/nope", 404), ("GET", "/api/edit", 405),
                                                  ("DELETE", "/api/session", 405)])
def test_unknown_routes_and_methods_are_json(app, method, path, status):
    refused(call(app, method, path), status, "path")


def test_a_missing_session_id_names_the_session(app):
    for method, path in (("POST", "/api/edit"), ("POST", "/api/choose"), ("POST", "/api/upload"),
                         ("GET", "/api/save"), ("GET", "/api/report")):
        assert "no session id" in refused(call(app, method, path, body=b"{}"), 400, "session")


def test_the_app_still_works_after_the_refusals(app, sid):
    r = call(app, "POST", "/api/edit", query={"id": sid}, body=b'{"seq": 999, "changes": {"mass_kg": 270}}')
    assert r.status == 200 and r.json()["ok"]
    assert "mass_kg = 270.0" in call(app, "GET", "/api/save", query={"id": sid}).body.decode()
