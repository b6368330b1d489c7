"""Vehicle.params() and without_overrides(): computed once per vehicle, kept on that instance (the parameter
records made are counted: each is one VehicleParams)."""

from __future__ import annotations

import dataclasses

import pytest

import qsslap
from qsslap_vehicle import params as params_module
from tests.helpers import ROOT


@pytest.fixture
def rs8():
    return qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")


@pytest.fixture
def records(monkeypatch):
    """The parameter records made from now on (mass of each): every VehicleParams built."""
    made = []
    real = params_module.VehicleParams

    def counted(**fields):
        made.append(fields["mass_kg"])
        return real(**fields)

    monkeypatch.setattr(params_module, "VehicleParams", counted)
    return made


def test_params_made_once_per_vehicle(rs8, records):
    p = rs8.params()
    assert rs8.params().mass_kg == p.mass_kg
    assert records == [p.mass_kg]  # asked twice, made once
    heavier = rs8.replace({"mass_kg": 300.0})
    assert heavier.params().mass_kg == 300.0 and heavier.params().mass_kg == 300.0
    assert rs8.params().mass_kg != 300.0
    assert records == [p.mass_kg, 300.0]  # its own record, once; the first vehicle's is kept


def test_without_overrides_made_once_and_itself_without_overrides(rs8, records):
    from qsslap_vehicle.vehicle import _mark_compat_only

    # a top speed as an OptimumLap file stores it (compat-only); one set by replace() would stay
    stored = _mark_compat_only(rs8.replace({"top_speed_mps": 30.0}), ["top_speed_mps"])
    plain = stored.without_overrides()
    assert "top_speed_mps" not in plain.values
    assert stored.params().top_speed_mps == 30.0 and plain.params().top_speed_mps != 30.0
    assert len(records) == 2
    for _ in range(2):  # the same vehicle without overrides each time, its record kept; itself has none
        assert stored.without_overrides().params().top_speed_mps == plain.params().top_speed_mps
        assert plain.without_overrides().params().top_speed_mps == plain.params().top_speed_mps
    assert len(records) == 2


def test_cached_values_do_not_change_equality_or_the_frozen_fields(rs8):
    other = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    rs8.params()
    assert rs8 == other
    with pytest.raises(dataclasses.FrozenInstanceError):
        rs8.name = "x"
