"""Issue 15, vehicle values: the readers (TOML, .OLVeh) and Vehicle.replace enforce the schema's hard
limits (low, floor, high) and the orders of the tables, each refusal one line naming the file and
the key; the typical ranges only warn; every bundled and reference vehicle stays valid."""

from __future__ import annotations

import math

import pytest

import qsslap
from qsslap import InputError
from qsslap_vehicle import schema
from qsslap_vehicle.errors import ArgumentTypeError
from tests.helpers import OPTIMUMLAP, ROOT, synthetic_car

RS8_TEXT = (ROOT / "vehicles" / "rs8.toml").read_text()


def _toml(tmp_path, old, new):
    assert old in RS8_TEXT
    path = tmp_path / "car.toml"
    path.write_text(RS8_TEXT.replace(old, new, 1))
    return path


def _refused(call, *words):
    with pytest.raises(InputError) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 300, msg
    for w in words:
        assert w in msg, msg
    return msg


@pytest.mark.parametrize(("new", "words"), [
    ("mass_kg = 1" + "0" * 400, ("mass_kg", "finite", "401 digits")),  # was OverflowError
    ("mass_kg = 1e30", ("mass_kg", "<= 10000")),
    ("mass_kg = 1e-300", ("mass_kg", ">= 1", "F / m")),
    ("mass_kg = 0", ("mass_kg", "> 0")),
    ("mass_kg = nan", ("mass_kg", "finite")),
    ("mass_kg = inf", ("mass_kg", "finite")),
    ("mass_kg = \"255\"", ("mass_kg", "must be a number", "'255'")),
    ("mass_kg = \"" + "x" * 5000 + "\"", ("mass_kg", "must be a number", "...")),
    ("mass_kg = [255.0]", ("mass_kg", "must be a number")),
    ("mass_kg = true", ("mass_kg", "must be a number")),
    ("mass_kg = 1979-05-27", ("mass_kg", "must be a number")),
    ("[mass_kg]\nx = 1", ("mass_kg", "must be a number, got a table")),
    ("mass_kg = 255.0\nmass = 255.0", ("mass", "unknown parameter")),
])
def test_bad_mass_in_a_toml_file(tmp_path, new, words):
    path = _toml(tmp_path, "mass_kg = 255.0", new)
    _refused(lambda: qsslap.load_vehicle(path), str(path), *words)


@pytest.mark.parametrize(("changes", "field", "words"), [
    ({"mass_kg": 1e30}, "mass_kg", ("<= 10000",)),
    ({"mass_kg": 10**400}, "mass_kg", ("finite",)),
    ({"tyre.mu_long": 1e300}, "tyre.mu_long", ("<= 10",)),
    ({"tyre.mu_lat": 1e-300}, "tyre.mu_lat", (">= 0.01",)),
    ({"tyre.radius_m": 1e6}, "tyre.radius_m", ("<= 5",)),
    ({"tyre.radius_m": 1e-6}, "tyre.radius_m", (">= 0.01",)),
    ({"engine.rev_limit_rpm": 1.0}, "engine.rev_limit_rpm", (">= 500", "hours")),
    ({"drivetrain.final_drive_ratio": 1e-300}, "drivetrain.final_drive_ratio", (">= 0.01",)),
    ({"engine.thermal_efficiency": 1e-300}, "engine.thermal_efficiency", (">= 0.01",)),
    ({"engine.fuel_energy_density_Jpkg": 1e-300}, "engine.fuel_energy_density_Jpkg", (">= 1000",)),
    ({"engine.fuel_density_kgpl": 1e-300}, "engine.fuel_density_kgpl", (">= 0.1",)),
    ({"engine.motor_efficiency": 1e-300}, "engine.motor_efficiency", (">= 0.01",)),
    ({"battery.energy_kWh": 1e-300}, "battery.energy_kWh", ("0 (not given)",)),
    ({"scaling.power_factor": 1e9}, "scaling.power_factor", ("<= 100",)),
    ({"drivetrain.gear_ratios": (0.95, 1.15164, 1.46602, 1.88738, 2.6284)}, "drivetrain.gear_ratios[2]",
     ("decrease",)),
    ({"drivetrain.gear_ratios": (2.0, 2.0)}, "drivetrain.gear_ratios[2]", ("decrease",)),
    ({"drivetrain.shift_speeds_mps": (15.0, 14.0, 25.0, 30.0)}, "drivetrain.shift_speeds_mps[2]", ("increase",)),
    ({"drivetrain.shift_speeds_mps": (0.0, 14.0, 25.0, 30.0)}, "drivetrain.shift_speeds_mps[1]", ("> 0",)),
    ({"drivetrain.shift_speeds_mps": (-1.0, 14.0, 25.0, 30.0)}, "drivetrain.shift_speeds_mps[1]", ("> 0",)),
    ({"top_speed_mps": 1e300}, "top_speed_mps", ("<= 200",)),
    ({"drivetrain.gear_ratios": {"first": 2.0}}, "drivetrain.gear_ratios", ("list of numbers",)),
])
def test_replace_enforces_the_hard_limits(changes, field, words):
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    msg = _refused(lambda: car.replace(changes), f"{field}: ", *words)
    assert msg.startswith(str(car.source))


@pytest.mark.parametrize(("changes", "field"), [
    ({"engine.kind": []}, "engine.kind"),  # was TypeError (unhashable)
    ({"engine.kind": 10**300}, "engine.kind"),  # a 300-digit message
    ({"engine.kind": "ic", "engine.electric": "abc"}, "engine.electric"),  # was ValueError
    ({"engine.kind": "ic", "engine.electric": 1.0}, "engine.kind"),
])
def test_engine_kind_found_by_the_fuzzer(changes, field):
    msg = _refused(lambda: synthetic_car(**changes), f"{field}: ")
    assert len(msg) < 150


def test_replace_wants_a_mapping():
    car = synthetic_car()
    with pytest.raises(ArgumentTypeError) as info:
        car.replace("mass_kg=300")
    assert info.value.argument == "changes" and isinstance(info.value, TypeError)


def test_a_car_that_cannot_move_is_still_a_valid_vehicle():
    """A power factor of 1e-6 or a 1 W power limit are values within the limits: simulate() refuses
    the run ("the car cannot move on this track"), the vehicle itself is valid."""
    synthetic_car(**{"scaling.power_factor": 1e-6})
    synthetic_car(**{"engine.power_limit_W": 1.0})


def test_values_outside_the_typical_range_are_accepted_and_reported():
    car = synthetic_car(mass_kg=900.0)  # typical 150 .. 450 kg
    assert car["mass_kg"] == 900.0
    assert "outside the validated range" in schema.check_typical("mass_kg", 900.0)
    assert schema.check_value("mass_kg", 900.0) is None


def test_every_floor_lies_inside_its_limits_and_below_the_typical_range():
    for k in schema.KEYS + schema.OVERRIDE_KEYS:
        if k.floor is not None:
            assert k.reason and k.floor > k.low and (k.high is None or k.floor < k.high)
            assert k.typical is None or k.floor <= k.typical[0], k.key
        if k.typical is not None:
            assert schema.check_value(k.key, k.typical[0]) is None or k.typical[0] == k.low == 0.0, k.key
            assert schema.check_value(k.key, k.typical[1]) is None, k.key


def _vehicle_files():
    yield from sorted((ROOT / "vehicles").glob("*.toml"))
    yield from sorted(OPTIMUMLAP.rglob("*.OLVeh")) if OPTIMUMLAP.exists() else ()


@pytest.mark.parametrize("path", list(_vehicle_files()), ids=lambda p: p.name)
def test_bundled_and_reference_vehicles_stay_valid(path):
    car = qsslap.load_vehicle(path)
    p = car.params()
    assert math.isfinite(p.top_speed_mps) and p.top_speed_mps > 1.0
