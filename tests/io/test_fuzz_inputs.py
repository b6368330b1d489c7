"""Hostile inputs: every class of issue 15 is refused with one line naming the input, quickly.

Each case is made here, at test time (FIFOs with ``os.mkfifo`` in ``tmp_path``, corrupted
OptimumLap files re-signed from the shared originals, GPS traces and logs written to tmp_path);
nothing is committed.  Each asserts the library's ``InputError`` (or ``ArgumentError`` /
``ArgumentTypeError`` for an API argument), a one-line message naming the input, and that the
refusal comes within a few seconds (a SIGALRM turns a hang into a failure).  The hypothesis
fuzzer at the end feeds random bytes and random lines to the track CSV reader.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import signal
import struct
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import qsslap
from qsslap.io import importers as im
from qsslap.io.tables import read_table
from qsslap.model import limits
from qsslap.model.track import Segment, Track, mesh_optimumlap
from qsslap_vehicle.dotnet import BinaryStream
from qsslap_vehicle.errors import ArgumentError, ArgumentTypeError, InputError
from tests.helpers import ROOT, examples, shared_path

SECONDS = 5  #: a refusal must come within this
ROOT_RS8 = ROOT / "vehicles" / "rs8.toml"


@contextlib.contextmanager
def deadline(seconds=SECONDS):
    """Fail (instead of hanging) if the block takes longer than ``seconds``."""
    def alarm(signum, frame):
        raise TimeoutError(f"took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    t0 = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert time.monotonic() - t0 < seconds


def refused(call, *names, error=InputError, argument=None):
    """Run ``call``; it must raise ``error`` with a one-line message containing every ``names``."""
    with deadline(), pytest.raises(error) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg and "Traceback" not in msg, msg
    for name in names:
        assert name in msg, f"{name!r} not in {msg!r}"
    if argument is not None:
        assert info.value.argument == argument, msg
    return msg


def write(tmp_path, name, text):
    p = tmp_path / name
    (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return p


# ----------------------------------------------------------------------------- not regular files

READERS = {
    "track.csv": qsslap.load_track,
    "track.OLTra": qsslap.load_track,
    "car.toml": qsslap.load_vehicle,
    "car.OLVeh": qsslap.load_vehicle,
    "line.csv": lambda p: im.import_track(p, kind="xy"),
    "detect.csv": im.import_track,
    "trace.gpx": im.import_gps,
    "map.yaml": im.import_cones,
    "table.csv": read_table,
}


@pytest.mark.parametrize("name", READERS)
def test_fifo_is_refused_without_blocking(tmp_path, name):
    fifo = tmp_path / name
    os.mkfifo(fifo)
    refused(lambda: READERS[name](fifo), str(fifo), "FIFO", "not a regular file")


@pytest.mark.parametrize("name", READERS)
def test_directory_is_refused(tmp_path, name):
    d = tmp_path / name
    d.mkdir()
    refused(lambda: READERS[name](d), str(d), "directory")


@pytest.mark.parametrize("call, argument", [
    (lambda: qsslap.load_track(None), "path"),
    (lambda: qsslap.load_track(Track("t", False, (Segment(10.0),))), "path"),
    (lambda: im.import_track(None), "path"),
    (lambda: im.import_gps(3.0), "path"),
    (lambda: read_table(None), "path"),
    (lambda: qsslap.load_vehicle(None), "path"),
])
def test_a_non_path_names_the_argument(call, argument):
    with deadline():
        try:
            call()
        except ArgumentTypeError as exc:
            assert exc.argument == argument and isinstance(exc, TypeError) and "file path" in str(exc)
            return
        except Exception as exc:  # noqa: BLE001 - any other error is the failure under test
            raise AssertionError(f"{type(exc).__name__}: {exc}") from None
    raise AssertionError("accepted")


# ----------------------------------------------------------------------------- track CSV magnitudes

SEG = "# closed: false\nkind,length_m,radius_m\n"


@pytest.mark.parametrize("rows, field, words", [
    ("straight,2e9,\n", "line 3 length", ["longer than the limit", "100000 m"]),
    ("straight,1e12,\n", "line 3 length", ["longer than the limit"]),
    ("straight,1e300,\n", "line 3 length", ["longer than the limit"]),
    ("straight,1e-300,\n", "line 3 length", ["shorter than the limit"]),
    ("left,10,1e-53\n", "line 3 radius", ["tighter than the limit"]),
    ("left,10,1e300\n", "line 3 radius", ["implausible, use a straight"]),
    ("straight,99000,\n" * 11, "length_m", ["more than the limit", "1e+06 m"]),
])
def test_segment_track_magnitudes(tmp_path, rows, field, words):
    refused(lambda: qsslap.load_track(write(tmp_path, "t.csv", SEG + rows)), "t.csv", field, *words)


STA = "# closed: false\ns_m,curvature_1pm\n"


@pytest.mark.parametrize("rows, field, words", [
    ("0,0\n2e12,0\n", "s_m", ["more than the limit"]),
    ("0,0\n1,1e300\n", "line 4 curvature_1pm", ["tighter than the limit"]),
    ("0,0\n1,-3\n", "line 4 curvature_1pm", ["radius 0.5 m"]),
])
def test_station_track_magnitudes(tmp_path, rows, field, words):
    refused(lambda: qsslap.load_track(write(tmp_path, "t.csv", STA + rows)), "t.csv", field, *words)


# ----------------------------------------------------------------------------- meshes

@pytest.mark.parametrize("track, ds", [
    (Track("huge", False, (Segment(2e9),)), 0.5),                 # a 2e9 m segment built in Python
    (Track("lap", True, (Segment(1000.0),)), 1e-6),                # ds 1e-6
    (Track("lap", True, (Segment(1000.0),)), 1e-4),                # below the smallest ds
    (Track("long", False, (Segment(99e3),) * 10), 0.1),            # 1e7 nodes
    (Track("st", False, (), np.array([0.0, 1e6]), np.zeros(2)), 0.01),
])
def test_mesh_size_is_refused_up_front(track, ds):
    msg = refused(lambda: track.mesh(ds), "ds", error=ArgumentError, argument="ds")
    assert "limit" in msg or "smallest" in msg
    if track.segments:
        refused(lambda: mesh_optimumlap(track, ds), "ds", error=ArgumentError, argument="ds")


def test_mesh_limit_message_gives_a_spacing_that_works():
    track = Track("long", False, (Segment(99e3),) * 10)
    msg = refused(lambda: track.mesh(0.1), "ds >=", error=ArgumentError, argument="ds")
    ds = float(msg.rsplit("ds >= ", 1)[1].split()[0]) * 1.001
    assert limits.check_mesh_size(track.length, ds) <= limits.MAX_MESH_NODES
    assert track.mesh(5.0).n == 198_001                      # well inside the limit: meshed


@pytest.mark.parametrize("s, k, field", [
    ([0.0, 1.0, 2.0], [0.0, 0.0], "station_curvature_1pm"),
    ([0.0, 2.0, 1.0], [0.0, 0.0, 0.0], "station_s_m"),
    ([0.0, 1.0, 1.0], [0.0, 0.0, 0.0], "station_s_m"),
    ([0.0, math.nan, 2.0], [0.0, 0.0, 0.0], "station_s_m"),
    ([0.0, 1.0, 2.0], [0.0, math.inf, 0.0], "station_curvature_1pm"),
    ([[0.0, 1.0]], [[0.0, 0.0]], "station_s_m"),
    ([0.0], [0.0], "station_s_m"),
    (["a", "b"], [0.0, 0.0], "station_s_m"),
])
def test_station_track_arrays_name_the_field(s, k, field):
    refused(lambda: Track("t", False, (), s, k, source="<api>"), "<api>", field, error=ArgumentError,
            argument=field)


# ----------------------------------------------------------------------------- importer arguments

def _circle_xy(tmp_path, r=50.0, n=200):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    lines = "\n".join(f"{r * math.cos(t):.6f},{r * math.sin(t):.6f}" for t in a)
    return write(tmp_path, "circle.csv", "x_m,y_m\n" + lines + "\n")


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
    f = write(tmp_path, "log.csv", "t_s,v_mps,ay_mps2\n" + rows + "\n")
    refused(lambda: im.import_log(f, ds=1e-6), "ds", "below the smallest", error=ArgumentError, argument="ds")
    refused(lambda: im.import_log(f, smooth_m=1e6), "smooth_m", "above the limit", error=ArgumentError,
            argument="smooth_m")
    refused(lambda: im.import_log(f, smooth_m=60.0), "smooth_m", "line's length", error=ArgumentError,
            argument="smooth_m")


# ----------------------------------------------------------------------------- corrupted OptimumLap tracks

def _oltra_arrays(body: bytes):
    """Offsets of the first value of the segment length and radius arrays, and the arrays."""
    s = BinaryStream(body, "<probe>")
    s.byte("v")
    for _ in range(8):
        s.string("header")
    s.string("description")
    s.float64("header number")
    s.string("country")
    s.string("city")
    for _ in range(4):
        s.byte("flag")
    at_len = s.pos + 4
    lengths = s.float64_array("length")
    at_rad = s.pos + 4
    radii = s.float64_array("radius")
    return at_len, at_rad, lengths, radii


@pytest.mark.parametrize("array, value, field, words", [
    ("length", 1e12, "segment {} length", ["longer than the limit"]),        # compat hung
    ("length", 1e300, "segment {} length", ["longer than the limit"]),
    ("length", 6.8e-43, "segment {} length", ["shorter than the limit"]),    # energy, fuel, CO2 NaN
    ("radius", 8e-53, "segment {} radius", ["tighter than the limit"]),      # curvature overflow
    ("radius", 1e300, "segment {} radius", ["implausible"]),
])
def test_corrupted_oltra_with_valid_sha1(tmp_path, array, value, field, words):
    raw = shared_path("reference", "optimumlap", "raw", "FSAE Skidpads.OLTra").read_bytes()
    body = bytearray(raw[:-20])
    at_len, at_rad, lengths, radii = _oltra_arrays(bytes(body))
    k = next(i for i, r in enumerate(radii) if r > 0)    # a corner: both fields mean something there
    struct.pack_into("<d", body, (at_len if array == "length" else at_rad) + 8 * k, value)
    f = write(tmp_path, "t.OLTra", bytes(body) + hashlib.sha1(bytes(body)).digest())
    refused(lambda: qsslap.load_track(f), "t.OLTra", field.format(k + 1), *words)


# ----------------------------------------------------------------------------- GPS plausibility

def _latlon_circle(lat0, lon0, r_m=100.0, n=120):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    dlat = np.degrees(r_m * np.sin(a) / 6371000.0)
    dlon = np.degrees(r_m * np.cos(a) / (6371000.0 * math.cos(math.radians(lat0))))
    lon = (lon0 + dlon + 180.0) % 360.0 - 180.0          # as a receiver writes it: within +-180
    return lat0 + dlat, lon


def _gps_csv(tmp_path, lat, lon, header="lat_deg,lon_deg", order="latlon", name="gps.csv"):
    cols = zip(lat, lon) if order == "latlon" else zip(lon, lat)
    text = (header + "\n" if header else "") + "\n".join(f"{a:.9f},{b:.9f}" for a, b in cols) + "\n"
    return write(tmp_path, name, text)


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


def test_gps_column_order(tmp_path):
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
    gpx = write(tmp_path, "t.gpx", "<gpx><trk><trkseg>" + "".join(
        f'<trkpt lat="{a}" lon="{b}"/>' for a, b in zip(lat, lon)) + "</trkseg></trk></gpx>")
    refused(lambda: im.import_gps(gpx, latlon_order="latlon"), "latlon_order", "GPX", error=ArgumentError)
    refused(lambda: im.import_track(_circle_xy(tmp_path), kind="xy", latlon_order="latlon"), "latlon_order",
            "does not apply to xy", error=ArgumentError, argument="latlon_order")
    refused(lambda: im.import_gps(lonlat, latlon_order="yx"), "latlon_order", "latlon, lonlat",
            error=ArgumentError, argument="latlon_order")


def test_gpx_out_of_range_names_the_point(tmp_path):
    lat, lon = _latlon_circle(45.0, 10.0)
    lat[5] = 91.0
    gpx = write(tmp_path, "t.gpx", "<gpx><trk><trkseg>" + "".join(
        f'<trkpt lat="{a}" lon="{b}"/>' for a, b in zip(lat, lon)) + "</trkseg></trk></gpx>")
    refused(lambda: im.import_gps(gpx), "t.gpx", "trkpt 6 latitude", "outside -90..90")


def test_xy_coordinates_beyond_any_frame(tmp_path):
    f = write(tmp_path, "far.csv", "x_m,y_m\n0,0\n1e300,0\n2e300,1e300\n0,1e300\n")
    refused(lambda: im.import_xy(f), "far.csv", "point 2", "beyond the limit")


# ----------------------------------------------------------------------------- logged laps

def _log(tmp_path, column, values, v=15.0):
    t = np.arange(len(values)) * 0.05
    rows = "\n".join(f"{ti:.2f},{v},{a}" for ti, a in zip(t, values))
    return write(tmp_path, "log.csv", f"t_s,v_mps,{column}\n{rows}\n")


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


# ----------------------------------------------------------------------------- cone maps

def _cone_map(tmp_path, n, r_in, r_out):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    side = {r: "\n".join(f"- [{r * math.cos(t):.4f}, {r * math.sin(t):.4f}]" for t in a) for r in (r_in, r_out)}
    return write(tmp_path, "map.yaml", f"cones_left:\n{side[r_in]}\ncones_right:\n{side[r_out]}\n")


@pytest.mark.parametrize("n, r_in, r_out, field, words", [
    (1001, 100.0, 104.0, "cones_left", ["1,001 cones on this side", "limit of 1,000"]),
    (200, 1e6, 1.00001e6, "cones", ["more than the limit of 16,000,000"]),       # 6000 km of cones
    (200, 1e300, 1.1e300, "cones_left[0]", ["beyond the limit of 1e+08 m"]),
])
def test_cone_map_size(tmp_path, n, r_in, r_out, field, words):
    refused(lambda: im.import_cones(_cone_map(tmp_path, n, r_in, r_out)), "map.yaml", field, *words)


# ----------------------------------------------------------------------------- messages name parameters

def test_messages_name_parameters_not_flags(tmp_path):
    f = write(tmp_path, "what.csv", "a_m,b_m\n0,0\n1,1\n2,0\n3,1\n")
    msg = refused(lambda: im.import_track(f), "kind=", "header")
    assert "--" not in msg
    eight = [(10 * math.sin(t), 5 * math.sin(2 * t)) for t in np.linspace(0, 2 * np.pi, 80, endpoint=False)]
    g = write(tmp_path, "eight.csv", "x_m,y_m\n" + "\n".join(f"{x:.6f},{y:.6f}" for x, y in eight) + "\n")
    msg = refused(lambda: im.import_xy(g, closed=True, smooth_m=1.0), "allow_crossing=True", "crosses itself")
    assert "--" not in msg


# ----------------------------------------------------------------------------- the track CSV fuzzer

TOKENS = ["kind", "length_m", "radius_m", "s_m", "curvature_1pm", "x_m", "y_m", "straight", "left", "right",
          "", " ", "nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-0", "1", "-1", "9.125", "75",
          "1e5", "2e9", "abc", "\u00e9", '"', "#", "# closed: true", "# closed: maybe", "# name: x"]
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.integers(-10**12, 10**12).map(str), st.sampled_from(TOKENS))
line = st.lists(numbers, min_size=0, max_size=5).map(",".join)
header = st.sampled_from(["kind,length_m,radius_m", "s_m,curvature_1pm", "s_m,curvature_1pm,x_m,y_m",
                          "kind,length_m", "x,y", ""])
csv_text = st.builds(lambda d, h, rows: "\n".join(d + [h] + rows) + "\n",
                     st.lists(st.sampled_from(["# closed: true", "# closed: false", "# name: fuzz", "#", ""]),
                              max_size=3),
                     header, st.lists(line, max_size=30))


def _read_or_refuse(path):
    """The reader's contract on any file: a Track (whose mesh is sane) or a one-line InputError."""
    with deadline():
        try:
            track = qsslap.load_track(path)
        except InputError as exc:
            assert "\n" not in str(exc)
            return
        ds = max(0.5, track.length / 20_000)
        mesh = track.mesh(ds)
        assert np.all(np.isfinite(mesh.curvature_1pm)) and np.all(np.diff(mesh.s_m) > 0)
        assert np.max(np.abs(mesh.curvature_1pm)) <= limits.MAX_CURVATURE_1PM


SETTINGS = settings(max_examples=examples(150), deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(text=csv_text)
def test_fuzz_track_csv_lines(tmp_path, text):
    p = tmp_path / "fuzz.csv"
    p.write_text(text, encoding="utf-8")
    _read_or_refuse(p)


wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, -1.0, 1e-300, 1e-4, 0.49, 1e5 + 1, 1e6 + 1, 2e9, 1e300]))
plausible = st.floats(min_value=0.5, max_value=5000.0)
magnitude = st.one_of(plausible, plausible, plausible, plausible, wild)         # mostly plausible
segment_row = st.tuples(st.sampled_from(["straight", "left", "right"]), magnitude,
                        st.one_of(st.none(), magnitude))
segment_csv = st.lists(segment_row, min_size=1, max_size=8).map(
    lambda rows: SEG + "".join(f"{k},{L!r},{'' if r is None or k == 'straight' else repr(r)}\n" for k, L, r in rows))
curvature = st.one_of(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), wild)
station_csv = st.lists(st.tuples(magnitude, curvature), min_size=1, max_size=8).map(
    lambda rows: STA + "0,0\n" + "".join(f"{s!r},{k!r}\n" for s, k in zip(np.cumsum([r[0] for r in rows]).tolist(),
                                                                           [r[1] for r in rows])))


@SETTINGS
@given(text=st.one_of(segment_csv, station_csv))
def test_fuzz_track_csv_numbers(tmp_path, text):
    p = tmp_path / "fuzz.csv"
    p.write_text(text, encoding="utf-8")
    _read_or_refuse(p)


@SETTINGS
@given(data=st.binary(max_size=400), prefix=st.sampled_from([b"", b"kind,length_m,radius_m\n",
                                                             b"s_m,curvature_1pm\n"]))
def test_fuzz_track_csv_bytes(tmp_path, data, prefix):
    p = tmp_path / "fuzz.csv"
    p.write_bytes(prefix + data)
    _read_or_refuse(p)


# ----------------------------------------------------------------------------- sizes: refused before the work

LOG_HEADER = b"t_s,v_mps,ay_mps2\n"


@pytest.mark.parametrize("reader, ending", [
    (lambda p: im.import_track(p, kind="log"), b"\n"),
    (lambda p: im.import_track(p, kind="xy"), b"\n"),
    (lambda p: im.import_track(p, kind="gps"), b"\n"),
    (im.import_track, b"\n"),
    (read_table, b"\r\n"),
    (read_table, b"\r"),
])
def test_a_table_beyond_the_line_limit_is_refused_before_it_is_split(tmp_path, reader, ending):
    """A 10 M-row log took 2 min 42 s and 5.7 GB to import (and ``correlate`` gave nothing after 180 s)."""
    rows = limits.MAX_TABLE_LINES  # with the header: one line too many
    path = write(tmp_path, "huge.csv", LOG_HEADER.replace(b"\n", ending) + b"1.5,15.0,0.5" + ending * 1 +
                 (b"0.5,15.0,0.5" + ending) * (rows - 1))
    refused(lambda: reader(path), "huge.csv", "lines", f"{rows + 1:,} lines", f"limit of {rows:,}")


def test_a_table_at_the_line_limit_is_read(tmp_path):
    lines = [f"{i},{i % 7}" for i in range(50)]
    path = write(tmp_path, "t.csv", "x_m,y_m\n" + "\n".join(lines) + "\n")
    assert len(read_table(path, max_lines=51).rows) == 50
    refused(lambda: read_table(path, max_lines=50), "t.csv", "51 lines", "limit of 50")


def test_correlate_refuses_a_log_beyond_the_line_limit_before_any_work(tmp_path):
    from qsslap.analysis.correlate import correlate

    path = write(tmp_path, "huge.csv", LOG_HEADER + b"0.5,15.0,0.5\n" * limits.MAX_TABLE_LINES)
    refused(lambda: correlate(ROOT_RS8, path), "huge.csv", "lines", f"limit of {limits.MAX_TABLE_LINES:,}")


def test_correlate_refuses_a_log_longer_than_its_limit_before_the_fit(tmp_path, monkeypatch):
    from qsslap.analysis import correlate as cmod

    def lap(*args, **kw):
        raise AssertionError("simulated")

    monkeypatch.setattr(cmod, "_lap", lap)
    t = np.arange(0.0, 2000.0, 0.05)                      # 2000 s at 30 m/s: a 60 km "lap"
    rows = "\n".join(f"{ti:.2f},30.0,{2.0 * math.sin(ti / 7):.4f}" for ti in t)
    path = write(tmp_path, "long.csv", "t_s,v_mps,ay_mps2\n" + rows + "\n")
    refused(lambda: cmod.correlate(ROOT_RS8, path), "long.csv", "distance", "60 km", "limit of 50 km")


@pytest.mark.parametrize("quoted", [True, False])
def test_a_cell_over_the_csv_field_limit_names_the_file_and_line(tmp_path, quoted):
    """A field over 131 kB was the csv module's own error (an internal error)."""
    cell = "7" * 200_000
    text = f"x_m,y_m\n0,0\n1,{chr(34) + cell + chr(34) if quoted else cell + 'x'}\n2,0\n"
    path = write(tmp_path, "wide.csv", text)
    msg = refused(lambda: im.import_xy(path), "wide.csv", "line 3")
    assert len(msg) < 300, msg
    msg = refused(lambda: qsslap.load_track(write(tmp_path, "t.csv", "# closed: false\nkind,length_m,radius_m\n"
                                                  f"straight,{chr(34) + cell + chr(34) if quoted else cell + 'x'},\n")),
                  "t.csv", "line 3")
    assert len(msg) < 300, msg


def test_gpx_beyond_the_point_limit_is_refused_while_it_is_read(tmp_path, monkeypatch):
    from qsslap.io.importers import gps

    monkeypatch.setattr(gps, "MAX_GPX_POINTS", 50)
    pts = "".join(f'<trkpt lat="{31 + 1e-4 * math.sin(i / 9):.7f}" lon="{121 + 1e-4 * math.cos(i / 9):.7f}"/>'
                  for i in range(51))
    path = write(tmp_path, "t.gpx", f'<gpx xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>{pts}'
                 "</trkseg></trk></gpx>")
    refused(lambda: im.import_gps(path), "t.gpx", "trkpt", "limit of 50 points")


def test_gpx_points_are_read_as_a_stream_in_order(tmp_path):
    """The reader drops the points it has read in batches: every point is still read, in order."""
    from qsslap.io.importers.gps import _read_gpx

    n = 10_000
    pts = "\n".join(f'<trkpt lat="{31 + i * 1e-7:.7f}" lon="{121 + i * 2e-7:.7f}"><ele>{i % 5}</ele></trkpt>'
                    for i in range(n))
    path = write(tmp_path, "t.gpx", f'<gpx xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>{pts}'
                 '</trkseg></trk><rte><rtept lat="x" lon="1"/></rte></gpx>')
    lat, lon, ele = _read_gpx(path)
    np.testing.assert_array_equal(lat, [float(f"{31 + i * 1e-7:.7f}") for i in range(n)])
    np.testing.assert_array_equal(lon, [float(f"{121 + i * 2e-7:.7f}") for i in range(n)])
    np.testing.assert_array_equal(ele, [float(i % 5) for i in range(n)])


def test_a_cone_map_beyond_the_size_limit_is_refused_before_it_is_parsed(tmp_path):
    path = write(tmp_path, "map.yaml", "cones_left: []\n# " + "x" * limits.MAX_CONE_MAP_BYTES + "\n")
    refused(lambda: im.import_cones(path), "map.yaml", f"limit of {limits.MAX_CONE_MAP_BYTES:,} bytes")


@pytest.mark.parametrize("text", [
    "a = " + "[" * 100_000 + "]" * 100_000,
    "a" + ".a" * 100_000 + " = 1",
])
def test_competition_toml_nested_too_deeply_is_one_line(tmp_path, text):
    from qsslap.analysis.points import load_competition

    path = write(tmp_path, "competition.toml", text + "\n")
    refused(lambda: load_competition(path), "competition.toml", "nested")


# ----------------------------------------------------------------------------- segments, closed: no silent nonsense

@pytest.mark.parametrize("args, field, words", [
    ((20.0, 10.0, 5), "direction", ["+1 (left), -1 (right) or 0", "got 5"]),     # scaled the curvature 5 x
    ((20.0, 10.0, -7), "direction", ["got -7"]),
    ((20.0, 10.0, 0.5), "direction", ["got 0.5"]),
    ((20.0, 10.0, True), "direction", ["got True"]),
    ((20.0, 10.0, "1"), "direction", ["got '1'"]),
    ((20.0, -10.0, 1), "radius_m", ["finite number of metres > 0", "got -10"]),     # was accepted
    ((20.0, math.nan, 1), "radius_m", ["got nan"]),                                  # "the car cannot move"
    ((20.0, math.inf, -1), "radius_m", ["got inf"]),
    ((20.0, 0.0, 1), "radius_m", ["needs a radius > 0 m"]),
    ((20.0, 10.0), "direction", ["is 0 (a straight) but radius_m is 10"]),
    ((math.nan, 10.0, 1), "length_m", ["got nan"]),                                  # "use ds >= nan m"
    ((math.inf,), "length_m", ["got inf"]),
    ((0.0,), "length_m", ["> 0", "got 0.0"]),
    ((-5.0,), "length_m", ["got -5.0"]),
    (("20",), "length_m", ["number of metres", "str"]),
])
def test_a_segment_that_is_not_a_straight_or_an_arc_is_refused(args, field, words):
    refused(lambda: Segment(*args), f"{field}: ", *words, error=ArgumentError, argument=field)


def test_valid_segments_keep_their_curvature():
    assert Segment(20.0, 10.0, 1).curvature_1pm == 0.1
    assert Segment(20.0, 10.0, -1.0).curvature_1pm == -0.1
    assert Segment(20.0, 10.0, np.int64(-1)).kind == "right"
    assert Segment(20.0).curvature_1pm == 0.0 and Segment(20.0, 0.0, 0).kind == "straight"


def test_a_track_names_the_index_of_a_bad_segment():
    bad = Segment(20.0, 10.0, 1)
    object.__setattr__(bad, "radius_m", math.nan)           # past its own check (as an old pickle could)
    refused(lambda: Track("t", True, (Segment(50.0), bad)), "segments[1].radius_m", "got nan",
            error=ArgumentError, argument="segments[1].radius_m")
    refused(lambda: Track("t", True, (Segment(50.0), (20.0, 10.0, 1))), "segments[1]", "must be a Segment",
            error=ArgumentTypeError, argument="segments[1]")


@pytest.mark.parametrize("closed", ["no", "false", 0, 1, None, 1.0])
def test_closed_must_be_a_bool(closed):
    """``Track(..., closed='no')`` was a closed track."""
    refused(lambda: Track("t", closed, (Segment(50.0),)), "closed", "True (a lap) or False", error=ArgumentTypeError,
            argument="closed")
    refused(lambda: Track("t", closed, (), np.array([0.0, 10.0]), np.zeros(2)), "closed", error=ArgumentTypeError,
            argument="closed")


def test_a_numpy_bool_is_a_bool():
    track = Track("t", np.bool_(False), (Segment(50.0),))
    assert track.closed is False and track.mesh(1.0).closed is False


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


@pytest.mark.parametrize("field, words", [("radius_m", ["line 3 radius_m", "finite number", "'nan'"]),
                                          ("length_m", ["line 3 length_m", "finite number", "'nan'"])])
def test_nan_in_a_segment_file_names_the_line_and_field(tmp_path, field, words):
    row = "left,nan,10\n" if field == "length_m" else "left,10,nan\n"
    refused(lambda: qsslap.load_track(write(tmp_path, "t.csv", SEG + row)), "t.csv", *words)


cell = st.one_of(st.sampled_from(["0", "1.5", "-2e3", "nan", "", "x", '"', '"1,2"', "#"]),
                 st.integers(0, 300_000).map(lambda n: "7" * n),
                 st.integers(131_000, 140_000).map(lambda n: '"' + "7" * n + '"'))
table_text = st.tuples(st.lists(st.lists(cell, min_size=1, max_size=3), min_size=1, max_size=12),
                       st.sampled_from(["\n", "\r\n", "\r", "\x0c", "\u2028"]))


@settings(max_examples=examples(60), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(table=table_text, max_lines=st.integers(1, 14))
def test_fuzz_table_sizes_and_cells(tmp_path, table, max_lines):
    """Random line counts against a line limit, line ends of every kind, cells up to 300 kB (quoted or not):
    a table of at most the limit's lines, or one short line naming the file."""
    rows, end = table
    text = "x_m,y_m" + end + end.join(",".join(r) for r in rows) + end
    path = tmp_path / "t.csv"
    path.write_text(text, encoding="utf-8", newline="")
    with deadline():
        try:
            t = read_table(path, max_lines=max_lines)
        except InputError as exc:
            msg = str(exc)
            assert "\n" not in msg and len(msg) < 300 and msg.startswith(str(path)), msg[:400]
            if len(text.splitlines()) > max_lines:
                assert "lines" in msg, msg
            return
        assert len(text.splitlines()) <= max_lines
        for i in range(len(t.names)):
            try:
                t.column(i, t.names[i])
            except InputError as exc:
                assert "\n" not in str(exc) and len(str(exc)) < 300


wild_number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10),
                        st.sampled_from([0.0, -0.0, 1.0, -1.0, 5e-324, 1e300]), st.booleans(), st.text(max_size=3),
                        st.none())


@settings(max_examples=examples(300), deadline=None)
@given(length=wild_number, radius=wild_number, direction=wild_number)
def test_fuzz_segments(length, radius, direction):
    """Any Segment(length, radius, direction): a straight or an arc with the curvature it says, or an
    ArgumentError naming the field."""
    try:
        g = Segment(length, radius, direction)
    except ArgumentError as exc:
        assert exc.argument in ("length_m", "radius_m", "direction") and "\n" not in str(exc)
        return
    assert math.isfinite(g.length_m) and g.length_m > 0
    assert direction in (-1, 0, 1) and not isinstance(direction, bool)
    if direction == 0:
        assert radius == 0 and g.curvature_1pm == 0.0 and g.kind == "straight"
    else:
        assert math.isfinite(radius) and radius > 0 and g.curvature_1pm == direction / radius
        assert g.kind == ("left" if direction > 0 else "right")
