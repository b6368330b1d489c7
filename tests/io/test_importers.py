"""qsslap.io.importers: x/y lines, GPS traces, logged laps and cone maps into station tracks; malformed or
implausible files, options beyond the limits and files beyond the size limits refused with one line naming
the file, the line or the argument, within the deadline (arguments before the file is read)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

import qsslap
from qsslap.io import importers as im
from qsslap.io.importers import geometry as geo
from qsslap.io.importers.cones import _dedupe
from qsslap.io.track_files import read_track_csv, write_track_csv
from qsslap.model import limits
from qsslap_vehicle.errors import ArgumentError, ArgumentTypeError, InputError
from tests.helpers import deadline, refused, write_file

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"
CENTRELINES = SHARED / "data" / "centerlines"
CONES = SHARED / "data" / "cones"
OLVEH = SHARED / "reference" / "optimumlap" / "raw" / "FSAE No Aero.OLVeh"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"{path} is absent (../shared holds the third-party data)")
    return path


def car():
    rs8 = ROOT / "vehicles" / "rs8.toml"
    return qsslap.load_vehicle(rs8 if rs8.exists() else need(OLVEH))


def load_cones(name):
    yaml = pytest.importorskip("yaml")
    data = yaml.safe_load(need(CONES / name).read_text())
    return _dedupe(np.array(data["cones_left"], float)), _dedupe(np.array(data["cones_right"], float))


# --- x/y centre lines and racelines ---------------------------------------------------------

@pytest.mark.parametrize("name", ["Shanghai_raceline.csv", "Monza_raceline.csv"])
def test_tumftm_raceline_imports_as_closed_lap_and_a_lap_runs(name):
    path = need(CENTRELINES / name)
    xy = np.loadtxt(path, delimiter=",", comments="#")
    polyline = geo.polyline_length(xy[:, 0], xy[:, 1], closed=True)
    track = im.import_xy(path)
    assert track.closed
    assert track.length == pytest.approx(polyline, rel=0.005)
    assert abs(np.trapezoid(track.station_curvature_1pm, track.station_s_m)) == pytest.approx(2 * math.pi, rel=1e-4)
    result = qsslap.simulate(car(), track)
    assert 100.0 < result.lap_time < 300.0
    assert result.channels["s_m"].iloc[-1] == pytest.approx(track.length)


def test_tumftm_centreline_keeps_its_widths():
    path = need(CENTRELINES / "Monza_centerline.csv")
    track = im.import_xy(path, ds=2.0)
    wl, wr = track.meta["w_left_m"], track.meta["w_right_m"]
    assert len(wl) == len(wr) == len(track.station_s_m)
    assert 4.0 < np.median(wl) < 8.0 and 4.0 < np.median(wr) < 8.0
    assert np.median(np.diff(track.station_s_m)) == pytest.approx(2.0, rel=0.01)


def test_xy_csv_with_header_open_line(tmp_path):
    s = np.arange(0.0, 101.0, 2.0)
    f = tmp_path / "line.csv"
    f.write_text("# a straight then a bend\nx_m,y_m\n" + "".join(f"{a},{0.002 * a * a}\n" for a in s))
    track = im.import_xy(f, smooth_m=2.0)
    assert not track.closed
    assert track.name == "line"
    mid = np.interp(50.0, track.meta["x_m"], track.station_curvature_1pm)
    # y = c x^2 has curvature 2c / (1 + (2cx)^2)^1.5
    assert mid == pytest.approx(0.004 / (1 + 0.2**2) ** 1.5, rel=0.01)


def test_station_csv_round_trip_keeps_positions(tmp_path):
    path = need(CENTRELINES / "Shanghai_raceline.csv")
    track = im.import_xy(path, ds=5.0)
    out = tmp_path / "sh.csv"
    write_track_csv(track, out)
    back = read_track_csv(out)
    assert back.closed and back.length == pytest.approx(track.length)
    assert np.allclose(back.meta["x_m"], track.meta["x_m"])
    assert np.allclose(back.station_curvature_1pm, track.station_curvature_1pm)
    # a file without positions still reads, and writes without them
    plain = qsslap.Track("p", False, (), np.array([0.0, 1.0]), np.array([0.0, 0.0]))
    write_track_csv(plain, out, overwrite=True)
    assert "x_m" not in out.read_text() and read_track_csv(out).meta == {}


# --- cone maps ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["fssim_FSG.yaml", "fssim_FSI.yaml"])
def test_trackdrive_cones_give_a_centre_line_inside_the_cones(name):
    from matplotlib.path import Path as MPath

    left, right = load_cones(name)
    track = im.import_cones(CONES / name)
    assert track.closed
    pts = np.column_stack([track.meta["x_m"], track.meta["y_m"]])
    in_left, in_right = MPath(left).contains_points(pts), MPath(right).contains_points(pts)
    outer_is_left = abs(geo.signed_area(*left.T)) > abs(geo.signed_area(*right.T))
    inside_outer, inside_inner = (in_left, in_right) if outer_is_left else (in_right, in_left)
    assert inside_outer.all() and not inside_inner.any()
    # and with a margin: at least 1 m from every cone (the lanes are 3 m or more)
    d = np.hypot(pts[:, None, 0] - np.vstack([left, right])[None, :, 0],
                 pts[:, None, 1] - np.vstack([left, right])[None, :, 1]).min(axis=1)
    assert d.min() > 1.0
    assert 150.0 < track.length < 500.0
    assert abs(np.trapezoid(track.station_curvature_1pm, track.station_s_m)) == pytest.approx(2 * math.pi, rel=1e-3)


def test_cone_order_does_not_matter():
    left, right = load_cones("fssim_FSG.yaml")
    ref = im.track_from_cones(left, right, start=(6.0, 0.0))
    rng = np.random.default_rng(4)
    shuffled = im.track_from_cones(rng.permutation(left), rng.permutation(right), start=(6.0, 0.0))
    assert shuffled.closed
    assert shuffled.length == pytest.approx(ref.length, rel=0.005)


def test_acceleration_cones_are_an_open_straight():
    track = im.import_cones(need(CONES / "fssim_acceleration.yaml"))
    assert not track.closed
    assert track.length == pytest.approx(65.0, rel=0.01)
    assert np.max(np.abs(track.station_curvature_1pm)) < 1e-6


def _skidpad_rings(left, right):
    """The test's own reading of the fssim skid pad: per half-plane (y > 0, y < 0) the inner
    ring (the complete one: more cones), its centre (the cones' mean), the mean radii of the
    inner and the outer ring, and which side's list holds the outer ring."""
    out = {}
    for half in (1, -1):
        a, b = left[np.sign(left[:, 1]) == half], right[np.sign(right[:, 1]) == half]
        inner, outer, outer_side = (a, b, "right") if len(a) > len(b) else (b, a, "left")
        centre = inner.mean(axis=0)
        out[half] = {"centre": centre, "inner": inner, "outer_side": outer_side,
                     "r_in": np.hypot(*(inner - centre).T).mean(), "r_out": np.hypot(*(outer - centre).T).mean()}
    return out


def test_skidpad_is_recognised_as_its_timed_circle():
    from matplotlib.path import Path as MPath

    left, right = load_cones("fssim_skidpad.yaml")
    track = im.import_cones(CONES / "fssim_skidpad.yaml")
    info = track.meta["skidpad"]
    assert track.closed and info["circle"] == "right"
    ring = _skidpad_rings(left, right)[1 if track.meta["y_m"].mean() > 0 else -1]
    r = info["radius_m"]
    assert r == pytest.approx(0.5 * (ring["r_in"] + ring["r_out"]), rel=0.02)
    assert r == pytest.approx(9.125, rel=0.02)         # FSAE D.10 geometry
    assert track.length == pytest.approx(2 * math.pi * r, rel=1e-9)
    assert track.station_curvature_1pm == pytest.approx(-1 / r)
    pts = np.column_stack([track.meta["x_m"], track.meta["y_m"]])
    d = np.hypot(*(pts - ring["centre"]).T)
    assert (d > ring["r_in"]).all() and (d < ring["r_out"]).all()
    # inside the cones: within the outline of the outer ring's side list, outside the inner ring
    inner = ring["inner"]
    inner = inner[np.argsort(np.arctan2(inner[:, 1] - ring["centre"][1], inner[:, 0] - ring["centre"][0]))]
    outline = left if ring["outer_side"] == "left" else right
    assert MPath(outline).contains_points(pts).all()
    assert not MPath(inner).contains_points(pts).any()
    other = im.import_cones(CONES / "fssim_skidpad.yaml", circle="left")
    assert other.meta["skidpad"]["circle"] == "left"
    assert other.station_curvature_1pm == pytest.approx(1 / other.meta["skidpad"]["radius_m"])
    res = qsslap.simulate(car(), track)
    assert res.lap_time == pytest.approx(track.length / res.channels["v_mps"].mean(), rel=1e-3)


def test_skidpad_recognised_in_any_order_and_placement():
    left, right = load_cones("fssim_skidpad.yaml")
    rng = np.random.default_rng(11)
    a = 0.7
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    move = np.array([120.0, -40.0])
    l2 = rng.permutation(left) @ rot.T + move + rng.normal(0, 0.03, left.shape)
    r2 = rng.permutation(right) @ rot.T + move + rng.normal(0, 0.03, right.shape)
    track = im.track_from_cones(l2, r2)
    assert track.meta["skidpad"]["radius_m"] == pytest.approx(9.125, rel=0.01)
    assert im.detect_skidpad(*load_cones("fssim_FSG.yaml")) is None


# --- GPS ------------------------------------------------------------------------------------

def _latlon_from_xy(x, y, lat0, lon0):
    """Independent projection for the test: geodesics from a reference point (GeographicLib)."""
    geodesic = pytest.importorskip("geographiclib.geodesic")
    g = geodesic.Geodesic.WGS84
    out = [g.Direct(lat0, lon0, math.degrees(math.atan2(a, b)), math.hypot(a, b)) for a, b in zip(x, y)]
    return np.array([o["lat2"] for o in out]), np.array([o["lon2"] for o in out])


def test_gps_trace_of_a_known_track_comes_back(tmp_path):
    xy = np.loadtxt(need(CENTRELINES / "Shanghai_raceline.csv"), delimiter=",", comments="#")
    x, y = xy[:, 0], xy[:, 1]
    lat, lon = _latlon_from_xy(x, y, 31.3389, 121.2197)            # Shanghai International Circuit
    f = tmp_path / "trace.csv"
    alt = 5.0 + 0.001 * np.arange(len(x))
    f.write_text("time_s,lat_deg,lon_deg,alt_m\n" + "".join(
        f"{0.1 * i:.1f},{a:.10f},{b:.10f},{h:.3f}\n" for i, (a, b, h) in enumerate(zip(lat, lon, alt))))
    gps = im.import_gps(f)
    known = im.track_from_xy(x, y)
    assert gps.closed and gps.meta["kind"] == "gps"
    assert gps.length == pytest.approx(known.length, rel=0.005)
    assert gps.length == pytest.approx(geo.polyline_length(x, y, closed=True), rel=0.005)
    mean_k = np.mean(np.abs(gps.station_curvature_1pm))
    assert mean_k == pytest.approx(np.mean(np.abs(known.station_curvature_1pm)), rel=0.01)
    assert gps.meta["z_m"].min() == pytest.approx(0.0, abs=1e-6)


def test_gps_gpx_and_noisy_trace(tmp_path):
    rng = np.random.default_rng(8)
    th = np.arange(0, 2 * math.pi, 2.0 / 40.0)
    x, y = 40 * np.cos(th), 40 * np.sin(th)                        # R = 40 m circle, 2 m apart
    lat, lon = _latlon_from_xy(x + rng.normal(0, 0.05, len(x)), y + rng.normal(0, 0.05, len(x)), 47.2197, 14.7647)
    f = tmp_path / "lap.gpx"
    pts = "".join(f'<trkpt lat="{a:.10f}" lon="{b:.10f}"><ele>700.0</ele></trkpt>' for a, b in zip(lat, lon))
    f.write_text('<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1">'
                 f"<trk><trkseg>{pts}</trkseg></trk></gpx>")
    track = im.import_track(f, smooth_m=8.0)
    assert track.closed
    assert track.length == pytest.approx(2 * math.pi * 40, rel=0.005)
    assert np.mean(np.abs(track.station_curvature_1pm)) == pytest.approx(1 / 40, rel=0.01)


def test_geodetic_to_enu_small_distances():
    e, n, u = im.geodetic_to_enu([0.0, 0.0, 0.001], [0.0, 0.001, 0.0], lat0_deg=0.0, lon0_deg=0.0)
    assert e[1] == pytest.approx(111.319, rel=1e-4)               # 1e-3 deg of longitude at the equator
    assert n[2] == pytest.approx(110.574, rel=1e-4)               # 1e-3 deg of latitude at the equator
    assert abs(u[1]) < 1e-3


# --- logged laps ----------------------------------------------------------------------------

def _logged_lap(track, channel="ay", rate_hz=20.0, seed=3):
    result = qsslap.simulate(car(), track)
    ch = result.channels
    t = ch["t_s"].to_numpy()
    tt = np.arange(0.0, t[-1], 1.0 / rate_hz)
    tt = np.append(tt, t[-1])
    rng = np.random.default_rng(seed)
    v = np.interp(tt, t, ch["v_mps"].to_numpy())
    ay = np.interp(tt, t, ch["ay_mps2"].to_numpy())
    v_noisy = v + rng.normal(0, 0.05, len(tt))                     # wheel-speed noise
    cols = {"t_s": tt, "v_mps": v_noisy}
    if channel == "ay":
        cols["ay_mps2"] = ay + rng.normal(0, 0.2, len(tt))          # accelerometer noise
    else:
        cols["yaw_rate_degps"] = np.degrees(ay / np.maximum(v, 1e-9)) + rng.normal(0, 0.2, len(tt))
    return result, cols


@pytest.mark.parametrize("channel", ["ay", "yaw"])
def test_logged_lap_reproduces_its_lap_time(tmp_path, channel):
    known = qsslap.load_track(need(SHARED / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"))
    result, cols = _logged_lap(known, channel)
    f = tmp_path / "log.csv"
    names = list(cols)
    f.write_text(",".join(names) + "\n" + "".join(
        ",".join(f"{cols[n][i]:.6f}" for n in names) + "\n" for i in range(len(cols["t_s"]))))
    assert im.detect_kind(f) == "log"
    track = im.import_log(f)
    assert track.closed
    assert track.length == pytest.approx(known.length, rel=0.005)
    again = qsslap.simulate(car(), track)
    assert again.lap_time == pytest.approx(result.lap_time, rel=0.01)


def test_logged_lap_from_distance_with_a_standstill():
    s = np.linspace(0.0, 200.0, 801)
    v = np.where(s < 10, 0.0, 15.0)                                # at rest at the start
    ay = np.where((s > 80) & (s < 120), 15.0**2 / 25.0, 0.0)       # a R = 25 m left turn
    track = im.track_from_log(v, s_m=s, ay_mps2=ay, closed=False, smooth_m=1.0)
    assert not track.closed and track.length == pytest.approx(200.0)
    assert np.interp(100.0, track.station_s_m, track.station_curvature_1pm) == pytest.approx(1 / 25, rel=1e-6)
    assert np.max(np.abs(track.station_curvature_1pm[track.station_s_m < 10])) < 1e-9


# --- malformed input ------------------------------------------------------------------------

def _write(tmp_path, name, text):
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.mark.parametrize("name, text, match", [
    ("few.csv", "x_m,y_m\n0,0\n1,0\n2,1\n", "too few points"),
    ("dup.csv", "x_m,y_m\n0,0\n1,0\n1,0\n2,1\n3,1\n", "duplicate point"),
    ("nan.csv", "x_m,y_m\n0,0\n1,0\nnan,1\n3,1\n4,2\n", "finite number"),
    ("blank.csv", "x_m,y_m\n0,0\n1,0\n,1\n3,1\n4,2\n", "missing value"),
    ("text.csv", "x_m,y_m\n0,0\n1,0\nabc,1\n3,1\n4,2\n", "not a number"),
    ("nox.csv", "a,b\n0,0\n1,0\n", "cannot tell"),
    ("empty.csv", "# nothing\n", "no data rows"),
])
def test_malformed_xy_files_are_rejected(tmp_path, name, text, match):
    f = _write(tmp_path, name, text)
    with pytest.raises(InputError, match=match) as exc:
        im.import_track(f)
    assert str(exc.value).startswith(str(f)) and "\n" not in str(exc.value)


def test_self_crossing_closed_lap_is_rejected(tmp_path):
    t = np.linspace(0, 2 * math.pi, 100, endpoint=False)
    f = _write(tmp_path, "eight.csv", "x_m,y_m\n" + "".join(
        f"{40 * math.sin(a)},{20 * math.sin(2 * a)}\n" for a in t))
    with pytest.raises(InputError, match="crosses itself"):
        im.import_xy(f)
    assert im.import_xy(f, allow_crossing=True).closed


def test_closed_line_that_does_not_close_is_rejected(tmp_path):
    f = _write(tmp_path, "u.csv", "x_m,y_m\n" + "".join(f"{a},{0.01 * a * a}\n" for a in range(0, 60, 2)))
    assert not im.import_xy(f).closed
    with pytest.raises(InputError, match="does not close"):
        im.import_xy(f, closed=True)


@pytest.mark.parametrize("text, match", [
    ("cones_left: [[0, 0], [5, 0], [10, 0]]\ncones_right: []\n", "no cones on this side"),
    ("cones_left: [[0, 0], [5, 0], [10, 0]]\n", "no cones on this side"),
    ("cones_left: [[0, 0], [5, 0]]\ncones_right: [[0, 3], [5, 3], [10, 3]]\n", "need at least 3"),
    ("cones_left: [[0, 0], [5, .nan], [10, 0]]\ncones_right: [[0, 3], [5, 3], [10, 3]]\n", "not a finite number"),
    ("cones_left: [[0, 0], [5, x], [10, 0]]\ncones_right: [[0, 3], [5, 3], [10, 3]]\n", "pairs of numbers"),
    ("- 1\n- 2\n", "expected a mapping"),
    ("cones_left: [[0, 0]\n", "not valid YAML"),
])
def test_malformed_cone_maps_are_rejected(tmp_path, text, match):
    f = _write(tmp_path, "cones.yaml", text)
    with pytest.raises(InputError, match=match):
        im.import_cones(f)


@pytest.mark.parametrize("text, match", [
    ("t_s,v_mps,ay_mps2\n0,10,0\n0.1,10,0\n0.1,10,0\n0.3,10,0\n0.4,10,0\n", "time must increase"),
    ("t_s,v_mps,ay_mps2\n0,1,0\n0.1,1,0\n0.2,1,0\n0.3,1,0\n0.4,10,0\n", "too slow"),
    ("t_s,v_mps\n0,10\n0.1,10\n0.2,10\n0.3,10\n", "no lateral acceleration"),
    ("t_s,ay_mps2\n0,10\n0.1,10\n0.2,10\n0.3,10\n", "no speed column"),
    ("0,10,0\n0.1,10,0\n0.2,10,0\n0.3,10,0\n", "header"),
    ("t_s,v_mps,ay_mps2\n0,10,0\n0.1,10,0\n", "too few samples"),
    ("s_m,v_mps,ay_mps2\n0,10,0\n1,10,0\n0.5,10,0\n3,10,0\n4,10,0\n", "must not decrease"),
    ("t_s,v_mps,ay_mps2\n0,10,0\n0.1,-10,0\n0.2,10,0\n0.3,10,0\n0.4,10,0\n", "negative"),
])
def test_malformed_logs_are_rejected(tmp_path, text, match):
    f = _write(tmp_path, "log.csv", text)
    with pytest.raises(InputError, match=match):
        im.import_log(f)


def test_malformed_gps_is_rejected(tmp_path):
    f = _write(tmp_path, "gps.csv", "lat,lon\n95,10\n95.1,10\n95.2,10\n95.3,10.1\n")
    with pytest.raises(InputError, match=r"line 2 lat: 95 deg is outside -90\.\.90 deg"):
        im.import_gps(f)
    f = _write(tmp_path, "far.csv", "lat,lon\n10,10\n12,10\n14,10\n16,10.1\n")
    with pytest.raises(InputError, match="more than 1 deg"):
        im.import_gps(f)
    with pytest.raises(InputError, match="no such file"):
        im.import_track(tmp_path / "missing.csv")
    with pytest.raises(InputError, match="unknown kind"):
        im.import_track(f, kind="laser")


# --- options per kind -----------------------------------------------------------------------

def _log_file(tmp_path):
    t = np.arange(0.0, 20.0, 0.05)
    return _write(tmp_path, "lap.csv", "t_s,v_mps,ay_mps2\n" + "".join(
        f"{a:.2f},12.0,{144.0 / 30.0 if a > 10.0 else 0.0}\n" for a in t))


def test_options_table_matches_the_importers():
    import inspect

    for kind in im.KINDS:
        params = inspect.signature(im.IMPORTERS[kind]).parameters
        assert set(im.OPTIONS[kind]) == {n for n, p in params.items() if p.kind is p.KEYWORD_ONLY}, kind


@pytest.mark.parametrize("kind, option, value", [
    ("log", "allow_crossing", True),
    ("log", "allow_crossing", False),
    ("log", "circle", "left"),
    ("xy", "circle", "right"),
    ("xy", "v_min_mps", 2.0),
    ("gps", "circle", "left"),
    ("gps", "v_min_mps", 0.0),
    ("cones", "v_min_mps", 3.0),
])
def test_option_of_another_kind_is_refused_before_reading(tmp_path, kind, option, value):
    from qsslap_vehicle.errors import ArgumentError

    missing = tmp_path / "not_there.csv"              # never opened: the refusal comes first
    with pytest.raises(ArgumentError) as exc:
        im.import_track(missing, kind, **{option: value})
    assert exc.value.argument == option
    assert str(exc.value).startswith(f"{option}: does not apply to {kind} data")
    assert "--" not in str(exc.value) and "\n" not in str(exc.value)


def test_option_of_another_kind_is_refused_after_detection(tmp_path):
    from qsslap_vehicle.errors import ArgumentError

    f = _log_file(tmp_path)
    with pytest.raises(ArgumentError, match="allow_crossing: does not apply to log data") as exc:
        im.import_track(f, allow_crossing=True)
    assert exc.value.argument == "allow_crossing"
    with pytest.raises(ArgumentError, match="v_min_mps: does not apply to xy data"):
        im.import_track(circle_file(tmp_path), v_min_mps=1.0)


def circle_file(tmp_path, radius=30.0):
    th = np.arange(0, 2 * math.pi, 2.0 / radius)
    return _write(tmp_path, "ring.csv", "x_m,y_m\n" + "".join(
        f"{radius * math.cos(a)},{radius * math.sin(a)}\n" for a in th))


def test_none_means_not_given_for_every_kind(tmp_path):
    unset = dict(closed=None, smooth_m=None, ds=None, name=None, allow_crossing=None, circle=None, v_min_mps=None)
    log = im.import_track(_log_file(tmp_path), **unset)
    assert log.meta["kind"] == "log" and log.closed and log.meta["v_min_mps"] == im.DEFAULT_V_MIN_MPS
    ring = im.import_track(circle_file(tmp_path), **unset)
    assert ring.meta["kind"] == "xy" and ring.meta["smooth_m"] == im.DEFAULT_SMOOTH_M["xy"]


def test_options_that_apply_are_passed_on(tmp_path):
    log = im.import_track(_log_file(tmp_path), "log", v_min_mps=1.5, closed=False, name="lap 1", smooth_m=1.0)
    assert log.meta["v_min_mps"] == 1.5 and not log.closed and log.name == "lap 1" and log.meta["smooth_m"] == 1.0
    ring = im.import_track(circle_file(tmp_path), allow_crossing=True, ds=2.0)
    assert np.median(np.diff(ring.station_s_m)) == pytest.approx(2.0, rel=0.01)
    lane = _write(tmp_path, "lane.yaml", "cones_left: [[0, 0], [5, 0], [10, 0], [15, 0]]\n"
                  "cones_right: [[0, -3], [5, -3], [10, -3], [15, -3]]\n")
    track = im.import_track(lane, circle="left", allow_crossing=True, closed=False)
    assert track.meta["kind"] == "cones" and not track.closed and track.length == pytest.approx(15.0, rel=0.01)


def test_unknown_option_name_is_a_type_error(tmp_path):
    from qsslap_vehicle.errors import ArgumentTypeError

    with pytest.raises(ArgumentTypeError, match="smooth: is not an option of import_track") as exc:
        im.import_track(tmp_path / "not_there.csv", "xy", smooth=3.0)
    assert exc.value.argument == "smooth" and isinstance(exc.value, TypeError)


# --- importer arguments, checked before the file is read ------------------------------------

def _circle_xy(tmp_path, r=50.0, n=200):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    lines = "\n".join(f"{r * math.cos(t):.6f},{r * math.sin(t):.6f}" for t in a)
    return write_file(tmp_path, "circle.csv", "x_m,y_m\n" + lines + "\n")


@pytest.mark.parametrize("options, argument, error, words", [
    ({"ds": 1e-6}, "ds", ArgumentError, ["below the smallest"]),
    ({"ds": 0.0}, "ds", ArgumentError, ["positive"]),
    ({"ds": "1"}, "ds", ArgumentTypeError, ["number"]),
    ({"smooth_m": 1e6}, "smooth_m", ArgumentError, ["above the limit"]),
    ({"smooth_m": 190.0}, "smooth_m", ArgumentError, ["line's length"]),   # the lap is 314 m
    ({"smooth_m": -1.0}, "smooth_m", ArgumentError, [">= 0"]),
])
def test_importer_arguments_beyond_the_limits(tmp_path, options, argument, error, words):
    f = _circle_xy(tmp_path)
    refused(lambda: im.import_track(f, kind="xy", **options), argument, *words, error=error, argument=argument)


@pytest.mark.parametrize("importer, name", [(im.import_xy, "a.csv"), (im.import_gps, "a.csv"), (im.import_log, "a.csv"),
                                            (im.import_cones, "a.yaml")])
def test_importer_arguments_are_checked_before_the_file_is_read(tmp_path, importer, name):
    fifo = tmp_path / name
    os.mkfifo(fifo)                                       # reading it first would block (or say FIFO)
    refused(lambda: importer(fifo, ds=1e-6), "ds", error=ArgumentError, argument="ds")
    refused(lambda: importer(fifo, smooth_m=1e6), "smooth_m", error=ArgumentError, argument="smooth_m")


def test_log_arguments_beyond_the_limits(tmp_path):
    t = np.arange(0, 10, 0.05)                                 # 10 s at 10 m/s: a 100 m run
    rows = "\n".join(f"{ti:.2f},10,2" for ti in t)
    f = write_file(tmp_path, "log.csv", "t_s,v_mps,ay_mps2\n" + rows + "\n")
    refused(lambda: im.import_log(f, ds=1e-6), "ds", "below the smallest", error=ArgumentError, argument="ds")
    refused(lambda: im.import_log(f, smooth_m=1e6), "smooth_m", "above the limit", error=ArgumentError,
            argument="smooth_m")
    refused(lambda: im.import_log(f, smooth_m=60.0), "smooth_m", "line's length", error=ArgumentError,
            argument="smooth_m")


@pytest.mark.parametrize("call", [
    lambda f: im.import_track(f, kind="xy", closed="no"),
    lambda f: im.import_xy(f, closed="no"),
    lambda f: im.import_gps(f, closed=1),
    lambda f: im.import_log(f, closed="false"),
    lambda f: im.import_cones(f, closed="no"),
])
def test_importers_refuse_a_closed_that_is_not_a_bool_before_reading(tmp_path, call):
    fifo = tmp_path / "a.csv"
    os.mkfifo(fifo)                                       # reading it first would block (or say FIFO)
    refused(lambda: call(fifo), "closed", error=ArgumentTypeError, argument="closed")


def test_messages_name_parameters_not_flags(tmp_path):
    f = write_file(tmp_path, "what.csv", "a_m,b_m\n0,0\n1,1\n2,0\n3,1\n")
    msg = refused(lambda: im.import_track(f), "kind=", "header")
    assert "--" not in msg
    eight = [(10 * math.sin(t), 5 * math.sin(2 * t)) for t in np.linspace(0, 2 * np.pi, 80, endpoint=False)]
    g = write_file(tmp_path, "eight.csv", "x_m,y_m\n" + "\n".join(f"{x:.6f},{y:.6f}" for x, y in eight) + "\n")
    msg = refused(lambda: im.import_xy(g, closed=True, smooth_m=1.0), "allow_crossing=True", "crosses itself")
    assert "--" not in msg


# --- GPS plausibility, x/y beyond any frame -------------------------------------------------

def _latlon_circle(lat0, lon0, r_m=100.0, n=120):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    dlat = np.degrees(r_m * np.sin(a) / 6371000.0)
    dlon = np.degrees(r_m * np.cos(a) / (6371000.0 * math.cos(math.radians(lat0))))
    lon = (lon0 + dlon + 180.0) % 360.0 - 180.0          # as a receiver writes it: within +-180
    return lat0 + dlat, lon


def _gps_csv(tmp_path, lat, lon, header="lat_deg,lon_deg", order="latlon", name="gps.csv"):
    cols = zip(lat, lon) if order == "latlon" else zip(lon, lat)
    text = (header + "\n" if header else "") + "\n".join(f"{a:.9f},{b:.9f}" for a, b in cols) + "\n"
    return write_file(tmp_path, name, text)


def test_gps_across_the_date_line_is_unwrapped(tmp_path):
    lat, lon = _latlon_circle(-16.5, 180.0)               # Fiji: the trace straddles 180 deg
    assert lon.min() < -179.99 and lon.max() > 179.99
    with deadline():
        track = im.import_gps(_gps_csv(tmp_path, lat, lon), smooth_m=5.0)
    ref = im.import_gps(_gps_csv(tmp_path, *_latlon_circle(-16.5, 170.0), name="ref.csv"), smooth_m=5.0)
    assert track.closed
    assert track.length == pytest.approx(2 * math.pi * 100.0, rel=0.01)
    assert track.length == pytest.approx(ref.length, rel=1e-6)


@pytest.mark.parametrize("lat, lon, field, words", [
    (95.0, 10.0, "line 4 lat_deg", ["95 deg is outside -90..90", "swapped"]),
    (45.0, 190.0, "line 4 lon_deg", ["190 deg is outside -180..180"]),
    (-120.0, 150.0, "line 4 lat_deg", ["outside -90..90"]),
])
def test_gps_out_of_range_names_the_line(tmp_path, lat, lon, field, words):
    la, lo = _latlon_circle(45.0, 10.0)
    la[2], lo[2] = lat, lon
    refused(lambda: im.import_gps(_gps_csv(tmp_path, la, lo)), "gps.csv", field, *words)


def test_gps_column_order_comes_from_the_names_or_the_option(tmp_path):
    lat, lon = _latlon_circle(47.2, 8.5)                   # both below 90: a swap is undetectable
    named = im.import_gps(_gps_csv(tmp_path, lat, lon, header="lon,lat", order="lonlat", name="n.csv"))
    lonlat = _gps_csv(tmp_path, lat, lon, header=None, order="lonlat", name="h.csv")
    given = im.import_track(lonlat, kind="gps", latlon_order="lonlat")
    assert given.length == pytest.approx(named.length, rel=1e-12)
    np.testing.assert_allclose(given.station_curvature_1pm, named.station_curvature_1pm, atol=1e-12)
    swapped = im.import_gps(lonlat)                         # read as lat, lon: a different (wrong) line
    assert abs(swapped.length - named.length) > 1.0
    # the option contradicting the names, given for GPX, or for another kind, or a bad value
    refused(lambda: im.import_gps(_gps_csv(tmp_path, lat, lon, name="c.csv"), latlon_order="lonlat"),
            "latlon_order", "contradicts", error=ArgumentError, argument="latlon_order")
    gpx = write_file(tmp_path, "t.gpx", "<gpx><trk><trkseg>" + "".join(
        f'<trkpt lat="{a}" lon="{b}"/>' for a, b in zip(lat, lon)) + "</trkseg></trk></gpx>")
    refused(lambda: im.import_gps(gpx, latlon_order="latlon"), "latlon_order", "GPX", error=ArgumentError)
    refused(lambda: im.import_track(_circle_xy(tmp_path), kind="xy", latlon_order="latlon"), "latlon_order",
            "does not apply to xy", error=ArgumentError, argument="latlon_order")
    refused(lambda: im.import_gps(lonlat, latlon_order="yx"), "latlon_order", "latlon, lonlat",
            error=ArgumentError, argument="latlon_order")


def test_gpx_out_of_range_names_the_point(tmp_path):
    lat, lon = _latlon_circle(45.0, 10.0)
    lat[5] = 91.0
    gpx = write_file(tmp_path, "t.gpx", "<gpx><trk><trkseg>" + "".join(
        f'<trkpt lat="{a}" lon="{b}"/>' for a, b in zip(lat, lon)) + "</trkseg></trk></gpx>")
    refused(lambda: im.import_gps(gpx), "t.gpx", "trkpt 6 latitude", "outside -90..90")


def test_xy_coordinates_beyond_any_frame_name_the_point(tmp_path):
    f = write_file(tmp_path, "far.csv", "x_m,y_m\n0,0\n1e300,0\n2e300,1e300\n0,1e300\n")
    refused(lambda: im.import_xy(f), "far.csv", "point 2", "beyond the limit")


# --- logged laps: implausible samples -------------------------------------------------------

def _log(tmp_path, column, values, v=15.0):
    t = np.arange(len(values)) * 0.05
    rows = "\n".join(f"{ti:.2f},{v},{a}" for ti, a in zip(t, values))
    return write_file(tmp_path, "log.csv", f"t_s,v_mps,{column}\n{rows}\n")


@pytest.mark.parametrize("column, value, words", [
    ("ay_mps2", 2000.0, ["line 42 ay_mps2", "lateral acceleration 2000 m/s^2", "limit of 50 m/s^2"]),
    ("ay_mps2", -98.1, ["line 42 ay_mps2", "98.1 m/s^2"]),
    ("ay_g", 9.0, ["line 42 ay_g", "88.2", "about 5 g"]),
    ("yaw_rate_radps", 5.0, ["line 42 yaw_rate_radps", "yaw rate x speed 75 m/s^2", "5 rad/s at 15 m/s"]),
    ("yaw_rate_degps", 300.0, ["line 42 yaw_rate_degps", "yaw rate x speed"]),
])
def test_log_implausible_lateral_names_the_sample(tmp_path, column, value, words):
    vals = np.full(400, 0.5 if "yaw" not in column else 0.02)
    vals[40] = value                                  # line 42: header is line 1, sample 1 line 2
    refused(lambda: im.import_log(_log(tmp_path, column, vals)), "log.csv", *words)


def test_log_array_api_names_the_sample():
    v = np.full(100, 20.0)
    ay = np.zeros(100)
    ay[9] = 60.0
    refused(lambda: im.track_from_log(v, t_s=np.arange(100) * 0.1, ay_mps2=ay), "sample 10 lateral acceleration",
            "60 m/s^2")


# --- cone maps and GPX: sizes refused before the work ---------------------------------------

def _cone_map(tmp_path, n, r_in, r_out):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    side = {r: "\n".join(f"- [{r * math.cos(t):.4f}, {r * math.sin(t):.4f}]" for t in a) for r in (r_in, r_out)}
    return write_file(tmp_path, "map.yaml", f"cones_left:\n{side[r_in]}\ncones_right:\n{side[r_out]}\n")


@pytest.mark.parametrize("n, r_in, r_out, field, words", [
    (1001, 100.0, 104.0, "cones_left", ["1,001 cones on this side", "limit of 1,000"]),
    (200, 1e6, 1.00001e6, "cones", ["more than the limit of 16,000,000"]),       # 6000 km of cones
    (200, 1e300, 1.1e300, "cones_left[0]", ["beyond the limit of 1e+08 m"]),
])
def test_cone_maps_beyond_the_size_limits_name_the_side(tmp_path, n, r_in, r_out, field, words):
    refused(lambda: im.import_cones(_cone_map(tmp_path, n, r_in, r_out)), "map.yaml", field, *words)


def test_gpx_beyond_the_point_limit_is_refused_while_it_is_read(tmp_path, monkeypatch):
    from qsslap.io.importers import gps

    monkeypatch.setattr(gps, "MAX_GPX_POINTS", 50)
    pts = "".join(f'<trkpt lat="{31 + 1e-4 * math.sin(i / 9):.7f}" lon="{121 + 1e-4 * math.cos(i / 9):.7f}"/>'
                  for i in range(51))
    path = write_file(tmp_path, "t.gpx", f'<gpx xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>{pts}'
                 "</trkseg></trk></gpx>")
    refused(lambda: im.import_gps(path), "t.gpx", "trkpt", "limit of 50 points")


def test_gpx_points_are_read_as_a_stream_in_order(tmp_path):
    """The reader drops the points it has read in batches: every point is still read, in order."""
    from qsslap.io.importers.gps import _read_gpx

    n = 10_000
    pts = "\n".join(f'<trkpt lat="{31 + i * 1e-7:.7f}" lon="{121 + i * 2e-7:.7f}"><ele>{i % 5}</ele></trkpt>'
                    for i in range(n))
    path = write_file(tmp_path, "t.gpx", f'<gpx xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>{pts}'
                 '</trkseg></trk><rte><rtept lat="x" lon="1"/></rte></gpx>')
    lat, lon, ele = _read_gpx(path)
    np.testing.assert_array_equal(lat, [float(f"{31 + i * 1e-7:.7f}") for i in range(n)])
    np.testing.assert_array_equal(lon, [float(f"{121 + i * 2e-7:.7f}") for i in range(n)])
    np.testing.assert_array_equal(ele, [float(i % 5) for i in range(n)])


def test_a_cone_map_beyond_the_size_limit_is_refused_before_it_is_parsed(tmp_path):
    path = write_file(tmp_path, "map.yaml", "cones_left: []\n# " + "x" * limits.MAX_CONE_MAP_BYTES + "\n")
    refused(lambda: im.import_cones(path), "map.yaml", f"limit of {limits.MAX_CONE_MAP_BYTES:,} bytes")
