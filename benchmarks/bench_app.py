"""Benchmark: ``qsslap app``, a parameter change to redrawn results, driven in headless Chromium.

Starts ``qsslap app VEHICLE --no-browser``, opens it in headless Chromium (Debian's chromium and
chromedriver through selenium, as the browser tests), and times, in the page's own clock, from the
``input`` event of a new ``mass_kg`` (the moment the user's keystroke lands) to the charts redrawn
with the new results, for all four events on the bundled tracks.  The time includes the page's
debounce (``DEBOUNCE_MS``), the request, the four events, the comparison and the SVG drawing.
Prints min, median and max over ``--repeat`` changes.  Target (issue 13): under 0.5 s.

    python benchmarks/bench_app.py [--vehicle vehicles/rs8.toml] [--repeat 30]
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
    args = ap.parse_args(argv)

    from tests.browser import chromium_driver

    proc = subprocess.Popen([sys.executable, "-m", "qsslap.cli", "app", args.vehicle, "--no-browser"],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    gen = chromium_driver.__wrapped__()
    driver = next(gen)
    try:
        url = re.search(r"http://127\.0\.0\.1:\d+/", proc.stdout.readline()).group(0)
        driver.get(url)
        end = time.monotonic() + 60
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


if __name__ == "__main__":
    raise SystemExit(main())
