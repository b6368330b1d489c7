"""Start-up of the command line, as whole processes: ``qsslap event all vehicles/rs8.toml``.

    python benchmarks/bench_startup.py [--runs 3] [--skip-foreground]

* first run, empty caches: a new cache folder (``QSSLAP_CACHE_DIR``) per run; the run uses the plain-Python
  solver and starts the background compile, which is waited for (not timed) before the next run;
* the background compile itself (the command with ``QSSLAP_COMPILE_IN_BACKGROUND=1``, empty caches), i.e.
  how long until the compiled solver is there;
* first run, empty caches, compiling in the foreground (``QSSLAP_BACKGROUND_COMPILE=0``: what a
  command that runs many simulations pays once);
* warm: the compiled solver cached.

Prints the median, min and max wall seconds of each (``time.perf_counter`` around the whole process).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMAND = [sys.executable, "-m", "qsslap.cli", "event", "all", str(ROOT / "vehicles" / "rs8.toml")]


def _wall(argv, env) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def _env(cache: Path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("QSSLAP_JIT", "NUMBA_CACHE_DIR")}
    env.update(QSSLAP_CACHE_DIR=str(cache), **extra)
    return env


def _wait_for_background(cache: Path) -> None:
    """Until the background compile started by a first run holds no lock (it finished)."""
    import fcntl

    for lock in cache.glob("numba-*/compile.lock"):
        with open(lock) as f:
            fcntl.flock(f, fcntl.LOCK_EX)  # blocks while the compile runs


def _line(name, walls):
    print(f"{name:<52} median {statistics.median(walls):6.2f} s   min {min(walls):6.2f}   max {max(walls):6.2f}"
          f"   ({len(walls)} runs)", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--skip-foreground", action="store_true", help="do not time the foreground compile")
    args = ap.parse_args()
    first, background, foreground = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            cache = Path(tmp) / f"first{i}"
            first.append(_wall(COMMAND, _env(cache)))
            time.sleep(0.5)  # the background compile takes its lock
            _wait_for_background(cache)
            shutil.rmtree(cache)
            cache = Path(tmp) / f"bg{i}"
            background.append(_wall(COMMAND, _env(cache, QSSLAP_COMPILE_IN_BACKGROUND="1")))
            if not args.skip_foreground:
                foreground.append(_wall(COMMAND, _env(Path(tmp) / f"fg{i}", QSSLAP_BACKGROUND_COMPILE="0")))
        warm = [_wall(COMMAND, _env(Path(tmp) / "bg0")) for _ in range(max(3, args.runs))]
    print(f"qsslap event all vehicles/rs8.toml, whole processes ({os.cpu_count()} CPUs)")
    _line("first run, empty caches (plain Python; compile queued)", first)
    _line("background compile, empty caches", background)
    if foreground:
        _line("first run, empty caches, compiling in the foreground", foreground)
    _line("warm (compiled solver cached)", warm)
    return 0


if __name__ == "__main__":
    sys.exit(main())
