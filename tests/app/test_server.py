"""The app's server without a browser: bad requests get messages, the server goes on."""

from __future__ import annotations

import json
import threading
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def base_url():
    pytest.importorskip("starlette")
    uvicorn = pytest.importorskip("uvicorn")
    from qsslap.app import model, ui

    car, text = model.load_car(REPO / "vehicles" / "rs8.toml")
    app = ui.create_app({"rs8.toml": car}, {"rs8.toml": text})
    sock = ui.bind(0)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.02)
    yield f"http://127.0.0.1:{sock.getsockname()[1]}"
    server.should_exit = True
    thread.join(timeout=10)


def _post(url, body: bytes):
    req = urllib.request.Request(url, data=body, method="POST", headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def test_bad_requests_get_messages_and_the_server_goes_on(base_url):
    status, doc = _post(base_url + "/api/edit", b"not json")
    assert status == 500 and not doc["ok"]
    status, doc = _post(base_url + "/api/edit", json.dumps({"id": "nope", "changes": {}}).encode())
    assert doc["errors"]["session"] == "session: unknown session (reload the page)"
    _, doc = _post(base_url + "/api/session", b"{}")
    sid = doc["id"]
    _, bad = _post(base_url + "/api/edit", json.dumps({"id": sid, "seq": 1, "changes": {"nope": 1}}).encode())
    assert bad["errors"] == {"nope": "nope: unknown parameter"}
    _, bad = _post(base_url + "/api/edit", json.dumps({"id": sid, "seq": 2, "changes": {"mass_kg": -5}}).encode())
    assert bad["errors"] == {"mass_kg": "mass_kg: must be > 0, got -5"}
    _, bad = _post(base_url + "/api/upload?id=" + sid + "&name=x.txt", b"hello")
    assert "unknown vehicle file type" in bad["errors"]["upload"]
    _, good = _post(base_url + "/api/edit", json.dumps({"id": sid, "seq": 3, "changes": {"mass_kg": 260}}).encode())
    assert good["ok"] and good["values"]["mass_kg"] == 260.0


def test_stale_edit_is_dropped(base_url):
    _, doc = _post(base_url + "/api/session", b"{}")
    sid = doc["id"]
    _, new = _post(base_url + "/api/edit", json.dumps({"id": sid, "seq": 5, "changes": {"mass_kg": 270}}).encode())
    _, old = _post(base_url + "/api/edit", json.dumps({"id": sid, "seq": 4, "changes": {"mass_kg": 300}}).encode())
    assert new["ok"] and old.get("stale")
    with urllib.request.urlopen(f"{base_url}/api/save?id={sid}") as r:
        assert "mass_kg = 270.0" in r.read().decode()
