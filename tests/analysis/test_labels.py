"""Vehicle display names: the file's name key or --label, unique in every legend, header and report."""

from __future__ import annotations

import shutil

import pytest

import qsslap
from qsslap import cli
from qsslap.analysis.labels import unique, vehicle_labels
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"


@pytest.fixture
def twins(tmp_path):
    """a/car.toml and b/car.toml: the same file name (and the same name key) in two folders."""
    out = []
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        out.append(tmp_path / d / "car.toml")
        shutil.copy(RS8, out[-1])
    return out


def test_names_come_from_the_file():
    assert vehicle_labels([RS8, ROOT / "vehicles" / "rs9.toml"]) == ["RS8", "RS9"]
    assert vehicle_labels([qsslap.load_vehicle(RS8)]) == ["RS8"]


def test_equal_names_get_their_folder(twins):
    assert vehicle_labels(twins) == ["RS8 (a)", "RS8 (b)"]


def test_given_labels_win_and_are_made_unique(twins):
    assert vehicle_labels(twins, ["baseline", "light"]) == ["baseline", "light"]
    assert vehicle_labels(twins, ["x", "x"]) == ["x (a)", "x (b)"]
    assert vehicle_labels(twins, ["", "light"]) == ["RS8", "light"]
    assert unique(["x", "x", "x"]) == ["x", "x #2", "x #3"]
    with pytest.raises(qsslap.ArgumentError):
        vehicle_labels(twins, ["only one"])


def test_compare_headers_are_distinct(twins, capsys):
    assert cli.main(["compare", *map(str, twins), "--events", "none"]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert "RS8 (a)" in header and "RS8 (b)" in header


@pytest.mark.integration
def test_compare_headers_and_legends_are_distinct(twins, tmp_path, capsys):
    """The legends too: every figure of a skid-pad compare (~2.5 s of figures)."""
    code = cli.main(["compare", *map(str, twins), "--events", "skidpad", "--plots", str(tmp_path / "p")])
    assert code == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0]
    assert "RS8 (a)" in header and "RS8 (b)" in header
    svgs = sorted((tmp_path / "p").glob("*.svg"))
    assert svgs
    for svg in svgs:
        text = svg.read_text(encoding="utf-8")
        assert "RS8 (a)" in text and "RS8 (b)" in text, svg.name


def test_label_option(twins, tmp_path, capsys):
    code = cli.main(["compare", *map(str, twins), "--events", "none", "--label", "base", "--label", "light"])
    assert code == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert "base" in header and "light" in header


def test_label_count_must_match(twins, capsys):
    assert cli.main(["compare", *map(str, twins), "--events", "none", "--label", "one"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--label" in err and "Traceback" not in err


def test_run_label_reaches_the_figures(tmp_path, capsys, monkeypatch):
    """``run --label``: write_plots gets the label (and the figures it draws are keyed by it), without drawing."""
    from qsslap.present import plots

    calls = []
    monkeypatch.setattr(plots, "write_plots", lambda results, d, **kw: calls.append((results, kw)) or [])
    code = cli.main(["run", str(RS8), str(ROOT / "tracks" / "skidpad.csv"), "--ds", "1.0", "--label", "RS8 baseline",
                     "--plots", str(tmp_path / "p")])
    assert code == 0
    ((results, kw),) = calls
    assert kw["labels"] == ["RS8 baseline"] and kw["vehicle_figures"]
    assert [n for n, _, _ in plots.event_figures(results, kw["labels"], kw["vehicles"])] == ["speed", "traces", "gg"]
    assert list(plots.plot_speed(results, None, kw["labels"])) == ["RS8 baseline"]


@pytest.mark.integration
def test_run_label_names_the_car_in_the_figures(tmp_path, capsys):
    """Every figure's SVG names the car (~2 s of figures)."""
    out = tmp_path / "p"
    code = cli.main(["run", str(RS8), str(ROOT / "tracks" / "skidpad.csv"), "--ds", "1.0", "--label", "RS8 baseline",
                     "--plots", str(out)])
    assert code == 0
    svgs = sorted(out.glob("*.svg"))
    assert {p.stem for p in svgs} == {"engine", "tractive_force", "speed", "traces", "gg"}
    for svg in svgs:
        assert "RS8 baseline" in svg.read_text(encoding="utf-8"), svg.name


def test_event_all_writes_the_vehicle_figures_once(tmp_path, capsys, monkeypatch):
    from qsslap.present import plots

    calls = []
    monkeypatch.setattr(plots, "write_plots", lambda results, d, **kw: calls.append(kw["vehicle_figures"]) or [])
    assert cli.main(["event", "all", str(RS8), "--ds", "2.0", "--laps", "1", "--plots", str(tmp_path / "p")]) == 0
    assert calls == [True, False, False, False]
