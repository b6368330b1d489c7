"""Sensitivities against closed forms: the steady skid pad of a car without aero."""

from __future__ import annotations

import math

import pytest

import qsslap
from qsslap import InputError
from qsslap.sweeps.sensitivity import format_study, plot_lines, plot_map, sensitivities, study_targets
from tests.helpers import ROOT, synthetic_car


@pytest.fixture(scope="module")
def study():
    car = synthetic_car()
    return car, sensitivities(car, study_targets(["skidpad"]), ["tyre.mu_lat", "mass_kg", "tyre.mu_long"])


def test_skidpad_closed_forms(study):
    car, st = study
    rows = {s.key: s for s in st.rows}
    t = rows["tyre.mu_lat"].time_s
    mu = car["tyre.mu_lat"]
    # t = 2 pi R / sqrt(mu g R): t ~ mu^-1/2, so dt/dmu = -t / (2 mu)
    assert rows["tyre.mu_lat"].dt_dx == pytest.approx(-t / (2 * mu), rel=0.01)
    assert rows["tyre.mu_lat"].dt_pct == pytest.approx(-t / (2 * mu) * 0.01 * mu, rel=0.01)
    # no aero, no load sensitivity: the corner limit does not depend on the mass (t ~ m^0)
    assert abs(rows["mass_kg"].dt_dx) * car["mass_kg"] < 1e-3 * t * 0.01
    assert abs(rows["tyre.mu_long"].dt_dx) < 1e-9
    assert st.rows[0].key == "tyre.mu_lat"  # ranked first
    assert rows["tyre.mu_lat"].check < 1e-3  # half step agrees
    assert rows["tyre.mu_lat"].dx == pytest.approx(1e-3 * mu)
    text = format_study(st)
    assert "step h = 0.001" in text and "tyre.mu_lat" in text


def test_zero_baseline_uses_absolute_forward_step():
    car = synthetic_car()
    st = sensitivities(car, study_targets(["skidpad"]), ["aero.drag_coefficient"])
    s = st.rows[0]
    assert s.scheme == "forward" and s.dx == 1e-3 and abs(s.dt_dx) < 1e-9  # no drag effect at corner speed


def test_points_sensitivity_with_competition(tmp_path):
    comp = tmp_path / "comp.toml"
    comp.write_text("[fastest]\nskidpad_s = 4.5\n")
    car = synthetic_car()
    st = sensitivities(car, study_targets(["skidpad"], competition=str(comp)), ["tyre.mu_lat"])
    s = st.rows[0]
    assert s.dp_dx > 0 and not math.isnan(s.points)
    # chain rule against the points formula's slope, by a finite difference of the score itself
    from qsslap.analysis import points

    h = 1e-6
    slope = (points.skidpad_score(s.time_s + h, 4.5) - points.skidpad_score(s.time_s - h, 4.5)) / (2 * h)
    assert s.dp_dx == pytest.approx(slope * s.dt_dx, rel=0.01)


def test_two_events_and_plots(tmp_path):
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    targets = study_targets(["acceleration", "skidpad"])
    st = sensitivities(car, targets, ["mass_kg", "aero.lift_coefficient"])
    assert {s.event for s in st.rows} == {"acceleration", "skidpad"}  # no sum of seconds across events
    acc = next(s for s in st.rows if s.event == "acceleration" and s.key == "mass_kg")
    assert acc.dt_dx > 0  # heavier is slower off the line
    files = plot_lines(car, targets, ["mass_kg"], tmp_path, n=5)
    assert files[0].read_bytes()[:4] == b"\x89PNG"
    p = plot_map(car, "skidpad", targets["skidpad"], "mass_kg", "aero.lift_coefficient", tmp_path / "m.png", n=4)
    assert p.read_bytes()[:4] == b"\x89PNG"


def test_an_unknown_parameter_event_or_step_is_an_input_error():
    car = synthetic_car()
    with pytest.raises(InputError):
        sensitivities(car, study_targets(["skidpad"]), ["nope"])
    with pytest.raises(InputError):
        study_targets(["drag_race"])
    with pytest.raises(InputError):
        sensitivities(car, study_targets(["skidpad"]), ["mass_kg"], step=0.7)


def test_capped_points_rank_by_time():
    """RS8 beats examples/competition.toml's fastest endurance: the points sit at the cap, every
    points derivative is 0, and the study ranks by time (tyre.mu_lat first, as the time derivatives do)."""
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    targets = study_targets(["endurance"], competition=str(ROOT / "examples" / "competition.toml"))
    st = sensitivities(car, targets, ["mass_kg", "tyre.mu_lat", "aero.drag_coefficient"])
    assert st.capped == ["endurance"] and st.ranked_by["endurance"] == "time"
    assert all(s.dp_dx == 0 for s in st.rows)
    assert st.rows[0].key == "tyre.mu_lat"
    assert any("cap" in n for n in st.notes)
    assert "ranked by time (points at the cap)" in format_study(st)


def test_per_percent_at_zero_baseline_is_null_in_json():
    import json

    from qsslap.cli.format import to_json
    from qsslap.sweeps.sensitivity import to_records

    car = synthetic_car()  # aero.lift_coefficient = 0: a per-1 % effect is undefined there
    st = sensitivities(car, study_targets(["skidpad"]), ["aero.lift_coefficient", "mass_kg"])
    zero = next(s for s in st.rows if s.key == "aero.lift_coefficient")
    assert zero.x0 == 0.0 and math.isnan(zero.dt_pct) and math.isfinite(zero.dt_dx)
    doc = json.loads(to_json({"rows": to_records(st)}), parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
    row = next(r for r in doc["rows"] if r["key"] == "aero.lift_coefficient")
    assert row["dt_pct"] is None and row["dt_dx"] is not None
    assert st.rows[0].key == "mass_kg"  # the undefined per-1 % effect ranks last
    assert "-" in format_study(st)


def test_cli_ranks_mu_lat_first_on_capped_endurance(capsys):
    """``qsslap sensitivity vehicles/rs8.toml endurance --competition
    examples/competition.toml``, default parameters: ranked by time, tyre.mu_lat first; strict JSON."""
    import json

    from qsslap.cli import main

    assert main(["sensitivity", str(ROOT / "vehicles" / "rs8.toml"), "endurance", "--competition",
                 str(ROOT / "examples" / "competition.toml"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
    assert doc["ranked_by"] == {"endurance": "time"}
    assert doc["rows"][0]["key"] == "tyre.mu_lat"
    times = [abs(r["dt_pct"]) for r in doc["rows"] if r["dt_pct"] is not None]
    assert times == sorted(times, reverse=True)
    assert sorted(w["code"] for w in doc["warnings"]) == ["points_at_cap", "track_not_competition"]


def test_maps_for_every_event_in_time_and_points(tmp_path):
    """``write_maps``: a time map per event; a points map where the points vary over the grid, a note
    where every setup scores the same (here: the skid pad's fastest time is far above the car's, so it
    scores the cap everywhere; the acceleration's fastest time is a little below the car's, so its points vary)."""
    from qsslap.sweeps.sensitivity import write_maps

    comp = tmp_path / "comp.toml"
    comp.write_text("[fastest]\nskidpad_s = 9.0\nacceleration_s = 4.2\n")
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    targets = study_targets(["skidpad", "acceleration"], competition=str(comp))
    paths, notes = write_maps(car, targets, "mass_kg", "tyre.mu_lat", tmp_path / "maps", span=0.05, n=3)
    names = sorted(p.name for p in paths)
    assert names == ["map_acceleration_mass_kg_tyre_mu_lat.png", "map_acceleration_mass_kg_tyre_mu_lat_points.png",
                     "map_skidpad_mass_kg_tyre_mu_lat.png"]
    assert len(notes) == 1 and notes[0].startswith("skidpad: no points map")
    assert all(p.stat().st_size > 1000 for p in paths)
