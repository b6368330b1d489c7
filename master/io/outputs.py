"""Output files and folders: checked before any work, written last and atomically.

* :func:`check_destination` refuses a destination equal to an input, one that exists and is not a
  regular file (a FIFO, a device, a socket: never replaced), or whose folder is missing or not
  writable (``kind="dir"``: a folder that exists, or one that can be made);
* :func:`atomic_write` is the one writer of every file the library writes (API and command line alike;
  :func:`write_bytes`, :func:`write_text`, :func:`save_figure` and :func:`open_append` are built on the
  same rules): a temporary file created exclusively under a random name in the destination's folder
  (``.NAME.qsslap-tmp-PID-RANDOM``, no link followed), fsync'd and renamed over the destination; a device,
  FIFO or folder is refused, an existing file is replaced only where the caller asks for it; the temporary
  file is removed on any error or signal, and stale ones of earlier runs are removed first;
* :func:`check_new` refuses, before any work, outputs that exist where the caller did not ask to
  replace them (the public writers' ``overwrite=False``); :func:`save_figures` writes one figure in
  several formats, :func:`open_rw` and :func:`truncate` open or cut a file the library owns (a sweep's
  lock, its table) on the same rules (no link followed, nothing but a regular file).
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


class WriteError(InputError):
    """An output that could not be written (an OSError: a full disk, no permission ...); ``reason`` is the
    system's words for it (``"No space left on device"``)."""

    def __init__(self, path, problem, reason):
        self.reason = reason
        super().__init__(path, None, problem)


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


def check_new(paths, argument="overwrite") -> None:
    """An :class:`InputError` naming the first of ``paths`` that exists: an output a caller may not replace
    (a public writer called with ``overwrite=False``; the message says how to replace it).  Called before
    any work, so that nothing is computed for an output that would be refused."""
    for p in [paths] if isinstance(paths, (str, os.PathLike)) else paths:
        if not os.path.lexists(p):
            continue
        try:
            st = os.stat(p)
        except OSError:
            st = None
        if st is not None and not stat.S_ISREG(st.st_mode):  # a device, a FIFO: that is what is wrong
            raise InputError(p, None, f"is {_what(st.st_mode)}, not a regular file (refused as an output)")
        raise InputError(p, None, f"exists (not replaced; pass {argument}=True to replace it)")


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


def is_temporary(name) -> bool:
    """Whether the file name ``name`` is one of :func:`tmp_name`'s (``.NAME.qsslap-tmp-PID-RANDOM``)."""
    name = os.fspath(name)
    return name.startswith(".") and TMP_MARK in name


def remove_stale(path: Path, *, every=False) -> None:
    """Remove temporary files of earlier runs for ``path`` whose process is gone (links are removed, never
    followed); ``every=True``: those of any destination in the folder ``path``."""
    path = Path(path)
    folder = path if every else (path.parent if str(path.parent) else Path("."))
    prefix = "." if every else f".{path.name}{TMP_MARK}"
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if not (name.startswith(prefix) and is_temporary(name)):
            continue
        pid = name.rsplit(TMP_MARK, 1)[1].split("-", 1)[0]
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


def atomic_write(path, write, what="output", *, replace=True, text=False, inputs=(), check=None) -> Path:
    """Write the file ``path`` atomically: the one writer of every file qsslap writes.

    ``write(f)`` is given an open file (binary; ``text=True``: UTF-8 text with newlines as written) on a new
    temporary file in the destination's folder, created exclusively under a random name (a planted file or
    symbolic link is never followed); the file is fsync'd and renamed over ``path``, and the folder fsync'd.
    On any error (or KeyboardInterrupt) the temporary file is removed and ``path`` is left as it was.

    ``replace``: whether an existing ``path`` may be replaced (``False``: an existing file is refused, also one
    that appears while writing).  A destination that is not a regular file (a device, a FIFO, a folder, a
    socket) and one equal to an ``inputs`` file are always refused.  An OSError becomes a
    :class:`WriteError` (an :class:`InputError`) naming ``path`` and ``what``.

    ``check(tmp)``, where given, is called with the path of the written and fsync'd temporary before it
    replaces ``path`` (e.g. to read it back); whatever it raises leaves ``path`` as it was, and an
    :class:`InputError` it raises names ``path``, never the temporary.  Returns ``path``.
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
        if check is not None:
            try:
                check(tmp)
            except InputError as exc:
                if str(tmp) not in str(exc) and tmp.name not in str(exc):
                    raise
                source = path if exc.source == str(tmp) else exc.source
                problem = exc.problem.replace(str(tmp), str(path)).replace(tmp.name, path.name)
                raise InputError(source, exc.field, problem) from None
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
            reason = exc.strerror or str(exc)
            raise WriteError(path, f"cannot write {what} ({reason})", reason) from None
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


def save_figures(fig, paths, what="figure", *, replace=True, **savefig) -> list[Path]:
    """One matplotlib figure saved to each of ``paths`` (``NAME.png``, ``NAME.svg``: the format from each
    extension) by :func:`save_figure`; with ``replace=False`` every path is checked first (:func:`check_new`),
    so none is written where one of them exists."""
    paths = [Path(p) for p in paths]
    if not replace:
        check_new(paths)
    return [save_figure(fig, p, what, replace=replace, **savefig) for p in paths]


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


def open_rw(path, what="output", *, create=True) -> int:
    """A descriptor of ``path`` opened read-write (a lock file, a table cut back to its last row): created where
    missing if ``create`` (never through a link), refused where it is a link, a device, a FIFO or a folder."""
    path = Path(path)
    flags = os.O_RDWR | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0) | (os.O_CREAT if create else 0)
    try:
        fd = os.open(path, flags | getattr(os, "O_NONBLOCK", 0), 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(path, None, "is a symbolic link (refused as an output)") from None
        reason = exc.strerror or str(exc)
        raise WriteError(path, f"cannot write {what} ({reason})", reason) from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise InputError(path, None, f"is {_what(st.st_mode)}, not a regular file (refused as an output)")
    os.set_blocking(fd, True)
    return fd


def truncate(path, size: int, what="output") -> None:
    """Cut the file ``path`` (that exists) to ``size`` bytes, fsync'd (:func:`open_rw`: no link followed)."""
    fd = open_rw(path, what, create=False)
    try:
        os.ftruncate(fd, size)
        os.fsync(fd)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise WriteError(path, f"cannot write {what} ({reason})", reason) from None
    finally:
        os.close(fd)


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
