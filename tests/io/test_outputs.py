"""The one writer (qsslap.io.outputs): devices, FIFOs and planted links are refused or never followed, an existing
file is replaced only where asked, nothing half-written or temporary is left behind."""

import os
import stat

import pytest

from qsslap.io import outputs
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


def test_check_new_refuses_an_existing_file_and_says_how_to_replace_it(tmp_path):
    old = tmp_path / "a.csv"
    old.write_text("keep")
    outputs.check_new([tmp_path / "missing.csv"])
    with pytest.raises(InputError, match=r"a.csv: exists \(not replaced; pass overwrite=True to replace it\)"):
        outputs.check_new([tmp_path / "missing.csv", old])
    dangling = tmp_path / "link.csv"
    dangling.symlink_to(tmp_path / "nowhere")
    with pytest.raises(InputError, match="exists"):  # a link is something there, even one to nothing
        outputs.check_new(dangling)
    if os.path.exists("/dev/null"):
        with pytest.raises(InputError, match="character device"):
            outputs.check_new("/dev/null")


def test_a_failed_check_names_the_destination_and_replaces_nothing(tmp_path):
    out = tmp_path / "car.toml"
    out.write_text("old")

    def refuse(tmp):
        assert tmp.parent == tmp_path and outputs.is_temporary(tmp.name) and tmp.read_bytes() == b"new"
        raise InputError(tmp, "mass_kg", f"must be >= 1 (in {tmp.name})")

    with pytest.raises(InputError) as err:
        outputs.atomic_write(out, lambda f: f.write(b"new"), check=refuse)
    assert str(err.value) == f"{out}: mass_kg: must be >= 1 (in car.toml)"
    assert out.read_text() == "old" and leftovers(tmp_path) == []


def test_a_write_error_keeps_the_systems_reason(tmp_path):
    def full(f):
        raise OSError(28, "No space left on device")

    with pytest.raises(outputs.WriteError) as err:
        outputs.atomic_write(tmp_path / "a", full, "the table")
    assert err.value.reason == "No space left on device" and "cannot write the table" in str(err.value)


def test_save_figures_checks_every_file_before_writing_one(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    (tmp_path / "f.svg").write_text("keep")
    with pytest.raises(InputError, match="f.svg: exists"):
        outputs.save_figures(fig, [tmp_path / "f.png", tmp_path / "f.svg"], replace=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.svg"]
    outputs.save_figures(fig, [tmp_path / "f.png", tmp_path / "f.svg"])
    plt.close(fig)
    assert (tmp_path / "f.svg").read_bytes().startswith(b"<?xml") and leftovers(tmp_path) == []


def test_open_rw_and_truncate_refuse_links_and_fifos(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    link = tmp_path / "out.lock"
    link.symlink_to(victim)
    with pytest.raises(InputError, match="symbolic link"):
        outputs.open_rw(link)
    with pytest.raises(InputError, match="symbolic link"):
        outputs.truncate(link, 0)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="FIFO"):
        outputs.open_rw(fifo)
    assert victim.read_text() == "precious"
    table = tmp_path / "rows.csv"
    table.write_bytes(b"a\nb\nhalf")
    outputs.truncate(table, 4)
    assert table.read_bytes() == b"a\nb\n"
    with pytest.raises(InputError, match="cannot write"):  # a missing file is not made by a cut
        outputs.truncate(tmp_path / "missing.csv", 0)
    os.close(outputs.open_rw(tmp_path / "new.lock"))
    assert (tmp_path / "new.lock").is_file()


def test_stale_temporaries_of_every_destination_in_a_folder(tmp_path):
    dead = [tmp_path / f".{n}{outputs.TMP_MARK}999999999-0123456789ab" for n in ("a.parquet", "b.parquet")]
    live = tmp_path / f".c.parquet{outputs.TMP_MARK}{os.getppid()}-0123456789ab"
    other = tmp_path / "part-0000000000-2.parquet"
    for p in [*dead, live, other]:
        p.write_text("x")
    outputs.remove_stale(tmp_path, every=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, other.name])
    assert outputs.is_temporary(live.name) and not outputs.is_temporary(other.name)
