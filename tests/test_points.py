"""FSAE 2024 / FSG scoring: the rules' test vectors (fsae-rules.md) and the competition file."""

from __future__ import annotations

from pathlib import Path

import pytest

from qsslap import InputError
from qsslap import points as P

ROOT = Path(__file__).resolve().parents[1]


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


def test_penalties():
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
