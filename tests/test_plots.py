"""Every figure: the files exist in both formats, the PNG is not blank, and the data drawn are
the result's channels (read back from the plotted artists)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import qsslap
from qsslap import Segment, Track, plots
from qsslap_vehicle.envelope import resistance_N
from qsslap_vehicle.powertrain import engine_force_in_gear_N, engine_torque_Nm

ROOT = Path(__file__).resolve().parents[1]
FILES = ["rs8.toml", "ev_example.toml"]


def course():
    """A short closed course with corners of three radii (left and right)."""
    return Track("test course", True, (Segment(40.0), Segment(math.pi * 9.0, 9.0, 1), Segment(25.0),
                                       Segment(0.5 * math.pi * 20.0, 20.0, -1), Segment(30.0),
                                       Segment(1.5 * math.pi * 15.0, 15.0, 1)))


@pytest.fixture(scope="module")
def cars():
    return [qsslap.load_vehicle(ROOT / "vehicles" / f) for f in FILES]


@pytest.fixture(scope="module")
def runs(cars):
    return [qsslap.simulate(c, course(), ds=1.0) for c in cars]


def check_image(stem: Path, min_px=(300, 200)):
    png, svg = stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".svg")
    assert png.stat().st_size > 5000 and svg.stat().st_size > 5000
    with Image.open(png) as im:
        assert im.size[0] >= min_px[0] and im.size[1] >= min_px[1]
        a = np.asarray(im.convert("L"), dtype=float)
    assert a.std() > 5.0  # not one flat colour
    assert np.mean(a < 200) > 0.01  # ink on at least 1 % of the pixels
    text = svg.read_text(encoding="utf-8")
    assert "<svg" in text and "<path" in text


def same(a, b):
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=1e-12, atol=1e-9)


def test_engine_figure(tmp_path, cars):
    data = plots.plot_engine(cars, tmp_path / "engine", FILES)
    check_image(tmp_path / "engine")
    assert set(data) == set(FILES)
    for car, f in zip(cars, FILES):
        d = data[f]
        p = car.params()
        omega = d["engine_speed_rpm"] * math.pi / 30
        assert omega[-1] == pytest.approx(p.rev_limit_radps)
        expected = np.minimum(engine_torque_Nm(p, omega), p.power_limit_W * p.motor_efficiency / omega)
        same(d["torque_Nm"], expected)
        same(d["power_W"], expected * omega)
    # the EV's power curve is flat at its capped shaft power (80 kW x 0.92)
    assert data["ev_example.toml"]["power_W"].max() == pytest.approx(80e3 * 0.92)


def test_tractive_force_figure(tmp_path, cars):
    data = plots.plot_tractive_force(cars, tmp_path / "tractive", FILES)
    check_image(tmp_path / "tractive")
    rs8 = data["rs8.toml"]
    p = cars[0].without_overrides().params()
    assert len([k for k in rs8 if k.startswith("gear_")]) == len(p.gear_ratios)
    for g in range(len(p.gear_ratios)):
        d = rs8[f"gear_{g + 1}"]
        same(d["force_N"], engine_force_in_gear_N(p, d["v_mps"], g))
    same(rs8["resistance"]["force_N"], resistance_N(p, rs8["resistance"]["v_mps"], 0.0))


def test_track_map_figure(tmp_path, runs):
    data = plots.plot_track_map(runs[0], tmp_path / "map", FILES[0])
    check_image(tmp_path / "map")
    d = data[FILES[0]]
    ch = runs[0].channels
    same(d["v_mps"], ch["v_mps"])
    x, y = plots.track_xy(ch["s_m"], ch["curvature_1pm"], runs[0].info["mesh"].cell_curvature_1pm)
    same(d["x_m"], x)
    same(d["y_m"], y)
    # the heading turns by the integral of curvature: 2 pi over this course
    s, k = ch["s_m"].to_numpy(), ch["curvature_1pm"].to_numpy()
    assert np.sum(0.5 * (k[1:] + k[:-1]) * np.diff(s)) == pytest.approx(2 * math.pi, rel=0.05)


def test_track_map_of_a_closed_lap_closes(tmp_path):
    import qsslap

    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    res = qsslap.simulate(car, qsslap.load_track(ROOT / "tracks" / "endurance.csv"), ds=1.0)
    data = plots.plot_track_map(res, tmp_path / "map")
    (d,) = data.values()
    assert math.hypot(d["x_m"][-1] - d["x_m"][0], d["y_m"][-1] - d["y_m"][0]) < 1e-6


def test_track_xy_of_a_circle():
    r = 10.0
    s = np.linspace(0.0, 2 * math.pi * r, 2001)
    x, y = plots.track_xy(s, np.full_like(s, 1 / r))
    assert np.max(np.abs(np.hypot(x, y - r) - r)) < 1e-4


def test_speed_figure(tmp_path, runs):
    data = plots.plot_speed(runs, tmp_path / "speed", FILES)
    check_image(tmp_path / "speed")
    assert list(data) == FILES
    for run, f in zip(runs, FILES):
        same(data[f]["s_m"], run.channels["s_m"])
        same(data[f]["v_mps"], run.channels["v_mps"])


def test_lateral_figure(tmp_path, runs):
    data = plots.plot_lateral(runs, tmp_path / "lateral", FILES)
    check_image(tmp_path / "lateral")
    for run, f in zip(runs, FILES):
        same(data[f]["s_m"], run.channels["s_m"])
        same(data[f]["ay_mps2"], run.channels["ay_mps2"])


def test_ay_vs_radius_figure(tmp_path, runs):
    data = plots.plot_ay_vs_radius(runs, tmp_path / "ayr", FILES)
    check_image(tmp_path / "ayr")
    for run, f in zip(runs, FILES):
        ch = run.channels
        mask = ch["curvature_1pm"] != 0
        same(data[f]["radius_m"], 1 / np.abs(ch["curvature_1pm"][mask]))
        same(data[f]["ay_abs_mps2"], np.abs(ch["ay_mps2"][mask]))
        assert set(np.round(data[f]["radius_m"], 6)) == {9.0, 15.0, 20.0}


def test_gg_figure(tmp_path, runs):
    data = plots.plot_gg(runs, tmp_path / "gg", FILES)
    check_image(tmp_path / "gg")
    for run, f in zip(runs, FILES):
        same(data[f]["ax_mps2"], run.channels["ax_mps2"])
        same(data[f]["ay_mps2"], run.channels["ay_mps2"])


def test_write_plots(tmp_path, runs, cars):
    paths = plots.write_plots(runs[:1], tmp_path / "out", vehicles=cars[:1], labels=FILES[:1], prefix="lap_")
    names = {p.name for p in paths}
    for stem in ("engine", "tractive_force", "speed", "lateral", "ay_vs_radius", "gg", "track_map"):
        assert f"lap_{stem}.png" in names and f"lap_{stem}.svg" in names
    assert len(names) == 14
    for p in paths:
        if p.suffix == ".png":
            check_image(p.with_suffix(""))
