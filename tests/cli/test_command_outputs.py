"""Outputs of the command line: a destination equal to an input (also through another path), a FIFO, a
device, a missing or unwritable folder, a folder that is a file, a full disk, planted links -- one line,
status 2, no traceback, nothing changed; outputs written atomically and replaced on a re-run."""

from __future__ import annotations

import errno
import os
import shutil
import stat
import time

import pytest

from qsslap.cli import main
from qsslap.io import outputs
from tests.helpers import ROOT

RS8 = str(ROOT / "vehicles" / "rs8.toml")
SKIDPAD = str(ROOT / "tracks" / "skidpad.csv")


def one_line(capsys, start="qsslap: error: "):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(start), err
    return err.strip()


@pytest.fixture
def copies(tmp_path):
    """Copies of a vehicle and a track (the bundled ones are never an output, even by mistake)."""
    car, track = tmp_path / "car.toml", tmp_path / "track.csv"
    shutil.copy(RS8, car)
    shutil.copy(SKIDPAD, track)
    return car, track


def snapshot(folder):
    return {p: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("which", [0, 1])
def test_channels_naming_an_input_is_refused(tmp_path, copies, capsys, which):
    before = snapshot(tmp_path)
    t0 = time.perf_counter()
    assert main(["run", str(copies[0]), str(copies[1]), "--channels", str(copies[which])]) == 2
    assert "is also an input" in one_line(capsys)
    assert snapshot(tmp_path) == before
    assert time.perf_counter() - t0 < 5


def test_channels_through_another_path_to_an_input_is_refused(tmp_path, copies, capsys):
    link = tmp_path / "link.csv"
    os.link(copies[1], link)  # a hard link: another name, the same file
    assert main(["run", str(copies[0]), str(copies[1]), "--channels", str(link)]) == 2
    assert "is also an input" in one_line(capsys)


def test_track_import_onto_its_input_is_refused(tmp_path, capsys):
    data = tmp_path / "line.csv"
    data.write_text("x,y\n0,0\n10,0\n20,5\n")
    before = data.read_bytes()
    assert main(["track", "import", str(data), "-o", str(data)]) == 2
    assert "is also an input" in one_line(capsys)
    assert data.read_bytes() == before


def test_channels_onto_a_fifo_is_refused_not_replaced(tmp_path, copies, capsys):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    assert main(["run", str(copies[0]), str(copies[1]), "--channels", str(fifo)]) == 2
    assert "FIFO" in one_line(capsys)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_channels_kept_when_plots_cannot_be_made(tmp_path, copies, capsys):
    out = tmp_path / "old.csv"
    out.write_text("keep me\n")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", str(copies[0]), str(copies[1]), "--channels", str(out), "--plots", str(blocker / "d")]) == 2
    one_line(capsys)
    assert out.read_text() == "keep me\n"


@pytest.mark.parametrize("where", ["missing/dir/out.csv", "ro/out.csv"])
def test_channels_in_a_missing_or_unwritable_folder(tmp_path, copies, capsys, where):
    if os.geteuid() == 0 and where.startswith("ro"):
        pytest.skip("root writes anywhere")
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro").chmod(0o500)
    try:
        assert main(["run", str(copies[0]), str(copies[1]), "--channels", str(tmp_path / where)]) == 2
        one_line(capsys)
    finally:
        (tmp_path / "ro").chmod(0o700)


def test_channels_written_atomically_and_no_temporary_left(tmp_path, copies, capsys):
    out = tmp_path / "ch.csv"
    stale = out.with_name(f".ch.csv{outputs.TMP_MARK}999999999-0123456789ab")
    stale.write_text("stale")
    assert main(["run", str(copies[0]), str(copies[1]), "--channels", str(out)]) == 0
    assert out.read_text().startswith("s_m") or out.stat().st_size > 100
    assert not [p for p in tmp_path.iterdir() if outputs.TMP_MARK in p.name]


def test_full_disk_while_writing_channels(tmp_path, copies, capsys, monkeypatch):
    import pandas as pd

    out = tmp_path / "ch.csv"
    out.write_text("old\n")

    def full(self, f, *a, **k):
        f.write("half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", full)
    assert main(["run", str(copies[0]), str(copies[1]), "--channels", str(out)]) == 2
    assert "No space left" in one_line(capsys)
    assert out.read_text() == "old\n"
    assert not [p for p in tmp_path.iterdir() if outputs.TMP_MARK in p.name]


def test_report_folder_that_is_a_file(tmp_path, copies, capsys):
    target = tmp_path / "rep"
    target.write_text("x")
    assert main(["report", str(copies[0]), "-o", str(target)]) == 2
    assert "not a folder" in one_line(capsys)
    assert target.read_text() == "x"


def test_track_import_full_disk_leaves_no_temporary(tmp_path, capsys, monkeypatch):
    data = tmp_path / "line.csv"
    data.write_text("x,y\n" + "".join(f"{i},{(i % 7) * 0.1}\n" for i in range(60)))
    out = tmp_path / "t.csv"
    out.write_text("old\n")

    def full(fd):  # the written text reaches the disk only at fsync: it is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(outputs.os, "fsync", full)
    code = main(["track", "import", str(data), "-o", str(out), "--open"])
    monkeypatch.undo()
    assert code == 2
    assert "No space left" in one_line(capsys)
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["line.csv", "t.csv"]


def test_sensitivity_plot_folder_that_is_a_file(tmp_path, copies, capsys):
    blocker = tmp_path / "f"
    blocker.write_text("x")
    assert main(["sensitivity", str(copies[0]), "skidpad", "--plot", str(blocker)]) == 2
    assert "not a folder" in one_line(capsys)


@pytest.mark.parametrize("argv", [
    ["build-fmu", "-o", "vehicles/rs8.toml"],
    ["build-fmu", "--vehicle", "vehicles/rs8.toml", "-o", "vehicles/rs8.toml.fmu/../rs8.toml"],
    ["compare", "vehicles/rs8.toml", "--events", "none", "--plots", "vehicles/rs8.toml"],
    ["cosim", "export", "vehicles/rs8.toml", "tracks/skidpad.csv", "-o", "tracks/skidpad.csv"],
])
def test_other_commands_refuse_an_input_as_output(argv, capsys, monkeypatch):
    """``build-fmu -o``, ``compare --plots``, ``cosim export -o`` check their destinations first."""
    monkeypatch.chdir(ROOT)
    before = {p: p.read_bytes() for p in (ROOT / "vehicles" / "rs8.toml", ROOT / "tracks" / "skidpad.csv")}
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("qsslap: error:") and "Traceback" not in err[0]
    assert before == {p: p.read_bytes() for p in before}


# ----------------------------------------------------------------------------- the one writer, from the CLI

def _line_data(tmp_path):
    data = tmp_path / "line.csv"
    data.write_text("x,y\n" + "".join(f"{i},{(i % 7) * 0.1}\n" for i in range(60)))
    return data


#: (argv given the folder, the copies and the file written; the file's name in the folder)
WRITES = {
    "run --channels": (lambda d, c: ["run", str(c[0]), str(c[1]), "--channels", str(d / "ch.csv")], "ch.csv"),
    "run --plots": (lambda d, c: ["run", str(c[0]), str(c[1]), "--plots", str(d)], "speed.svg"),
    "track import -o": (lambda d, c: ["track", "import", str(_line_data(d.parent)), "-o", str(d / "t.csv"),
                                      "--open"], "t.csv"),
    "track show --plots": (lambda d, c: ["track", "show", str(c[1]), "--plots", str(d)], "track_curvature.png"),
    "vehicle convert -o": (lambda d, c: ["vehicle", "convert", str(c[0]), "-o", str(d / "car.OLVeh")],
                           "car.OLVeh"),
}


@pytest.mark.parametrize("device", ["/dev/full", "/dev/null"])
@pytest.mark.parametrize("case", sorted(WRITES))
def test_an_output_that_is_a_device_or_links_to_one_is_refused(tmp_path, copies, capsys, case, device):
    if not os.path.exists(device):
        pytest.skip(f"{device} is absent on this machine")
    argv, name = WRITES[case]
    d = tmp_path / "out"
    d.mkdir()
    (d / name).symlink_to(device)
    assert main(argv(d, copies)) == 2
    assert "character device" in one_line(capsys)
    assert stat.S_ISCHR(os.stat(device).st_mode) and (d / name).is_symlink()


@pytest.mark.parametrize("device", ["/dev/full", "/dev/null"])
def test_track_import_onto_a_device_is_refused_and_it_stays_a_device(tmp_path, capsys, device):
    if not os.path.exists(device):
        pytest.skip(f"{device} is absent on this machine")
    assert main(["track", "import", str(_line_data(tmp_path)), "-o", device, "--open"]) == 2
    assert "character device" in one_line(capsys)
    assert stat.S_ISCHR(os.stat(device).st_mode)


@pytest.mark.parametrize("case", sorted(WRITES))
def test_an_output_that_is_a_fifo_is_refused_without_blocking(tmp_path, copies, capsys, case):
    import threading

    argv, name = WRITES[case]
    d = tmp_path / "out"
    d.mkdir()
    os.mkfifo(d / name)
    done, box = threading.Event(), {}
    threading.Thread(target=lambda: (box.setdefault("code", main(argv(d, copies))), done.set()), daemon=True).start()
    if not done.wait(600):  # a writer that opened the FIFO waits for a reader: give it one, then fail
        os.close(os.open(d / name, os.O_RDONLY | os.O_NONBLOCK))
        pytest.fail(f"{case} blocked on a FIFO")
    assert box["code"] == 2
    assert "FIFO" in one_line(capsys)
    assert stat.S_ISFIFO(os.lstat(d / name).st_mode)


@pytest.mark.parametrize("case", sorted(WRITES))
def test_planted_temporary_links_are_not_followed(tmp_path, copies, capsys, monkeypatch, case):
    argv, name = WRITES[case]
    d = tmp_path / "out"
    d.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("precious")
    stem, suffix = os.path.splitext(name)
    pid = os.getpid()
    planted = [d / n for n in (f"{name}.tmp", f".{name}.tmp", f".{name}.{pid}.tmp", f".{stem}.{pid}.check{suffix}",
                               f".{stem}.tmp{suffix}", f".{name}{outputs.TMP_MARK}{pid}-aaaaaaaaaaaa")]
    for p in planted:
        p.symlink_to(victim)
    real, seen = outputs.tmp_name, set()

    def first_draw_is_planted(path):
        if path in seen:
            return real(path)
        seen.add(path)
        return path.with_name(f".{path.name}{outputs.TMP_MARK}{pid}-aaaaaaaaaaaa")

    monkeypatch.setattr(outputs, "tmp_name", first_draw_is_planted)
    assert main(argv(d, copies)) == 0
    capsys.readouterr()
    assert victim.read_text() == "precious" and all(p.is_symlink() for p in planted)
    assert stat.S_ISREG(os.lstat(d / name).st_mode) and d / name in seen


@pytest.mark.parametrize("case", sorted(WRITES))
def test_the_command_line_replaces_its_outputs_on_a_re_run(tmp_path, copies, capsys, case):
    """An existing output is replaced (the API's writers refuse it without overwrite=True: tests/io/test_writers.py)."""
    argv, name = WRITES[case]
    d = tmp_path / "out"
    d.mkdir()
    (d / name).write_bytes(b"old")
    assert main(argv(d, copies)) == 0
    capsys.readouterr()
    assert (d / name).read_bytes() != b"old"
    assert not [p for p in d.iterdir() if outputs.is_temporary(p.name)]


def test_a_planted_sweep_lock_link_is_refused_not_followed(tmp_path, copies, capsys):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    out = tmp_path / "s.csv"
    out.with_name("s.csv.lock").symlink_to(victim)
    assert main(["sweep", str(copies[0]), str(copies[1]), "-p", "mass_kg=240,250", "-o", str(out)]) == 2
    assert "symbolic link" in one_line(capsys)
    assert victim.read_text() == "precious" and not out.exists()
