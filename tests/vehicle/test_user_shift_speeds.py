"""Shift speeds and a top speed set by the user (in a file's [drivetrain] / top level, or by replace()) act in the
default numerics; those an OptimumLap file stored (an .OLVeh, a TOML file's [optimumlap] table) stay compat-only."""

from __future__ import annotations

import pytest

import qsslap
from qsslap.simulation.events import run_event
from tests.helpers import ROOT, shared_path

RS8 = ROOT / "vehicles" / "rs8.toml"
SHIFTS = [4.0, 6.0, 8.0, 10.0]


def test_replace_set_shift_speeds_act_in_the_default_numerics():
    car = qsslap.load_vehicle(RS8)
    shifted = car.replace({"drivetrain.shift_speeds_mps": SHIFTS})
    assert tuple(shifted.without_overrides().params().shift_speeds_mps) == tuple(SHIFTS)
    a, b = run_event("acceleration", car).kpis, run_event("acceleration", shifted).kpis
    assert b["time_s"] > a["time_s"] + 0.5  # shifting at 10 m/s into 5th: much slower
    assert b["gear_shifts"] == 4


def test_file_set_shift_speeds_and_top_speed_act(tmp_path):
    text = RS8.read_text().replace("[drivetrain]\n", f"[drivetrain]\nshift_speeds_mps = {SHIFTS}\n")
    text = text.replace('name = "RS8"\n', 'name = "RS8"\ntop_speed_mps = 25.0\n')
    path = tmp_path / "car.toml"
    path.write_text(text)
    car = qsslap.load_vehicle(path)
    p = car.without_overrides().params()
    assert tuple(p.shift_speeds_mps) == tuple(SHIFTS) and p.top_speed_mps == 25.0
    assert run_event("acceleration", car).kpis["v_max_mps"] <= 25.0 + 1e-9


def test_an_optimumlap_files_stored_shift_speeds_stay_compat_only(tmp_path):
    car = qsslap.load_vehicle(shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh"))
    assert "drivetrain.shift_speeds_mps" in car.values
    plain = car.without_overrides()
    assert "drivetrain.shift_speeds_mps" not in plain.values and "top_speed_mps" not in plain.values
    # a TOML file's [optimumlap] table (what vehicle convert writes) likewise
    text = RS8.read_text() + f"\n[optimumlap]\nshift_speeds_mps = {SHIFTS}\n"
    path = tmp_path / "car.toml"
    path.write_text(text)
    toml_car = qsslap.load_vehicle(path)
    assert "drivetrain.shift_speeds_mps" not in toml_car.without_overrides().values
    # ... until the user changes them
    changed = toml_car.replace({"drivetrain.shift_speeds_mps": [5.0, 7.0, 9.0, 11.0]})
    assert tuple(changed.without_overrides().params().shift_speeds_mps) == (5.0, 7.0, 9.0, 11.0)


@pytest.mark.parametrize("compat", [None, "optimumlap"])
def test_compat_uses_them_too(compat):
    car = qsslap.load_vehicle(RS8).replace({"drivetrain.shift_speeds_mps": SHIFTS})
    kw = {"compat": compat} if compat else {}
    assert run_event("acceleration", car, **kw).kpis["gear_shifts"] == 4
