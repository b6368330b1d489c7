"""Vehicle values: the readers (TOML, .OLVeh) and Vehicle.replace enforce the schema's hard limits (low,
floor, high) and the orders of the tables, each refusal one line naming the file and the key, before any
work; the typical ranges only warn; every bundled and reference vehicle stays valid."""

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
    ({"mass_kg": 1e-300}, "mass_kg", (">= 1",)),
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
def test_a_bad_engine_kind_is_one_short_line_naming_it(changes, field):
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


# ----------------------------------------------------------------------------- sizes: refused before any work

def _no_value_checked(monkeypatch, key):
    """Fail if any element of the array ``key`` is checked (the length must be refused first)."""
    from qsslap_vehicle import vehicle as vmod

    real = vmod._number

    def number(source, name, val, spec):
        assert not name.startswith(f"{key}["), f"{name} was checked before the length was refused"
        return real(source, name, val, spec)

    monkeypatch.setattr(vmod, "_number", number)


@pytest.mark.parametrize(("changes", "field", "limit"), [
    ({"engine.speed_rpm": [float(i) for i in range(1, 2_000_001)], "engine.torque_Nm": [40.0] * 2_000_000},
     "engine.speed_rpm", "10,000"),
    ({"engine.speed_rpm": [float(i) for i in range(1, 10_002)], "engine.torque_Nm": [40.0] * 10_001},
     "engine.speed_rpm", "10,000"),
    ({"drivetrain.gear_ratios": [100.0 - i for i in range(21)]}, "drivetrain.gear_ratios", "20"),
])
def test_an_array_beyond_its_limit_is_refused_before_its_values_are_read(monkeypatch, changes, field, limit):
    """A 2e6-value table was refused only after ~45 s of work (the up-shift speeds scan it per gear)."""
    from qsslap_vehicle.vehicle import MAX_ARRAY_VALUES

    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    _no_value_checked(monkeypatch, field)
    msg = _refused(lambda: car.replace(changes), field, "values, more than the limit of", limit)
    assert f"{len(changes[field]):,} values" in msg
    assert MAX_ARRAY_VALUES[field] == int(limit.replace(",", ""))


def test_the_largest_tables_allowed_make_a_vehicle(tmp_path):
    from qsslap_vehicle.errors import MAX_TOML_FILE_BYTES
    from qsslap_vehicle.vehicle import MAX_GEARS, MAX_TABLE_POINTS

    rpm = ", ".join(repr(1000.0 + 1.9 * i) for i in range(MAX_TABLE_POINTS))
    torque = ", ".join(repr(40.0 + 1e-9 * i) for i in range(MAX_TABLE_POINTS))
    text = RS8_TEXT.split("speed_rpm = ")[0] + f"speed_rpm = [{rpm}]\ntorque_Nm = [{torque}]\n"
    text = text.replace("gear_ratios = [2.62840, 1.88738, 1.46602, 1.15164, 0.95000]",
                        "gear_ratios = [" + ", ".join(str(3.0 - 0.1 * i) for i in range(MAX_GEARS)) + "]")
    text = text.replace("rev_limit_rpm = 11500.0", "rev_limit_rpm = 19000.0")
    path = tmp_path / "largest.toml"
    path.write_text(text)
    assert path.stat().st_size < MAX_TOML_FILE_BYTES
    car = qsslap.load_vehicle(path)
    assert len(car["engine.torque_Nm"]) == MAX_TABLE_POINTS and len(car["drivetrain.gear_ratios"]) == MAX_GEARS
    assert len(car.params().shift_speeds_mps) == MAX_GEARS - 1


def test_a_vehicle_file_beyond_the_size_limit_is_refused_before_it_is_parsed(tmp_path, monkeypatch):
    import tomllib

    from qsslap_vehicle.errors import MAX_TOML_FILE_BYTES

    def parse(*args, **kw):
        raise AssertionError("parsed")

    monkeypatch.setattr(tomllib, "loads", parse)
    path = tmp_path / "big.toml"
    path.write_text(RS8_TEXT + "# " + "x" * MAX_TOML_FILE_BYTES + "\n")
    _refused(lambda: qsslap.load_vehicle(path), str(path), "more than the limit of", f"{MAX_TOML_FILE_BYTES:,} bytes")


@pytest.mark.parametrize(("extra", "words"), [
    ("a = " + "[" * 100_000 + "]" * 100_000, ("nested too deeply",)),  # was RecursionError
    ("a = " + "{b = " * 100_000 + "1" + "}" * 100_000, ("nested too deeply",)),  # was RecursionError
    ("a" + ".a" * 100_000 + " = 1", ("line 2", "nested more than 16 levels")),  # was ~40 GB of memory
    ("[" + "a." * 100_000 + "a]\nx = 1", ("line 2", "nested more than 16 levels")),
    ('"a"' + '."a"' * 100_000 + " = 1", ("line 2", "nested more than 16 levels")),
])
def test_toml_nested_too_deeply_is_one_line_naming_the_file(tmp_path, extra, words):
    path = tmp_path / "deep.toml"
    path.write_text('name = "deep"\n' + extra + "\n")
    _refused(lambda: qsslap.load_vehicle(path), str(path), *words)


def test_keys_up_to_the_depth_limit_are_read_as_toml():
    from qsslap_vehicle.errors import MAX_TOML_KEY_DEPTH, parse_toml

    key = ".".join(["a"] * (MAX_TOML_KEY_DEPTH + 1))  # MAX_TOML_KEY_DEPTH dots
    doc = parse_toml("<t>", f'{key} = 1\nv = [1.5, 2.5e3, "a.b.c.d.e.f.g.h.i.j.k.l.m.n.o.p.q.r"]\n')
    assert doc["v"][1] == 2500.0
    with pytest.raises(InputError, match="<t>: line 1: a key or table name nested"):
        parse_toml("<t>", f"{key}.a = 1\n")


@pytest.mark.parametrize("name", ["RS8\x00", "a\r\nb", "x" * 256])
def test_a_name_with_control_characters_or_too_long_is_refused(tmp_path, name):
    import tomlkit

    src = (ROOT / "vehicles" / "rs8.toml").read_text(encoding="utf-8")
    doc = tomlkit.parse(src)
    doc["name"] = name
    path = tmp_path / "car.toml"
    path.write_text(tomlkit.dumps(doc), encoding="utf-8")
    with pytest.raises(InputError, match="name: must be printable text"):
        qsslap.load_vehicle(path)
