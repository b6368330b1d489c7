"""Headless Chromium for the browser tests (Debian's chromium and chromedriver, driven by selenium).

Chromium starts with a fresh profile and its background networking, component updates and sync
off, so that every network event of the page target is one the page itself initiated; the
performance log (``Network.*`` events) is on for the tests that count them.  Where no browser is
installed the tests skip saying why (under CI, ``QSSLAP_REQUIRE_ALL=1``, they fail).
Screenshots go to ``$QSSLAP_ARTIFACTS`` (default ``tests/artifacts/``, git-ignored).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from tests.conftest import require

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
