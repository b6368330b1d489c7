"""Output files and folders: checked before any work, written last and atomically.

* :func:`check_destination` refuses a destination equal to an input, one that exists and is not a
  regular file (a FIFO, a device, a socket: never replaced), or whose folder is missing or not
  writable (``kind="dir"``: a folder that exists, or one that can be made);
* :func:`atomic_write` is the one writer of every file the library writes (API and command line alike;
  :func:`write_bytes`, :func:`write_text`, :func:`save_figure` and :func:`open_append` are built on the
  same rules): a temporary file created exclusively under a random name in the destination's folder
  (``.NAME.qsslap-tmp-PID-RANDOM``, no link followed), fsync'd and renamed over the destination; a device,
  FIFO or folder is refused, an existing file is replaced only where the caller asks for it; the temporary
  file is removed on any error or signal, and stale ones of earlier runs are removed first.
"""

from __future__ import annotations

import errno
import io
import os
import secrets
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
    """A fresh temporary name beside ``path``: ``.NAME.qsslap-tmp-PID-RANDOM`` (random, so it cannot be planted)."""
    return path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}-{secrets.token_hex(6)}")


def remove_stale(path: Path) -> None:
    """Remove temporary files of earlier runs for ``path`` whose process is gone (links are removed, never
    followed)."""
    folder = path.parent if str(path.parent) else Path(".")
    prefix = f".{path.name}{TMP_MARK}"
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if not name.startswith(prefix):
            continue
        pid = name[len(prefix):].split("-", 1)[0].split(".", 1)[0]
        if pid.isdigit() and (int(pid) == os.getpid() or _alive(int(pid))):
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


#: flags of a temporary output file: created here and now, never through a link (O_EXCL does not follow one)
_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


def _create_tmp(path: Path) -> tuple[Path, int]:
    """A new temporary file beside ``path`` (mode 0666 less the umask, as a plain ``open`` would give): its path
    and an open descriptor.  Made with O_EXCL under a random name: a planted file or link is never written."""
    for _ in range(16):
        tmp = tmp_name(path)
        try:
            return tmp, os.open(tmp, _CREATE, 0o666)
        except FileExistsError:
            continue
    raise OSError(errno.EEXIST, "no free temporary name")  # pragma: no cover - 16 collisions of 48 random bits


def atomic_write(path, write, what="output", *, replace=True, text=False, inputs=()) -> Path:
    """Write the file ``path`` atomically: the one writer of every file qsslap writes.

    ``write(f)`` is given an open file (binary; ``text=True``: UTF-8 text with newlines as written) on a new
    temporary file in the destination's folder, created exclusively under a random name (a planted file or
    symbolic link is never followed); the file is fsync'd and renamed over ``path``, and the folder fsync'd.
    On any error (or KeyboardInterrupt) the temporary file is removed and ``path`` is left as it was.

    ``replace``: whether an existing ``path`` may be replaced (``False``: an existing file is refused, also one
    that appears while writing).  A destination that is not a regular file (a device, a FIFO, a folder, a
    socket) and one equal to an ``inputs`` file are always refused.  An OSError becomes an
    :class:`InputError` naming ``path`` and ``what``.  Returns ``path``.
    """
    path = check_destination(path, inputs)
    if not replace and os.path.lexists(path):
        raise InputError(path, None, f"exists (refused: {what} would replace it)")
    remove_stale(path)
    tmp, fd = None, -1
    try:
        tmp, fd = _create_tmp(path)
        with os.fdopen(fd, "wb") as raw:
            fd = -1
            if text:
                f = io.TextIOWrapper(raw, encoding="utf-8", newline="")
                write(f)
                f.flush()
                f.detach()
            else:
                write(raw)
            raw.flush()
            os.fsync(raw.fileno())
        if replace:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)  # fails where a file appeared meanwhile: never replaces one
            os.unlink(tmp)
        tmp = None
    except BaseException as exc:
        if fd >= 0:
            os.close(fd)
        if tmp is not None:
            _unlink(tmp)
        if isinstance(exc, FileExistsError) and not replace:
            raise InputError(path, None, f"exists (refused: {what} would replace it)") from None
        if isinstance(exc, OSError):
            raise InputError(path, None, f"cannot write {what} ({exc.strerror or exc})") from None
        raise
    fsync_dir(path.parent)
    return path


def write_bytes(path, data: bytes, what="output", *, replace=True, inputs=()) -> Path:
    """``data`` written to ``path`` by :func:`atomic_write`."""
    return atomic_write(path, lambda f: f.write(data), what, replace=replace, inputs=inputs)


def write_text(path, text: str, what="output", *, replace=True, inputs=()) -> Path:
    """``text`` written to ``path`` as UTF-8 by :func:`atomic_write` (newlines as given)."""
    return atomic_write(path, lambda f: f.write(text), what, replace=replace, text=True, inputs=inputs)


def save_figure(fig, path, what="figure", *, replace=True, **savefig) -> Path:
    """A matplotlib figure saved to ``path`` by :func:`atomic_write` (the format from the file's extension)."""
    path = Path(path)
    fmt = savefig.pop("format", None) or path.suffix.lstrip(".").lower() or None
    return atomic_write(path, lambda f: fig.savefig(f, format=fmt, **savefig), what, replace=replace)


def open_append(path, what="output"):
    """``path`` opened for appending in binary, the file the one writer's appends go to: created if missing
    (never through a link), refused where it is a link, a device, a FIFO or a folder."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except OSError:
        st = None
    if st is not None and stat.S_ISLNK(st.st_mode):
        raise InputError(path, None, "is a symbolic link (refused as an output)")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise InputError(path, None, f"is {_what(st.st_mode)}, not a regular file (refused as an output)")
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags | getattr(os, "O_NONBLOCK", 0), 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(path, None, "is a symbolic link (refused as an output)") from None
        raise InputError(path, None, f"cannot write {what} ({exc.strerror or exc})") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise InputError(path, None, f"is {_what(st.st_mode)}, not a regular file (refused as an output)")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "ab")


def _unlink(p) -> None:
    try:
        os.unlink(p)
    except OSError:
        pass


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
