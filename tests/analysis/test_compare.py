"""qsslap compare: every row present, JSON parses, one input moves only the rows it should."""

from __future__ import annotations

import json

import pytest

import qsslap
from qsslap import cli
from qsslap.analysis.compare import EVENT_ROWS, TOP_SPEED_ROWS, VEHICLE_ROWS, compare, format_tables, vehicle_section
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"
RS9 = ROOT / "vehicles" / "rs9.toml"
EVENTS = ["acceleration", "skidpad"]


@pytest.fixture(scope="module")
def data():
    cars = [qsslap.load_vehicle(RS8), qsslap.load_vehicle(RS9)]
    return compare(cars, EVENTS, compat="optimumlap")  # shares the compiled solver with test_validation


def test_every_row_is_printed(data):
    text = format_tables(data)
    for _, label, *_ in VEHICLE_ROWS:
        assert label in text
    for _, label in TOP_SPEED_ROWS:
        assert label in text
    for i in range(4):
        assert f"gear {i + 1}-{i + 2} (crossover)" in text
    for e in EVENTS:
        assert f"Event: {e}" in text
    section = text.split("Event: skidpad")[1]
    for key, label, *_ in EVENT_ROWS:
        assert label in section, key
    assert "RS8" in text and "RS9" in text


def test_cli_json_parses_and_is_si(monkeypatch, capsys):
    code = cli.main(["compare", str(RS8), str(RS9), "--events", "skidpad", "--start", "skidpad=rolling", "--compat",
                     "optimumlap", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["name"] for c in out["vehicles"]] == ["RS8", "RS9"]
    car = out["vehicles"][0]
    assert car["vehicle_kpis"]["downforce_100kph_N"] == pytest.approx(1456, rel=0.01)
    assert car["events"]["skidpad"]["gear_engaged"] == 2
    assert set(car["top_speeds_mps"]) == {k for k, _ in TOP_SPEED_ROWS}


@pytest.mark.parametrize("argv", [["--start", "skidpad=flying"], ["--track", "skidpad"], ["--events", "drag"]])
def test_cli_bad_input_exits_2(monkeypatch, capsys, argv):
    assert cli.main(["compare", str(RS8), *argv]) == 2
    assert "qsslap: error" in capsys.readouterr().err


def _changed(a, b):
    out = set()
    for k, v in a["vehicle_kpis"].items():
        if v != pytest.approx(b["vehicle_kpis"][k], rel=1e-9, nan_ok=True):
            out.add(k)
    for k, v in a["top_speeds_mps"].items():
        if v != pytest.approx(b["top_speeds_mps"][k], rel=1e-9):
            out.add(f"top:{k}")
    if a["shift_speeds_mps"]["crossover"] != pytest.approx(b["shift_speeds_mps"]["crossover"], rel=1e-12):
        out.add("shift")
    return out


def test_lift_coefficient_moves_only_downforce_rows():
    car = qsslap.load_vehicle(RS8)
    a = vehicle_section(car)
    b = vehicle_section(car.replace({"aero.lift_coefficient": 3.5}))
    changed = _changed(a, b)
    assert "shift" not in changed
    for k in ("top:none", "top:rolling", "top:aero", "top:rolling_aero_no_downforce", "top_speed_rev_limit_mps",
              "drag_100kph_N"):
        assert k not in changed
    for k in ("top:rolling_aero", "top_speed_mps", "downforce_100kph_N", "drag_rolling_100kph_N",
              "traction_limit_force_N", "braking_distance_100_0kph_exact_m"):
        assert k in changed


def test_drag_coefficient_moves_only_drag_rows():
    car = qsslap.load_vehicle(RS8)
    a = vehicle_section(car)
    b = vehicle_section(car.replace({"aero.drag_coefficient": 2.0}))
    changed = _changed(a, b)
    for k in ("shift", "top:none", "top:rolling", "top_speed_rev_limit_mps", "downforce_100kph_N",
              "traction_limit_force_N", "traction_limit_speed_mps"):
        assert k not in changed
    for k in ("top:aero", "top:rolling_aero", "drag_100kph_N", "drag_rolling_100kph_N",
              "braking_distance_100_0kph_exact_m"):
        assert k in changed


def test_final_drive_moves_engine_rows_not_aero_rows():
    car = qsslap.load_vehicle(RS8)
    a = vehicle_section(car)
    b = vehicle_section(car.replace({"drivetrain.final_drive_ratio": 8.0}))
    changed = _changed(a, b)
    assert {"shift", "top:none", "top_speed_rev_limit_mps"} <= changed
    for k in ("downforce_100kph_N", "drag_100kph_N", "drag_rolling_100kph_N", "braking_distance_100_0kph_exact_m",
              "braking_distance_100_0kph_euler_m"):
        assert k not in changed


def test_cli_plots_the_vehicle_figures_once_and_each_event_once(tmp_path, capsys, monkeypatch):
    """What ``compare --plots`` asks :mod:`qsslap.present.plots` for, without drawing (the files: below,
    integration)."""
    from qsslap.present import plots

    calls = []
    monkeypatch.setattr(plots, "write_vehicle_plots",
                        lambda cars, d, labels, **kw: calls.append(("vehicle", len(cars), labels)) or [])
    monkeypatch.setattr(plots, "write_plots", lambda results, d, **kw: calls.append(
        (kw["prefix"], kw["vehicle_figures"], [n for n, _, _ in plots.event_figures(results, kw["labels"],
                                                                                    kw["vehicles"])])) or [])
    out = tmp_path / "plots"
    assert cli.main(["compare", str(RS8), str(RS9), "--events", "acceleration,skidpad", "--plots", str(out)]) == 0
    assert calls == [("vehicle", 2, ["RS8", "RS9"]),  # the vehicle figures once, not per event
                     ("acceleration_", False, ["speed", "delta_time", "traces"]),  # no ay plots
                     # the skid pad: no maps of one colour (constant speed), one radius
                     ("skidpad_", False, ["speed", "delta_time", "traces", "gg"])]


@pytest.mark.integration
def test_cli_plots_once_per_car_set_and_per_event(tmp_path, capsys):
    """The files themselves (~3 s of figures)."""
    out = tmp_path / "plots"
    assert cli.main(["compare", str(RS8), str(RS9), "--events", "acceleration,skidpad", "--plots", str(out)]) == 0
    stems = sorted({p.stem for p in out.iterdir()})
    assert len(list(out.iterdir())) == 2 * len(stems)  # PNG and SVG of each
    assert stems == sorted(["engine", "tractive_force",  # the vehicle figures once, not per event
                            "acceleration_speed", "acceleration_delta_time", "acceleration_traces",  # no ay plots
                            # the skid pad: no maps of one colour (constant speed), one radius
                            "skidpad_speed", "skidpad_delta_time", "skidpad_traces", "skidpad_gg"])
