"""A headless browser for the tests: Debian's chromium, driven from the command line.

``chromium`` (a pytest fixture; import it into a test module with
``from tests.browser import chromium  # noqa: F401``) gives a :class:`Browser` or skips,
saying why, where no chromium is installed (under CI, ``QSSLAP_REQUIRE_ALL=1``, it fails
instead: ``.ci/run`` installs Debian's ``chromium``).  No network, no CDN: the browser runs with
background networking, component updates and sync off, in a throw-away profile.

* :meth:`Browser.dump_dom` - the DOM after the page loaded (and its scripts ran);
* :meth:`Browser.screenshot` - a PNG of the rendered page;
* :meth:`Browser.probe_images` - every ``<img>``'s natural size and completeness, measured by
  the browser (a copy of the page with a small probe script; the page itself stays script-free).

Selenium-driven Chromium (the app's tests): the fixture ``chromium_driver`` (a selenium WebDriver
of headless Chromium with chromedriver; the performance log of ``Network.*`` events on, so a
test can count the requests the page itself initiated); screenshots go to ``$QSSLAP_ARTIFACTS``
(default ``tests/artifacts/``, git-ignored).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from tests.conftest import require

CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
         "--hide-scrollbars", "--mute-audio")

PROBE = """<script>
window.addEventListener("load", function () {
  var out = Array.prototype.map.call(document.images, function (im) {
    return {w: im.naturalWidth, h: im.naturalHeight, complete: im.complete, alt: im.alt};
  });
  var pre = document.createElement("pre");
  pre.id = "qsslap-image-probe";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def find_chromium() -> str | None:
    """The chromium executable (Debian's ``/usr/bin/chromium`` first), or None."""
    for path in CANDIDATES:
        if os.access(path, os.X_OK):
            return path
    return shutil.which("chromium") or shutil.which("chromium-browser")


class Browser:
    def __init__(self, executable: str, profile: Path):
        self.executable = executable
        self.profile = Path(profile)

    def _run(self, *args, timeout=120) -> subprocess.CompletedProcess:
        cmd = [self.executable, *FLAGS, f"--user-data-dir={self.profile}", *args]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0:
            raise AssertionError(f"chromium exited with {proc.returncode}: {proc.stderr[-2000:]}")
        return proc

    def dump_dom(self, page: Path, budget_ms: int = 10000) -> str:
        """The serialised DOM of ``page`` (a file) after it loaded."""
        return self._run(f"--virtual-time-budget={budget_ms}", "--dump-dom", Path(page).resolve().as_uri()).stdout

    def screenshot(self, page: Path, png: Path, size=(1200, 2400)) -> Path:
        """A PNG of ``page`` rendered at ``size`` (width, height) pixels."""
        self._run(f"--window-size={size[0]},{size[1]}", f"--screenshot={Path(png).resolve()}",
                  Path(page).resolve().as_uri())
        return Path(png)

    def probe_images(self, page: Path, workdir: Path) -> list[dict]:
        """``[{w, h, complete, alt}]`` of every ``<img>`` of ``page`` as the browser decoded it."""
        text = Path(page).read_text(encoding="utf-8")
        probe = Path(workdir) / ("probe_" + Path(page).name)
        probe.write_text(text.replace("</body>", PROBE + "</body>", 1), encoding="utf-8")
        dom = self.dump_dom(probe)
        m = re.search(r'<pre id="qsslap-image-probe">(.*?)</pre>', dom, re.S)
        assert m, "the image probe did not run (no load event?)"
        return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


@pytest.fixture
def chromium(tmp_path_factory):
    """A :class:`Browser` on Debian's chromium, or skip (fail under CI) where none is installed."""

    exe = find_chromium()
    require(exe is not None, "no chromium installed (apt-get install chromium; .ci/run installs it)")
    return Browser(exe, tmp_path_factory.mktemp("chromium-profile"))


# ----------------------------------------------------------------------------- selenium (the app)

CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
                 "--window-size=1500,1000")


def _find(*names):
    return next((p for p in map(shutil.which, names) if p), None)


def artifacts_path() -> Path:
    """The folder for screenshots and other test artifacts (created)."""
    path = Path(os.environ.get("QSSLAP_ARTIFACTS") or Path(__file__).with_name("artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="session")
def chromium_driver():
    """A selenium WebDriver of headless Chromium, shared by the session's browser tests."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        require(False, "selenium is not installed (pip install -e '.[test]')")
    browser = _find("chromium", "chromium-browser", "google-chrome")
    driver_path = _find("chromedriver")
    require(browser is not None and driver_path is not None,
            "no chromium and chromedriver on PATH (apt-get install chromium chromium-driver)")
    profile = tempfile.mkdtemp(prefix="qsslap-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for arg in CHROMIUM_ARGS:
        opts.add_argument(arg)
    opts.add_argument(f"--user-data-dir={profile}")
    opts.set_capability("goog:loggingPrefs", {"performance": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=opts)  # no selenium-manager: paths given
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def chromium_network_requests(driver) -> list[str]:
    """URLs of the requests the page target sent since the last call (its Network.requestWillBeSent events)."""
    import json

    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
    return urls
