"""The app's server over real HTTP (uvicorn in a thread): bad requests get messages, the server goes on,
and what the guard refuses is refused on the wire too."""

from __future__ import annotations

import http.client
import json
import threading
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
RS8 = REPO / "vehicles" / "rs8.toml"


@pytest.fixture(scope="module")
def server():
    pytest.importorskip("starlette")
    uvicorn = pytest.importorskip("uvicorn")
    from qsslap.app import model, ui

    car, text = model.load_car(RS8)
    sock = ui.bind(0)
    port = sock.getsockname()[1]
    app = ui.create_app({"rs8.toml": car}, {"rs8.toml": text}, port=port)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    end = time.monotonic() + 60
    while not server.started and time.monotonic() < end:  # readiness (a thread starting), not a timing
        time.sleep(0.02)
    assert server.started
    yield app, f"http://127.0.0.1:{port}"
    server.should_exit = True
    thread.join(timeout=30)
    app.state.close()


@pytest.fixture(scope="module")
def base_url(server):
    return server[1]


def _headers(server_app, extra=None):
    from qsslap.app import guard

    return {"Content-Type": "application/json", guard.TOKEN_HEADER: server_app.state.token, **(extra or {})}


def _post(server, path, body: bytes, headers=None):
    app, base = server
    req = urllib.request.Request(base + path, data=body, method="POST", headers=_headers(app, headers))
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def _get(server, path, headers=None):
    app, base = server
    req = urllib.request.Request(base + path, headers=_headers(app, headers))
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def test_bad_requests_get_messages_and_the_server_goes_on(server):
    status, doc = _post(server, "/api/edit?id=x", b"not json")
    assert status == 404 and doc["errors"]["session"] == "session: unknown session (reload the page)"
    status, doc = _post(server, "/api/session", b"{}")
    sid = doc["id"]
    status, doc = _post(server, f"/api/edit?id={sid}", b"not json")
    assert status == 400 and not doc["ok"] and doc["errors"]["body"].startswith("body: not valid JSON")
    status, bad = _post(server, f"/api/edit?id={sid}", json.dumps({"seq": 1, "changes": {"nope": 1}}).encode())
    assert status == 422 and bad["errors"] == {"nope": "nope: unknown parameter"}
    _, bad = _post(server, f"/api/edit?id={sid}", json.dumps({"seq": 2, "changes": {"mass_kg": -5}}).encode())
    assert bad["errors"] == {"mass_kg": "mass_kg: must be > 0, got -5"}
    status, bad = _post(server, f"/api/upload?id={sid}&name=x.txt", b"hello")
    assert status == 422 and "unknown file type" in bad["errors"]["name"]
    _, good = _post(server, f"/api/edit?id={sid}", json.dumps({"seq": 3, "changes": {"mass_kg": 260}}).encode())
    assert good["ok"] and good["values"]["mass_kg"] == 260.0


def test_stale_edit_is_dropped(server):
    _, doc = _post(server, "/api/session", b"{}")
    sid = doc["id"]
    _, new = _post(server, f"/api/edit?id={sid}", json.dumps({"seq": 5, "changes": {"mass_kg": 270}}).encode())
    _, old = _post(server, f"/api/edit?id={sid}", json.dumps({"seq": 4, "changes": {"mass_kg": 300}}).encode())
    assert new["ok"] and old.get("stale")
    status, _, body = _get(server, f"/api/save?id={sid}")
    assert status == 200 and "mass_kg = 270.0" in body.decode()


def _raw(base_url, method, path, headers, body=None):
    """A request with exactly these headers (http.client: the Host header as given)."""
    port = int(base_url.rsplit(":", 1)[1])
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    conn.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
    for k, v in headers.items():
        conn.putheader(k, v)
    conn.endheaders(body)
    r = conn.getresponse()
    out = r.status, dict(r.getheaders()), r.read()
    conn.close()
    return out


def test_a_dns_rebinding_page_and_a_cross_site_post_are_refused_on_the_wire(server):
    app, base = server
    port = app.state.port
    before = len(app.state.sessions)
    # what `curl -H 'Host: evil.example' http://127.0.0.1:PORT/` sends, with the secret even
    status, _, body = _raw(base, "GET", "/", {"Host": "evil.example", "X-Qsslap-Token": app.state.token})
    assert status == 403 and json.loads(body)["errors"]["host"].startswith("host: this app answers only to")
    # a page elsewhere POSTing text/plain to /api/session (a "simple" request, sent without preflight)
    status, _, body = _raw(base, "POST", "/api/session", {"Host": f"127.0.0.1:{port}", "Content-Type": "text/plain",
                                                          "Content-Length": "2"}, b"{}")
    assert status == 403 and "token" in json.loads(body)["errors"]
    status, _, body = _raw(base, "POST", "/api/session", {"Host": f"127.0.0.1:{port}", "Origin": "http://evil.example",
                                                          "X-Qsslap-Token": app.state.token,
                                                          "Content-Type": "text/plain", "Content-Length": "2"}, b"{}")
    assert status == 403 and "origin" in json.loads(body)["errors"]
    assert len(app.state.sessions) == before


def test_a_crlf_vehicle_name_saves_with_a_safe_filename_over_http(server):
    _, doc = _post(server, "/api/session", b"{}")
    sid = doc["id"]
    text = RS8.read_text().replace('name = "RS8"', 'name = "bad\\r\\nX-Injected: 1"', 1)
    status, doc = _post(server, f"/api/upload?id={sid}&kind=vehicle&name=crlf.toml", text.encode())
    assert status == 422 and "must be printable text" in doc["errors"]["upload"]  # the vehicle reader refuses it
    from qsslap import Vehicle  # a name from the Python API is not read from a file: the download is safe all the same

    app, _ = server
    s = app.state.sessions.get(sid).session
    s.working = Vehicle.from_values("bad\r\nX-Injected: 1", s.working.values, s.working.source)
    status, headers, body = _get(server, f"/api/save?id={sid}")
    assert status == 200 and body.startswith(b"#") and "X-Injected" not in headers
    assert headers["content-disposition"].startswith('attachment; filename="badX-Injected__1.toml"')


def test_an_oversized_upload_is_refused_413_and_the_connection_closed(server):
    app, base = server
    _, doc = _post(server, "/api/session", b"{}")
    sid = doc["id"]
    port = app.state.port
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    conn.putrequest("POST", f"/api/upload?id={sid}&kind=track&event=endurance&name=big.csv", skip_host=True)
    conn.putheader("Host", f"127.0.0.1:{port}")
    conn.putheader("X-Qsslap-Token", app.state.token)
    conn.putheader("Transfer-Encoding", "chunked")
    conn.endheaders()
    sent = 0
    chunk = b"x" * 2**16
    try:
        while sent < 2**30:  # stops long before: the app answers and closes
            conn.send(b"%x\r\n%s\r\n" % (len(chunk), chunk))
            sent += len(chunk)
    except (BrokenPipeError, ConnectionResetError):
        pass
    r = conn.getresponse()
    assert r.status == 413 and r.getheader("connection") == "close"
    assert json.loads(r.read())["errors"]["body"] == "body: more than this request may send (8 MiB)"
    assert sent < 2**30
    conn.close()
