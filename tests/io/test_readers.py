"""Every reader rejects malformed files with one clear line naming the file and the field: OptimumLap
files (truncated, wrong type codes, values beyond the limits), qsslap's own TOML and CSV (magnitudes beyond
the limits), and a FIFO, a directory or a non-path given to any reader, each refused within the deadline.

Malformed files are made here, at test time: OptimumLap files from the shared originals (with the SHA-1
trailer recomputed where the test is about a field), FIFOs with ``os.mkfifo``; none is committed.
"""

from __future__ import annotations

import hashlib
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

import qsslap
from qsslap import InputError
from qsslap.io import importers as im
from qsslap.io.tables import read_table
from qsslap.model.track import Segment, Track
from qsslap_vehicle.dotnet import BinaryStream
from qsslap_vehicle.errors import ArgumentTypeError
from tests.helpers import ROOT, deadline, refused, run_cli, shared_path, write_file

RAW = ("reference", "optimumlap", "raw")


def resign(body: bytes) -> bytes:
    return body + hashlib.sha1(body).digest()


def olveh_bytes():
    return shared_path(*RAW, "FSAE No Aero.OLVeh").read_bytes()[:-20]


def oltra_bytes():
    return shared_path(*RAW, "FSAE Endurance Nebraska 2012.OLTra").read_bytes()[:-20]


def value_offset(body: bytes, key: str) -> int:
    """Offset of the float64 (or int32 array count) of record ``key``."""
    k = key.encode()
    i = body.index(bytes([len(k)]) + k + bytes([len(k)]) + k)
    j = body.index(b"\x01", i + 2 * (len(k) + 1))  # the type code string, length 1
    while body[j + 1:j + 2] not in (b"4", b"5", b"6"):
        j = body.index(b"\x01", j + 1)
    return j + 2


def write(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    return p


def expect(path, *words, loader=None):
    loader = loader or (qsslap.load_vehicle if str(path).lower().endswith((".olveh", ".toml")) else qsslap.load_track)
    with pytest.raises(InputError) as info:
        loader(path)
    msg = str(info.value)
    assert str(path) in msg and "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


# ----------------------------------------------------------------------------- OptimumLap vehicle

def test_olveh_truncated(tmp_path):
    data = shared_path(*RAW, "FSAE No Aero.OLVeh").read_bytes()
    expect(write(tmp_path, "t.OLVeh", data[: len(data) // 2]), "SHA-1")


def test_olveh_truncated_but_resigned(tmp_path):
    body = olveh_bytes()
    expect(write(tmp_path, "t.OLVeh", resign(body[: len(body) - 100])), "truncated")


def test_olveh_wrong_type_code(tmp_path):
    body = bytearray(olveh_bytes())
    off = value_offset(bytes(body), "mass")
    body[off - 1:off] = b"9"
    expect(write(tmp_path, "t.OLVeh", resign(bytes(body))), "mass", "type code")


def test_olveh_nan(tmp_path):
    body = bytearray(olveh_bytes())
    off = value_offset(bytes(body), "dragcoefficient")
    body[off:off + 8] = struct.pack("<d", float("nan"))
    expect(write(tmp_path, "t.OLVeh", resign(bytes(body))), "dragcoefficient", "finite")


def test_olveh_zero_gear_ratio(tmp_path):
    body = bytearray(olveh_bytes())
    off = value_offset(bytes(body), "gearratiodata") + 4
    body[off:off + 8] = struct.pack("<d", 0.0)
    expect(write(tmp_path, "t.OLVeh", resign(bytes(body))), "drivetrain.gear_ratios[1]", "> 0")


def test_olveh_non_increasing_rpm(tmp_path):
    body = bytearray(olveh_bytes())
    off = value_offset(bytes(body), "rpmdata") + 4 + 8  # second rpm point
    body[off:off + 8] = struct.pack("<d", 1.0)
    expect(write(tmp_path, "t.OLVeh", resign(bytes(body))), "engine.speed_rpm[2]", "increasing")


def test_olveh_empty_torque_table(tmp_path):
    body = olveh_bytes()
    off = value_offset(body, "torquedata")
    (n,) = struct.unpack_from("<i", body, off)
    cut = body[:off] + struct.pack("<i", 0) + body[off + 4 + 8 * n:]
    expect(write(tmp_path, "t.OLVeh", resign(cut)), "engine.torque_Nm", "empty")


def test_olveh_friction_beyond_the_limit_is_refused_when_read(tmp_path):
    """μ 1e300 in OptimumLap's numerics was a ZeroDivisionError."""
    body = bytearray(olveh_bytes())
    off = value_offset(bytes(body), "longfriction")
    body[off:off + 8] = struct.pack("<d", 1e300)
    expect(write(tmp_path, "mu.OLVeh", resign(bytes(body))), "tyre.mu_long", "<= 10")


# ----------------------------------------------------------------------------- OptimumLap track

def test_oltra_truncated(tmp_path):
    data = shared_path(*RAW, "FSAE Endurance Nebraska 2012.OLTra").read_bytes()
    expect(write(tmp_path, "t.OLTra", data[:-7]), "SHA-1")
    expect(write(tmp_path, "u.OLTra", resign(oltra_bytes()[:300])), "truncated")


def first_length_offset(body):
    # the three arrays follow the header; find the length array by its count (54 segments)
    i = body.index(struct.pack("<i", 54))
    return i + 4


def test_oltra_negative_length(tmp_path):
    body = bytearray(oltra_bytes())
    off = first_length_offset(bytes(body))
    body[off:off + 8] = struct.pack("<d", -37.7)
    expect(write(tmp_path, "t.OLTra", resign(bytes(body))), "segment 1 length", "> 0")


def test_oltra_nan_radius(tmp_path):
    body = bytearray(oltra_bytes())
    off = first_length_offset(bytes(body)) + 8 * 54 + 4 + 8  # radius of segment 2
    body[off:off + 8] = struct.pack("<d", float("nan"))
    expect(write(tmp_path, "t.OLTra", resign(bytes(body))), "segment radius[2]", "finite")


def test_oltra_corner_with_zero_radius(tmp_path):
    body = bytearray(oltra_bytes())
    off = first_length_offset(bytes(body)) + 8 * 54 + 4 + 8  # segment 2 turns left
    body[off:off + 8] = struct.pack("<d", 0.0)
    expect(write(tmp_path, "t.OLTra", resign(bytes(body))), "segment 2 radius", "radius > 0")


def test_oltra_wrong_type_code(tmp_path):
    body = bytearray(oltra_bytes())
    off = value_offset(bytes(body), "totallength")
    body[off - 1:off] = b"3"
    expect(write(tmp_path, "t.OLTra", resign(bytes(body))), "totallength", "type code")


# ----------------------------------------------------------------------------- qsslap's own files

GOOD_TOML = """
name = "reader test car"
mass_kg = 255.0
[aero]
drag_coefficient = 1.0
lift_coefficient = 2.0
frontal_area_m2 = 1.1
[tyre]
radius_m = 0.23
mu_long = 1.6
mu_lat = 1.7
[drivetrain]
efficiency = 0.9
final_drive_ratio = 3.5
gear_ratios = [2.5, 2.0, 1.6]
[engine]
rev_limit_rpm = 11000.0
speed_rpm = [3000, 4000, 8000, 11000]
torque_Nm = [30, 40, 45, 35]
"""


def test_good_toml_reads(tmp_path):
    car = qsslap.load_vehicle(write(tmp_path, "car.toml", GOOD_TOML.encode()))
    assert car.name == "reader test car" and car["tyre.rolling_resistance_coefficient"] == 0.0


@pytest.mark.parametrize("old,new,words", [
    ("mass_kg = 255.0", "mass_kg = -255.0", ("mass_kg", "> 0")),
    ("mass_kg = 255.0", "mass_kg = nan", ("mass_kg", "finite")),
    ("mass_kg = 255.0", 'mass_kg = "heavy"', ("mass_kg", "number")),
    ("mass_kg = 255.0", "", ("mass_kg", "missing")),
    ("gear_ratios = [", "gear_ratios = [0.0, ", ("drivetrain.gear_ratios[1]", "> 0")),
    ("speed_rpm = [3000, 4000", "speed_rpm = [3000, 3000", ("engine.speed_rpm[2]", "increasing")),
    ("mass_kg = 255.0", "mass_kgg = 255.0\nmass_kg = 255.0", ("mass_kgg", "unknown")),
    ("[aero]", "[aero\n", ("not valid TOML",)),
])
def test_a_bad_toml_vehicle_value_is_refused_naming_the_key(tmp_path, old, new, words):
    assert old in GOOD_TOML
    text = GOOD_TOML.replace(old, new, 1)
    expect(write(tmp_path, "car.toml", text.encode()), *words)


def test_toml_empty_torque_table(tmp_path):
    import re

    text = re.sub(r"torque_Nm = \[[^\]]*\]", "torque_Nm = []", GOOD_TOML)
    text = re.sub(r"speed_rpm = \[[^\]]*\]", "speed_rpm = []", text)
    expect(write(tmp_path, "car.toml", text.encode()), "empty")


TRACK_HEAD = "# closed: false\nkind,length_m,radius_m\n"


@pytest.mark.parametrize("rows,words", [
    ("straight,-5,\n", ("line 3 length", "> 0")),
    ("left,10,0\n", ("line 3 radius", "radius > 0")),
    ("left,10,\n", ("line 3 radius", "radius > 0")),
    ("left,nan,10\n", ("line 3 length_m", "finite")),
    ("curvy,10,10\n", ("line 3 kind", "straight, left or right")),
    ("straight,ten,\n", ("line 3 length_m", "not a number")),
    ("", ("rows", "no rows")),
])
def test_a_bad_csv_track_row_is_refused_naming_the_line(tmp_path, rows, words):
    expect(write(tmp_path, "t.csv", (TRACK_HEAD + rows).encode()), *words)


def test_unknown_extensions(tmp_path):
    expect(write(tmp_path, "car.json", b"{}"), "unknown vehicle file type", loader=qsslap.load_vehicle)
    expect(write(tmp_path, "t.gpx", b""), "unknown track file type", loader=qsslap.load_track)


def test_missing_file(tmp_path):
    expect(tmp_path / "nope.toml", "cannot read", loader=qsslap.load_vehicle)


def test_bad_vehicle_at_the_command_line_is_one_line_and_status_2(tmp_path, capsys):
    bad = write(tmp_path, "bad.toml", GOOD_TOML.replace("mass_kg = 255.0", "mass_kg = -1.0").encode())
    code, out, err = run_cli(capsys, "event", "acceleration", bad)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "mass_kg" in lines[0]
    assert out == ""


@pytest.mark.integration
def test_command_line_prints_one_line_and_exits_non_zero(tmp_path):
    """The executable (a subprocess): status 2, one line, no traceback."""
    bad = write(tmp_path, "bad.toml", GOOD_TOML.replace("mass_kg = 255.0", "mass_kg = -1.0").encode())
    proc = subprocess.run([sys.executable, "-m", "qsslap.cli", "event", "acceleration", str(bad)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "mass_kg" in lines[0]
    assert proc.stdout == ""


def test_command_line_bad_track_leaves_existing_output(tmp_path, capsys):
    out = tmp_path / "channels.csv"
    out.write_text("precious\n")
    bad = write(tmp_path, "t.csv", (TRACK_HEAD + "left,10,0\n").encode())
    car = write(tmp_path, "car.toml", GOOD_TOML.encode())
    code, _, err = run_cli(capsys, "run", car, bad, "--channels", out)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert out.read_text() == "precious\n"


def test_the_reference_optimumlap_files_read_as_decoded():
    for name in ("FSAE No Aero.OLVeh", "FSAE Aero.OLVeh", "2013.OLVeh", "FSAE No Aero EV - Emrax - 200V.OLVeh"):
        qsslap.load_vehicle(shared_path(*RAW, name))
    decoded = shared_path("reference", "optimumlap", "decoded")
    for path in sorted(Path(decoded).glob("*.csv")):
        import csv

        rows = [r for r in csv.reader(path.read_text().splitlines()[2:]) if r]
        name = path.stem.replace("_", " ") + ".OLTra"
        track = qsslap.load_track(shared_path(*RAW, name))
        assert len(track.segments) == len(rows)
        for seg, row in zip(track.segments, rows):
            assert (seg.length_m, seg.radius_m, seg.direction) == (float(row[1]), float(row[2]), int(float(row[3])))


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
def test_oltra_magnitudes_beyond_the_limits_name_the_segment(tmp_path, array, value, field, words):
    raw = shared_path("reference", "optimumlap", "raw", "FSAE Skidpads.OLTra").read_bytes()
    body = bytearray(raw[:-20])
    at_len, at_rad, lengths, radii = _oltra_arrays(bytes(body))
    k = next(i for i, r in enumerate(radii) if r > 0)    # a corner: both fields mean something there
    struct.pack_into("<d", body, (at_len if array == "length" else at_rad) + 8 * k, value)
    f = write_file(tmp_path, "t.OLTra", bytes(body) + hashlib.sha1(bytes(body)).digest())
    refused(lambda: qsslap.load_track(f), "t.OLTra", field.format(k + 1), *words)


# ----------------------------------------------------------------------------- track CSV magnitudes

@pytest.mark.parametrize("rows, field, words", [
    ("straight,2e9,\n", "line 3 length", ["longer than the limit", "100000 m"]),
    ("straight,1e12,\n", "line 3 length", ["longer than the limit"]),
    ("straight,1e300,\n", "line 3 length", ["longer than the limit"]),
    ("straight,1e-300,\n", "line 3 length", ["shorter than the limit"]),
    ("left,10,1e-53\n", "line 3 radius", ["tighter than the limit"]),
    ("left,10,1e300\n", "line 3 radius", ["implausible, use a straight"]),
    ("straight,99000,\n" * 11, "length_m", ["more than the limit", "1e+06 m"]),
])
def test_segment_file_magnitudes_beyond_the_limits_name_the_line(tmp_path, rows, field, words):
    refused(lambda: qsslap.load_track(write_file(tmp_path, "t.csv", TRACK_HEAD + rows)), "t.csv", field, *words)


STA = "# closed: false\ns_m,curvature_1pm\n"


@pytest.mark.parametrize("rows, field, words", [
    ("0,0\n2e12,0\n", "s_m", ["more than the limit"]),
    ("0,0\n1,1e300\n", "line 4 curvature_1pm", ["tighter than the limit"]),
    ("0,0\n1,-3\n", "line 4 curvature_1pm", ["radius 0.5 m"]),
])
def test_station_file_magnitudes_beyond_the_limits_name_the_line(tmp_path, rows, field, words):
    refused(lambda: qsslap.load_track(write_file(tmp_path, "t.csv", STA + rows)), "t.csv", field, *words)


@pytest.mark.parametrize("field, words", [("radius_m", ["line 3 radius_m", "finite number", "'nan'"]),
                                          ("length_m", ["line 3 length_m", "finite number", "'nan'"])])
def test_nan_in_a_segment_file_names_the_line_and_field(tmp_path, field, words):
    row = "left,nan,10\n" if field == "length_m" else "left,10,nan\n"
    refused(lambda: qsslap.load_track(write_file(tmp_path, "t.csv", TRACK_HEAD + row)), "t.csv", *words)


# ----------------------------------------------------------------------------- not regular files, not paths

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
