"""Which solver a command-line run uses, decided at its start, before the physics is imported.

The native solver is compiled by numba on first use and cached (:mod:`.native`); compiling it takes
10-20 s on two cores, while the plain-Python solver (the same source, ``QSSLAP_JIT=0``) gives the very
same numbers (bit for bit) in about a second for the few runs of ``event``, ``run``, ``compare``,
``points``, ``report``, ``vehicle`` and ``track``.  So the first run of one of those, with nothing
compiled yet, uses the plain-Python solver and builds the compiled one in the background, once
(:func:`start_background_compile`: a detached ``qsslap event all`` of the bundled RS8, one at a time, which
marks the cache complete when done); a command that runs many simulations (``sweep``, ``sensitivity``,
``correlate``, ``app``, ...) compiles in the foreground.  Either way one line on stderr says what
happens, how long to expect and where the compiled code is cached.

This module imports neither numba nor the physics: it runs before them.
"""

from __future__ import annotations

import functools
import hashlib
import os
import subprocess
import sys
from pathlib import Path

#: commands that run a handful of simulations: plain Python on a first run, the compile in the background
FEW_RUNS = frozenset({"run", "event", "compare", "points", "report", "vehicle", "track"})
#: "0": never compile in the background (a first run of a command of :data:`FEW_RUNS` compiles in the foreground)
BACKGROUND_ENV = "QSSLAP_BACKGROUND_COMPILE"
#: set by :func:`choose_solver` where this process compiles: :mod:`.native` prints the note at the first compile
NOTE_ENV = "QSSLAP_COMPILE_NOTE"
#: the file that says the background compile finished (in the cache folder of the source digest)
MARKER = "complete"
#: the expected compile time said in the notes (two cores, idle: benchmarks/bench_startup.py)
EXPECT = "about 15 s on two cores"

_MASTER = Path(__file__).resolve().parents[1]  #: the package qsslap's folder (master/ in a checkout)


@functools.cache
def source_digest() -> str:
    """Digest of numba's version, where qsslap is installed, the physics package, the passes and the KPI
    kernels (what the compiled code is made of: numba checks only the file of a compiled function, not those
    of the functions compiled into it)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        numba_version = version("numba")
    except PackageNotFoundError:  # pragma: no cover - numba is a dependency
        numba_version = "none"
    physics = _MASTER.parent / "fmu_src" / "qsslap_vehicle"
    if not physics.is_dir():  # an installed package: qsslap_vehicle beside qsslap
        physics = _MASTER.parent / "qsslap_vehicle"
    here = Path(__file__).resolve().parent
    h = hashlib.sha1(numba_version.encode())
    h.update(str(_MASTER).encode())  # numba keys its entries by the source file's path: one folder per install
    for f in sorted(physics.glob("*.py")) + [here / "passes.py", here / "kpis.py", here / "batch.py"]:
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_base() -> Path:
    """The folder the compiled code's folder is in: ``$NUMBA_CACHE_DIR/qsslap`` where the user set one, else
    qsslap's one cache root (:func:`qsslap.io.cache.cache_root`)."""
    from ..io.cache import cache_root

    user = os.environ.get("NUMBA_CACHE_DIR")
    return Path(user) / "qsslap" if user else cache_root()


def cache_dir(base=None) -> Path:
    """numba's on-disk cache for qsslap's compiled functions, keyed by the source they are made of (a folder per
    source digest never serves stale code); ``base``: its parent (default :func:`cache_base`)."""
    return Path(base if base is not None else cache_base()) / f"numba-{source_digest()}"


def is_complete() -> bool:
    """The compiled solver of this source is in the cache (the background compile finished)."""
    return (cache_dir() / MARKER).is_file()


#: "1": print the notes even where stderr is not a terminal (a log, a test)
NOTES_ENV = "QSSLAP_NOTES"


def _note(text: str) -> None:
    """One line on stderr where a person reads it (a terminal, or :data:`NOTES_ENV` set): a pipe, a log or a test
    reading stderr gets only the command's own output and errors."""
    try:
        if os.environ.get(NOTES_ENV) == "1" or sys.stderr.isatty():
            print(f"qsslap: {text}", file=sys.stderr, flush=True)
    except (AttributeError, OSError, ValueError):  # no or a closed stderr: the note is not worth an error
        pass


def choose_solver(command: list[str]) -> None:
    """At the start of the ``qsslap`` executable (``command``: its first argument, or none): where the compiled
    solver is not in the cache yet, either run this process on the plain-Python solver and compile in the
    background (a command of :data:`FEW_RUNS`), or let it compile here, with a note at the first compile."""
    if os.environ.get(ROLE_ENV) == "1":
        if not _take_background_role():
            sys.exit(0)  # another background compile runs
        return
    if os.environ.get("QSSLAP_JIT", "1") == "0" or not command or command[0].startswith("-"):
        return
    try:
        if is_complete():
            return
        where = cache_dir()
    except Exception:  # noqa: BLE001 - an unusable cache folder: numba's own compile path reports it
        return
    if command[0] in FEW_RUNS and os.environ.get(BACKGROUND_ENV, "1") != "0":
        started = start_background_compile()
        os.environ["QSSLAP_JIT"] = "0"  # this process only (the background compile was started without it)
        what = "compiling it in the background once" if started else "it is being compiled in the background"
        _note(f"the compiled solver is not built yet: this run uses the plain-Python solver (the same numbers); "
              f"{what} ({EXPECT}; cached in {where})")
    else:
        os.environ[NOTE_ENV] = "1"


def compile_note(where) -> None:
    """The note :mod:`.native` prints at the first compile of a process that :func:`choose_solver` let compile."""
    _note(f"compiling the solver on first use ({EXPECT}, more on a loaded machine; cached in {where} for later "
          "runs)")


#: set in the background compile's environment: the process holds the lock and marks the cache complete at its end
ROLE_ENV = "QSSLAP_COMPILE_IN_BACKGROUND"
_held = []  #: the background compile's lock descriptor (held until the process ends)


def _open_lock() -> int:
    """A descriptor of the compile lock file in the cache folder (the one writer's lock-file opener)."""
    from ..io.cache import private_dir
    from ..io.outputs import open_rw

    return open_rw(private_dir(cache_dir().name, root=cache_base()) / "compile.lock", "compile lock")


def _try_lock(f) -> bool:
    import fcntl

    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def start_background_compile() -> bool:
    """Start the background compile unless one is running; True where it was started.  It is the command
    ``qsslap event all`` of the bundled RS8 (every entry point of the commands of :data:`FEW_RUNS`), detached,
    its output discarded, compiled (:data:`ROLE_ENV`: it holds the lock, and marks the cache complete when it
    succeeded, :func:`finish_background_compile`)."""
    try:
        fd = _open_lock()
    except Exception:  # noqa: BLE001 - no cache folder: the compile says why when it runs in the foreground
        return False
    try:
        if not _try_lock(fd):
            return False  # one is running
    finally:
        os.close(fd)
    from ..io.bundled import bundled_dir

    env = {k: v for k, v in os.environ.items() if k not in ("QSSLAP_JIT", NOTE_ENV)}
    env[ROLE_ENV] = "1"
    argv = [sys.executable, "-m", "qsslap.cli", "event", "all", str(bundled_dir("vehicles") / "rs8.toml")]
    try:
        subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         env=env, start_new_session=True, close_fds=True, cwd=str(cache_base()))
    except OSError:
        return False
    return True


def _take_background_role() -> bool:
    """In the background compile: hold the lock (False where another one holds it: nothing to do)."""
    os.environ.pop(ROLE_ENV, None)
    try:
        fd = _open_lock()  # held until the process ends
    except Exception:  # noqa: BLE001
        return False
    if not _try_lock(fd):
        os.close(fd)
        return False
    _held.append(fd)
    return True


def finish_background_compile(status: int) -> None:
    """At the end of the ``qsslap`` executable: in the background compile that succeeded, mark the cache
    complete (the next first run of a command of :data:`FEW_RUNS` is compiled)."""
    if _held and status == 0:
        mark_complete()


def mark_complete() -> None:
    """Mark the cache complete: every entry point of :data:`FEW_RUNS`'s commands was compiled into it (by a
    ``qsslap event all``, in the background or elsewhere)."""
    from ..io.cache import private_dir
    from ..io.outputs import write_text

    folder = private_dir(cache_dir().name, root=cache_base())
    write_text(folder / MARKER, f"compiled solver of source {source_digest()}\n", "compile marker")
