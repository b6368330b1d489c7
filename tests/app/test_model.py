"""The app's logic without a browser: edits, per-field messages, results kept, TOML round trip."""

from __future__ import annotations

from pathlib import Path

import pytest

import qsslap
from qsslap.app import model
from qsslap.events import EVENTS

REPO = Path(__file__).resolve().parents[2]
RS8 = REPO / "vehicles" / "rs8.toml"


@pytest.fixture(scope="module")
def session():
    car, text = model.load_car(RS8)
    return model.Session({"RS8": car}, texts={"RS8": text})


def test_editor_fields_come_from_the_schema():
    fields = {f["key"]: f for f in model.editor_fields()}
    assert fields["mass_kg"]["unit"] == "kg" and fields["mass_kg"]["bounds"] == "> 0 and <= 10000"
    assert fields["engine.speed_rpm"]["kind"] == "array"
    assert "vehicle mass" in fields["mass_kg"]["description"]


def test_bad_mass_gives_the_field_message_and_keeps_results(session):
    before = session.comparison()["events"]
    out = session.edit({"mass_kg": "-5"})
    assert out == {"ok": False, "errors": {"mass_kg": "mass_kg: must be > 0, got -5"}}
    assert session.comparison()["events"] == before
    out = session.edit({"mass_kg": "abc"})
    assert out["errors"]["mass_kg"] == "mass_kg: must be a number, got 'abc'"


def test_non_increasing_rpm_table_names_the_table(session):
    rpm = list(session.working["engine.speed_rpm"])
    rpm[1] = rpm[0] - 1
    out = session.edit({"engine.speed_rpm": rpm})
    assert not out["ok"]
    assert out["errors"]["engine.speed_rpm"].startswith("engine.speed_rpm[2]: rpm table must be strictly increasing")


def test_edit_reruns_all_events_as_the_api(session):
    car = qsslap.load_vehicle(RS8)
    assert session.edit({"mass_kg": car["mass_kg"] + 20})["ok"]
    rows = {r["event"]: r for r in session.comparison()["events"]}
    heavier = car.replace({"mass_kg": car["mass_kg"] + 20})
    for e in EVENTS:
        assert rows[e]["working_s"] == qsslap.events.run_event(e, heavier).kpis["time_s"]
        assert rows[e]["baseline_s"] == qsslap.events.run_event(e, car).kpis["time_s"]
        assert rows[e]["delta_s"] > 0
    ov = session.comparison()["overlays"]["endurance"]
    assert len(ov["s_m"]) == len(ov["v_work_kmh"]) == len(ov["dt_s"]) <= model.CURVE_POINTS + 2
    session.reset()


def test_toml_round_trip_keeps_comments(tmp_path, session):
    assert session.edit({"mass_kg": 275.0, "drivetrain.gear_ratios": "2.7, 1.9, 1.5, 1.2, 0.95"})["ok"]
    text = session.toml()
    assert "# Table 1, with fuel and driver" in text
    path = tmp_path / "saved.toml"
    path.write_text(text)
    back = qsslap.load_vehicle(path)
    assert dict(back.values) == dict(session.working.values)
    session.reset()


def test_toml_without_original_and_electric(tmp_path):
    car = qsslap.load_vehicle(REPO / "vehicles" / "ev_example.toml")
    path = tmp_path / "ev.toml"
    path.write_text(model.vehicle_toml(car))
    assert dict(qsslap.load_vehicle(path).values) == dict(car.values)


def test_report_names_the_changed_parameter(session):
    assert session.edit({"mass_kg": 265.0})["ok"]
    page = model.report_html(session)
    assert "<code>mass_kg</code>" in page and "endurance" in page
    session.reset()
