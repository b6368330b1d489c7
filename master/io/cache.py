"""The one cache root of qsslap, and the private folders under it.

Every cache (built FMUs, unpacked FMUs, compiled code, meshes, helper binaries) lives under
:func:`cache_root`: ``$QSSLAP_CACHE_DIR`` where set, else ``$XDG_CACHE_HOME/qsslap`` where
``XDG_CACHE_HOME`` is set to an absolute path (the XDG base-directory rule: an empty or relative value
is ignored), else ``~/.cache/qsslap``.

:func:`private_dir` makes (or checks) a folder under it that only this user can write: mode 0700,
owned by this user, no symbolic link anywhere in the part of the path qsslap makes. A folder that
fails the check is refused with an :class:`InputError` naming it, never used.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from qsslap_vehicle.errors import InputError

#: the environment variable that moves every qsslap cache
CACHE_ENV = "QSSLAP_CACHE_DIR"


def cache_root() -> Path:
    """The folder every qsslap cache lives under (not made here; see the module docstring for the rule)."""
    own = os.environ.get(CACHE_ENV)
    if own:
        return Path(own).expanduser().absolute()
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "qsslap"
    return Path.home() / ".cache" / "qsslap"


def _check_private(path: Path) -> None:
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        raise InputError(path, None, "is a symbolic link (refused as a private cache folder)")
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(path, None, "is not a folder (refused as a private cache folder)")
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        raise InputError(path, None, f"belongs to user id {st.st_uid}, not to this user (refused as a private cache "
                                     "folder)")
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise InputError(path, None, f"can be written by other users (mode {stat.S_IMODE(st.st_mode):o}; refused as a "
                                     "private cache folder)")


def private_dir(*parts: str, root: Path | None = None) -> Path:
    """``cache_root()/parts...`` made with mode 0700 where missing, and checked: a folder of this user's that no
    other user can write and that is not a link (each part made here is checked; the root's own parents are the
    user's choice).  Else InputError naming the folder."""
    base = Path(root) if root is not None else cache_root()
    try:
        base.mkdir(mode=0o700, parents=True, exist_ok=True)
        _check_private(base)
        path = base
        for part in parts:
            if not part or part in (".", "..") or "/" in part or "\0" in part:
                raise InputError(path, None, f"{part!r} is not a folder name")
            path = path / part
            try:
                os.mkdir(path, 0o700)
            except FileExistsError:
                pass
            _check_private(path)
        return path
    except OSError as exc:
        raise InputError(base, None, f"cannot make the cache folder ({exc.strerror or exc})") from None
