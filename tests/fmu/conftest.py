"""Fixtures of the native-layer tests (test_build.py, test_hosts.py): one QSSVehicle FMU built with
the native layer per session, unzipped once, fmpy's default experiment as the reference, and the
C hosts (``c_host.c`` compiled with gcc, ecospy's ``ecos`` command line made executable); the FMI 3.0
build of the same vehicle (test_fmi3.py), once per session through ``build_fmu.py --fmi 3``."""

from __future__ import annotations

import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import require
from tests.helpers import ROOT

OTHER = Path(__file__).parent / "other"


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory) -> Path:
    """QSSVehicle.fmu (default vehicle vehicles/rs8.toml) built with the native layer."""
    pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")
    require(shutil.which("gcc") is not None, "gcc is absent (apt-get install gcc): the native layer is compiled")
    from qsslap.fmu.build import build

    return build(ROOT / "vehicles" / "rs8.toml", tmp_path_factory.mktemp("native") / "QSSVehicle.fmu")


@pytest.fixture(scope="session")
def master_fmu(tmp_path_factory) -> Path:
    """The master's own FMU (profile "master": the public interface with the batch block and effective.*) of
    the default vehicle vehicles/rs8.toml, as ``backend="fmu"`` builds it into the cache."""
    pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")
    require(shutil.which("gcc") is not None, "gcc is absent (apt-get install gcc): the native layer is compiled")
    from qsslap.fmu.build import build

    return build(ROOT / "vehicles" / "rs8.toml", tmp_path_factory.mktemp("master") / "QSSVehicle.fmu",
                 profile="master")


@pytest.fixture(scope="session")
def fmi3_build(tmp_path_factory) -> tuple[Path, float, str]:
    """(QSSVehicle3.fmu, build wall time [s], the script's stdout): ``build_fmu.py --fmi 3`` with the default
    vehicle vehicles/rs8.toml, in a subprocess."""
    import importlib.util
    import time

    require(importlib.util.find_spec("pythonfmu3") is not None,
            "pythonfmu3 is not installed (pip install -e .[fmu3]): the FMI 3.0 build")
    out = tmp_path_factory.mktemp("fmi3") / "QSSVehicle3.fmu"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--fmi", "3", "--vehicle",
                           str(ROOT / "vehicles" / "rs8.toml"), "-o", str(out)], capture_output=True, text=True,
                          cwd=ROOT, timeout=600)
    seconds = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, seconds, proc.stdout


@pytest.fixture(scope="session")
def fmi3_fmu(fmi3_build) -> Path:
    return fmi3_build[0]


@pytest.fixture(scope="session")
def unzipped(native_fmu, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("unzipped")
    with zipfile.ZipFile(native_fmu) as z:
        z.extractall(out)
    return out


@pytest.fixture(scope="session")
def model(native_fmu):
    from fmpy import read_model_description

    return read_model_description(str(native_fmu))


@pytest.fixture(scope="session")
def vrs(model) -> dict:
    return {v.name: v.valueReference for v in model.modelVariables}


@pytest.fixture(scope="session")
def reference(native_fmu, tmp_path_factory):
    """fmpy simulate_fmu of the default experiment (in a subprocess): times, v_mps, s_m every 0.01 s."""
    import numpy as np

    out = tmp_path_factory.mktemp("ref") / "ref.npy"
    code = ("import sys, numpy as np; from fmpy import simulate_fmu; "
            "r = simulate_fmu(sys.argv[1], output_interval=0.01, output=['v_mps', 's_m']); "
            "np.save(sys.argv[2], np.array([r['time'], r['v_mps'], r['s_m']]).T)")
    proc = subprocess.run([sys.executable, "-c", code, str(native_fmu), str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = np.load(out)
    return rows[1:]  # after each step (time 0 is the initial state)


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    gcc = shutil.which("gcc")
    require(gcc is not None, "gcc is absent (apt-get install gcc): c_host.c is compiled")
    exe = tmp_path_factory.mktemp("c_host") / "c_host"
    proc = subprocess.run([gcc, "-O1", "-o", str(exe), str(OTHER / "c_host.c"), "-ldl"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


@pytest.fixture(scope="session")
def ecos_cli(tmp_path_factory) -> Path:
    """ecospy's ``ecos`` command line (its wheel installs it without the execute bit: copied and chmod-ed)."""
    try:
        import ecospy
    except Exception as exc:  # noqa: BLE001 - ImportError, or OSError for a missing libtbb12
        require(False, f"ecospy is not usable ({exc}); pip install ecospy, apt-get install libtbb12")
    src = Path(ecospy.__file__).parent / "binaries" / "ecos"
    require(src.is_file(), f"{src} is absent (ecospy without its command line)")
    exe = tmp_path_factory.mktemp("ecos") / "ecos"
    shutil.copyfile(src, exe)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return exe
