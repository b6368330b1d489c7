"""Shared fixtures: the project root, ../shared (skip where absent), a synthetic test car."""

from __future__ import annotations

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


@pytest.fixture
def nebraska():
    """(vehicle, track) of OptimumLap's export case."""
    import qsslap

    veh = qsslap.load_vehicle(shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh"))
    track = qsslap.load_track(shared_path("reference", "optimumlap", "raw", "FSAE Endurance Nebraska 2012.OLTra"))
    return veh, track


# pythonfmu's native library can abort at interpreter exit ("free(): corrupted ...") after all
# results are written (../shared/reference/fmi-notes.md): a test run that loaded an FMU in
# process ends through os._exit with pytest's own status, after pytest has finished reporting.
_EXIT = {}


def pytest_sessionfinish(session, exitstatus):
    _EXIT["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import os
    import sys

    if "fmpy" in sys.modules and "status" in _EXIT:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["status"])
