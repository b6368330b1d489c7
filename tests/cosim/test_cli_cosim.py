"""``qsslap cosim export`` and ``qsslap cosim run`` at the command line (the 75 m acceleration run: short)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.helpers import ROOT, run_cli

QSSLAP = [sys.executable, "-m", "qsslap.cli"]


def _qsslap(*args, cwd):
    return subprocess.run([*QSSLAP, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=600)


@pytest.mark.integration
@pytest.mark.requires_fmu
def test_export_and_run(tmp_path):
    pytest.importorskip("pythonfmu")
    out = _qsslap("cosim", "export", ROOT / "vehicles" / "rs8.toml", ROOT / "tracks" / "acceleration.csv",
                  "-o", "acc.ssp", "--step", "0.01", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "wrote" in out.stdout and (tmp_path / "acc.ssp").is_file()
    out = _qsslap("cosim", "run", "acc.ssp", "--json", "--channels", "ch.csv", "--plots", "plots", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    kpis = json.loads(out.stdout)
    assert kpis["engine"] == "fmpy" and abs(kpis["lap_time_delta_pct"]) < 1.5
    assert (tmp_path / "ch.csv").is_file() and (tmp_path / "plots" / "cosim_speed.png").is_file()


@pytest.mark.integration
@pytest.mark.requires_fmu
def test_libcosim_runs_and_exits_with_nothing_logged_as_an_error(tmp_path):
    """Under libcosim the FMUs are terminated while the process's Python is already finalizing: that exit is
    quiet (every exit logged ``fmi2Terminate: the process's Python is not running``, status 0)."""
    pytest.importorskip("pythonfmu")
    pytest.importorskip("libcosimpy")
    out = _qsslap("cosim", "export", ROOT / "vehicles" / "rs8.toml", ROOT / "tracks" / "acceleration.csv",
                  "-o", "acc.ssp", "--step", "0.01", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    for _ in range(3):
        out = _qsslap("cosim", "run", "acc.ssp", "--engine", "libcosim", "--json", cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        assert "not running" not in out.stderr and "error" not in out.stderr.lower(), out.stderr[-2000:]
        assert json.loads(out.stdout)["engine"] == "libcosim"


def test_bad_arguments_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "cosim", "run", "missing.ssp")
    assert code == 2 and "missing.ssp" in err
    code, _, err = run_cli(capsys, "cosim", "export", ROOT / "vehicles" / "rs8.toml",
                           ROOT / "tracks" / "acceleration.csv", "-o", "x.ssp", "--step", "0")
    assert code == 2 and "--step" in err
    assert not (tmp_path / "x.ssp").exists()


@pytest.mark.integration
def test_bad_arguments_exit_2_from_the_executable(tmp_path):
    """The process: ``python -m qsslap.cli`` exits 2 with the message and no traceback."""
    out = _qsslap("cosim", "run", "missing.ssp", cwd=tmp_path)
    assert out.returncode == 2 and "missing.ssp" in out.stderr and "Traceback" not in out.stderr
