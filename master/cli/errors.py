"""The command line's one error path: bad input is one line on stderr and status 2, Ctrl-C is 130,
a closed stdout pipe (``qsslap ... | head -1``) or a stdout closed from the start (``qsslap ... >&-``)
ends silently with 141 (128 + SIGPIPE, as a shell reports it).

Library code raises :class:`~qsslap_vehicle.errors.ArgumentError` naming the API parameter
(``ds``, ``start_speed_mps``, ...); :data:`FLAGS` is the one place that says which flag sets
which parameter, so the message names the flag the user typed (``--ds: ...``).
"""

from __future__ import annotations

import errno
import io
import re
import sys

from qsslap_vehicle.errors import ArgumentError, InputError

EXIT_OK = 0
EXIT_INTERNAL = 1  #: a bug: one line with a hint to report it
EXIT_INPUT = 2  #: bad input (a file, a field, an argument)
EXIT_INTERRUPTED = 130  #: SIGINT (128 + 2, as a shell reports it)
EXIT_PIPE = 141  #: stdout closed by the reader (128 + SIGPIPE 13)
PREFIX = "qsslap: error: "

#: API parameter -> the flag that sets it (every command uses the same flag for a parameter)
FLAGS = {
    "ds": "--ds",
    "compat": "--compat",
    "backend": "--backend",
    "fmu": "--fmu",
    "fmu_path": "--fmu",
    "start_speed_mps": "--start-speed",
    "staged_m": "--staged",
    "laps": "--laps",
    "start": "--start",
    "starts": "--start",
    "track": "--track",
    "tracks": "--track",
    "events": "--events",
    "competition": "--competition",
    "rules": "--rules",
    "params": "--param",
    "keys": "--param",
    "samples": "--samples",
    "method": "--method",
    "seed": "--seed",
    "kpis": "--kpis",
    "chunk": "--chunk",
    "threads": "--threads",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "output": "--output",
    "overwrite": "--overwrite",
    "step": "--step",
    "smooth_m": "--smooth",
    "v_min_mps": "--v-min",
    "allow_crossing": "--allow-crossing",
    "circle": "--circle",
    "closed": "--closed/--open",
    "kind": "--kind",
    "name": "--name",
}


def usage_error(flag: str, problem: str) -> InputError:
    """An error about a flag found by the command line itself (``--track: ...``)."""
    return InputError(flag, None, problem)


def message(exc: InputError) -> str:
    """The one line shown for ``exc``: an API argument under its flag, anything else as it reads."""
    text = str(exc)
    remedy = FLAGS.get(getattr(exc, "remedy", None))
    if remedy:  # a file the user can tell the command to replace
        where = f"{exc.source}: {exc.field}" if exc.field else exc.source
        text = f"{where}: {exc.short_problem} ({remedy} starts afresh)"
    elif isinstance(exc, ArgumentError) and exc.source == str(exc.argument) and exc.argument in FLAGS:
        text = f"{FLAGS[exc.argument]}: {exc.problem}"
    return " ".join(text.splitlines())


def run_command(func, args) -> int:
    """Run one command's function; its errors become one line on stderr and an exit status."""
    try:
        code = func(args)
    except InputError as exc:
        print(PREFIX + message(exc), file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("qsslap: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return closed_pipe()
    except (ImportError, OSError) as exc:  # the environment, not the input: a missing extra or system library,
        missing = missing_dependency(exc)  # a full disk, a file that went away
        if missing:
            print(PREFIX + missing, file=sys.stderr)
            return EXIT_INPUT
        if not isinstance(exc, OSError):
            return internal_error(exc)
        if exc.filename is not None:
            print(PREFIX + f"{exc.filename}: {exc.strerror or exc}", file=sys.stderr)
            return EXIT_INPUT
        if exc.errno in _DEVICE_ERRNOS:  # writing stdout onto a full device
            return stdout_error(exc)
        return internal_error(exc)
    except Exception as exc:  # noqa: BLE001 - the one place a bug becomes one line, not a traceback
        return internal_error(exc)
    return flush_stdout(code)


#: optional Python packages -> the extra of qsslap that installs them
EXTRAS = {"pythonfmu": "fmu", "fmpy": "fmu", "pythonfmu3": "fmu3", "dask": "dask", "distributed": "dask",
          "starlette": "app", "uvicorn": "app", "libcosimpy": "test", "ecospy": "test", "pdoc": "docs",
          "selenium": "test", "scipy": "test"}
#: shared libraries a host loads -> the Debian/Ubuntu package that has them
SYSTEM_LIBRARIES = {"libtbb.so.12": "libtbb12", "libtbb.so.2": "libtbb2", "libpython3.11.so.1.0": "libpython3.11",
                    "libpython3.12.so.1.0": "libpython3.12", "libgomp.so.1": "libgomp1"}
_SONAME = re.compile(r"(lib[\w.+-]+?\.so(?:\.[\d.]+)?): cannot open shared object file")


def missing_dependency(exc: BaseException) -> str | None:
    """The one line for an optional package or a system library that is not installed (what to install), or None
    for any other error."""
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        top = exc.name.split(".")[0]
        if top in EXTRAS:
            return (f"the Python package '{top}' is not installed (it comes with the '{EXTRAS[top]}' extra: "
                    f"pip install 'qsslap[{EXTRAS[top]}]', or -e '.[{EXTRAS[top]}]' in a clone)")
    m = _SONAME.search(str(exc))
    if m:
        package = SYSTEM_LIBRARIES.get(m[1])
        how = f"on Debian/Ubuntu: apt-get install {package}" if package else "install the package that provides it"
        return f"the system library {m[1]} is missing ({how})"
    return None


def flush_stdout(code: int) -> int:
    """Flush stdout inside the error path (a closed pipe or a full device shows here, not at exit)."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        return closed_pipe()
    except OSError as exc:
        return stdout_error(exc)
    return code


#: errors of a write to a device (full disk, I/O error, quota, file too large)
_DEVICE_ERRNOS = (errno.ENOSPC, errno.EIO, errno.EDQUOT, errno.EFBIG)


def stdout_error(exc: OSError) -> int:
    """stdout cannot be written (a full device): one line on stderr, status 2; stdout is then
    pointed at /dev/null so the exit-time flush does not fail again."""
    print(PREFIX + f"<stdout>: cannot write ({exc.strerror or exc})", file=sys.stderr)
    _stdout_to_devnull()
    return EXIT_INPUT


def internal_error(exc: BaseException) -> int:
    """Any other exception is a bug: one line naming it and a hint to report it, status 1."""
    text = " ".join(str(exc).splitlines())
    print(f"qsslap: internal error: {type(exc).__name__}: {text} (please report it with the command line)",
          file=sys.stderr)
    return EXIT_INTERNAL


def closed_pipe() -> int:
    """The reader of stdout went away: no message, no traceback, status 141.  Python would flush
    stdout again at exit and fail again; stdout is pointed at /dev/null first."""
    _stdout_to_devnull()
    return EXIT_PIPE


class ClosedStdout(io.TextIOBase):
    """What ``sys.stdout`` is when the process started with file descriptor 1 closed (Python leaves
    it None, and the first print or flush was an AttributeError): writing raises
    :class:`BrokenPipeError`, so the command ends as it does when its reader has gone
    (:func:`closed_pipe`, status 141); flushing is a no-op (nothing was written)."""

    def writable(self) -> bool:
        return True

    def write(self, text) -> int:
        raise BrokenPipeError(errno.EPIPE, "stdout is closed")

    def flush(self) -> None:
        pass


def guard_closed_streams() -> None:
    """A closed stdout becomes :class:`ClosedStdout` and a closed stderr /dev/null (a ``print(...,
    file=None)`` would otherwise write the error line to stdout)."""
    import os

    if sys.stdout is None:
        sys.stdout = ClosedStdout()
    if sys.stderr is None:
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the process


def occupy_closed_descriptors() -> None:
    """Open /dev/null on any of file descriptors 0, 1, 2 that the process started without: the next
    file opened would otherwise take that number, and whatever writes to "stdout" at the C level
    (a native library, a child process) would write into it (a channels CSV, a sweep's output)."""
    import os

    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            new = os.open(os.devnull, os.O_RDWR)
            if new != fd:  # a lower one was closed too and took it: move it
                os.dup2(new, fd)
                os.close(new)


def _stdout_to_devnull():
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real file descriptor (a test's captured stdout)
        pass
