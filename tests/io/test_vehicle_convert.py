"""``qsslap vehicle convert``: OptimumLap .OLVeh <-> commented qsslap TOML.

References from outside the code: the raw OptimumLap files (byte for byte) and OptimumLap's own
CSV export of FSAE No Aero on Nebraska 2012.  The files are made at test time, in tmp_path.
"""

from __future__ import annotations

import re
import tomllib

import numpy as np
import pytest

import qsslap
from qsslap.cli import main
from qsslap.io import vehicle_files as vf
from qsslap_vehicle.schema import KEYS
from tests.helpers import ROOT, SHARED, shared_path

RAW = ("reference", "optimumlap", "raw")
OLVEH_NAMES = ("2013", "FSAE Aero", "FSAE No Aero EV - Emrax - 200V", "FSAE No Aero")


def assert_same_params(a, b):
    pa, pb = a.params(), b.params()
    for name in pa._fields:
        assert np.array_equal(np.asarray(getattr(pa, name)), np.asarray(getattr(pb, name))), name


def in_si(vehicle) -> dict:
    """A car's values with the rpm keys as the rad/s the physics uses."""
    from qsslap_vehicle.schema import BY_NAME
    from qsslap_vehicle.units import RPM_TO_RADPS

    def si(key, val):
        if key not in BY_NAME or BY_NAME[key].unit != "rpm":
            return val
        return tuple(x * RPM_TO_RADPS for x in val) if isinstance(val, (list, tuple)) else val * RPM_TO_RADPS

    return {key: si(key, val) for key, val in vehicle.values.items()}


@pytest.mark.requires_shared
@pytest.mark.parametrize("name", OLVEH_NAMES)
def test_olveh_to_toml_to_olveh_byte_for_byte(name, tmp_path):
    src = shared_path(*RAW, f"{name}.OLVeh")
    toml_path = tmp_path / f"{name}.toml"
    vf.convert(src, toml_path)
    # the TOML reads as the same car: the same parameter record, engine.electric included
    original, converted = qsslap.load_vehicle(src), qsslap.load_vehicle(toml_path)
    assert_same_params(original, converted)
    assert in_si(converted) == in_si(original)  # an rpm written as its clean decimal: the same rad/s
    assert converted.values["engine.electric"] == original.values["engine.electric"]
    assert converted.name == original.name
    assert_same_params(original.without_overrides(), converted.without_overrides())
    # ... and writes back the original file exactly, SHA-1 trailer included
    back = tmp_path / f"{name}.OLVeh"
    res = vf.convert(toml_path, back)
    assert back.read_bytes() == src.read_bytes()
    assert res["not_carried"] == []
    # ... with clean numbers where a clean decimal is the same SI value (no 5500.000000000001)
    text = toml_path.read_text(encoding="utf-8")
    speeds = re.search(r"(?m)^speed_rpm = \[([^\]]*)\]", text)[1].split(",")
    assert sum(len(x.strip()) > 12 for x in speeds) <= len(speeds) // 5, speeds


def test_every_raw_olveh_is_covered():
    raw = SHARED.joinpath(*RAW)
    if not raw.is_dir():
        pytest.skip(f"{raw} is absent (../shared holds the third-party reference data)")
    assert sorted(p.stem for p in raw.glob("*.OLVeh")) == sorted(OLVEH_NAMES)


@pytest.mark.requires_shared
def test_converted_toml_is_documented(tmp_path):
    out = tmp_path / "car.toml"
    vf.convert(shared_path(*RAW, "2013.OLVeh"), out)
    text = out.read_text(encoding="utf-8")
    doc = tomllib.loads(text)
    for k in KEYS:
        leaf = "kind" if k.key == "engine.electric" else k.key.rpartition(".")[2]
        line = next(ln for ln in text.splitlines() if ln.startswith(f"{leaf} = "))
        assert "#" in line and (k.unit == "1" or f"[{k.unit}]" in line), line
    assert set(doc["optimumlap"]) == {"shift_speeds_mps", "top_speed_mps", "file"}
    # OptimumLap's "not set" thermal efficiency (0) reads as the default, and is carried exactly
    assert doc["engine"]["thermal_efficiency"] == 0.3
    assert doc["optimumlap"]["file"]["exact"]["engineefficiency"] == {"raw": 0.0, "value": 0.3}
    # OptimumLap's computed vehicle KPIs, which qsslap does not model, are carried as stored
    assert "accelerationtimefordistance" in doc["optimumlap"]["file"]["values"]


@pytest.mark.requires_shared
def test_compat_lap_from_converted_toml_equals_the_export(tmp_path):
    from tests.solver.test_optimumlap_export import read_export

    out = tmp_path / "no_aero.toml"
    vf.convert(shared_path(*RAW, "FSAE No Aero.OLVeh"), out)
    car = qsslap.load_vehicle(out)
    track = qsslap.load_track(shared_path(*RAW, "FSAE Endurance Nebraska 2012.OLTra"))
    res = qsslap.simulate(car, track, ds=0.25, compat="optimumlap")
    kpis, nodes = read_export()
    assert len(res.channels) == len(nodes)
    assert np.max(np.abs(res.channels["v_mps"].to_numpy() - nodes["speed"].to_numpy() / 3.6)) < 1e-6
    assert abs(res.lap_time - kpis["Lap time [s]"]) < 1e-5
    # and the default numerics as the .OLVeh's (stored shift speeds not used)
    direct = qsslap.simulate(qsslap.load_vehicle(shared_path(*RAW, "FSAE No Aero.OLVeh")), track)
    assert qsslap.simulate(car, track).lap_time == direct.lap_time


@pytest.mark.parametrize("name", ["rs8", "rs9", "ev_example"])
def test_bundled_toml_to_olveh_to_toml(name, tmp_path):
    src = ROOT / "vehicles" / f"{name}.toml"
    olveh = tmp_path / f"{name}.OLVeh"
    res = vf.convert(src, olveh)
    back = tmp_path / f"{name}.toml"
    vf.convert(olveh, back)
    a, b = qsslap.load_vehicle(src), qsslap.load_vehicle(back)
    for key, val in a.values.items():
        if key in res["not_carried"]:
            continue
        np.testing.assert_allclose(np.asarray(b.values[key]), np.asarray(val), rtol=1e-12, atol=0, err_msg=key)
    # what an .OLVeh has no record for is said, not silently dropped
    expected = {"engine.fuel_density_kgpl", "engine.fuel_co2_kgpl"} if name != "ev_example" else {
        "engine.power_limit_W", "engine.motor_efficiency", "battery.energy_kWh", "regen.efficiency",
        "regen.power_limit_W"}
    assert expected <= set(res["not_carried"])
    # the fresh .OLVeh stores qsslap's computed shift speeds and top speed, as OptimumLap does
    np.testing.assert_allclose(b.params().shift_speeds_mps, a.params().shift_speeds_mps, rtol=1e-12)


def test_optimumlap_table_is_read_as_the_overrides(tmp_path):
    text = (ROOT / "vehicles" / "rs8.toml").read_text(encoding="utf-8")
    path = tmp_path / "car.toml"
    path.write_text(text + "\n[optimumlap]\nshift_speeds_mps = [12.0, 17.0, 22.0, 27.0]\ntop_speed_mps = 36.0\n"
                    "[optimumlap.file]\nheader = []\n", encoding="utf-8")
    car = qsslap.load_vehicle(path)
    assert car.values["drivetrain.shift_speeds_mps"] == (12.0, 17.0, 22.0, 27.0)
    assert car.values["top_speed_mps"] == 36.0
    bad = tmp_path / "bad.toml"
    bad.write_text(text + "\n[optimumlap]\nshift_speed = 3\n", encoding="utf-8")
    with pytest.raises(qsslap.InputError, match=r"optimumlap\.shift_speed: unknown key"):
        qsslap.load_vehicle(bad)
    twice = tmp_path / "twice.toml"
    twice.write_text(text.replace("\nmass_kg =", "\ntop_speed_mps = 31.0\nmass_kg =", 1)
                     + "\n[optimumlap]\ntop_speed_mps = 30.0\n", encoding="utf-8")
    with pytest.raises(qsslap.InputError, match=r"optimumlap\.top_speed_mps: given twice"):
        qsslap.load_vehicle(twice)


def test_update_vehicle_file_keeps_comments(tmp_path):
    out = tmp_path / "calibrated.toml"
    vf.update_vehicle_file(ROOT / "vehicles" / "rs8.toml", out, {"scaling.grip_factor": 0.95, "mass_kg": 260.0})
    text = out.read_text(encoding="utf-8")
    assert "# Table 1, with fuel and driver" in text and "estimated" in text.lower()
    car = qsslap.load_vehicle(out)
    assert car["scaling.grip_factor"] == 0.95 and car["mass_kg"] == 260.0
    with pytest.raises(qsslap.ArgumentError, match="is the input file"):
        vf.update_vehicle_file(out, out, {"mass_kg": 1.0})


def test_cli_convert_and_show(tmp_path, capsys):
    out = tmp_path / "rs8.OLVeh"
    assert main(["vehicle", "convert", str(ROOT / "vehicles" / "rs8.toml"), "-o", str(out)]) == 0
    assert "fuel_co2_kgpl" in capsys.readouterr().out
    assert qsslap.load_vehicle(out).name == "RS8"
    assert main(["vehicle", "convert", str(out), "-o", str(out)]) == 2
    assert capsys.readouterr().err.startswith("qsslap: error: --output:")
    assert main(["vehicle", "show", str(ROOT / "vehicles" / "rs8.toml")]) == 0
    text = capsys.readouterr().out
    assert "time_0_100kph_euler [s]" in text and "mass_kg" in text and "shift_speeds_crossover [km/h]" in text
    assert main(["vehicle", "show", str(ROOT / "vehicles" / "missing.toml")]) == 2


@pytest.mark.requires_shared
def test_changed_car_gets_its_computed_records_afresh(tmp_path):
    from qsslap.io import olveh

    src = shared_path(*RAW, "FSAE No Aero.OLVeh")
    toml_path, changed = tmp_path / "car.toml", tmp_path / "changed.toml"
    vf.convert(src, toml_path)
    vf.update_vehicle_file(toml_path, changed, {"scaling.power_factor": 1.1})
    out = tmp_path / "changed.OLVeh"
    vf.convert(changed, out)
    rec = {r.key: r.value for r in olveh.parse(out).records()}
    raw = {r.key: r.value for r in olveh.parse(src).records()}
    fresh = vf.computed_outputs(qsslap.load_vehicle(changed))
    assert rec["powerfactor"] == 1.1
    assert rec["accelerationtimefordistance"] == fresh["accelerationtimefordistance"]
    assert rec["accelerationtimefordistance"] != raw["accelerationtimefordistance"]
    assert rec["shiftSpeed1to2"] == raw["shiftSpeed1to2"]  # the [optimumlap] shift speeds as the TOML says
    assert rec["rpmdata"] == raw["rpmdata"]  # unchanged inputs still exact


def test_a_converted_file_is_named_after_its_destination_never_a_temporary(tmp_path, capsys):
    """A car with no name converted to .OLVeh: the car read back is the destination's (its name is the file's
    stem, as for any .OLVeh without one), and nothing printed names a temporary file."""
    from qsslap.io import outputs

    src = tmp_path / "nameless.toml"
    src.write_text((ROOT / "vehicles" / "rs8.toml").read_text(encoding="utf-8").replace('name = "RS8"', 'name = ""'))
    out = tmp_path / "e.OLVeh"
    res = vf.convert(src, out)
    assert res["vehicle"].name == "e" and res["vehicle"].source == str(out)
    out.unlink()
    assert main(["vehicle", "convert", str(src), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"-> {out} (e)" in printed and ".check" not in printed and outputs.TMP_MARK not in printed


@pytest.mark.parametrize("kind, reader", [(".OLVeh", "read_olveh"), (".toml", "read_toml")])
def test_a_written_file_that_does_not_read_back_names_the_destination(tmp_path, capsys, monkeypatch, kind, reader):
    """The output is read back from the writer's temporary before it replaces anything: a failure there names
    the user's destination, never the temporary, and leaves nothing behind."""
    from qsslap.io import outputs
    from qsslap_vehicle.errors import InputError

    src = ROOT / "vehicles" / "rs8.toml"
    if kind == ".toml":
        src = tmp_path / "rs8.OLVeh"
        vf.convert(ROOT / "vehicles" / "rs8.toml", src)
    real = getattr(vf, reader)

    def refuse_written(path):
        if outputs.TMP_MARK in str(path):
            raise InputError(path, "records", f"cannot read {path} back")
        return real(path)

    monkeypatch.setattr(vf, reader, refuse_written)
    out = tmp_path / f"out{kind}"
    out.write_bytes(b"old")
    assert main(["vehicle", "convert", str(src), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"qsslap: error: {out}: records: cannot read {out} back\n"
    assert out.read_bytes() == b"old"
    assert not [p for p in tmp_path.iterdir() if outputs.is_temporary(p.name)]


def test_an_existing_vehicle_file_is_replaced_only_with_overwrite(tmp_path, capsys):
    from qsslap_vehicle.errors import InputError

    out = tmp_path / "rs8.OLVeh"
    out.write_bytes(b"old")
    with pytest.raises(InputError, match="overwrite=True"):
        vf.convert(ROOT / "vehicles" / "rs8.toml", out)
    calibrated = tmp_path / "c.toml"
    calibrated.write_text("old")
    with pytest.raises(InputError, match="overwrite=True"):
        vf.update_vehicle_file(ROOT / "vehicles" / "rs8.toml", calibrated, {"mass_kg": 260.0})
    assert out.read_bytes() == b"old" and calibrated.read_text() == "old"
    vf.convert(ROOT / "vehicles" / "rs8.toml", out, overwrite=True)
    assert qsslap.load_vehicle(out).name == "RS8"
    assert main(["vehicle", "convert", str(ROOT / "vehicles" / "rs8.toml"), "-o", str(out)]) == 0  # the CLI replaces
