"""FSAE 2024 / FSG scoring: the rules' test vectors (fsae-rules.md) and the competition file."""

from __future__ import annotations

from pathlib import Path

import pytest

from qsslap import InputError
from qsslap.analysis import points as P
from tests.helpers import refused, write_file

ROOT = Path(__file__).resolve().parents[2]


def test_acceleration_test_vectors():
    # FSAE Electric 2017: 4.095 s (fastest) -> 100, 4.126 s -> 97.85
    assert P.acceleration_score(4.095, 4.095) == pytest.approx(100.0, abs=0.01)
    assert P.acceleration_score(4.126, 4.095) == pytest.approx(97.85, abs=0.01)


def test_skidpad_test_vectors():
    # 5.465 s (fastest) -> 75, 5.518 s -> 71.21 (published; the formula on the printed times: 71.203)
    assert P.skidpad_score(5.465, 5.465) == pytest.approx(75.0, abs=0.01)
    assert P.skidpad_score(5.518, 5.465) == pytest.approx(71.21, abs=0.01)
    assert P.skidpad_score(5.518, 5.465) == pytest.approx(71.203, abs=0.001)


def test_maxima_and_floors():
    assert P.autocross_score(50.0, 50.0) == pytest.approx(125.0)
    assert P.autocross_score(1.45 * 50.0, 50.0) == pytest.approx(6.5)
    assert P.autocross_score(100.0, 50.0) == pytest.approx(6.5)
    assert P.acceleration_score(10.0, 4.0) == pytest.approx(4.5)
    assert P.skidpad_score(10.0, 5.0) == pytest.approx(3.5)
    assert P.endurance_time_score(1000.0, 1000.0) == pytest.approx(250.0)
    assert P.endurance_time_score(1450.0, 1000.0) == pytest.approx(0.0)
    assert P.endurance_time_score(2000.0, 1000.0) == 0.0
    # midway in 1/T: half the points
    t_half = 1.0 / (0.5 * (1 / 1000.0 + 1 / 1450.0))
    assert P.endurance_time_score(t_half, 1000.0) == pytest.approx(125.0)


def test_cones_and_off_courses_add_their_seconds():
    assert P.acceleration_score(4.0, 4.0, cones=1) == pytest.approx(P.acceleration_score(6.0, 4.0))
    assert P.skidpad_score(5.0, 5.0, cones=2) == pytest.approx(P.skidpad_score(5.25, 5.0))
    assert P.skidpad_score(5.0, 5.0, "fsg", cones=1) == pytest.approx(P.skidpad_score(5.2, 5.0, "fsg"))
    assert P.autocross_score(50.0, 50.0, off_course=1) == pytest.approx(P.autocross_score(70.0, 50.0))


def test_laps_score_table():
    assert P.laps_score(22, P.default_laps_points(22)) == pytest.approx(25.0)
    assert P.laps_score(11, P.default_laps_points(22)) == pytest.approx(12.5)
    assert P.laps_score(30, [2.0] * 30) == 25.0


def test_efficiency_factor_and_ef_min():
    # a car both fastest and the most frugal has EF = 1
    assert P.efficiency_factor(1400.0, 22, 5.0, 1400.0, 22, 5.0, 22) == pytest.approx(1.0)
    # EF_min: the reference car (1.45 Tmin, 60.06 kg/100 km) put through the EF formula
    lap_m, laps = 1000.0, 22
    co2_ref = 60.06 * laps * lap_m / 100e3
    ef_ref = P.efficiency_factor(1.45 * 1400.0, laps, co2_ref, 1400.0, laps, 5.0, laps)
    assert P.ef_min(1400.0, laps, 5.0, laps, lap_m) == pytest.approx(ef_ref)
    co2_ev = 20.02 * laps * lap_m / 100e3
    ef_ev = P.efficiency_factor(1.45 * 1400.0, laps, co2_ev, 1400.0, laps, 5.0, laps)
    assert P.ef_min(1400.0, laps, 5.0, laps, lap_m, electric=True) == pytest.approx(ef_ev)
    assert P.efficiency_score(0.8, 0.2, 0.8) == pytest.approx(100.0)
    assert P.efficiency_score(0.5, 0.2, 0.8) == pytest.approx(50.0)
    assert P.efficiency_score(0.1, 0.2, 0.8) == 0.0
    assert P.efficiency_score(0.8, 0.2, 0.8, eligible=False) == 0.0


def test_fsg_variant():
    assert P.acceleration_score(4.0, 4.0, "fsg") == pytest.approx(75.0)
    assert P.acceleration_score(6.0, 4.0, "fsg") == pytest.approx(0.05 * 75)
    assert P.autocross_score(1.25 * 50, 50.0, "fsg") == pytest.approx(5.0)
    assert P.endurance_time_score(1000.0, 1000.0, "fsg") == pytest.approx(250.0)
    assert P.endurance_time_score(1333.0, 1000.0, "fsg") == pytest.approx(25.0)
    assert P.fsg_efficiency_score(2.0, 2.0) == pytest.approx(75.0)
    assert P.fsg_efficiency_score(3.0, 2.0) == pytest.approx(0.0)
    with pytest.raises(InputError):
        P.acceleration_score(4.0, 4.0, "fs-uk")


def test_bad_times_raise_input_error():
    with pytest.raises(InputError):
        P.acceleration_score(0.0, 4.0)
    with pytest.raises(InputError):
        P.skidpad_score(5.0, float("nan"))


def test_example_competition_file_reads():
    comp = P.load_competition(ROOT / "examples" / "competition.toml")
    assert comp.rules == "fsae"
    assert comp.acceleration_s == pytest.approx(4.10)
    assert comp.ef_max == pytest.approx(0.92)
    assert P.laps_score(22, comp.laps_points) == pytest.approx(25.0)


@pytest.mark.parametrize("text, field", [
    ("[fastest]\nacceleration_s = -1\n", "fastest.acceleration_s"),
    ("[fastest]\nacceleration = 4.0\n", "fastest.acceleration"),
    ("rules = 'f1'\n", "rules"),
    ("[endurance]\nlaps_points = [1, 'a']\n", "endurance.laps_points"),
    ("[penalties]\nskidpad_cones = 1.5\n", "penalties.skidpad_cones"),
    ("[paddock]\nx = 1\n", "paddock"),
    ("not toml = = 1", None),
])
def test_bad_competition_file(tmp_path, text, field):
    path = tmp_path / "competition.toml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        P.load_competition(path)
    assert exc.value.field == field


def test_missing_competition_file(tmp_path):
    with pytest.raises(InputError):
        P.load_competition(tmp_path / "absent.toml")


@pytest.mark.parametrize("text", [
    "a = " + "[" * 100_000 + "]" * 100_000,
    "a" + ".a" * 100_000 + " = 1",
])
def test_competition_toml_nested_too_deeply_is_one_line(tmp_path, text):
    path = write_file(tmp_path, "competition.toml", text + "\n")
    refused(lambda: P.load_competition(path), "competition.toml", "nested")


# ----------------------------------------------------------------------------- honest points: what they rest on

def _ev_endurance(battery_kwh, laps=5):
    import math

    import qsslap
    from qsslap import Segment, Track
    from qsslap.simulation.events import run_event
    from tests.helpers import ROOT

    bend = Segment(math.pi * 12.0, 12.0, 1)
    oval = Track("oval", True, (Segment(120.0), bend, Segment(120.0), bend))
    ev = qsslap.load_vehicle(ROOT / "vehicles" / "ev_example.toml").replace({"battery.energy_kWh": battery_kwh})
    return run_event("endurance", ev, oval, laps=laps)


def test_over_capacity_ev_does_not_finish():
    probe = _ev_endurance(7.0)
    first = probe.runs["first_lap"].kpis["battery_energy_J"]
    lap = probe.runs["lap"].kpis["battery_energy_J"]
    capacity = first + 2.5 * lap  # the first lap and two flying laps, not the third
    end = _ev_endurance(capacity / 3.6e6)
    k = end.kpis
    assert k["battery_used_pct"] > 100
    comp = P.Competition(endurance_s=0.5 * k["time_s"], endurance_laps=5, co2_min_kg=0.5 * k["co2_kg"],
                         co2_min_laps=5, ef_max=0.9, laps_points=[5.0] * 5, source="test")
    s = P.score_car({"endurance": end}, comp)
    covered = 3
    e = s["endurance"]
    assert e["finished"] is False and e["laps_completed"] == covered
    assert e["time_points"] == 0.0 and e["laps_points"] == 5.0 * covered and e["points"] == e["laps_points"]
    assert "battery" in e["reason"]
    assert s["efficiency"]["points"] == 0.0 and "battery" in s["efficiency"]["reason"]
    from qsslap.analysis.warnings import points_caveats

    assert "battery_over_capacity" in {c.code for c in points_caveats(s)}


def test_ev_within_capacity_finishes_and_uses_the_ev_ef_min():
    end = _ev_endurance(7.0)
    s = P.score_car({"endurance": end}, P.Competition())
    assert "finished" not in s["endurance"] and s["endurance"]["points"] == 275.0
    k = P.endurance_totals(end)
    assert s["efficiency"]["co2_kg"] == pytest.approx(k["battery_energy_J"] / 3.6e6 * P.CO2_ELECTRIC_KGPKWH)
    lap_len = k["distance_m"] / k["laps"]
    ev_min = P.ef_min(k["time_s"], 5, k["co2_kg"], 5, lap_len, electric=True)
    assert s["efficiency"]["ef_min"] == pytest.approx(ev_min)  # electric inferred from the energy


def test_fastest_from_says_where_the_field_came_from():
    from qsslap.analysis.warnings import points_caveats

    end = _ev_endurance(7.0, laps=2)
    own = P.score_car({"endurance": end})
    assert own["endurance"]["fastest_from"] == "own"
    field = P.score_field([{"endurance": end}])
    assert field[0]["endurance"]["fastest_from"] == "cars"
    assert [c.code for c in points_caveats(field[0])] == ["own_field"]
    comp = P.Competition(endurance_s=1e6, source="x")
    slow = P.score_car({"endurance": end}, comp)
    assert slow["endurance"]["fastest_from"] == "competition"
    assert [c.code for c in points_caveats(slow)] == ["points_at_cap"]


def test_competition_tracks_table(tmp_path):
    from qsslap.analysis.warnings import sha1_of, track_caveats
    from qsslap.simulation.events import DEFAULT_TRACKS

    sha = sha1_of(DEFAULT_TRACKS["skidpad"])
    f = tmp_path / "c.toml"
    f.write_text(f'[tracks]\nskidpad = "{sha}"\nautocross = "my_autocross.csv"\n')
    comp = P.load_competition(f)
    assert comp.tracks == {"skidpad": sha, "autocross": str((tmp_path / "my_autocross.csv").resolve())}
    found = track_caveats(comp, {"skidpad": None, "autocross": None, "endurance": None})
    assert [(c.code, c.subject) for c in found] == [("track_not_competition", "endurance"),
                                                     ("track_not_competition", "autocross")]
    assert "bundled" in found[0].message and "my_autocross.csv" in found[1].message
    assert track_caveats(P.Competition(), {"skidpad": None}) == []  # no file: nothing to compare with
    f.write_text('[tracks]\nskidpad = 3\n')
    with pytest.raises(InputError, match="tracks.skidpad"):
        P.load_competition(f)
    f.write_text('[tracks]\nfigure8 = "x.csv"\n')
    with pytest.raises(InputError, match="tracks.figure8"):
        P.load_competition(f)


def test_vehicle_outside_validated_ranges():
    import qsslap
    from qsslap.analysis.warnings import vehicle_caveats
    from tests.helpers import ROOT, synthetic_car

    assert vehicle_caveats(qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")) == []
    heavy = synthetic_car(mass_kg=900.0)
    found = vehicle_caveats(heavy)
    assert "mass_kg" in [c.subject for c in found] and all("validated range" in c.message for c in found)
    assert "mass_kg" not in [c.subject for c in vehicle_caveats(synthetic_car())]
