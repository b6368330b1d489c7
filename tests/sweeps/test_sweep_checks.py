"""What a sweep checks before anything runs: its resources, ``workers`` (a local Dask cluster: at most
WORKERS_PER_CPU per usable CPU; ``workers=1000000`` hung) and ``threads`` (at most numba's
NUMBA_NUM_THREADS; -3 passed); a start speed above the car's top speed; its size; the scheduler's address;
the competition file.  Each refusal is one line naming the argument (the flag on the command line), within
the deadline, and nothing is written; a sweep that runs says first how many setups it has and how long
they take."""

from __future__ import annotations

import pytest

import qsslap
from qsslap import ArgumentError
from qsslap.sweeps.run import WORKERS_PER_CPU, max_threads, max_workers, usable_cpus
from qsslap_vehicle.errors import ArgumentTypeError
from tests.helpers import ROOT, deadline, run_cli

RS8 = ROOT / "vehicles" / "rs8.toml"
ACCELERATION = ROOT / "tracks" / "acceleration.csv"
SKIDPAD = ROOT / "tracks" / "skidpad.csv"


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


def _error_line(err):
    """The one error line of a sweep's stderr (its ``qsslap: sweep:`` progress lines aside)."""
    lines = [line for line in err.splitlines() if not line.startswith("qsslap: sweep: ")]
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    assert lines[0].startswith("qsslap: error: "), lines
    return lines[0]


@pytest.mark.parametrize("extra", [
    ["-p", "mass_kg=1:100000000:1"],  # one grid of 1e8 values
    ["-p", "mass_kg=200:300:0.01", "-p", "tyre.mu_lat=1:2:0.0001"],  # 1e4 x 1e4
    ["-p", "tyre.mu_lat=1:2", "--samples", "1000000000"],
])
def test_too_large_a_sweep_is_refused_up_front(tmp_path, capsys, extra):
    out = tmp_path / "s.csv"
    with deadline():
        code, _, err = run_cli(capsys, "sweep", RS8, SKIDPAD, *extra, "-o", out)
    assert code == 2 and "too" in _error_line(err)
    assert not out.exists()


def test_a_scheduler_that_is_not_an_address_is_refused(tmp_path, capsys):
    code, _, err = run_cli(capsys, "sweep", RS8, SKIDPAD, "-p", "mass_kg=240:260:5", "-o", tmp_path / "s.csv",
                           "--scheduler", "hello")
    assert code == 2 and "--scheduler: expected a scheduler address" in _error_line(err)


def test_a_missing_competition_file_is_refused_before_the_sweep(tmp_path, capsys):
    out = tmp_path / "s.csv"
    code, _, err = run_cli(capsys, "sweep", RS8, "skidpad", "-p", "mass_kg=240,250", "-o", out,
                           "--competition", tmp_path / "nope.toml")
    assert code == 2 and "nope.toml" in _error_line(err)
    assert list(tmp_path.iterdir()) == []


def test_the_count_is_printed_up_front_and_a_short_sweep_gets_no_estimate(tmp_path, capsys):
    code, _, err = run_cli(capsys, "sweep", RS8, SKIDPAD, "-p", "mass_kg=240:260:5", "--kpis", "time", "-o",
                           tmp_path / "s.csv")
    assert code == 0
    assert "qsslap: sweep: 5 setups, 0 already in s.csv, 5 to run\n" in err
    assert "about" not in err  # no time from the first setup's (compiling) time, none for a sweep this short
