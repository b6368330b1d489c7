"""Sweep pictures and the best setup (``qsslap.sweeps.plots``, ``qsslap sweep-plot``)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import qsslap
from qsslap.cli import main
from qsslap.sweeps import read_table
from qsslap.sweeps.plots import best_setup, plot_sweep, report_best, sweep_figures, sweep_layout
from tests.helpers import ROOT

RS8 = str(ROOT / "vehicles" / "rs8.toml")


@pytest.fixture(scope="module")
def grid_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "skidpad.csv"
    qsslap.sweep(RS8, "skidpad", ["mass_kg=235:275:20", "tyre.mu_lat=1.65:1.85:0.1"], str(out), progress=False)
    return out


def best_marks(fig):
    return [(float(ln.get_xdata()[0]), float(ln.get_ydata()[0]))
            for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == "best"]


def test_heat_map_marks_the_row_minimum(grid_sweep, tmp_path):
    table = read_table(grid_sweep)
    params, time_col = sweep_layout(table)
    assert params == ["mass_kg", "tyre.mu_lat"] and time_col == "time_s"
    (name, fig), = sweep_figures(table, params, time_col)
    # the row minimum read from the file itself, not from qsslap's table reader
    raw = pd.read_csv(grid_sweep)
    row = raw.loc[raw["time_s"].idxmin()]
    assert best_marks(fig) == [(row["mass_kg"], row["tyre.mu_lat"])]
    assert any(type(a).__name__ == "QuadMesh" for a in fig.axes[0].collections)  # a heat map
    paths = plot_sweep(table, params, time_col, tmp_path / "plots", stem="skidpad")
    assert sorted(p.suffix for p in paths) == [".png", ".svg"] and all(p.stat().st_size > 0 for p in paths)


def synthetic_table(n_params, n=40, seed=3):
    rng = np.random.default_rng(seed)
    cols = {"setup": np.arange(n)}
    names = [f"p{i}" for i in range(n_params)]
    for name in names:
        cols[name] = rng.uniform(0, 1, n)
    cols["lap_time_s"] = 50 + sum((cols[k] - 0.3) ** 2 for k in names)
    cols["points"] = 100 - cols["lap_time_s"]
    cols["error"] = [""] * n
    cols["error"][0] = "failed"  # a failed setup is never the best
    cols["lap_time_s"][0] = 1.0
    return pd.DataFrame(cols), names


def test_one_and_many_parameters():
    table, names = synthetic_table(1)
    (_, fig), = sweep_figures(table, names, "lap_time_s")
    i = int(table["lap_time_s"][1:].idxmin())
    assert best_marks(fig) == [(table["p0"][i], table["lap_time_s"][i])]
    table, names = synthetic_table(3)
    (name, fig), = sweep_figures(table, names, "lap_time_s")
    assert name == "main_effects" and len(best_marks(fig)) == 3
    table, names = synthetic_table(2)  # scattered samples: filled contours, best marked
    (_, fig), = sweep_figures(table, names, "lap_time_s")
    i = int(table["lap_time_s"][1:].idxmin())
    assert best_marks(fig) == [(table["p0"][i], table["p1"][i])]


def test_best_setup_and_report():
    table, names = synthetic_table(2)
    best = best_setup(table, names, "lap_time_s", baseline={"p0": 0.5, "p1": 0.5, "lap_time_s": 50.08})
    i = int(table["lap_time_s"][1:].idxmin())
    assert best["setup"] == i and best["value"] == table["lap_time_s"][i]
    assert best["change"]["p0"] == pytest.approx(table["p0"][i] - 0.5)
    assert best["value_change"] == pytest.approx(table["lap_time_s"][i] - 50.08)
    assert best_setup(table, names, "points")["setup"] == i  # highest points
    text = report_best(table, baseline={"p0": 0.5, "p1": 0.5, "lap_time_s": 50.08})
    lines = text.splitlines()
    assert lines[0].startswith("best lap_time_s: ") and "against the baseline 50.0800" in lines[0]
    assert lines[1].startswith("best points: ")


def test_the_command_prints_the_best_setup_against_the_baseline_and_refuses_bad_input(grid_sweep, tmp_path, capsys):
    assert main(["sweep-plot", str(grid_sweep), "--plots", str(tmp_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    raw = pd.read_csv(grid_sweep)
    assert data["best"][0]["value"] == raw["time_s"].min()
    base = qsslap.run_event("skidpad", qsslap.load_vehicle(RS8)).kpis["time_s"]
    assert data["best"][0]["baseline_value"] == pytest.approx(base)
    assert data["best"][0]["change"]["mass_kg"] == data["best"][0]["params"]["mass_kg"] - 255.0
    assert len(data["written"]) == 2
    assert main(["sweep-plot", str(grid_sweep)]) == 0
    assert "against the baseline" in capsys.readouterr().out
    assert main(["sweep-plot", str(tmp_path / "none.csv")]) == 2
    assert capsys.readouterr().err.endswith("none.csv: no such file\n")
    assert main(["sweep-plot", str(grid_sweep), "--target", "nope"]) == 2
    assert capsys.readouterr().err.startswith("qsslap: error: --target:")


def test_after_sweep_is_what_sweep_prints(grid_sweep, tmp_path):
    from qsslap.sweeps.plots import after_sweep

    text = after_sweep(grid_sweep, tmp_path / "p")
    lines = text.splitlines()
    assert lines[0].startswith("best time_s: ") and "against the baseline" in lines[0]
    assert sum(line.startswith("  wrote ") for line in lines) == 2


def test_a_parameter_of_one_value_is_not_an_axis():
    table, names = synthetic_table(2)
    table["p1"] = 1.4  # e.g. -p tyre.mu_lat=1.4 beside a grid of p0: a line over p0, not a (degenerate) map
    (name, fig), = sweep_figures(table, names, "lap_time_s")
    i = int(table["lap_time_s"][1:].idxmin())
    assert best_marks(fig) == [(table["p0"][i], table["lap_time_s"][i])]
    assert fig.axes[0].get_xlabel() == "p0"
