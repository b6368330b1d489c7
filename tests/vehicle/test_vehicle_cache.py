"""Vehicle.params() and without_overrides(): computed once per vehicle, kept on that instance."""

from __future__ import annotations

import dataclasses

import pytest

import qsslap
from tests.helpers import ROOT


@pytest.fixture
def rs8():
    return qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")


def test_params_made_once_per_vehicle(rs8):
    p = rs8.params()
    assert rs8.params() is p
    heavier = rs8.replace({"mass_kg": 300.0})
    assert heavier.params() is not p and heavier.params().mass_kg == 300.0 and rs8.params().mass_kg != 300.0


def test_without_overrides_made_once_and_itself_without_overrides(rs8):
    assert rs8.without_overrides() is rs8.without_overrides()
    stored = rs8.replace({"top_speed_mps": 30.0})
    plain = stored.without_overrides()
    assert plain is not stored and plain is stored.without_overrides()
    assert "top_speed_mps" not in plain.values and plain.without_overrides() is plain
    assert stored.params().top_speed_mps == 30.0 and plain.params().top_speed_mps != 30.0


def test_cached_values_do_not_change_equality_or_the_frozen_fields(rs8):
    other = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    rs8.params()
    assert rs8 == other
    with pytest.raises(dataclasses.FrozenInstanceError):
        rs8.name = "x"
