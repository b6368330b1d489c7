"""``qsslap report`` and ``qsslap points``: the self-contained HTML page, its Markdown twin, the CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from qsslap import cli

ROOT = Path(__file__).resolve().parents[1]
CARS = [str(ROOT / "vehicles" / "rs8.toml"), str(ROOT / "vehicles" / "ev_example.toml")]
TRACK = """# name: short {kind}
# closed: {closed}
kind,length_m,radius_m
straight,50,
left,40,12
straight,30,
right,25,9
left,80,25
"""


@pytest.fixture(scope="module")
def tracks(tmp_path_factory):
    d = tmp_path_factory.mktemp("tracks")
    out = {}
    for event, closed in (("autocross", "false"), ("endurance", "true")):
        p = d / f"{event}.csv"
        p.write_text(TRACK.format(kind=event, closed=closed))
        out[event] = str(p)
    return out


@pytest.fixture
def plugins():
    """The commands are always registered (there is no plugin tuple to patch any more)."""


def track_args(tracks):
    return ["--track", f"autocross={tracks['autocross']}", "--track", f"endurance={tracks['endurance']}",
            "--ds", "1.0"]


@pytest.fixture(scope="module")
def report(tracks, tmp_path_factory):
    from qsslap.report import build_report

    out = tmp_path_factory.mktemp("report")
    html_path, md_path, scores = build_report(CARS, out, tracks=tracks, ds=1.0)
    return out, html_path, md_path, scores


def test_html_is_self_contained(report):
    out, html_path, _, _ = report
    page = html_path.read_text(encoding="utf-8")
    srcs = re.findall(r'src="([^"]*)"', page)
    assert len(srcs) >= 2 + 4 * 6  # vehicle figures + per event: 4 overlays and 2 track maps
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "href=" not in page and "<link" not in page and "<script" not in page
    for title in ("Acceleration", "Skid pad", "Autocross", "Endurance", "Points", "Energy (whole event)"):
        assert f">{title}" in page
    for label in ("rs8.toml", "ev_example.toml", "lap_time [s]", "co2 [kg]", "total"):
        assert label in page


def test_markdown_twin(report):
    out, _, md_path, scores = report
    text = md_path.read_text(encoding="utf-8")
    links = re.findall(r"\]\((figures/[^)]+)\)", text)
    assert len(links) >= 26
    assert all((out / link).stat().st_size > 5000 for link in links)
    assert text.count("## ") >= 6
    # the points table shows the scores the report computed
    for s in scores:
        assert f"{s['total']:.2f}" in text


def test_report_points_use_the_cars_as_field(report):
    scores = report[3]
    for event in ("acceleration", "skidpad", "autocross"):
        pts = [s[event]["points"] for s in scores]
        assert max(pts) == pytest.approx(scores[0][event]["max_points"])  # the faster car sets Tmin


def test_points_command_json(plugins, tracks, capsys):
    code = cli.main(["points", *CARS, *track_args(tracks), "--json",
                     "--competition", str(ROOT / "examples" / "competition.toml")])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == set(CARS) | {"warnings"}  # issue 11: a warnings list beside the cars
    warnings = data.pop("warnings")
    assert {w["vehicle"] for w in warnings} <= set(CARS)
    # the competition's fastest skid pad (4.95 s) is slower than both cars on the bundled track
    assert {(w["vehicle"], w["code"], w["subject"]) for w in warnings} >= {
        (car, "points_at_cap", "skidpad") for car in CARS}
    for s in data.values():
        assert s["rules"] == "fsae"
        assert s["acceleration"]["fastest_s"] == pytest.approx(4.10)
        assert 0 <= s["total"] <= 675
        assert s["total"] == pytest.approx(sum(s[e]["points"] for e in
                                               ("acceleration", "skidpad", "autocross", "endurance", "efficiency")))


def test_points_command_table_fsg(plugins, tracks, capsys):
    assert cli.main(["points", CARS[0], *track_args(tracks), "--rules", "fsg"]) == 0
    out = capsys.readouterr().out
    assert "FSG" in out and "total" in out


def test_report_command(plugins, tracks, tmp_path, capsys):
    code = cli.main(["report", CARS[1], *track_args(tracks), "-o", str(tmp_path / "r")])
    assert code == 0
    assert (tmp_path / "r" / "report.html").stat().st_size > 50_000
    assert (tmp_path / "r" / "report.md").exists()


@pytest.mark.parametrize("args", [
    ["points", CARS[0], "--track", "paddock=x.csv"],
    ["points", CARS[0], "--start", "autocross=flying"],
    ["points", CARS[0], "--competition", "/nonexistent/competition.toml"],
    ["points", "/nonexistent/car.toml"],
])
def test_bad_input_exits_2(plugins, capsys, args):
    assert cli.main(args) == 2
    assert "qsslap: error:" in capsys.readouterr().err


def test_report_has_a_warnings_section(report):
    html_text = Path(report[1]).read_text(encoding="utf-8")
    md = Path(report[2]).read_text(encoding="utf-8")
    assert "<h2>Warnings</h2>" in html_text and "## Warnings" in md
    # no competition file: every car is scored against the cars given
    assert md.count("[own_field]") == len(CARS)
