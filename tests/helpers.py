"""Shared test helpers: the project root, ../shared (skip where absent), a synthetic test car, the check
of a refusal (one line naming the input, within a deadline)."""

from __future__ import annotations

import contextlib
import signal
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
OPTIMUMLAP = SHARED / "reference" / "optimumlap"


def shared_path(*parts) -> Path:
    """A file under ../shared, or skip the test saying why."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent (../shared holds the third-party reference data)")
    return path


def synthetic_car(**changes):
    """A one-gear, constant-torque test car (no aero, no load sensitivity unless changed)."""
    from qsslap import Vehicle

    values = {
        "mass_kg": 250.0,
        "aero.drag_coefficient": 0.0,
        "aero.lift_coefficient": 0.0,
        "aero.frontal_area_m2": 1.0,
        "aero.air_density_kgpm3": 1.2,
        "tyre.radius_m": 0.25,
        "tyre.rolling_resistance_coefficient": 0.0,
        "tyre.mu_long": 1.4,
        "tyre.mu_lat": 1.5,
        "drivetrain.efficiency": 0.9,
        "drivetrain.final_drive_ratio": 4.0,
        "drivetrain.gear_ratios": [2.0],
        "engine.speed_rpm": [1000.0, 20000.0],
        "engine.torque_Nm": [50.0, 50.0],
        "engine.rev_limit_rpm": 20000.0,
    }
    values.update(changes)
    return Vehicle.from_values("synthetic", values, "<synthetic>")


def run_cli(capsys, *argv):
    """``qsslap ARGV`` in this process: (exit status, stdout, stderr).

    The status is :func:`qsslap.cli.main`'s return value or, where argparse exits, its ``SystemExit``
    code; an exception that escapes ``main`` fails the test (the executable would print a traceback).
    A subprocess costs a fresh interpreter's imports (numpy, numba, qsslap: ~1 s); the tests about
    the process itself (exit codes of the executable, no traceback, signals) stay subprocesses,
    marked ``integration``.
    """
    from qsslap.cli import main

    capsys.readouterr()
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


#: True in the fast loop (``pytest -m "not integration"``); set by tests/conftest.py before collection.
FAST_LOOP = False


def examples(n: int) -> int:
    """A fuzz test's hypothesis ``max_examples``: ``n`` in the full suite (what CI runs), a fifth in the fast loop.

    The fuzz tests of the readers, the vehicle file and the FMU slave draw hundreds of inputs (~5 s);
    the fast loop draws a sample of them, the full suite (``pytest -q``) every one.
    """
    return max(10, n // 5) if FAST_LOOP else n


#: a refusal must come within this [s]
REFUSAL_SECONDS = 5


@contextlib.contextmanager
def deadline(seconds=REFUSAL_SECONDS):
    """Fail (instead of hanging) if the block takes longer than ``seconds``."""
    def alarm(signum, frame):
        raise TimeoutError(f"took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    t0 = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert time.monotonic() - t0 < seconds


def refused(call, *names, error=None, argument=None):
    """Run ``call``; it must raise ``error`` (default: the library's InputError) within the deadline, with a
    one-line message containing every ``names`` (and, given ``argument``, naming that argument)."""
    if error is None:
        from qsslap_vehicle.errors import InputError as error
    with deadline(), pytest.raises(error) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg and "Traceback" not in msg, msg
    for name in names:
        assert name in msg, f"{name!r} not in {msg!r}"
    if argument is not None:
        assert info.value.argument == argument, msg
    return msg


def write_file(folder, name, content):
    """``folder/name`` holding ``content`` (text or bytes); its path."""
    p = folder / name
    (p.write_bytes if isinstance(content, bytes) else p.write_text)(content)
    return p


#: the KPIs every result must have finite (no NaN/inf time, speed, energy, fuel, CO2)
FINITE_KPIS = ("lap_time_s", "v_max_mps", "v_min_mps", "v_avg_mps", "energy_J", "fuel_kg", "fuel_l", "co2_kg",
               "wheel_energy_J", "braking_energy_J", "resistance_energy_J", "tank_energy_J")


def assert_finite_result(res):
    """``res`` (a qsslap Result): its lap time, the FINITE_KPIS and the main channels are finite."""
    import math

    import numpy as np

    for key in FINITE_KPIS:
        assert math.isfinite(res.kpis[key]), (key, res.kpis[key])
    assert math.isfinite(res.lap_time)
    for ch in ("t_s", "v_mps", "ax_mps2", "power_W", "fuel_rate_kgps"):
        assert np.all(np.isfinite(res.channels[ch].to_numpy())), ch
