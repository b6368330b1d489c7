"""The load-transfer model outside the physics: files, vehicle show, convert to .OLVeh, the OptimumLap numerics."""

from __future__ import annotations

import pytest

import qsslap
from qsslap.io.vehicle_files import convert, vehicle_document, write_document
from qsslap_vehicle.errors import ArgumentError
from tests.helpers import ROOT, run_cli

LT_CHANGES = {"model": "load_transfer", "chassis.cg_height_m": 0.3, "chassis.front_weight_fraction": 0.47,
              "drivetrain.layout": "AWD", "brakes.bias_front": 0.6}


@pytest.fixture
def lt_file(tmp_path):
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml").replace(LT_CHANGES)
    path = tmp_path / "rs8_lt.toml"
    write_document(vehicle_document(car), path)
    return car, path


def test_written_file_names_the_model_and_layout_and_reads_back(lt_file):
    car, path = lt_file
    text = path.read_text()
    assert 'model = "load_transfer"' in text and 'layout = "AWD"' in text
    assert qsslap.load_vehicle(path).values == car.values


def test_optimumlap_numerics_refuse_the_load_transfer_model(lt_file):
    car, _ = lt_file
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    with pytest.raises(ArgumentError, match="compat: the OptimumLap numerics are point-mass only"):
        qsslap.simulate(car, track, compat="optimumlap")


def test_cli_compat_refusal_is_one_line_with_status_2(capsys, lt_file):
    _, path = lt_file
    code, out, err = run_cli(capsys, "event", "skidpad", path, "--compat", "optimumlap")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "point-mass only" in err, err


def test_convert_to_olveh_names_the_load_transfer_keys_as_dropped(capsys, lt_file, tmp_path):
    _, path = lt_file
    res = convert(path, tmp_path / "out.OLVeh")
    assert {"model", "chassis.cg_height_m", "chassis.front_weight_fraction", "chassis.lltd_front",
            "drivetrain.layout", "brakes.bias_front"} <= set(res["not_carried"])
    code, out, err = run_cli(capsys, "vehicle", "convert", path, "-o", tmp_path / "again.OLVeh")
    assert code == 0 and 'has no field for model = "load_transfer" (read back as "point_mass")' in out, out + err
    assert 'drivetrain.layout = "AWD" (read back as "RWD")' in out and "chassis.cg_height_m = 0.3" in out, out


def test_vehicle_show_lists_the_model_and_its_keys(capsys, lt_file):
    _, path = lt_file
    code, out, _ = run_cli(capsys, "vehicle", "show", path)
    assert code == 0
    assert "load_transfer" in out and "chassis.cg_height_m" in out and "AWD" in out
    assert "driven_weight_fraction" not in out  # the point mass's own key: not this car's
    code, out, _ = run_cli(capsys, "vehicle", "show", ROOT / "vehicles" / "rs8.toml")
    assert "point_mass" in out and "chassis.cg_height_m" not in out
