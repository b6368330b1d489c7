"""``qsslap app`` on the command line: its flags and its refusals."""

from __future__ import annotations

import http.client
import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from qsslap.cli.parser import build_parser


def test_app_flags_parse():
    args = build_parser().parse_args(["app", "a.toml", "b.OLVeh", "--track", "endurance=x.csv", "--port", "8123",
                                      "--no-browser"])
    assert args.vehicles == ["a.toml", "b.OLVeh"] and args.port == 8123 and args.no_browser
    assert args.track == ["endurance=x.csv"]


def test_bad_port_is_refused(capsys):
    from qsslap.cli import main

    pytest.importorskip("starlette")
    assert main(["app", "--port", "99999", "--no-browser"]) == 2
    assert "--port: must be 0 .. 65535, got 99999" in capsys.readouterr().err


# ----------------------------------------------------------------------------- the command as a process

QSSLAP = [sys.executable, "-m", "qsslap.cli"]
REPO = Path(__file__).resolve().parents[2]
URL = re.compile(r"http://127\.0\.0\.1:(\d+)/\?token=([A-Za-z0-9_-]{40,})")


def _start(tmp_path):
    """``qsslap app --no-browser --port 0`` with its own TMPDIR; (process, port, token), once it printed its URL."""
    pytest.importorskip("starlette")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(QSSLAP + ["app", str(REPO / "vehicles" / "rs8.toml"), "--no-browser", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=env)
    line = proc.stdout.readline()  # readiness: the URL is printed once the socket listens
    m = URL.search(line)
    if not m:
        proc.kill()
        raise AssertionError(f"no URL printed: {line!r} {proc.stderr.read()[-2000:]}")
    return proc, tmp, int(m.group(1)), m.group(2)


def _request(port, method, path, headers, body=None):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    conn.request(method, path, body=body, headers=headers)
    r = conn.getresponse()
    out = r.status, r.read()
    conn.close()
    return out


@pytest.mark.integration
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_app_cleanly_and_removes_its_folder(tmp_path, signum):
    proc, tmp, port, token = _start(tmp_path)
    try:
        folders = [p for p in tmp.iterdir() if p.name.startswith("qsslap-app-")]
        assert len(folders) == 1 and (folders[0].stat().st_mode & 0o777) == 0o700
        auth = {"X-Qsslap-Token": token, "Content-Type": "application/json"}
        assert _request(port, "GET", "/", {"Host": "evil.example"})[0] == 403
        assert _request(port, "GET", "/", {})[0] == 403  # no secret
        status, body = _request(port, "POST", "/api/session", auth, b"{}")
        assert status == 200, body
        sid = json.loads(body)["id"]
        track = (REPO / "tracks" / "endurance.csv").read_bytes()
        status, body = _request(port, "POST", f"/api/upload?id={sid}&kind=track&event=endurance&name=mine.csv",
                                auth, track)
        assert status == 200, body
        assert list(folders[0].rglob("mine.csv"))
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and f"qsslap app: stopped ({signal.Signals(signum).name})" in err
    assert not folders[0].exists() and not list(tmp.iterdir())


@pytest.mark.integration
def test_a_signal_before_the_first_request_also_removes_the_folder(tmp_path):
    proc, tmp, port, token = _start(tmp_path)
    proc.send_signal(signal.SIGTERM)  # at once: the server may not have started yet
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and not list(tmp.iterdir())
