"""A sweep's output: outputs that are not what they claim (a broken CSV or sweep.json, a foreign part, a FIFO,
an input, a planted link), a full disk, a kill -9, two sweeps on one output: one line, status 2, nothing
appended to a broken file, every setup exactly once after a resume (environment errors run again)."""

from __future__ import annotations

import errno
import fcntl
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from qsslap.cli import main
from qsslap.sweeps import read_table, store
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"
SKIDPAD = ROOT / "tracks" / "skidpad.csv"
PARAMS = ["-p", "mass_kg=240:260:5", "--kpis", "time"]  # 5 setups


def cmd(out, *extra):
    return ["sweep", str(RS8), str(SKIDPAD), *PARAMS, "-o", str(out), *extra]


def one_line(capsys):
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("qsslap: sweep: ")]
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith("qsslap: error: "), err
    return err[0]


@pytest.fixture
def done_csv(tmp_path):
    out = tmp_path / "s.csv"
    assert main(cmd(out, "--chunk", "2")) == 0
    return out


@pytest.mark.parametrize("text, problem", [
    ("", "is empty"),
    ("{not json", "not valid JSON"),
    ("[1, 2]", "holds a JSON list"),
    ("\xff\xfe", "not UTF-8"),
])
def test_a_broken_sweep_json_is_refused_naming_it(done_csv, capsys, text, problem):
    meta = store.meta_path(done_csv)
    meta.write_bytes(text.encode("latin-1"))
    before = done_csv.read_bytes()
    assert main(cmd(done_csv)) == 2
    line = one_line(capsys)
    assert problem in line and str(meta) in line and "--overwrite" in line
    assert done_csv.read_bytes() == before


@pytest.mark.parametrize("edit, problem", [
    (lambda b: b.replace(b"\n2,", b"\n2,,,,", 1), "line 4 has"),
    (lambda b: b.replace(b"\n3,", b"\n\n3,", 1), "is blank"),
    (lambda b: b[:-3] + b"\xff\n", "not UTF-8"),
    (lambda b: b.split(b"\n", 1)[1], "not the header"),
    (lambda b: b.replace(b"\n1,", b"\nx,", 1), "not a whole number"),
    (lambda b: b + b.split(b"\n")[1] + b"\n", "there twice"),
])
def test_broken_csv_rows_are_refused_and_nothing_is_appended(done_csv, capsys, edit, problem):
    done_csv.write_bytes(edit(done_csv.read_bytes()))
    before = done_csv.read_bytes()
    assert main(cmd(done_csv)) == 2
    line = one_line(capsys)
    assert problem in line and str(done_csv) in line
    assert done_csv.read_bytes() == before  # nothing appended to a broken file


def test_a_parquet_output_overwritten_by_csv_text_is_refused(tmp_path, capsys):
    out = tmp_path / "s.parquet"
    assert main(cmd(out)) == 0
    out.write_text("setup,mass_kg\n0,240\n")
    assert main(cmd(out)) == 2
    assert "not a readable Parquet file" in one_line(capsys)


@pytest.mark.parametrize("name, data, problem", [
    ("part-0000000000-2.parquet", b"garbage", "not a readable Parquet file"),
    ("notes.txt", b"hello", "not a part file"),
])
def test_a_corrupted_or_foreign_part_is_refused(tmp_path, capsys, monkeypatch, name, data, problem):
    out = tmp_path / "s.parquet"

    def stop(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(store.ParquetStore, "finish", stop)  # parts left as after a kill
    assert main(cmd(out, "--chunk", "2")) == 130
    capsys.readouterr()
    monkeypatch.undo()
    (store.ParquetStore(out).parts / name).write_bytes(data)
    assert main(cmd(out)) == 2
    assert problem in one_line(capsys)


def full_after(monkeypatch, n_ok, partial=True):
    """Inject ENOSPC at the writer after ``n_ok`` chunks (the failing one half-written)."""
    calls = {"n": 0}
    real = store._write

    def write(f, data):
        calls["n"] += 1
        if calls["n"] > n_ok:
            if partial:
                f.write(data[:-3])
                f.flush()
            raise OSError(errno.ENOSPC, "No space left on device")
        real(f, data)

    monkeypatch.setattr(store, "_write", write)


def test_full_disk_keeps_every_complete_row_then_resumes(tmp_path, capsys, monkeypatch):
    out = tmp_path / "s.csv"
    full_after(monkeypatch, 1)
    assert main(cmd(out, "--chunk", "2")) == 2
    line = one_line(capsys)
    assert "No space left on device" in line and "stopped before setup 2" in line
    assert out.read_text().count("\n") == 3  # header + 2 complete rows, no half row
    monkeypatch.undo()
    assert main(cmd(out, "--chunk", "2")) == 0
    assert read_table(out)["setup"].tolist() == [0, 1, 2, 3, 4]


@pytest.mark.integration
def test_kill_9_while_the_disk_is_full_then_resume(tmp_path):
    """A half-written chunk on a full disk, then kill -9 before anything is cut back: the resume
    (with space) runs every setup exactly once."""
    out = tmp_path / "s.csv"
    script = textwrap.dedent(f"""
        import os, signal, sys
        from qsslap.sweeps import store
        calls = [0]
        real = store._write
        def write(f, data):
            calls[0] += 1
            if calls[0] > 1:
                f.write(data[:-3]); f.flush(); os.fsync(f.fileno())
                os.kill(os.getpid(), signal.SIGKILL)
            real(f, data)
        store._write = write
        from qsslap.cli import main
        sys.exit(main({cmd(out, "--chunk", "2")!r}))
    """)
    p = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert not out.read_bytes().endswith(b"\n")  # a row cut short
    assert store.lock_path(out).exists()  # left by kill -9, but not held
    assert main(cmd(out, "--chunk", "2")) == 0
    df = read_table(out)
    assert df["setup"].tolist() == [0, 1, 2, 3, 4]
    assert out.read_text().count("\n") == 6
    assert not store.lock_path(out).exists()


def test_second_sweep_on_one_output_is_refused_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "s.csv"
    lock = store.lock_path(out)
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    os.write(fd, b"pid 4242 on somehost\n")
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        assert main(cmd(out)) == 2
        line = one_line(capsys)
        assert "another sweep is writing this output" in line and "pid 4242 on somehost" in line
        assert not out.exists()
    finally:
        os.close(fd)
    assert main(cmd(out)) == 0  # the lock released: the sweep runs


@pytest.mark.integration
def test_two_sweeps_started_together(tmp_path):
    out = tmp_path / "s.csv"
    argv = [sys.executable, "-m", "qsslap.cli", *cmd(out, "--chunk", "1")]
    argv[argv.index("mass_kg=240:260:5")] = "mass_kg=200:300:1"
    a = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    b = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ra, rb = a.wait(timeout=300), b.wait(timeout=300)
    assert sorted([ra, rb]) == [0, 2] or (ra, rb) == (0, 0)  # (0, 0): the first had finished already
    df = read_table(out)
    assert df["setup"].tolist() == list(range(101))


def test_environment_errors_are_retried_on_resume(tmp_path):
    out = tmp_path / "s.csv"
    assert main(cmd(out)) == 0
    text = out.read_text().splitlines()
    header = text[0].split(",")
    cols = text[2].split(",")
    cols[header.index("error")] = store.ENVIRONMENT + "x.toml: cannot read file"
    out.write_text("\n".join([text[0], text[1], ",".join(cols), *text[3:]]) + "\n")
    assert main(cmd(out)) == 0
    df = read_table(out)
    assert df["setup"].tolist() == [0, 1, 2, 3, 4] and (df["error"] == "").all()


def test_output_equal_to_an_input_is_refused(tmp_path, capsys):
    import shutil

    track = tmp_path / "t.csv"
    shutil.copy(SKIDPAD, track)
    before = track.read_bytes()
    assert main(["sweep", str(RS8), str(track), *PARAMS, "-o", str(track)]) == 2
    assert "is also an input" in one_line(capsys)
    assert track.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]


def test_output_that_is_a_fifo_is_refused(tmp_path, capsys):
    out = tmp_path / "s.csv"
    os.mkfifo(out)
    assert main(cmd(out)) == 2
    assert "not a regular file" in one_line(capsys)


def test_full_disk_on_parquet_keeps_every_part_then_resumes(tmp_path, capsys, monkeypatch):
    import pandas as pd

    out = tmp_path / "s.parquet"
    real = pd.DataFrame.to_parquet
    calls = {"n": 0}

    def full(self, f, *a, **k):  # f: the writer's open temporary
        calls["n"] += 1
        if calls["n"] > 1:
            f.write(b"PAR1 half")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, f, *a, **k)

    monkeypatch.setattr(pd.DataFrame, "to_parquet", full)
    assert main(cmd(out, "--chunk", "2")) == 2
    line = one_line(capsys)
    assert "No space left on device" in line and "stopped before setup 2" in line
    parts = store.ParquetStore(out).parts
    assert sorted(p.name for p in parts.iterdir()) == ["part-0000000000-2.parquet"]  # no temporary left
    monkeypatch.undo()
    assert main(cmd(out, "--chunk", "2")) == 0
    assert read_table(out)["setup"].tolist() == [0, 1, 2, 3, 4]


def test_a_killed_runs_temporary_part_is_removed_on_resume(tmp_path, capsys, monkeypatch):
    """A kill -9 while a part file was written leaves the writer's temporary in OUT.parts: the resume removes it
    (its process is gone) and completes the table; a CSV's planted temporary link is never followed."""
    from qsslap.io import outputs

    out = tmp_path / "s.parquet"

    def stop(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(store.ParquetStore, "finish", stop)  # parts left as after a kill
    assert main(cmd(out, "--chunk", "2")) == 130
    monkeypatch.undo()
    parts = store.ParquetStore(out).parts
    stale = parts / f".part-0000000004-1.parquet{outputs.TMP_MARK}999999999-0123456789ab"
    stale.write_bytes(b"PAR1 half")
    assert main(cmd(out)) == 0
    capsys.readouterr()
    assert not stale.exists() and not parts.exists()
    assert read_table(out)["setup"].tolist() == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("victim_exists", [True, False])
def test_a_sweep_json_link_planted_beside_the_output_is_refused(tmp_path, capsys, victim_exists):
    """A link at ``OUT.sweep.json`` (to a file, or dangling: where a write through it would create one) is
    refused; nothing is written through it."""
    victim = tmp_path / "victim"
    if victim_exists:
        victim.write_text("precious")
    out = tmp_path / "s.csv"
    store.meta_path(out).symlink_to(victim)
    assert main(cmd(out)) == 2
    one_line(capsys)
    assert (victim.read_text() == "precious") if victim_exists else not victim.exists()
    assert not out.exists() and store.meta_path(out).is_symlink()
