"""What the commands print: the first screen of ``qsslap event`` (the numbers of its JSON), details only where
they apply, warnings in the console and in JSON, strict JSON of every command, decelerations signed."""

from __future__ import annotations

import json
import re

import pytest

from qsslap.cli import main
from qsslap.present.display import display
from tests.helpers import ROOT

RS8 = str(ROOT / "vehicles" / "rs8.toml")
COMP = str(ROOT / "examples" / "competition.toml")


def strict(text):
    """JSON as a strict parser reads it: NaN / Infinity are refused."""
    def refuse(const):
        raise ValueError(f"not JSON: {const}")

    return json.loads(text, parse_constant=refuse)


def run(capsys, *argv):
    assert main(list(argv)) == 0
    return capsys.readouterr().out


def signed_decelerations(doc, path="$"):
    """Every ax_min_mps2 anywhere in a JSON document (one sign convention: <= 0)."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k == "ax_min_mps2":
                yield path + "." + k, v
            yield from signed_decelerations(v, path + "." + k)
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from signed_decelerations(v, f"{path}[{i}]")


def test_event_all_first_screen_matches_json(capsys):
    text = run(capsys, "event", "all", RS8)
    doc = strict(run(capsys, "event", "all", RS8, "--json"))
    lines = text.splitlines()
    assert len(lines) <= 30
    assert "sweeps" not in text and "lap_time" not in text and "battery" not in text  # combustion car
    assert "-0.0" not in text and "e+" not in text
    header = lines[1].split()
    assert header == ["acceleration", "skidpad", "autocross", "endurance"]
    rows = {"time [s]": ("time_s", 1.0), "average speed [km/h]": ("v_avg_mps", 3.6),
            "top speed [km/h]": ("v_max_mps", 3.6), "fuel [l]": ("fuel_l", 1.0), "CO2 [kg]": ("co2_kg", 1.0),
            "min longitudinal accel. [g] (braking < 0)": ("ax_min_mps2", None)}
    checked = 0
    for line in lines[2:]:
        for label, (key, factor) in rows.items():
            if line.strip().startswith(label):
                cells = line.strip()[len(label):].split()
                assert len(cells) == 4, line
                for event, cell in zip(header, cells):
                    value = doc[event][key]
                    shown = value * factor if factor else float(display(key, value)[1])
                    decimals = len(cell.split(".")[1]) if "." in cell else 0
                    assert float(cell) == pytest.approx(round(shown, decimals), abs=10 ** -decimals / 2), (label, event)
                checked += 1
    assert checked == len(rows)
    assert doc["warnings"] == [] and set(doc) == {"acceleration", "skidpad", "autocross", "endurance", "warnings"}


def test_details_leave_out_what_does_not_apply(capsys):
    text = run(capsys, "event", "skidpad", RS8, "--details")
    assert "v_max [km/h]" in text and "ay_max [g]" in text
    assert "sweeps" not in text and "battery" not in text and "lap_time" not in text
    assert not re.search(r"\s-0\.0+\b", text)


def test_points_at_the_cap_warn_in_console_and_json(capsys):
    text = run(capsys, "event", "skidpad", RS8, "--competition", COMP)
    assert "warnings:" in text and "beats the competition's fastest" in text
    assert "bundled track" in text  # examples/competition.toml names no [tracks]
    doc = strict(run(capsys, "event", "skidpad", RS8, "--competition", COMP, "--json"))
    codes = {w["code"] for w in doc["warnings"]}
    assert codes == {"points_at_cap", "track_not_competition"}
    assert doc["points"]["skidpad"]["points"] == 75.0


def test_every_command_json_is_strict_and_decelerations_signed(capsys, tmp_path):
    skid = str(ROOT / "tracks" / "skidpad.csv")
    docs = {
        "run": strict(run(capsys, "run", RS8, skid, "--json")),
        "event": strict(run(capsys, "event", "autocross", RS8, "--json")),
        "compare": strict(run(capsys, "compare", RS8, RS8, "--events", "autocross", "--json")),
        "points": strict(run(capsys, "points", RS8, "--json")),
        "sensitivity": strict(run(capsys, "sensitivity", RS8, "skidpad", "--param", "mass_kg", "--json")),
    }
    for name in ("run", "event", "compare", "points", "sensitivity"):
        assert isinstance(docs[name]["warnings"], list), name
    assert {w["code"] for w in docs["points"]["warnings"]} == {"own_field"}
    found = [(name, p, v) for name, d in docs.items() for p, v in signed_decelerations(d)]
    assert {name for name, _, _ in found} >= {"run", "event", "compare"}
    assert all(v <= 0 for _, _, v in found), found
    assert any(v < 0 for _, _, v in found)


def test_compare_table_deceleration_signed(capsys):
    text = run(capsys, "compare", RS8, "--events", "autocross")
    line = next(x for x in text.splitlines() if x.startswith("min longitudinal acceleration"))
    assert float(line.split()[-1]) < 0


