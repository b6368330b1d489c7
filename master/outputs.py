"""Output files and folders: checked before any work, written last and atomically.

* :func:`check_destination` refuses a destination equal to an input, one that exists and is not a
  regular file (a FIFO, a device, a socket: never replaced), or whose folder is missing or not
  writable (``kind="dir"``: a folder that exists, or one that can be made);
* :func:`atomic_write` writes through a temporary file in the same folder
  (``.NAME.qsslap-tmp-PID``), fsyncs it and renames it over the destination; the temporary file is
  removed on any error or signal, and stale ones of earlier runs are removed first.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from qsslap_vehicle.errors import InputError

#: marker in the name of a temporary output file
TMP_MARK = ".qsslap-tmp-"

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _what(mode) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def same_file(a, b) -> bool:
    """Whether the paths ``a`` and ``b`` name one file (resolved paths, or ``os.path.samefile``)."""
    if a is None or b is None:
        return False
    a = Path(a)
    try:
        b = Path(b)
    except TypeError:
        return False
    try:
        if a.resolve() == b.resolve():
            return True
    except OSError:
        pass
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_destination(path, inputs=(), kind="file") -> Path:
    """``path`` as a Path if it can be written as an output, else an :class:`InputError` naming it.

    ``inputs``: the files the command reads (an output equal to one of them is refused).
    ``kind``: "file" (a regular file or nothing there yet) or "dir" (a folder, made if missing).
    """
    path = Path(path)
    for src in inputs:
        if src is not None and same_file(path, src):
            raise InputError(path, None, "is also an input of this command (give another output)")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InputError(path, None, f"cannot use as an output ({exc.strerror})") from None
    if kind == "dir":
        if st is not None:
            if not stat.S_ISDIR(st.st_mode):
                raise InputError(path, None, f"is {_what(st.st_mode)}, not a folder")
            if not os.access(path, os.W_OK | os.X_OK):
                raise InputError(path, None, "folder is not writable")
            return path
        parent = _existing_parent(path)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise InputError(path, None, f"cannot make the folder ({parent} is not writable)")
        return path
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise InputError(path, None, f"is {_what(st.st_mode)}, not a regular file (refused as an output)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(path, None, f"folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(path, None, f"folder {parent} is not writable")
    return path


def _existing_parent(path: Path) -> Path:
    p = path.absolute().parent
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise InputError(path, None, f"cannot make the folder ({p} is not a folder)")
    return p


def make_dir(path) -> Path:
    """Make the output folder ``path`` (checked by :func:`check_destination`) or InputError."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(path, None, f"cannot make the folder ({exc.strerror})") from None
    return path


def tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}")


def remove_stale(path: Path) -> None:
    """Remove temporary files of earlier runs for ``path`` whose process is gone."""
    folder = path.parent if str(path.parent) else Path(".")
    prefix = f".{path.name}{TMP_MARK}"
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if not name.startswith(prefix):
            continue
        pid = name[len(prefix):].split(".", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and _alive(int(pid)):
            continue
        try:
            os.unlink(folder / name)
        except OSError:
            pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _remove_tmp(tmp: Path):
    """Remove ``tmp`` and any temporary file a writer made beside it (``tmp.tmp``)."""
    for p in (tmp, tmp.with_name(tmp.name + ".tmp")):
        try:
            os.unlink(p)
        except OSError:
            pass


def atomic_write(path, write_fn, what="output") -> Path:
    """Call ``write_fn(tmp_path)`` to write a temporary file beside ``path``, fsync it and rename it
    over ``path``.  On any error (or KeyboardInterrupt) the temporary file is removed; an OSError
    becomes an :class:`InputError` naming ``path``."""
    path = check_destination(path)
    remove_stale(path)
    tmp = tmp_name(path)
    try:
        write_fn(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        _remove_tmp(tmp)
        if isinstance(exc, OSError):
            raise InputError(path, None, f"cannot write {what} ({exc.strerror or exc})") from None
        raise
    fsync_dir(path.parent)
    return path


def fsync_dir(folder) -> None:
    """fsync a folder, so that a rename in it is durable (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder if str(folder) else ".", os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
