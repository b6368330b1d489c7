"""Benchmark: ``qsslap app``, a parameter change to redrawn results, driven in headless Chromium.

Starts ``qsslap app VEHICLE --no-browser``, opens it in headless Chromium (Debian's chromium and
chromedriver through selenium, as the browser tests), and times, in the page's own clock, from the
``input`` event of a new ``mass_kg`` (the moment the user's keystroke lands) to the charts redrawn
with the new results, for all four events on the bundled tracks.  The time includes the page's
debounce (``DEBOUNCE_MS``), the request, the four events, the comparison and the SVG drawing.
Prints min, median and max over ``--repeat`` changes.  Target: under 0.5 s.

``--memory``: the app's peak memory under 1 GB bodies instead.  Starts the app in a subprocess, opens a
session, then sends 1 GB to ``/api/edit`` and to ``/api/upload``, each streamed from the client twice:
chunked (no Content-Length: the app reads until past its limit, answers 413 and closes) and with
``Content-Length: 1073741824`` (answered 413 before the body is read).  Prints the app process's peak
resident memory (``VmHWM`` of ``/proc/PID/status``) after start-up and a session, and after each
1 GB, with what the client got to send before the app closed the connection; then after opening
three times as many sessions as may live at once.

    python benchmarks/bench_app.py [--vehicle vehicles/rs8.toml] [--repeat 30]
    python benchmarks/bench_app.py --memory
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CHANGE = """
const done = arguments[arguments.length - 1];
const el = document.getElementById('in-mass_kg');
const before = document.body.dataset.drawn;
el.value = arguments[0];
const t0 = performance.now();
el.dispatchEvent(new Event('input', {bubbles: true}));
(function poll() {
  if (document.body.dataset.drawn !== before) done(performance.now() - t0);
  else setTimeout(poll, 2);
})();
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default=str(ROOT / "vehicles" / "rs8.toml"))
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--memory", action="store_true", help="peak RSS of the app under 1 GB bodies instead")
    args = ap.parse_args(argv)
    if args.memory:
        return memory(args.vehicle)

    from tests.browser import chromium_driver

    proc = subprocess.Popen([sys.executable, "-m", "qsslap.cli", "app", args.vehicle, "--no-browser"],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    gen = chromium_driver.__wrapped__()
    driver = next(gen)
    try:
        url = re.search(r"http://127\.0\.0\.1:\d+/\?token=\S+", proc.stdout.readline()).group(0)
        driver.get(url)
        end = time.monotonic() + 300  # the first results: minutes on a cold numba cache
        while not driver.execute_script("return document.body.dataset.drawn") and time.monotonic() < end:
            time.sleep(0.05)
        driver.set_script_timeout(30)
        mass = float(driver.find_element("id", "in-mass_kg").get_attribute("value"))
        driver.execute_async_script(CHANGE, str(mass + 1))  # warm-up
        times = [driver.execute_async_script(CHANGE, str(mass + 2 + i % 20)) / 1000.0 for i in range(args.repeat)]
    finally:
        try:
            next(gen)
        except StopIteration:
            pass
        proc.terminate()
        proc.wait(timeout=20)
    print(f"qsslap app, change of mass_kg to redrawn results (4 events, bundled tracks, {args.repeat} changes): "
          f"min {min(times):.3f} s, median {statistics.median(times):.3f} s, max {max(times):.3f} s "
          f"(target < 0.5 s)")
    return 0


GB = 10**9


def _vm_hwm_kib(pid: int) -> int:
    """Peak resident set size of process ``pid`` [KiB] (``VmHWM`` of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    raise RuntimeError("no VmHWM in /proc/PID/status (Linux only)")


def _send_gb(port: int, token: str, path: str, declared: bool):
    """Stream 1 GB of spaces to ``path``; (status, bytes the client sent before the reply or the close)."""
    import http.client

    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    conn.putrequest("POST", path, skip_host=True)
    conn.putheader("Host", f"127.0.0.1:{port}")
    conn.putheader("X-Qsslap-Token", token)
    conn.putheader("Content-Type", "application/json")
    if declared:
        conn.putheader("Content-Length", str(GB))
    else:
        conn.putheader("Transfer-Encoding", "chunked")
    conn.endheaders()
    chunk = b" " * 2**16
    frame = chunk if declared else b"%x\r\n%s\r\n" % (len(chunk), chunk)
    sent = 0
    try:
        while sent < GB:
            conn.sock.sendall(frame)
            sent += len(chunk)
        if not declared:
            conn.sock.sendall(b"0\r\n\r\n")
    except (TimeoutError, BrokenPipeError, ConnectionResetError):
        pass
    try:
        status = conn.getresponse().status
    except (ConnectionError, http.client.HTTPException):
        status = None
    conn.close()
    return status, sent


def memory(vehicle: str) -> int:
    import json
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "qsslap.cli", "app", vehicle, "--no-browser"],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        m = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=(\S+)", proc.stdout.readline())
        port, token = int(m.group(1)), m.group(2)
        req = urllib.request.Request(f"http://127.0.0.1:{port}/api/session", data=b"{}", method="POST",
                                     headers={"X-Qsslap-Token": token, "Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=600) as r:
            sid = json.loads(r.read())["id"]
        rows = [("after start-up and one session", None, None, _vm_hwm_kib(proc.pid))]
        for path in (f"/api/edit?id={sid}", f"/api/upload?id={sid}&kind=track&event=endurance&name=big.csv"):
            for declared in (False, True):
                status, sent = _send_gb(port, token, path, declared)
                how = "Content-Length 1 GB" if declared else "chunked, 1 GB"
                rows.append((f"{path.split('?')[0]} ({how})", status, sent, _vm_hwm_kib(proc.pid)))
        from qsslap.app.sessions import MAX_SESSIONS

        for _ in range(3 * MAX_SESSIONS):  # at most MAX_SESSIONS live: the oldest idle ones are freed
            with urllib.request.urlopen(req, timeout=600) as r:
                r.read()
        rows.append((f"after {3 * MAX_SESSIONS} more sessions (at most {MAX_SESSIONS} live)", None, None,
                     _vm_hwm_kib(proc.pid)))
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    print("qsslap app, peak RSS (VmHWM) of the app process with 1 GB bodies sent to it:")
    for what, status, sent, kib in rows:
        extra = "" if status is None and sent is None else f"  reply {status}, client sent {sent / 2**20:.1f} MiB"
        print(f"  {what:48s} VmHWM {kib / 1024:7.1f} MiB{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
