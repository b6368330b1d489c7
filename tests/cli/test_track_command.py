"""``qsslap track import|show`` (run in-process through :func:`qsslap.cli.main`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest

from qsslap.cli import main as main_track
from qsslap.cli.track import register
from qsslap.io.track_files import load_track

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"{path} is absent (../shared holds the third-party data)")
    return path


def circle_csv(tmp_path, radius=30.0, spacing=2.0, name="ring.csv"):
    n = int(round(2 * math.pi * radius / spacing))
    th = np.arange(n) * 2 * math.pi / n
    f = tmp_path / name
    f.write_text("x_m,y_m\n" + "".join(f"{radius * math.cos(a)},{radius * math.sin(a)}\n" for a in th))
    return f


def test_import_then_show_with_plots(tmp_path, capsys):
    src = circle_csv(tmp_path)
    out = tmp_path / "ring_track.csv"
    assert main_track(["track", "import", str(src), "-o", str(out), "--smooth", "3", "--ds", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "closed lap" in text and "wrote" in text
    track = load_track(out)
    assert track.closed and track.length == pytest.approx(2 * math.pi * 30, rel=1e-3)
    assert track.station_curvature_1pm == pytest.approx(1 / 30, rel=1e-3)
    assert "x_m" in track.meta                                   # the line's position is in the file
    plots = tmp_path / "plots"
    assert main_track(["track", "show", str(out), "--plots", str(plots)]) == 0
    text = capsys.readouterr().out
    radius = float(text.split("tightest radius ")[1].split()[0])
    assert radius == pytest.approx(30.0, rel=2e-3)
    files = sorted(p.name for p in plots.iterdir())
    assert files == ["ring_track_curvature.png", "ring_track_curvature.svg", "ring_track_map.png", "ring_track_map.svg"]
    for p in plots.iterdir():
        assert p.stat().st_size > 1000
    assert (plots / "ring_track_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<svg" in (plots / "ring_track_map.svg").read_text()[:1000]


def test_import_cones_and_open_flag(tmp_path, capsys):
    src = need(SHARED / "data" / "cones" / "fssim_skidpad.yaml")
    out = tmp_path / "skidpad.csv"
    assert main_track(["track", "import", str(src), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "skid pad: right circle, fitted centre-line radius 9.125 m" in text
    assert load_track(out).length == pytest.approx(2 * math.pi * 9.125, rel=1e-6)
    src = need(SHARED / "data" / "cones" / "fssim_acceleration.yaml")
    assert main_track(["track", "import", str(src), "-o", str(out), "--open", "--kind", "cones"]) == 0
    assert not load_track(out).closed


def test_show_a_segment_track(tmp_path, capsys):
    track = ROOT / "tracks" / "skidpad.csv"
    if not track.exists():
        pytest.skip("tracks/skidpad.csv not in this tree")
    assert main_track(["track", "show", str(track), "--plots", str(tmp_path)]) == 0
    assert "segments" in capsys.readouterr().out
    assert len(list(tmp_path.glob("*.png"))) == 2


@pytest.mark.parametrize("argv_tail, match", [
    (["--smooth", "-1"], "--smooth: smooth: must be >= 0 m"),
    (["--ds", "0"], "--ds: ds: must be > 0 m"),
    (["--closed", "--kind", "xy"], "does not close"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv_tail, match):
    src = tmp_path / "arc.csv"
    src.write_text("x_m,y_m\n" + "".join(f"{a},{0.01 * a * a}\n" for a in range(0, 60, 2)))
    code = main_track(["track", "import", str(src), "-o", str(tmp_path / "o.csv"), *argv_tail])
    err = capsys.readouterr().err
    assert code == 2
    assert match in err and err.count("\n") == 1


def test_missing_file_and_crossing_lap(tmp_path, capsys):
    assert main_track(["track", "import", str(tmp_path / "nope.csv"), "-o", str(tmp_path / "o.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    t = np.linspace(0, 2 * math.pi, 100, endpoint=False)
    src = tmp_path / "eight.csv"
    src.write_text("x_m,y_m\n" + "".join(f"{40 * math.sin(a)},{20 * math.sin(2 * a)}\n" for a in t))
    assert main_track(["track", "import", str(src), "-o", str(tmp_path / "o.csv")]) == 2
    assert "crosses itself" in capsys.readouterr().err
    assert main_track(["track", "import", str(src), "-o", str(tmp_path / "o.csv"), "--allow-crossing"]) == 0


def test_register_adds_track_to_another_parser():
    ap = argparse.ArgumentParser(prog="qsslap")
    sub = ap.add_subparsers(dest="command", required=True)
    register(sub)
    args = ap.parse_args(["track", "show", "x.csv"])
    assert args.command == "track" and args.track_command == "show" and callable(args.func)
    args = ap.parse_args(["track", "import", "a.yaml", "-o", "b.csv", "--kind", "cones", "--circle", "left"])
    assert args.kind == "cones" and args.circle == "left" and args.closed is None
