"""Every figure: the files exist in both formats, the PNG is not blank, and the data drawn are
the result's channels (read back from the plotted artists)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import qsslap
from qsslap import Segment, Track
from qsslap.present import plots
from qsslap_vehicle.envelope import resistance_N
from qsslap_vehicle.powertrain import engine_force_in_gear_N, engine_torque_Nm

ROOT = Path(__file__).resolve().parents[2]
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


def test_gg_envelope_is_the_vehicle_physics(tmp_path, runs, cars):
    from qsslap_vehicle.envelope import accel_available_mps2, decel_available_mps2
    from qsslap_vehicle.tyre import lateral_limit_mps2

    data = plots.plot_gg(runs, tmp_path / "gg", FILES, vehicles=cars)
    check_image(tmp_path / "gg")
    for run, car, f in zip(runs, cars, FILES):
        same(data[f]["ax_mps2"], run.channels["ax_mps2"])
        env = data[f]["envelope"]
        assert 1 <= len(env) <= 4
        p = car.params()
        for v, d in env.items():
            ay, ax = d["ay_mps2"], d["ax_mps2"]
            n = (len(ay) - 1) // 2
            assert np.max(np.abs(ay)) == pytest.approx(lateral_limit_mps2(p, v, 0.0), rel=1e-9)
            k = ay / v**2
            same(ax[:n], accel_available_mps2(p, np.full(n, v), k[:n], np.zeros(n)))
            same(ax[n:2 * n], -decel_available_mps2(p, np.full(n, v), k[n:2 * n], np.zeros(n)))
        # the lap's points lie inside (or on) the envelope at their own speed, to the mesh's accuracy
        assert np.max(np.abs(run.channels["ay_mps2"])) <= lateral_limit_mps2(p, run.channels["v_mps"], 0.0).max() + 1e-6


def test_delta_time_figure(tmp_path, runs):
    data = plots.plot_delta_time(runs, tmp_path / "dt", FILES)
    check_image(tmp_path / "dt")
    assert list(data) == FILES[1:]
    a, b = runs[0].channels, runs[1].channels
    same(data[FILES[1]]["s_m"], a["s_m"])
    same(data[FILES[1]]["delta_t_s"], np.interp(a["s_m"], b["s_m"], b["t_s"]) - a["t_s"])
    # at the finish line the delta is the difference of the lap times
    assert data[FILES[1]]["delta_t_s"][-1] == pytest.approx(runs[1].lap_time - runs[0].lap_time, abs=1e-9)


def test_delta_time_refuses_different_tracks(runs, cars):
    other = qsslap.simulate(cars[1], Track("other", True, (Segment(60.0), Segment(math.pi * 9.0, 9.0, 1))), ds=1.0)
    with pytest.raises(qsslap.ArgumentError, match="different tracks"):
        plots.plot_delta_time([runs[0], other], None, FILES)
    with pytest.raises(qsslap.ArgumentError, match="different tracks"):
        plots.plot_track_map_delta(runs[0], other, None, FILES)


def test_traces_figure(tmp_path, runs):
    data = plots.plot_traces(runs, tmp_path / "traces", FILES)
    check_image(tmp_path / "traces")
    for run, f in zip(runs, FILES):
        ch = run.channels
        for col in ("s_m", "v_mps", "gear", "engine_speed_radps", "throttle", "brake", "ax_mps2", "ay_mps2"):
            same(data[f][col], ch[col])


def test_track_maps_share_one_colour_scale(tmp_path, runs):
    data = plots.plot_track_maps(runs, tmp_path / "maps", FILES)
    check_image(tmp_path / "maps")
    lo, hi = data["_clim_kmh"]
    v = np.concatenate([r.channels["v_mps"] for r in runs]) * plots.MPS_TO_KMH
    assert lo <= v.min() and hi >= v.max() and hi - lo < v.max() - v.min() + 2.0
    for run, f in zip(runs, FILES):
        same(data[f]["v_mps"], run.channels["v_mps"])
        x, y = plots.result_xy(run)
        same(data[f]["x_m"], x)
        same(data[f]["y_m"], y)


def test_track_map_delta_figure(tmp_path, runs):
    data = plots.plot_track_map_delta(runs[0], runs[1], tmp_path / "dmap", FILES)
    check_image(tmp_path / "dmap")
    a, b = runs[0].channels, runs[1].channels
    same(data["dv_mps"], np.interp(a["s_m"], b["s_m"], b["v_mps"]) - a["v_mps"])
    lo, hi = data["_clim_kmh"]
    assert lo == pytest.approx(-hi)  # symmetric diverging scale
    assert hi >= np.max(np.abs(data["dv_mps"])) * plots.MPS_TO_KMH - 1e-9


def test_log_axis_has_plain_ticks(tmp_path, runs):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([5.5, 13.0], [1, 2])
    ax.set_xscale("log")
    plots._plain_log_axis(ax.xaxis)
    fig.canvas.draw()
    texts = [t.get_text() for t in ax.xaxis.get_majorticklabels() + ax.xaxis.get_minorticklabels() if t.get_text()]
    plt.close(fig)
    assert "10" in texts and "6" in texts
    assert not any("times" in t or "^" in t or "×" in t for t in texts)


def test_write_plots_saves_what_it_returns(tmp_path, runs, cars, monkeypatch):
    """write_plots' files, named with the prefix, without rendering them (each figure's own test above
    renders it; the rendered set: test_write_plots, integration)."""
    import matplotlib.pyplot as plt

    saved = []

    def fake_save(fig, save_as, formats=plots.FORMATS, overwrite=False):
        plt.close(fig)
        saved.extend(Path(save_as).with_name(Path(save_as).name + "." + ext) for ext in formats)
        return saved[-len(formats):]

    monkeypatch.setattr(plots, "save", fake_save)
    paths = plots.write_plots(runs[:1], tmp_path / "out", vehicles=cars[:1], labels=FILES[:1], prefix="lap_")
    stems = ("engine", "tractive_force", "speed", "traces", "ay_vs_radius", "gg", "track_map")
    assert sorted(paths) == sorted(saved) == sorted(tmp_path / "out" / f"lap_{s}.{e}" for s in stems
                                                    for e in ("png", "svg"))


@pytest.mark.integration
def test_write_plots(tmp_path, runs, cars):
    """The figures rendered (~2.5 s)."""
    paths = plots.write_plots(runs[:1], tmp_path / "out", vehicles=cars[:1], labels=FILES[:1], prefix="lap_")
    names = {p.name for p in paths}
    stems = ("engine", "tractive_force", "speed", "traces", "ay_vs_radius", "gg", "track_map")
    for stem in stems:
        assert f"lap_{stem}.png" in names and f"lap_{stem}.svg" in names
    assert len(names) == 2 * len(stems)  # one car: no delta figures
    for p in paths:
        if p.suffix == ".png":
            check_image(p.with_suffix(""))


def test_event_figures_of_two_cars_and_of_a_straight(runs, cars):
    """Which figures an event gets (what write_plots writes, below in the full suite), without drawing them."""
    names = [name for name, _, _ in plots.event_figures(runs, FILES, cars)]
    assert set(names) == {"speed", "delta_time", "traces", "gg", "ay_vs_radius", "track_map", "track_map_delta"}
    assert len(names) == len(set(names))
    straight = Track("straight", False, (Segment(75.0),))
    on_straight = [qsslap.simulate(c, straight, ds=1.0) for c in cars]
    assert [name for name, _, _ in plots.event_figures(on_straight, FILES, cars)] == ["speed", "delta_time", "traces"]
    assert "ay_mps2" not in plots.plot_traces(on_straight, None, FILES)[FILES[0]]
    assert [name for name, _, _ in plots.event_figures(runs[:1], FILES[:1], cars[:1])] == [
        "speed", "traces", "gg", "ay_vs_radius", "track_map"]


@pytest.mark.integration
def test_write_plots_of_two_cars(tmp_path, runs, cars):
    paths = plots.write_plots(runs, tmp_path / "out", vehicles=cars, labels=FILES, vehicle_figures=False)
    stems = {p.stem for p in paths}
    assert stems == {"speed", "delta_time", "traces", "gg", "ay_vs_radius", "track_map", "track_map_delta"}


@pytest.mark.integration
def test_write_plots_of_a_straight_has_no_lateral_figures(tmp_path, cars):
    straight = Track("straight", False, (Segment(75.0),))
    runs = [qsslap.simulate(c, straight, ds=1.0) for c in cars]
    paths = plots.write_plots(runs, tmp_path / "out", vehicles=cars, labels=FILES, vehicle_figures=False)
    assert {p.stem for p in paths} == {"speed", "delta_time", "traces"}
    data = plots.plot_traces(runs, None, FILES)
    assert "ay_mps2" not in data[FILES[0]]
