"""The bundled examples show the features: a car that does not finish is DNF in the event table, a field that
beats the bundled cars, sample data for every kind of track import and for ``correlate``."""

from __future__ import annotations

import json

import pytest

from qsslap.cli import main
from tests.helpers import ROOT

EXAMPLES = ROOT / "examples"
FIELD = str(EXAMPLES / "competition_field.toml")
BUNDLED = [str(ROOT / "vehicles" / f) for f in ("rs8.toml", "rs9.toml", "ev_example.toml")]


def run(capsys, *argv):
    assert main([str(a) for a in argv]) == 0
    return capsys.readouterr().out


def row(table: str, label: str) -> list[str]:
    """The cells of the table row that starts with ``label`` (split on runs of two spaces or more)."""
    import re

    for line in table.splitlines():
        if line.strip().startswith(label):
            return re.split(r"\s{2,}", line.strip())[1:]
    raise AssertionError(f"no row {label!r} in\n{table}")


def test_an_ev_whose_battery_runs_out_shows_dnf_and_the_laps_covered(capsys):
    out = run(capsys, "event", "all", ROOT / "vehicles" / "ev_example.toml")
    assert row(out, "time [s]")[-1] == "DNF"
    covered, of, total = row(out, "laps")[-1].split()
    assert of == "of" and int(total) == 22 and 0 < int(covered) < 22
    doc = json.loads(run(capsys, "event", "endurance", ROOT / "vehicles" / "ev_example.toml", "--json"))
    assert doc["battery_used_pct"] > 100  # the JSON keeps the figures, the warning says it does not finish
    assert "battery_over_capacity" in [w["code"] for w in doc["warnings"]]


def test_the_larger_battery_ev_finishes_with_a_time(capsys):
    out = run(capsys, "event", "all", EXAMPLES / "ev_finishes.toml")
    assert "DNF" not in out
    assert row(out, "laps")[-1] == "22"
    assert float(row(out, "time [s]")[-1]) > 1000
    assert float(row(out, "battery used [%]")[-1]) < 100


def test_a_car_that_finishes_has_no_dnf(capsys):
    out = run(capsys, "event", "all", ROOT / "vehicles" / "rs8.toml")
    assert "DNF" not in out and row(out, "laps")[-1] == "22"


@pytest.mark.parametrize("car", BUNDLED, ids=lambda p: p.rsplit("/", 1)[-1])
def test_the_example_field_beats_every_bundled_car_in_some_event(capsys, car):
    doc = json.loads(run(capsys, "points", car, "--competition", FIELD, "--json"))
    (score,) = [v for k, v in doc.items() if k != "warnings"]
    below = [e for e in ("acceleration", "autocross", "endurance") if score[e]["points"] < score[e]["max_points"]]
    assert below == ["acceleration", "autocross", "endurance"], score


def test_sensitivity_against_the_field_ranks_by_points_with_nonzero_derivatives(capsys):
    doc = json.loads(run(capsys, "sensitivity", BUNDLED[0], "autocross", "--param", "mass_kg", "--competition", FIELD,
                         "--json"))
    assert doc["ranked_by"] == {"autocross": "points"}
    (r,) = doc["rows"]
    assert r["dp_dx"] < 0 < r["dt_dx"]  # heavier: slower, fewer points


@pytest.mark.parametrize("name, kind", [("endurance_xy.csv", "xy"), ("endurance_gps.gpx", "gps"),
                                        ("endurance_cones.yaml", "cones"), ("endurance_log.csv", "log")])
def test_every_kind_of_track_import_has_sample_data_of_the_bundled_lap(name, kind):
    import qsslap
    from qsslap.io.importers import detect_kind, import_track

    assert detect_kind(EXAMPLES / name) == kind
    track = import_track(EXAMPLES / name)
    bundled = qsslap.load_track(ROOT / "tracks" / "endurance.csv")
    assert track.closed
    assert abs(track.length - bundled.length) / bundled.length < 0.02


def test_the_sample_log_correlates_to_the_factors_it_was_made_with():
    """The log is the RS8 with grip x0.93 and power x0.95 plus noise (scripts/make_examples.py)."""
    from qsslap.analysis.correlate import correlate

    m = correlate(ROOT / "vehicles" / "rs8.toml", EXAMPLES / "endurance_log.csv", fit=("grip", "power")).summary()
    assert m["multipliers"]["grip"] == pytest.approx(0.93, abs=0.01)
    assert m["multipliers"]["power"] == pytest.approx(0.95, abs=0.01)
    assert abs(m["lap_time_error_after_s"]) < 0.1 < abs(m["lap_time_error_before_s"])
