"""The one cache root and its private folders (qsslap.io.cache)."""

import os

import pytest

from qsslap.io import cache
from qsslap_vehicle.errors import InputError


@pytest.mark.parametrize("xdg, expect", [("", "home"), ("relative/dir", "home"), ("/x/cache", "/x/cache/qsslap")])
def test_the_cache_root_follows_the_xdg_rule(monkeypatch, tmp_path, xdg, expect):
    monkeypatch.delenv(cache.CACHE_ENV, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("XDG_CACHE_HOME", xdg)
    want = tmp_path / ".cache" / "qsslap" if expect == "home" else expect
    assert str(cache.cache_root()) == str(want)
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "own"))
    assert cache.cache_root() == tmp_path / "own"


def test_a_private_folder_is_0700_and_checked(tmp_path):
    d = cache.private_dir("helpers", "ecos", root=tmp_path / "root")
    assert d == tmp_path / "root" / "helpers" / "ecos"
    assert oct(d.stat().st_mode & 0o777) == oct(0o700)
    assert cache.private_dir("helpers", "ecos", root=tmp_path / "root") == d  # again: the same, still checked


def test_a_planted_link_or_an_open_folder_is_refused(tmp_path):
    root = tmp_path / "root"
    root.mkdir(mode=0o700)
    (tmp_path / "elsewhere").mkdir()
    (root / "helpers").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(InputError, match="symbolic link"):
        cache.private_dir("helpers", root=root)
    (root / "open").mkdir()
    os.chmod(root / "open", 0o777)
    with pytest.raises(InputError, match="other users"):
        cache.private_dir("open", root=root)
    with pytest.raises(InputError, match="not a folder name"):
        cache.private_dir("..", root=root)


def test_a_folder_of_another_user_is_refused(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("only root can give a folder to another user")
    root = tmp_path / "root"
    (root / "theirs").mkdir(parents=True, mode=0o700)
    os.chown(root / "theirs", 65534, -1)
    with pytest.raises(InputError, match="not to this user"):
        cache.private_dir("theirs", root=root)
