"""``qsslap report`` and ``qsslap points``: the self-contained HTML page, its Markdown twin, the CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from qsslap import cli
from tests.browser import chromium  # noqa: F401  (the shared browser fixture)

ROOT = Path(__file__).resolve().parents[2]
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
    from qsslap.present.report import build_report

    out = tmp_path_factory.mktemp("report")
    html_path, md_path, scores = build_report(CARS, out, tracks=tracks, ds=1.0)
    return out, html_path, md_path, scores


def test_html_is_self_contained(report):
    out, html_path, _, _ = report
    page = html_path.read_text(encoding="utf-8")
    srcs = re.findall(r'src="([^"]*)"', page)
    # vehicle figures once + acceleration 3 (no lateral figures) + skid pad 4 (one radius, constant speed) + 7 + 7
    assert len(srcs) == 2 + 3 + 4 + 7 + 7
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "href=" not in page and "<link" not in page and "<script" not in page
    for title in ("Acceleration:", "Skid pad:", "Autocross:", "Endurance:", "How many points",
                  "Energy (whole event)", "How do the cars differ?"):
        assert f">{title}" in page
    for label in ("RS8", "EV example", "lap_time [s]", "co2 [kg]", "total"):
        assert label in page
    assert "Table " not in page  # headers are the team's questions, not the paper's tables


def test_markdown_twin(report):
    out, _, md_path, scores = report
    text = md_path.read_text(encoding="utf-8")
    links = re.findall(r"\]\((figures/[^)]+)\)", text)
    assert len(links) == 23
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
    assert set(data) == set(CARS) | {"warnings"}  # a warnings list beside the cars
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


@pytest.mark.integration
def test_report_command(plugins, tracks, tmp_path, capsys):
    """The whole command (~5 s: four events' figures drawn twice); ``report`` above is the page's content."""
    code = cli.main(["report", CARS[1], *track_args(tracks), "-o", str(tmp_path / "r")])
    assert code == 0
    assert (tmp_path / "r" / "report.html").stat().st_size > 50_000
    assert (tmp_path / "r" / "report.md").exists()


def test_report_command_passes_its_options_to_build_report(tracks, tmp_path, capsys, monkeypatch):
    """``qsslap report``'s options reach :func:`qsslap.present.report.build_report` (whose output is tested above)."""
    import qsslap.present.report

    calls = []

    def fake(paths, out, **kw):
        calls.append((paths, out, kw))
        return Path(out) / "report.html", Path(out) / "report.md", []

    monkeypatch.setattr(qsslap.present.report, "build_report", fake)
    out = tmp_path / "r"
    code = cli.main(["report", *CARS, *track_args(tracks), "--start", "autocross=rolling", "--rules", "fsg",
                     "--label", "base", "--label", "ev", "--competition", str(ROOT / "examples" / "competition.toml"),
                     "-o", str(out)])
    assert code == 0
    (paths, out_dir, kw), = calls
    assert paths == CARS and Path(out_dir) == out
    assert kw["tracks"] == tracks and kw["starts"] == {"autocross": "rolling"} and kw["ds"] == 1.0
    assert kw["rules"] == "fsg" and kw["labels"] == ["base", "ev"]
    assert str(kw["competition"].source).endswith("competition.toml")
    assert capsys.readouterr().out.strip() == f"wrote {out / 'report.html'} and {out / 'report.md'}"


@pytest.mark.parametrize("args", [
    ["points", CARS[0], "--track", "paddock=x.csv"],
    ["points", CARS[0], "--start", "autocross=flying"],
    ["points", CARS[0], "--competition", "/nonexistent/competition.toml"],
    ["points", "/nonexistent/car.toml"],
])
def test_bad_input_exits_2(plugins, capsys, args):
    assert cli.main(args) == 2
    assert "qsslap: error:" in capsys.readouterr().err


def test_report_has_the_caveats_in_its_warnings(report):
    _, html_path, md_path, _ = report
    md = Path(md_path).read_text(encoding="utf-8")
    # no competition file: every car is scored against the cars given (qsslap.analysis.warnings)
    assert md.count("[own_field]") == len(CARS)
    assert "[own_field]" in Path(html_path).read_text(encoding="utf-8")


def test_report_structure(report):
    _, html_path, _, _ = report
    page = html_path.read_text(encoding="utf-8")
    order = [page.index(x) for x in ('id="summary"', "What should we be careful with?", "How do the cars differ?",
                                     "How do they accelerate", "Acceleration:", "Endurance:")]
    assert order == sorted(order)  # the summary first, then inputs, vehicle KPIs, the events
    assert page.count("<details>") == 4  # the full KPI table of every event behind a fold
    body = page.split("<h2>Acceleration:")[1].split("<details>")[0]
    short = body.split("<table>")[1]
    assert short.count("<tr>") - 1 <= 10  # the short table: at most 10 rows
    assert 'class="diff"><td>mass (with driver) [kg]' in page  # RS8 and the EV differ in mass


def test_summary_equals_the_event_kpis(report):
    _, html_path, _, scores = report
    page = html_path.read_text(encoding="utf-8")
    table = page.split('id="summary"')[1].split("</table>")[0]
    rows = dict(re.findall(r'<tr data-event="(\w+)">(.*?)</tr>', table))
    assert list(rows) == ["acceleration", "skidpad", "autocross", "endurance"]
    for row in rows.values():
        cells = re.findall(r'<td data-col="\d+">([^<]*)</td>', row)
        t0, t1, delta = (float(c) for c in cells)
        assert delta == pytest.approx(t1 - t0, abs=1.5e-3)


def test_warnings_are_rendered():
    from qsslap.present.report import collect_warnings, render_warnings

    ws = collect_warnings([{"warnings": ["acceleration: points at the cap"]}, {"warnings": []}])
    h, m = render_warnings(ws)
    assert "points at the cap" in h and m == "- acceleration: points at the cap"
    assert render_warnings([])[0] == "<p>None.</p>"


@pytest.mark.integration
def test_twin_files_get_distinct_labels_in_the_report(tmp_path, tracks):
    """A second whole report (~4 s); the labels themselves: tests/analysis/test_labels.py."""
    import shutil

    from qsslap.present.report import build_report

    paths = []
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        paths.append(tmp_path / d / "car.toml")
        shutil.copy(CARS[0], paths[-1])
    html_path, md_path, _ = build_report(paths, tmp_path / "r", tracks=tracks, ds=2.0)
    for text in (html_path.read_text(encoding="utf-8"), md_path.read_text(encoding="utf-8")):
        assert "RS8 (a)" in text and "RS8 (b)" in text
        assert "<th>RS8</th>" not in text and "| RS8 |" not in text


def _summary_cells(dom):
    """{event: [cell texts]} of the summary table in a DOM dump."""
    table = dom.split('id="summary"')[1].split("</table>")[0]
    return {e: re.findall(r'<td data-col="\d+">([^<]*)</td>', row)
            for e, row in re.findall(r'<tr data-event="(\w+)">(.*?)</tr>', table, re.S)}


@pytest.mark.integration
def test_report_renders_in_chromium(report, tracks, chromium, tmp_path, capsys):  # noqa: F811
    from PIL import Image

    out, html_path, _, _ = report
    dom = chromium.dump_dom(html_path)
    assert "<h1>Design review:" in dom and dom.count("<img") == 23
    # no broken image: the browser decoded every one to its real size
    images = chromium.probe_images(html_path, tmp_path)
    assert len(images) == 23
    for im in images:
        assert im["complete"] and im["w"] >= 300 and im["h"] >= 200, im
    shot = chromium.screenshot(html_path, tmp_path / "page.png")
    with Image.open(shot) as im:
        a = np.asarray(im.convert("L"), dtype=float)
    assert a.std() > 5.0 and np.mean(a < 200) > 0.005  # the page has ink
    # the summary, as rendered, shows what `qsslap event EVENT VEHICLE --json` prints, to the printed digits
    cells = _summary_cells(dom)
    assert list(cells) == ["acceleration", "skidpad", "autocross", "endurance"]
    for event, row in cells.items():
        times = []
        for car in CARS:
            argv = ["event", event, car, "--ds", "1.0", "--json"]
            if event in tracks:
                argv += ["--track", tracks[event]]
            assert cli.main(argv) == 0
            times.append(json.loads(capsys.readouterr().out)["time_s"])
        assert row[0] == f"{times[0]:.3f}"
        assert row[1] == f"{times[1]:.3f}"
        assert row[2] == f"{times[1] - times[0]:+.3f}"


def test_summary_rows_with_points():
    from types import SimpleNamespace

    from qsslap.present.report import summary_rows

    results = [{"skidpad": SimpleNamespace(kpis={"time_s": 4.9}), "autocross": SimpleNamespace(kpis={"time_s": 50.0})},
               {"skidpad": SimpleNamespace(kpis={"time_s": 5.0}), "autocross": SimpleNamespace(kpis={"time_s": 49.5})}]
    scores = [{"skidpad": {"points": 75.0}, "autocross": {"points": 120.0}, "total": 195.0},
              {"skidpad": {"points": 70.0}, "autocross": {"points": 125.0}, "total": 195.5}]
    header, rows = summary_rows(results, scores, ["A", "B"], with_points=True)
    assert header == ["event", "A time [s]", "A points", "B time [s]", "B - A [s]", "B points"]
    assert rows[0] == ("skidpad", ["4.900", "75.00", "5.000", "+0.100", "70.00"])
    assert rows[1] == ("autocross", ["50.000", "120.00", "49.500", "-0.500", "125.00"])
    assert rows[-1][0].startswith("total") and rows[-1][1][1] == "195.00" and rows[-1][1][-1] == "195.50"
    header, rows = summary_rows(results, scores, ["A", "B"], with_points=False)
    assert header == ["event", "A time [s]", "B time [s]", "B - A [s]"]


def test_short_tables_leave_out_what_means_nothing(report):
    page = report[1].read_text(encoding="utf-8")
    acc = page.split("<h2>Acceleration:")[1].split("<details>")[0]
    assert "time [s]" in acc and "ay_max" not in acc and "lap_time" not in acc
    endu = page.split("<h2>Endurance:")[1].split("<details>")[0]
    assert "lap_time [s]" in endu and "ay_max [g]" in endu
