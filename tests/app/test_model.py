"""The app's logic without a browser: edits, per-field messages, results kept, TOML round trip."""

from __future__ import annotations

from pathlib import Path

import pytest

import qsslap
from qsslap.app import model
from qsslap.simulation.events import EVENTS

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
        assert rows[e]["working_s"] == qsslap.simulation.events.run_event(e, heavier).kpis["time_s"]
        assert rows[e]["baseline_s"] == qsslap.simulation.events.run_event(e, car).kpis["time_s"]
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


@pytest.mark.requires_shared
def test_olveh_baseline_behaves_as_the_command_line(tmp_path):
    from tests.helpers import shared_path

    path = shared_path("reference", "optimumlap", "raw", "FSAE Aero.OLVeh")
    car, text = model.load_car(path)
    assert text is None
    s = model.Session({path.name: car})
    rows = {r["event"]: r for r in s.comparison()["events"]}
    for e in EVENTS:  # the car as loaded, its stored shift speeds and top speed kept, as `qsslap event`
        assert rows[e]["baseline_s"] == qsslap.simulation.events.run_event(e, qsslap.load_vehicle(path)).kpis["time_s"]
    assert s.edit({"mass_kg": car["mass_kg"] + 10})["ok"]
    out = tmp_path / "aero.toml"
    out.write_text(s.toml())
    assert dict(qsslap.load_vehicle(out).values) == dict(s.working.values)


def test_points_warnings_and_track_choice():
    from qsslap.analysis.points import load_competition

    car, text = model.load_car(RS8)
    s = model.Session({"RS8": car}, texts={"RS8": text}, competition=load_competition(REPO / "examples" /
                                                                                       "competition.toml"))
    comp = s.comparison()
    assert comp["points"]["baseline"] == comp["points"]["working"] > 0
    assert {"points_at_cap", "track_not_competition"} <= {w["code"] for w in comp["warnings"]}
    assert all("working_points" in r for r in comp["events"])
    track = qsslap.load_track(REPO / "tracks" / "endurance.csv")
    s.set_track("endurance", track)
    rows = {r["event"]: r for r in s.comparison()["events"]}
    assert rows["endurance"]["baseline_s"] == qsslap.simulation.events.run_event("endurance", car, track).kpis["time_s"]
    with pytest.raises(qsslap.InputError):
        s.set_track("drag race", track)
    assert s.edit({"mass_kg": 600.0})["ok"]
    assert "mass_kg" in s.comparison()["typical"]  # outside the validated range: a warning beside the field


def test_overrides_as_an_olveh_has_them_are_kept_and_saved(tmp_path):
    car = qsslap.load_vehicle(RS8).replace({"top_speed_mps": 30.0, "drivetrain.shift_speeds_mps": (12, 17, 22, 27)})
    s = model.Session({"ol": car})
    rows = {r["event"]: r for r in s.comparison()["events"]}
    assert rows["endurance"]["baseline_s"] == qsslap.simulation.events.run_event("endurance", car).kpis["time_s"]
    out = tmp_path / "ol.toml"
    out.write_text(s.toml())
    assert dict(qsslap.load_vehicle(out).values) == dict(car.values)
