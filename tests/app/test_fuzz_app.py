"""Hostile requests to the app, generated: whatever the body, query or headers, the reply is JSON with a 2xx
or 4xx status (never a 500), and a refusal names a field and no server path (hypothesis, in-process)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

pytest.importorskip("starlette")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from qsslap.app import model, ui  # noqa: E402
from tests.app.asgi import call  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PORT = 8766
KEYS = ["mass_kg", "engine.speed_rpm", "drivetrain.gear_ratios", "scaling.grip_factor", "nope", "", "..", "\x00"]
SETTINGS = settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                            HealthCheck.too_slow], deadline=None)


@pytest.fixture(scope="module")
def app():
    car, text = model.load_car(REPO / "vehicles" / "rs8.toml")
    app = ui.create_app({"rs8.toml": car}, {"rs8.toml": text}, port=PORT)
    yield app
    app.state.close()


@pytest.fixture(scope="module")
def sid(app):
    return call(app, "POST", "/api/session", body=b"{}").json()["id"]


def check(app, reply):
    assert reply.status < 500, (reply.status, reply.body[:500])
    doc = reply.json()
    if reply.status >= 400:
        assert doc["ok"] is False and doc["errors"]
        for field, msg in doc["errors"].items():
            assert re.match(rf"{re.escape(field)}(\[\d+\])?: ", msg), doc  # the field, or its element
            assert str(app.state.workdir) not in msg and "/tmp/" not in msg and "Traceback" not in msg, msg
    return doc


scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**60, 2**60), st.floats(allow_nan=False),
                    st.text(max_size=40), st.sampled_from(["1e309", "nan", "-inf", "250", " 3 ", "1,2,3", ".."]))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner,
                                                                                             max_size=4), max_leaves=20)


@SETTINGS
@given(seq=st.one_of(st.integers(-5, 10**30), values), changes=st.one_of(
    st.dictionaries(st.sampled_from(KEYS), values, max_size=4), values))
def test_any_edit_is_answered_without_a_server_error(app, sid, seq, changes):
    body = json.dumps({"seq": seq, "changes": changes}).encode()
    check(app, call(app, "POST", "/api/edit", query={"id": sid}, body=body))


@SETTINGS
@given(doc=st.dictionaries(st.sampled_from(["baseline", "working", "event", "track", "id"]),
                           st.one_of(values, st.sampled_from(["rs8.toml", "endurance", "bundled", "..", "/etc/x"])),
                           max_size=4))
def test_any_choice_is_answered_without_a_server_error(app, sid, doc):
    check(app, call(app, "POST", "/api/choose", query={"id": sid}, body=json.dumps(doc).encode()))


@SETTINGS
@given(body=st.binary(max_size=2000))
def test_any_bytes_as_a_json_body_are_answered_without_a_server_error(app, sid, body):
    for path in ("/api/edit", "/api/choose", "/api/session"):
        check(app, call(app, "POST", path, query={"id": sid}, body=body))


@SETTINGS
@given(name=st.one_of(st.text(max_size=300), st.sampled_from(["..", ".", "a/../b.csv", "x.CSV", "x.oltra", "x.toml",
                                                               "x.OLVeh", "\x00.csv", "e\r\n.csv"])),
       kind=st.sampled_from(["track", "vehicle", "", "x"]), event=st.sampled_from(["endurance", "skidpad", "", "x"]),
       data=st.one_of(st.binary(max_size=3000), st.sampled_from([(REPO / "tracks" / "skidpad.csv").read_bytes(),
                                                                 (REPO / "vehicles" / "rs8.toml").read_bytes()])))
def test_any_upload_is_answered_without_a_server_error(app, sid, name, kind, event, data):
    check(app, call(app, "POST", "/api/upload", query={"id": sid, "name": name, "kind": kind, "event": event},
                    body=data))


@SETTINGS
@given(headers=st.dictionaries(st.sampled_from(["host", "origin", "referer", "cookie", "x-qsslap-token",
                                                "sec-fetch-site", "content-length"]),
                               st.text(st.characters(min_codepoint=32, max_codepoint=255), max_size=60), max_size=4),
       path=st.sampled_from(["/", "/api/session", "/api/save", "/api/report", "/api/edit", "/x", "/favicon.ico"]))
def test_any_headers_are_answered_without_a_server_error(app, sid, headers, path):
    r = call(app, "POST" if path in ("/api/session", "/api/edit") else "GET", path, query={"id": sid}, body=b"{}",
             headers=headers, content_length="content-length" not in headers)
    if r.status >= 400 or (r.header("content-type") or "").startswith("application/json"):
        check(app, r)  # every refusal is JSON
    else:
        assert r.status < 300, r.status
