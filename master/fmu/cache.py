"""The extraction cache: each FMU unpacked once per content, shared by processes, bounded in size and age.

An FMU is unzipped once per content into qsslap.io.cache.cache_root()/fmu/<digest>/ (a private
folder: 0700, this user's), shared by processes and kept (worker processes that are killed
cannot clean up after themselves); every extraction goes through qsslap.io.archive.unpack (names
kept inside, no links, size caps; a failure leaves nothing).  The unpacked FMUs there are kept
under MAX_CACHE_BYTES in all (the least recently used removed first) and for KEEP_DAYS unused.
Where that folder cannot be used, into a temporary folder removed at exit (:func:`cleanup`).
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import tempfile
import threading
from pathlib import Path

from .description import check_fmu_file, file_key

_lock = threading.Lock()
_extracted: dict[tuple, str] = {}  # (path, mtime, size) -> unzip dir
_temporary: list[tuple[str, int]] = []  # (fallback temporary folder, pid that made it)
KEEP_DAYS = 30  #: extracted FMUs not used for this long are removed when another one is extracted
MAX_CACHE_BYTES = 2 * 2**30  #: the unpacked FMUs in the cache, in all (least recently used removed first)
IN_USE_S = 3600  #: a folder used this recently is never removed (another process may still load from it)
STALE_PARTIAL_S = 3600  #: a partial extraction this old is abandoned (its process was killed) and removed


def fmu_dir(*, make: bool = True) -> Path:
    """The FMU folder of the cache, ``qsslap.io.cache.cache_root()/fmu``: the unpacked FMUs and the built ones.

    ``make``: made (or checked) private here (:func:`qsslap.io.cache.private_dir`: 0700, this user's, no link; else
    an InputError naming it); ``make=False``: only its path."""
    from ..io.cache import cache_root, private_dir

    return private_dir("fmu") if make else cache_root() / "fmu"


def _unzip(path: Path) -> str:
    """The folder holding ``path`` unzipped (extracted now if this content was not yet)."""
    import hashlib

    from qsslap_vehicle.errors import InputError

    from ..io import archive

    h = hashlib.sha256()
    with open(path, "rb") as f:  # the size is bounded: check_fmu_file ran first
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    digest = h.hexdigest()[:20]
    try:
        root = fmu_dir()
    except InputError:  # the cache folder is refused (not this user's, a link, ...): a private temporary one
        root = None
    if root is not None:
        target = root / digest
        try:
            if not (target / "modelDescription.xml").is_file():
                try:
                    archive.unpack(path, target, archive.FMU_LIMITS)
                except FileExistsError:  # another process extracted it meanwhile
                    pass
                _prune(root, keep=target)
            os.utime(target)
            return str(target)
        except OSError:
            pass
    tmp = tempfile.mkdtemp(prefix="qsslap_fmu_")
    _temporary.append((tmp, os.getpid()))
    return str(archive.unpack(path, Path(tmp) / "fmu", archive.FMU_LIMITS))


def _tree_bytes(folder: Path) -> int:
    total = 0
    for dirpath, _, filenames in os.walk(folder):
        for name in filenames:
            try:
                total += os.lstat(os.path.join(dirpath, name)).st_size
            except OSError:
                pass
    return total


def _prune(root: Path, keep: Path, *, max_bytes: int | None = None, now: float | None = None):
    """Bound the cache ``root``: remove unpacked FMUs unused for KEEP_DAYS, then the least recently used
    ones until the rest is at most ``max_bytes`` (default MAX_CACHE_BYTES), and partial extractions
    abandoned for STALE_PARTIAL_S; ``keep`` and folders used in the last IN_USE_S stay.  Built FMU files
    (``*.fmu``) are left alone.  Links are removed, never followed."""
    import time

    max_bytes = MAX_CACHE_BYTES if max_bytes is None else max_bytes
    now = time.time() if now is None else now
    folders = []
    for d in root.iterdir():
        try:
            st = os.lstat(d)
        except OSError:
            continue
        if d == keep:
            folders.append((st.st_mtime, d, _tree_bytes(d), True))
            continue
        if stat.S_ISLNK(st.st_mode):
            _remove(d)
            continue
        if not stat.S_ISDIR(st.st_mode):
            continue
        if d.name.startswith("."):  # a partial extraction (archive.unpack's mkdtemp)
            if st.st_mtime < now - STALE_PARTIAL_S:
                _remove(d)
            continue
        if st.st_mtime < now - KEEP_DAYS * 86400:
            _remove(d)
            continue
        folders.append((st.st_mtime, d, _tree_bytes(d), st.st_mtime >= now - IN_USE_S))
    total = sum(size for _, _, size, _ in folders)
    for _, d, size, busy in sorted(folders, key=lambda f: f[0]):
        if total <= max_bytes:
            break
        if not busy:
            _remove(d)
            total -= size


def _remove(path: Path) -> None:
    try:
        if os.path.islink(path) or not os.path.isdir(path):
            os.unlink(path)
        else:
            shutil.rmtree(path, ignore_errors=True)
    except OSError:
        pass


def unzipped(path: Path) -> str:
    """The folder of ``path`` unzipped, looked up once per process and file version (the file checked by
    :func:`check_fmu_file` first)."""
    check_fmu_file(path)
    key = file_key(path)
    with _lock:
        if key not in _extracted:
            _extracted[key] = _unzip(path)
        return _extracted[key]


def cleanup():
    """Remove this process's temporary extractions (and forget the folders extracted)."""
    with _lock:
        for tmp, pid in _temporary:
            if pid == os.getpid():  # a forked child leaves its parent's folders alone
                shutil.rmtree(tmp, ignore_errors=True)
        _temporary.clear()
        _extracted.clear()


atexit.register(cleanup)
