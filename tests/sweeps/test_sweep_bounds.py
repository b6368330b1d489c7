"""The sweep's resources are checked before anything runs: ``workers`` (a local Dask cluster: at most
WORKERS_PER_CPU per usable CPU; ``workers=1000000`` hung), ``threads`` (at most numba's
NUMBA_NUM_THREADS; -3 passed), and a start speed above the car's top speed."""

from __future__ import annotations

import pytest

import qsslap
from qsslap import ArgumentError
from qsslap.sweeps.run import WORKERS_PER_CPU, max_threads, max_workers, usable_cpus
from qsslap_vehicle.errors import ArgumentTypeError
from tests.helpers import ROOT, run_cli

RS8 = ROOT / "vehicles" / "rs8.toml"
ACCELERATION = ROOT / "tracks" / "acceleration.csv"


def _sweep(tmp_path, **kw):
    return qsslap.sweep(RS8, ACCELERATION, ["mass_kg=250,260"], tmp_path / "s.csv", **kw)


@pytest.fixture
def no_cluster(monkeypatch):
    """Fail if a Dask cluster would be started: the refusal comes first."""
    from qsslap.sweeps import dask as sweep_dask

    def runner(*args, **kw):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep_dask, "DaskRunner", runner)


@pytest.mark.parametrize("kw, argument, error, words", [
    ({"workers": 1_000_000}, "workers", ArgumentError, ["1,000,000 is more than the limit of", "per CPU"]),
    ({"workers": 0}, "workers", ArgumentError, [">= 1, got 0"]),
    ({"workers": -2}, "workers", ArgumentError, [">= 1, got -2"]),
    ({"workers": 2.5}, "workers", ArgumentTypeError, ["whole number"]),
    ({"workers": True}, "workers", ArgumentTypeError, ["whole number"]),
    ({"threads": -3}, "threads", ArgumentError, [">= 1, got -3"]),
    ({"threads": 0}, "threads", ArgumentError, [">= 1, got 0"]),
    ({"threads": 10**6}, "threads", ArgumentError, ["more than the limit of", "NUMBA_NUM_THREADS"]),
    ({"threads": "2"}, "threads", ArgumentTypeError, ["whole number"]),
    ({"start_speed_mps": 1e9}, "start_speed_mps", ArgumentError, ["above the top speed of RS8", "36.97 m/s"]),
])
def test_sweep_resources_are_checked_before_anything_runs(tmp_path, no_cluster, kw, argument, error, words):
    with pytest.raises(error) as info:
        _sweep(tmp_path, **kw)
    assert info.value.argument == argument
    for w in words:
        assert w in str(info.value), str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_the_limits_follow_the_machine():
    assert max_workers() == WORKERS_PER_CPU * usable_cpus() >= WORKERS_PER_CPU
    import numba

    assert max_threads() == numba.config.NUMBA_NUM_THREADS


def test_threads_up_to_the_limit_run(tmp_path):
    counts = _sweep(tmp_path, threads=max_threads())
    assert counts.total == counts.done == 2


@pytest.mark.parametrize("argv, flag", [
    (["--workers", "1000000"], "--workers"),
    (["--threads", "-3"], "--threads"),
    (["--start-speed", "1e9"], "--start-speed"),
])
def test_the_command_names_the_flag(tmp_path, capsys, no_cluster, argv, flag):
    out = tmp_path / "s.csv"
    code, stdout, err = run_cli(capsys, "sweep", RS8, ACCELERATION, "-p", "mass_kg=250,260", "-o", out, *argv)
    assert code == 2 and stdout == ""
    assert err.startswith(f"qsslap: error: {flag}: ") and err.count("\n") == 1, err
    assert not out.exists()
