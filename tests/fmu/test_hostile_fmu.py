"""The FMU backend (``--fmu``) and its cache against hostile FMU archives and files that are not FMUs (not a
zip, a FIFO, no modelDescription.xml, FMI 1.0, no co-simulation, no binary for this platform): refused as
input errors, on one line naming the file, before anything runs, nothing written outside the cache, a failed
extraction removed, the cache under the one cache root, private and bounded; a missing ``fmu``/``fmu3``
extra named with what to install.

The FMUs are small and made here: a modelDescription with qsslap's vehicle interface and an empty binary
(tests/cosim/hostile.py), so nothing in them ever runs."""

from __future__ import annotations

import os
import stat
import sys
import time
import zipfile
from pathlib import Path

import pytest

from qsslap_vehicle import interface
from qsslap_vehicle.errors import InputError
from tests.helpers import ROOT, deadline, run_cli

pytest.importorskip("fmpy")

from qsslap.fmu import backend, description  # noqa: E402
from qsslap.fmu import build as fmu_build  # noqa: E402
from qsslap.fmu import cache as fmu_cache  # noqa: E402
from qsslap.io import archive, cache
from tests.cosim import hostile  # noqa: E402

RS8 = ROOT / "vehicles" / "rs8.toml"
SKIDPAD = ROOT / "tracks" / "skidpad.csv"
VEHICLE_VARS = [(name, "input" if name in interface.QUERY_INPUTS else "output", kind)
                for kind, group in interface.REQUIRED.items() for name in group]


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv("QSSLAP_CACHE_DIR", str(root))
    return root


def _vehicle_fmu(path, extra=(), md=None):
    return hostile.fake_fmu(path, VEHICLE_VARS, ident="QSSVehicle", md=md, extra=extra)


def _left_in(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()) if root.exists() else []


def test_the_stand_in_passes_every_check_and_fails_only_at_loading(tmp_path, cache_dir):
    path = _vehicle_fmu(tmp_path / "ok.fmu")
    assert description.check_fmu_file(path) == "QSSVehicle"
    cwd = os.getcwd()
    with pytest.raises(InputError, match="cannot be loaded or instantiated"):
        backend.FMUVehicle(path, None)
    assert os.getcwd() == cwd  # fmpy's failed load does not leave the process in the library's folder
    unpacked = [p for p in (cache_dir / "fmu").iterdir()]
    assert len(unpacked) == 1 and (unpacked[0] / "modelDescription.xml").is_file()  # under cache_root()/fmu
    assert stat.S_IMODE(os.stat(cache_dir / "fmu").st_mode) == 0o700


@pytest.mark.parametrize("entry", [("../../evil.so", b"x"), ("resources/../../../evil", b"x"),
                                   ("/tmp/evil", b"x"), hostile.link_entry("resources/lib.so", "/etc/passwd"),
                                   hostile.device_entry("resources/dev")])
def test_hostile_entry_names_are_refused_before_anything_is_extracted(tmp_path, cache_dir, entry):
    path = _vehicle_fmu(tmp_path / "h.fmu", extra=[entry])
    with pytest.raises(InputError, match="entry") as err:
        backend.FMUVehicle(path, None)
    assert str(path) in str(err.value)
    assert _left_in(cache_dir) == [] and not list(tmp_path.rglob("evil*"))


def test_a_zip_bomb_is_refused_and_its_partial_extraction_removed(tmp_path, cache_dir):
    path = _vehicle_fmu(tmp_path / "bomb.fmu", extra=[hostile.bomb_entry("resources/zeros.bin", 16)])
    assert os.path.getsize(path) < 100_000
    with pytest.raises(InputError, match="inflates more than 200 times"):
        backend.FMUVehicle(path, None)
    assert _left_in(cache_dir) == []  # not the bomb, not the files before it, no partial folder
    assert [p.name for p in (cache_dir / "fmu").iterdir()] == []


def test_the_total_cap_is_injectable_and_counts_what_is_written(tmp_path, cache_dir, monkeypatch):
    monkeypatch.setattr(archive, "FMU_LIMITS", archive.Limits(archive_bytes=archive.MiB, total_bytes=200_000,
                                                              entries=100, ratio=200.0))
    path = _vehicle_fmu(tmp_path / "big.fmu", extra=[(hostile.zipfile.ZipInfo("resources/r.bin"), os.urandom(300_000))])
    with pytest.raises(InputError, match="unpacks to more than 200,000 bytes"):
        backend.FMUVehicle(path, None)
    assert _left_in(cache_dir) == []


def test_a_huge_model_description_is_refused_and_nothing_stays_in_the_cache(tmp_path, cache_dir):
    md = hostile.model_description(VEHICLE_VARS, ident="QSSVehicle").replace(
        b"<ModelVariables>", b"<!--" + b"x" * (60 * 2**20) + b"--><ModelVariables>")
    path = _vehicle_fmu(tmp_path / "huge.fmu", md=md)
    with pytest.raises(InputError, match="modelDescription.xml"):
        backend.FMUVehicle(path, None)
    assert _left_in(cache_dir) == []


def test_an_fmu_without_the_interface_is_refused_before_it_is_extracted(tmp_path, cache_dir):
    path = hostile.fake_fmu(tmp_path / "other.fmu", [("y", "output", "Real")], ident="QSSVehicle")
    with pytest.raises(InputError, match="lacks this variable"):
        backend.FMUVehicle(path, None)
    assert _left_in(cache_dir) == []


@pytest.mark.parametrize("case", ["doctype", "xxe", "no guid", "not xml", "not a zip"])
def test_broken_model_descriptions_are_input_errors(tmp_path, cache_dir, case):
    md = {"doctype": hostile.model_description(VEHICLE_VARS, ident="QSSVehicle",
                                               extra='<!DOCTYPE f [<!ENTITY a "b">]>'),
          "xxe": hostile.model_description(VEHICLE_VARS, ident="QSSVehicle",
                                           extra='<!DOCTYPE f [<!ENTITY e SYSTEM "file:///etc/passwd">]>'),
          "no guid": hostile.model_description(VEHICLE_VARS, ident="QSSVehicle", guid=""),
          "not xml": b"<fmiModelDescription", "not a zip": None}[case]
    path = _vehicle_fmu(tmp_path / "b.fmu", md=md) if md is not None else tmp_path / "b.fmu"
    if md is None:
        path.write_bytes(b"not a zip at all")
    with pytest.raises(InputError) as err:
        backend.FMUVehicle(path, None)
    assert str(path) in str(err.value)
    assert _left_in(cache_dir) == []


def test_the_command_line_says_one_line_for_a_bomb(tmp_path, cache_dir, capsys):
    path = _vehicle_fmu(tmp_path / "bomb.fmu", extra=[hostile.bomb_entry("resources/zeros.bin", 16)])
    code, _, err = run_cli(capsys, "run", hostile.__file__.replace("tests/cosim/hostile.py", "vehicles/rs8.toml"),
                           hostile.__file__.replace("tests/cosim/hostile.py", "tracks/acceleration.csv"),
                           "--backend", "fmu", "--fmu", path)
    assert code == 2 and "internal error" not in err and "inflates more than" in err, err
    assert _left_in(cache_dir) == []


# ----------------------------------------------------------------------------- files that are not FMUs

def _zipped(path, entries):
    import zipfile

    with zipfile.ZipFile(path, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return path


MD = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="{v}" modelName="m" guid="g">{cs}'
      '<ModelVariables/></fmiModelDescription>')
CS = '<CoSimulation modelIdentifier="m"/>'


def _not_fmus(tmp_path):
    """(file, what is wrong with it): files given as ``--fmu`` that are not FMUs of this platform."""
    from fmpy import platform, sharedLibraryExtension

    binary = f"binaries/{platform}/m{sharedLibraryExtension}"
    text = tmp_path / "text.fmu"
    text.write_text("not a zip")
    fifo = tmp_path / "fifo.fmu"
    os.mkfifo(fifo)
    return [
        (text, "not a readable zip file"),
        (fifo, "not a regular file"),
        (tmp_path / "missing.fmu", "FMU file not found"),
        (_zipped(tmp_path / "nomd.fmu", {"x.txt": "x"}), "no modelDescription.xml"),
        (_zipped(tmp_path / "trunc.fmu", {"modelDescription.xml": MD.format(v="2.0", cs=CS)[:60]}), "not valid XML"),
        (_zipped(tmp_path / "fmi1.fmu", {"modelDescription.xml": MD.format(v="1.0", cs=CS), binary: "x"}), "FMI 1.0"),
        (_zipped(tmp_path / "me.fmu", {"modelDescription.xml": MD.format(v="2.0", cs="")}), "without co-simulation"),
        (_zipped(tmp_path / "nobin.fmu", {"modelDescription.xml": MD.format(v="2.0", cs=CS)}), "no binary for this"),
    ]


def test_files_that_are_not_fmus_are_one_line_naming_the_file(tmp_path, cache_dir, capsys):
    for path, problem in _not_fmus(tmp_path):
        with deadline():
            code, _, err = run_cli(capsys, "run", RS8, SKIDPAD, "--backend", "fmu", "--fmu", path)
        assert code == 2, path
        assert err.count("\n") == 1 and err.startswith("qsslap: error: "), err
        assert problem in err and str(path) in err, (path, err)


def test_sweep_refuses_a_bad_fmu_before_it_starts(tmp_path, cache_dir, capsys):
    bad = _zipped(tmp_path / "nomd.fmu", {"x.txt": "x"})
    out = tmp_path / "s.csv"
    code, _, err = run_cli(capsys, "sweep", RS8, SKIDPAD, "-p", "mass_kg=240,250", "--backend", "fmu", "--fmu", bad,
                           "-o", out)
    assert code == 2 and err.count("\n") == 1 and "no modelDescription.xml" in err, err
    assert not out.exists()


# ----------------------------------------------------------------------------- the cache

def test_every_cache_is_under_the_one_cache_root(tmp_path, cache_dir):
    """The FMU extraction cache and the default FMU under cache_root()/fmu (numba's compiled code under
    cache_root()/numba-*: tests/solver/test_native_cache.py)."""
    unzipped = Path(fmu_cache.unzipped(_vehicle_fmu(tmp_path / "ok.fmu")))
    assert unzipped.parent == cache.cache_root() / "fmu" == cache_dir / "fmu"
    assert (unzipped / "modelDescription.xml").is_file()
    assert fmu_build.default_fmu_path().parent == cache.cache_root() / "fmu"


def test_a_cache_folder_of_another_mode_is_not_used(tmp_path, cache_dir):
    (cache_dir / "fmu").mkdir(parents=True)
    os.chmod(cache_dir / "fmu", 0o777)  # writable by anyone: refused; the extraction goes to a private temporary
    path = _vehicle_fmu(tmp_path / "ok.fmu")
    unzipped = fmu_cache.unzipped(path)
    assert not unzipped.startswith(str(cache_dir)) and os.path.isfile(os.path.join(unzipped, "modelDescription.xml"))
    assert list((cache_dir / "fmu").iterdir()) == []


def _folder(root, name, size, age_s):
    """A folder as an earlier extraction leaves it: ``size`` bytes, last used ``age_s`` ago."""
    d = root / name
    d.mkdir()
    (d / "data").write_bytes(b"x" * size)
    when = time.time() - age_s
    os.utime(d, (when, when))
    return d


def _unpacked_bytes(fmu):
    with zipfile.ZipFile(fmu) as z:
        return sum(info.file_size for info in z.infolist() if not info.is_dir())


def test_the_cache_is_bounded_least_recently_used_first(tmp_path, cache_dir, monkeypatch):
    """An extraction into a cache over MAX_CACHE_BYTES removes the least recently used folders until the rest
    fits, never one used in the last IN_USE_S; partial extractions abandoned for STALE_PARTIAL_S go, built
    FMU files stay; the next extraction removes the folders unused for KEEP_DAYS."""
    root = cache.private_dir("fmu")
    old = _folder(root, "a" * 20, 400, 5 * 86400)
    mid = _folder(root, "b" * 20, 400, 3 * 86400)
    new = _folder(root, "c" * 20, 400, 2 * 86400)
    busy = _folder(root, "d" * 20, 400, 60)  # used a minute ago: another process may load from it
    stale = _folder(root, ".x.unpack-1", 10, 2 * 3600)  # a killed extraction
    built = root / "QSSVehicle-abc.fmu"
    built.write_bytes(b"fmu")
    path = _vehicle_fmu(tmp_path / "ok.fmu")
    # room for this FMU, the busy folder and one more: the two least recently used go
    default = fmu_cache.MAX_CACHE_BYTES
    monkeypatch.setattr(fmu_cache, "MAX_CACHE_BYTES", _unpacked_bytes(path) + 2 * 400 + 100)
    unzipped = Path(fmu_cache.unzipped(path))
    assert not old.exists() and not mid.exists() and new.exists() and busy.exists()
    assert not stale.exists() and built.exists() and (unzipped / "modelDescription.xml").is_file()
    monkeypatch.setattr(fmu_cache, "MAX_CACHE_BYTES", default)
    ancient = _folder(root, "e" * 20, 1, 40 * 86400)
    fmu_cache.unzipped(_vehicle_fmu(tmp_path / "other.fmu", extra=[("resources/other.txt", b"other")]))
    assert not ancient.exists() and new.exists() and busy.exists() and unzipped.exists()


# ----------------------------------------------------------------------------- missing extras

def test_build_fmu_without_the_fmu_extra_names_it(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "pythonfmu", None)  # as if not installed
    with pytest.raises(fmu_build.BuildError, match=r"pip install 'qsslap\[fmu\]'"):
        fmu_build.build(output=tmp_path / "x.fmu")
    code, _, err = run_cli(capsys, "build-fmu", "-o", tmp_path / "x.fmu")
    assert code == 2 and "pip install 'qsslap[fmu]'" in err and "internal error" not in err
    assert err.count("\n") == 1 and not (tmp_path / "x.fmu").exists()


def test_build_fmu_fmi3_without_the_fmu3_extra_names_it(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "pythonfmu3", None)
    code, _, err = run_cli(capsys, "build-fmu", "--fmi", "3", "-o", tmp_path / "x.fmu")
    assert code == 2 and "pip install 'qsslap[fmu3]'" in err and "internal error" not in err


def test_cosim_without_fmpy_names_the_extra(monkeypatch, capsys, tmp_path):
    ssp = hostile.fake_ssp(tmp_path / "ok.ssp")
    monkeypatch.setitem(sys.modules, "fmpy", None)
    code, _, err = run_cli(capsys, "cosim", "run", ssp)
    assert code == 2 and "pip install 'qsslap[fmu]'" in err and "internal error" not in err
