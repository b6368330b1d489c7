"""The one writer (qsslap.outputs): devices, FIFOs and planted links are refused or never followed, an existing
file is replaced only where asked, nothing half-written or temporary is left behind."""

import os
import stat

import pytest

from qsslap import outputs
from qsslap_vehicle.errors import InputError


def leftovers(folder):
    return [p.name for p in folder.iterdir() if outputs.TMP_MARK in p.name]


def test_writes_atomically_with_the_umask_mode(tmp_path):
    out = tmp_path / "a.txt"
    old = os.umask(0o022)
    try:
        outputs.write_text(out, "one\r\ntwo\n")
    finally:
        os.umask(old)
    assert out.read_bytes() == b"one\r\ntwo\n"
    assert stat.S_IMODE(out.stat().st_mode) == 0o644
    assert leftovers(tmp_path) == []


def test_an_existing_file_is_replaced_only_where_asked(tmp_path):
    out = tmp_path / "a.bin"
    out.write_bytes(b"keep")
    with pytest.raises(InputError, match="exists"):
        outputs.write_bytes(out, b"new", replace=False)
    assert out.read_bytes() == b"keep"
    outputs.write_bytes(out, b"new")
    assert out.read_bytes() == b"new"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
def test_a_device_is_refused_and_stays_a_device(device):
    if not os.path.exists(device):
        pytest.skip(f"{device} is absent on this machine")
    with pytest.raises(InputError, match="character device"):
        outputs.write_text(device, "x")
    assert stat.S_ISCHR(os.stat(device).st_mode)


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="FIFO"):
        outputs.write_text(fifo, "x")
    with pytest.raises(InputError, match="FIFO"):
        outputs.open_append(fifo)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_planted_temporary_link_is_never_followed(tmp_path, monkeypatch):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    out = tmp_path / "out.csv"
    # the old predictable names, and the very name the writer will draw first
    for name in (out.name + ".tmp", f".{out.name}.tmp", f".{out.name}{outputs.TMP_MARK}{os.getpid()}-aaaaaaaaaaaa"):
        (tmp_path / name).symlink_to(victim)
    draws = iter(["aaaaaaaaaaaa", "bbbbbbbbbbbb"])
    monkeypatch.setattr(outputs.secrets, "token_hex", lambda n: next(draws))
    outputs.write_text(out, "data")
    assert out.read_text() == "data" and victim.read_text() == "precious"
    assert (tmp_path / f".{out.name}{outputs.TMP_MARK}{os.getpid()}-aaaaaaaaaaaa").is_symlink()


def test_a_failing_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    out = tmp_path / "a.txt"
    out.write_text("old")

    def half(f):
        f.write(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(InputError, match="No space left"):
        outputs.atomic_write(out, half, "the table")
    with pytest.raises(KeyboardInterrupt):
        outputs.atomic_write(out, lambda f: (_ for _ in ()).throw(KeyboardInterrupt))
    assert out.read_text() == "old" and leftovers(tmp_path) == []


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    out = tmp_path / "a.txt"
    dead = tmp_path / f".a.txt{outputs.TMP_MARK}999999999-0123456789ab"
    dead.write_text("stale")
    mine = tmp_path / f".a.txt{outputs.TMP_MARK}{os.getppid()}-0123456789ab"  # a live process's: kept
    mine.write_text("busy")
    outputs.write_text(out, "x")
    assert not dead.exists() and mine.exists()


def test_an_input_is_refused_as_an_output(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("data")
    with pytest.raises(InputError, match="also an input"):
        outputs.write_text(tmp_path / "." / "in.csv", "x", inputs=(src,))
    assert src.read_text() == "data"


def test_append_refuses_a_link_and_creates_a_file(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    link = tmp_path / "rows.csv"
    link.symlink_to(victim)
    with pytest.raises(InputError, match="symbolic link"):
        outputs.open_append(link)
    with outputs.open_append(tmp_path / "new.csv") as f:
        f.write(b"a\n")
    assert (tmp_path / "new.csv").read_bytes() == b"a\n" and victim.read_text() == "precious"


def test_a_figure_goes_through_the_writer(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    for ext, magic in (("png", b"\x89PNG"), ("svg", b"<?xml")):
        p = outputs.save_figure(fig, tmp_path / f"f.{ext}")
        assert p.read_bytes().startswith(magic)
    plt.close(fig)
    assert leftovers(tmp_path) == []
