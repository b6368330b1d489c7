"""Acceptance of ``qsslap app`` in a real browser (headless Chromium through chromedriver)."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlparse

import pytest

import qsslap
from tests.browser import artifacts_path, chromium_network_requests
from tests.conftest import require

REPO = Path(__file__).resolve().parents[2]
RS8 = REPO / "vehicles" / "rs8.toml"
QSSLAP = [sys.executable, "-m", "qsslap.cli"]

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def app_url():
    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError:
        require(False, "the app extra is not installed (pip install -e '.[app]')")
    proc = subprocess.Popen(QSSLAP + ["app", str(RS8), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=REPO)
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:\d+/\?token=[A-Za-z0-9_-]+", line)  # the printed URL, its secret
        assert m, f"no URL printed: {line!r}"
        yield m.group(0)
    finally:
        proc.terminate()
        proc.wait(timeout=60)


#: the first results can take minutes on a cold numba cache (a loaded 2-core CI machine): every wait polls a
#: condition up to this long
READY_S = 300.0


def _wait(driver, condition, timeout=READY_S, what="condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            value = condition()
            if value:
                return value
        except Exception:  # the element may not be there yet
            pass
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _type(driver, element_id, text):
    el = driver.find_element("id", element_id)
    el.clear()
    el.send_keys(text)


def _cli_endurance_time(tmp_path, mass):
    path = tmp_path / "rs8_heavier.toml"
    path.write_text(re.sub(r"(?m)^mass_kg = [0-9.]+", f"mass_kg = {mass!r}", RS8.read_text()))
    out = subprocess.run(QSSLAP + ["event", "endurance", str(path)], capture_output=True, text=True, cwd=REPO,
                         check=True).stdout
    return re.search(r"^\s*time \[s\]\s+(\S+)", out, re.M).group(1)


def test_edit_error_save_offline(chromium_driver, app_url, tmp_path):
    driver = chromium_driver
    chromium_network_requests(driver)  # drop what came before
    driver.execute_cdp_cmd("Browser.setDownloadBehavior", {"behavior": "allow", "downloadPath": str(tmp_path)})
    driver.get(app_url)
    _wait(driver, lambda: driver.execute_script("return document.body.dataset.drawn"), what="first results")
    car = qsslap.load_vehicle(RS8)
    mass = car["mass_kg"] + 20.0
    headings = [h.text for h in driver.find_elements("css selector", "#editor h3")]
    assert len(headings) == len(set(headings)), f"a section heading repeats: {headings}"
    assert not driver.find_element("id", "stale").is_displayed()

    # +20 kg: the page's endurance time is the command line's, to its printed digits
    before = driver.find_element("id", "time-endurance-working").text
    _type(driver, "in-mass_kg", f"{mass:g}")
    expected = _cli_endurance_time(tmp_path, mass)
    _wait(driver, lambda: driver.find_element("id", "time-endurance-working").text == expected,
          what=f"endurance time {expected} (was {before})")
    assert driver.find_element("id", "time-endurance-baseline").text == before
    typed = chromium_network_requests(driver)
    assert any(urlparse(u).path == "/api/edit" for u in typed)

    # -5 kg: the message beside the field; the results stay
    _type(driver, "in-mass_kg", "-5")
    err = _wait(driver, lambda: driver.find_element("id", "err-mass_kg").text, what="the error beside mass_kg")
    assert err == "mass_kg: must be > 0, got -5"
    field = driver.find_element("id", "in-mass_kg").find_element("xpath", "..")
    assert field.find_element("id", "err-mass_kg").text == err  # in the field's own row
    assert driver.find_element("id", "time-endurance-working").text == expected
    assert driver.find_element("id", "stale").is_displayed()  # the results kept are marked stale

    # screenshot of the main view: not blank, speed chart present
    assert driver.find_element("id", "chart-speed").find_elements("tag name", "polyline")
    shot = artifacts_path() / "app_main.png"
    driver.save_screenshot(str(shot))
    png = shot.read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 20000, "screenshot looks blank"
    import matplotlib.image

    pixels = matplotlib.image.imread(shot)[..., :3]
    assert pixels.std() > 0.05 and len({tuple(p) for p in pixels[::17, ::17].reshape(-1, 3)}) > 20, "blank screenshot"

    # save: the downloaded TOML loads to the working copy's parameters (the last good one, +20 kg)
    driver.find_element("id", "save").click()
    saved = _wait(driver, lambda: next((p for p in tmp_path.glob("*.toml") if p.name != "rs8_heavier.toml"
                                        and p.stat().st_size > 0), None), what="the saved file")
    back = _wait(driver, lambda: qsslap.load_vehicle(saved), what="the saved file complete")
    assert dict(back.values) == dict(car.replace({"mass_kg": mass}).values)
    assert "# Table 1" in saved.read_text()

    # no request from the page left 127.0.0.1
    urls = typed + chromium_network_requests(driver)
    hosts = {urlparse(u).hostname for u in urls if not u.startswith(("data:", "blob:"))}
    print(f"page requests: {len(urls)}, hosts: {sorted(h for h in hosts if h)}")
    (artifacts_path() / "app_requests.txt").write_text("\n".join(urls) + "\n")
    assert urls, "no network events recorded"
    assert hosts <= {"127.0.0.1"}, f"requests left 127.0.0.1: {hosts}"

    # debounced while typing: a burst of keystrokes (input events in one task, so no timer can fire
    # in between, whatever the machine's load) gives exactly one re-run, for the last value
    burst = [f"{mass + 5:g}"[:i] for i in range(1, len(f"{mass + 5:g}") + 1)]
    driver.execute_script("""const el = document.getElementById('in-mass_kg');
        for (const v of arguments[0]) { el.value = v; el.dispatchEvent(new Event('input', {bubbles: true})); }""",
                          burst)
    heavier = _cli_endurance_time(tmp_path, mass + 5)
    _wait(driver, lambda: driver.find_element("id", "time-endurance-working").text == heavier,
          what=f"endurance time {heavier} after the burst")
    assert not driver.find_element("id", "stale").is_displayed()  # valid again: results of the inputs shown
    edits = [u for u in chromium_network_requests(driver) if urlparse(u).path == "/api/edit"]
    assert len(edits) == 1, f"{len(burst)} keystrokes gave {len(edits)} re-runs (not debounced): {edits}"


def test_two_tabs_are_independent(chromium_driver, app_url):
    from qsslap.present.display import number
    from qsslap.simulation.events import run_event

    driver = chromium_driver
    car = qsslap.load_vehicle(RS8)
    expect = {m: number(run_event("endurance", car.replace({"mass_kg": m})).kpis["time_s"]) for m in (300.0, 400.0)}
    driver.get(app_url)
    _wait(driver, lambda: driver.execute_script("return document.body.dataset.drawn"), what="tab 1")
    first = driver.current_window_handle
    _type(driver, "in-mass_kg", "300")
    _wait(driver, lambda: driver.find_element("id", "time-endurance-working").text == expect[300.0], what="tab 1")
    driver.switch_to.new_window("tab")
    driver.get(app_url)
    _wait(driver, lambda: driver.execute_script("return document.body.dataset.drawn"), what="tab 2")
    assert driver.find_element("id", "in-mass_kg").get_attribute("value") == f"{car['mass_kg']:g}"
    _type(driver, "in-mass_kg", "400")
    _wait(driver, lambda: driver.find_element("id", "time-endurance-working").text == expect[400.0], what="tab 2")
    driver.close()
    driver.switch_to.window(first)
    # tab 1 still has its own working copy: another edit there runs on 300 kg, not 400
    drawn = driver.execute_script("return document.body.dataset.drawn")
    _type(driver, "in-scaling_grip_factor", "1")
    _wait(driver, lambda: driver.execute_script("return document.body.dataset.drawn") != drawn,
          what="tab 1 redrawn after its edit")
    assert driver.find_element("id", "time-endurance-working").text == expect[300.0]
    assert driver.find_element("id", "in-mass_kg").get_attribute("value") == "300"


def _responses(driver) -> list[tuple[str, int]]:
    """(url, status) of the responses the page target received since the log was last read."""
    import json

    out = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.responseReceived":
            out.append((msg["params"]["response"]["url"], msg["params"]["response"]["status"]))
    return out


HOSTILE = """<!doctype html><title>elsewhere</title><script>
// a page of another origin on the same host (another port: the same "site", so a SameSite=Strict cookie of
// 127.0.0.1 goes along): it tries to open a session of the app and to read its save
const app = "APP";
fetch(app + "/api/session", {method: "POST", mode: "no-cors", credentials: "include",
                             headers: {"Content-Type": "text/plain"}, body: "{}"})
  .then(() => fetch(app + "/api/save?id=x", {mode: "no-cors", credentials: "include"}))
  .then(() => { document.title = "sent"; }, () => { document.title = "failed"; });
</script>"""


def test_the_secret_flows_from_the_printed_url_and_other_pages_are_refused(chromium_driver, app_url, tmp_path):
    import http.server
    import threading

    from qsslap.app import ui

    driver = chromium_driver
    base = app_url.split("?", 1)[0]
    # a fresh browser without the secret: refused
    driver.delete_all_cookies()
    driver.get(base)
    _wait(driver, lambda: "token" in driver.find_element("tag name", "body").text, what="the refusal")
    assert "missing or wrong token" in driver.find_element("tag name", "body").text
    # from the start page qsslap app opens (a file in its private folder): the page, the secret now a cookie
    start = tmp_path / "open.html"
    start.write_text(ui.redirect_page(app_url))
    driver.get(start.as_uri())
    _wait(driver, lambda: driver.execute_script("return document.body.dataset.drawn"), what="first results")
    assert driver.current_url == base  # the secret is not left in the address bar
    assert "token" not in driver.execute_script("return document.cookie")  # HttpOnly: no script reads it
    cookie = next(c for c in driver.get_cookies() if c["name"].startswith("qsslap-token-"))
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and cookie["path"] == "/"
    # another page on 127.0.0.1 (another port) sends the cookie along; the app refuses it by its origin
    page = HOSTILE.replace("APP", base.rstrip("/")).encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(page)))
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *args):
            pass

    other = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=other.serve_forever, daemon=True)
    thread.start()
    try:
        _responses(driver)  # drop what came before
        driver.get(f"http://127.0.0.1:{other.server_address[1]}/")
        _wait(driver, lambda: driver.title in ("sent", "failed"), what="the other page's requests")
        seen = dict(_responses(driver))
        assert seen.get(base + "api/session") == 403, seen
        assert seen.get(base + "api/save?id=x") == 403, seen
    finally:
        other.shutdown()
        thread.join(timeout=30)
    # and the app itself still works from its own page
    driver.get(base)
    _wait(driver, lambda: driver.execute_script("return document.body.dataset.drawn"), what="the page again")
