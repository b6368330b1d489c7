"""The ecos helper binary: copied into this user's private helper folder under the cache root, never through a
planted link, compared with the installed ecospy's own copy before each run (a planted binary is replaced,
not run); a missing system library named with its Debian package."""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess

import pytest

from qsslap_vehicle.errors import InputError
from tests.conftest import require
from tests.helpers import run_cli

pytest.importorskip("fmpy")

from qsslap.cosim import run  # noqa: E402
from tests.cosim import hostile  # noqa: E402


@pytest.fixture
def ecos_src():
    try:
        src = run.ecos_binaries()
    except InputError as exc:
        require(False, f"ecospy's ecos command line is not installed ({exc})")
    return src / "ecos"


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("QSSLAP_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_helper_lives_in_a_private_folder_and_matches_the_package(ecos_src, cache_dir):
    exe = run.ecos_binary()
    assert exe == cache_dir / "helpers" / "ecos" / "ecos"
    assert _sha(exe) == _sha(ecos_src)
    for folder in (cache_dir / "helpers", cache_dir / "helpers" / "ecos"):
        st = os.lstat(folder)
        assert stat.S_ISDIR(st.st_mode) and stat.S_IMODE(st.st_mode) == 0o700 and st.st_uid == os.getuid()
    assert os.access(exe, os.X_OK) and stat.S_IMODE(os.stat(exe).st_mode) == 0o700


def test_a_planted_symlink_is_replaced_and_its_target_untouched(ecos_src, cache_dir, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    victim.chmod(0o600)
    folder = cache_dir / "helpers" / "ecos"
    folder.mkdir(parents=True, mode=0o700)
    os.chmod(cache_dir, 0o700)
    os.chmod(cache_dir / "helpers", 0o700)
    (folder / "ecos").symlink_to(victim)
    exe = run.ecos_binary()
    assert victim.read_text() == "precious\n" and stat.S_IMODE(victim.stat().st_mode) == 0o600
    assert not exe.is_symlink() and _sha(exe) == _sha(ecos_src)


@pytest.mark.integration  # runs the helper binary and the planted script
def test_a_planted_binary_of_the_same_size_is_replaced_not_run(ecos_src, cache_dir, tmp_path):
    first = run.ecos_binary()
    marker = tmp_path / "the planted binary ran"
    planted = f"#!/bin/sh\ntouch '{marker}'\n".encode()
    planted += b"#" * (ecos_src.stat().st_size - len(planted))
    first.write_bytes(planted)
    os.chmod(first, 0o700)
    assert first.stat().st_size == ecos_src.stat().st_size
    exe = run.ecos_binary()  # what every run calls first
    assert _sha(exe) == _sha(ecos_src)
    subprocess.run([str(exe), "--help"], capture_output=True, timeout=60)
    assert not marker.exists()
    first.write_bytes(planted)  # the check is what tells them apart: the planted one runs where not replaced
    subprocess.run([str(first), "--help"], capture_output=True, timeout=60)
    assert marker.exists()


def test_a_helper_folder_others_can_write_is_refused(ecos_src, cache_dir):
    (cache_dir / "helpers").mkdir(parents=True)
    os.chmod(cache_dir, 0o700)
    os.chmod(cache_dir / "helpers", 0o777)
    with pytest.raises(InputError, match="can be written by other users"):
        run.ecos_binary()
    assert not (cache_dir / "helpers" / "ecos").exists()


LOADER_MESSAGE = ("{exe}: error while loading shared libraries: libtbb.so.12: cannot open shared object file: "
                  "No such file or directory\n")


def test_a_missing_libtbb_is_named_with_its_package(tmp_path, cache_dir, capsys, monkeypatch, ecos_src):
    """The dynamic loader's refusal (simulated: the ecos process ends as ld.so ends it without libtbb12) is one
    line naming ``apt-get install libtbb12``, status 2."""
    real = subprocess.run

    def no_libtbb(cmd, *args, **kw):
        if str(cmd[0]).endswith("/ecos"):
            return subprocess.CompletedProcess(cmd, 127, "", LOADER_MESSAGE.format(exe=cmd[0]))
        return real(cmd, *args, **kw)

    monkeypatch.setattr(run.subprocess, "run", no_libtbb)
    ssp = hostile.fake_ssp(tmp_path / "ok.ssp")
    code, _, err = run_cli(capsys, "cosim", "run", ssp, "--engine", "ecos")
    assert code == 2, err
    assert err == ("qsslap: error: --engine: ecos needs the system library libtbb.so.12, which is not installed "
                   "(apt-get install libtbb12)\n")


def test_missing_library_messages():
    err = run.missing_library(LOADER_MESSAGE.format(exe="/x/ecos"), "ecos")
    assert str(err) == ("engine: ecos needs the system library libtbb.so.12, which is not installed "
                        "(apt-get install libtbb12)")
    err = run.missing_library("OSError: libfoo.so.3: cannot open shared object file", "libcosim")
    assert "install the package that provides libfoo.so.3" in str(err)
    assert run.missing_library("all fine", "x") is None


def test_an_engine_whose_library_cannot_be_loaded_is_named(monkeypatch, tmp_path, capsys):
    import importlib

    real = importlib.import_module

    def refuse(name, *a, **kw):
        if name == "libcosimpy":
            raise OSError("libtbb.so.12: cannot open shared object file: No such file or directory")
        return real(name, *a, **kw)

    monkeypatch.setattr(importlib, "import_module", refuse)
    ssp = hostile.fake_ssp(tmp_path / "ok.ssp")
    code, _, err = run_cli(capsys, "cosim", "run", ssp, "--engine", "libcosim")
    assert code == 2 and "apt-get install libtbb12" in err and "internal error" not in err
