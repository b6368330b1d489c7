"""The wheel and the sdist as a user gets them: built with ``python -m build`` without a warning, each installed
in a clean virtual environment outside the checkout, and run from an unrelated folder: ``qsslap event all``
prints the checkout's table, ``qsslap build-fmu`` without the ``fmu`` extra says what to install, and with it
builds the FMU (a C compiler is needed)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import require
from tests.helpers import ROOT

pytestmark = pytest.mark.integration

#: bounds on a hang (a network install, a compile), not timings: each step ends when it is done
STEP_BOUND_S = 1800


def _env(cache: Path) -> dict:
    """A user's environment: no checkout on the path, no venv of the tests, a cache of its own; the first
    compile in the foreground (no background process left behind)."""
    drop = ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONDONTWRITEBYTECODE", "QSSLAP_JIT", "NUMBA_CACHE_DIR",
            "QSSLAP_COMPILE_NOTE", "QSSLAP_COMPILE_IN_BACKGROUND")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    return {**env, "QSSLAP_CACHE_DIR": str(cache), "QSSLAP_BACKGROUND_COMPILE": "0"}


def _run(argv, *, cwd, env, check=True) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=STEP_BOUND_S)
    if check:
        assert proc.returncode == 0, f"{' '.join(map(str, argv))}: {proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return proc


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    env = _env(out / "cache")
    proc = _run([sys.executable, "-m", "build", "--outdir", out, ROOT], cwd=out, env=env)
    log = proc.stdout + proc.stderr
    warnings = [line for line in log.splitlines() if re.search(r"warning|deprecat", line, re.I)
                and not line.startswith("adding '") and "copying" not in line and "warnings.py" not in line]
    (wheel,) = out.glob("qsslap-*.whl")
    (sdist,) = out.glob("qsslap-*.tar.gz")
    return {"wheel": wheel, "sdist": sdist, "warnings": warnings}


def _venv(tmp_path, name) -> Path:
    venv = tmp_path / name
    _run([sys.executable, "-m", "venv", venv], cwd=tmp_path, env=_env(tmp_path / "cache"))
    return venv / "bin"


def _user_folder(tmp_path) -> Path:
    """An unrelated folder with a car file in it (the bundled tracks come from the installed package)."""
    folder = tmp_path / "somewhere" / "else"
    folder.mkdir(parents=True)
    shutil.copy(ROOT / "vehicles" / "rs8.toml", folder / "my_car.toml")
    return folder


def _checkout_table() -> str:
    proc = subprocess.run([sys.executable, "-m", "qsslap.cli", "event", "all", str(ROOT / "vehicles" / "rs8.toml")],
                          capture_output=True, text=True, cwd=ROOT, check=True)
    return proc.stdout


def test_the_build_prints_no_warning(dist):
    assert dist["warnings"] == []


def test_the_wheel_installs_and_runs_outside_the_checkout(dist, tmp_path):
    bin_ = _venv(tmp_path, "venv")
    env = _env(tmp_path / "cache")
    _run([bin_ / "python", "-m", "pip", "install", "-q", dist["wheel"]], cwd=tmp_path, env=env)
    folder = _user_folder(tmp_path)
    where = _run([bin_ / "python", "-c", "import qsslap; print(qsslap.__file__)"], cwd=folder, env=env).stdout
    assert str(ROOT) not in where and str(tmp_path / "venv") in where
    event = _run([bin_ / "qsslap", "event", "all", "my_car.toml"], cwd=folder, env=env)
    assert event.stdout == _checkout_table()
    # without the fmu extra: one line naming what to install, status 2
    no_extra = _run([bin_ / "qsslap", "build-fmu", "-o", "car.fmu"], cwd=folder, env=env, check=False)
    assert no_extra.returncode == 2 and "internal error" not in no_extra.stderr
    assert "qsslap[fmu]" in no_extra.stderr and len(no_extra.stderr.splitlines()) == 1
    require(shutil.which("gcc") is not None, "no C compiler (gcc): build-fmu compiles the FMU's native layer")
    _run([bin_ / "python", "-m", "pip", "install", "-q", f"{dist['wheel']}[fmu]"], cwd=tmp_path, env=env)
    _run([bin_ / "qsslap", "build-fmu", "-o", "car.fmu"], cwd=folder, env=env)
    assert (folder / "car.fmu").stat().st_size > 10_000


def test_the_sdist_installs_and_runs_outside_the_checkout(dist, tmp_path):
    bin_ = _venv(tmp_path, "venv")
    env = _env(tmp_path / "cache")
    _run([bin_ / "python", "-m", "pip", "install", "-q", dist["sdist"]], cwd=tmp_path, env=env)
    folder = _user_folder(tmp_path)
    event = _run([bin_ / "qsslap", "event", "all", "my_car.toml"], cwd=folder, env=env)
    assert event.stdout == _checkout_table()
