"""The FMU backend (``--fmu``) and its cache against hostile FMU archives: refused as input errors before
anything runs, nothing written outside the cache, a failed extraction removed, the cache under the one cache
root, private and bounded; a missing ``fmu``/``fmu3`` extra named with what to install.

The FMUs are small and made here: a modelDescription with qsslap's vehicle interface and an empty binary
(tests/cosim/hostile.py), so nothing in them ever runs."""

from __future__ import annotations

import os
import stat
import sys
import time

import pytest

from qsslap_vehicle import interface
from qsslap_vehicle.errors import InputError
from tests.helpers import run_cli

pytest.importorskip("fmpy")

from qsslap.fmu import backend, description  # noqa: E402
from qsslap.fmu import build as fmu_build  # noqa: E402
from qsslap.fmu import cache as fmu_cache  # noqa: E402
from qsslap.io import archive, cache
from tests.cosim import hostile  # noqa: E402

VEHICLE_VARS = [(name, "input" if name in interface.QUERY_INPUTS else "output", kind)
                for kind, group in interface.REQUIRED.items() for name in group]


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv("QSSLAP_CACHE_DIR", str(root))
    monkeypatch.setattr(fmu_cache, "_extracted", {})
    monkeypatch.setattr(description, "_checked", {})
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


# ----------------------------------------------------------------------------- the cache

def test_every_cache_is_under_the_one_cache_root(tmp_path, cache_dir, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert fmu_cache.fmu_dir() == cache_dir / "fmu"
    assert fmu_build.default_fmu_path().parent == cache.cache_root() / "fmu"
    from qsslap.solver import native

    if native.ENABLED:
        assert native._cache_dir().parent == cache.cache_root()


def test_a_cache_folder_of_another_mode_is_not_used(tmp_path, cache_dir):
    (cache_dir / "fmu").mkdir(parents=True)
    os.chmod(cache_dir / "fmu", 0o777)  # writable by anyone: refused; the extraction goes to a private temporary
    path = _vehicle_fmu(tmp_path / "ok.fmu")
    unzipped = fmu_cache.unzipped(path)
    assert not unzipped.startswith(str(cache_dir)) and os.path.isfile(os.path.join(unzipped, "modelDescription.xml"))
    assert list((cache_dir / "fmu").iterdir()) == []


def _folder(root, name, size, age_s, now):
    d = root / name
    d.mkdir()
    (d / "data").write_bytes(b"x" * size)
    os.utime(d, (now - age_s, now - age_s))
    return d


def test_the_cache_is_bounded_least_recently_used_first(tmp_path):
    root = tmp_path / "fmu"
    root.mkdir()
    now = time.time()
    old = _folder(root, "a" * 20, 400, 5 * 86400, now)
    mid = _folder(root, "b" * 20, 400, 3 * 86400, now)
    new = _folder(root, "c" * 20, 400, 2 * 86400, now)
    busy = _folder(root, "d" * 20, 400, 60, now)  # used a minute ago: another process may load from it
    stale = _folder(root, ".x.unpack-1", 10, 2 * 3600, now)  # a killed extraction
    built = root / "QSSVehicle-abc.fmu"
    built.write_bytes(b"fmu")
    fmu_cache._prune(root, keep=new, max_bytes=1000, now=now)
    assert not old.exists() and not mid.exists() and new.exists() and busy.exists()
    assert not stale.exists() and built.exists()
    ancient = _folder(root, "e" * 20, 1, 40 * 86400, now)
    fmu_cache._prune(root, keep=new, now=now)
    assert not ancient.exists()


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
