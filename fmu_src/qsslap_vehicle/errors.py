"""The one error type for bad input files and bad parameters."""

from __future__ import annotations

import os
import stat


class InputError(ValueError):
    """Bad input: names the file (or source), the field and what is wrong, on one line.

    The message is ``"SOURCE: FIELD: PROBLEM"`` (``"SOURCE: PROBLEM"`` without a field); the
    command line prints it and exits with status 2.

    Parameters
    ----------
    source : str or os.PathLike or None
        The file (or source) of the input; None is ``"<input>"``.
    field : str or None
        The key, column or line that is wrong.
    problem : str
        What is wrong.

    Attributes
    ----------
    source : str
        The source, as text.
    field : str or None
        The field.
    problem : str
        What is wrong.
    """

    def __init__(self, source, field, problem):
        self.source = str(source) if source is not None else "<input>"
        self.field = field
        self.problem = problem
        where = f"{self.source}: {field}" if field else self.source
        super().__init__(f"{where}: {problem}")


class ArgumentError(InputError):
    """A bad argument of a Python API call, raised where the call enters the library.

    The message is ``"ARGUMENT: PROBLEM"``; the command line shows it under the flag that set the
    parameter (``qsslap.cli`` maps parameters to flags in one place), so library code never names
    a flag.

    Parameters
    ----------
    argument : str
        The API parameter's name (``ds``, ``start_speed_mps``, ...).
    problem : str
        What is wrong.
    source : str, optional
        Where the argument came from (a track's file, for a bad field of it); the message is then
        ``"SOURCE: ARGUMENT: PROBLEM"``.

    Attributes
    ----------
    argument : str
        The API parameter's name.
    """

    def __init__(self, argument, problem, source=None):
        self.argument = argument
        super().__init__(argument if source is None else source, None if source is None else argument, problem)


class ArgumentTypeError(ArgumentError, TypeError):
    """An argument of the wrong type (a path where a Track is expected, None for a vehicle ...)."""


#: Largest text input file read (vehicle TOML, track CSV, track data) [bytes].  A 100 Hz GPS
#: trace of a whole day is ~300 MB less than this; parsed into cells a file takes ~10x its size
#: in memory, so larger files would exhaust it rather than be read.
MAX_TEXT_FILE_BYTES = 256 * 2**20
#: Largest TOML file read (a vehicle file, competition data) [bytes].  A vehicle file is a few kB (the
#: RS8's: 4 kB); the largest tables allowed (:data:`qsslap_vehicle.vehicle.MAX_TABLE_POINTS` rpm and
#: torque values, written in full precision) are ~0.3 MB.  Parsing takes ~0.3 s per MB, so a larger
#: file is refused before it is parsed (a 35 MB file with 2 million table values took 12 s to parse).
MAX_TOML_FILE_BYTES = 2**20

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def input_path(path, argument="path"):
    """``path`` as a :class:`pathlib.Path`, or :class:`ArgumentTypeError` naming ``argument`` if it
    is not a path (None, a number, a Track ...)."""
    from pathlib import Path

    if isinstance(path, (bytes, bytearray)):
        path = os.fsdecode(bytes(path))
    if not isinstance(path, (str, os.PathLike)):
        raise ArgumentTypeError(argument, f"must be a file path (str or os.PathLike), got {type(path).__name__}")
    return Path(path)


def regular_file_size(path, max_bytes) -> int:
    """The size of ``path`` [bytes] if it is a regular file of at most ``max_bytes``, else
    :class:`InputError` naming it.  Uses ``os.stat`` only, so a FIFO or a device is refused
    without being opened (opening a FIFO blocks until something writes to it)."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputError(path, None, f"cannot read file ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        what = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
        raise InputError(path, None, f"is {what}, not a regular file")
    if st.st_size > max_bytes:
        raise InputError(path, None, f"file is {st.st_size:,} bytes, more than the limit of {max_bytes:,} bytes")
    return st.st_size


def read_text_file(path, encoding="utf-8", argument="path", max_bytes=MAX_TEXT_FILE_BYTES) -> str:
    """The text of an input file, or an :class:`InputError` naming it (unreadable, not a regular
    file, larger than ``max_bytes`` (default :data:`MAX_TEXT_FILE_BYTES`), not UTF-8); a ``path``
    that is not a path raises :class:`ArgumentTypeError` naming ``argument``."""
    path = input_path(path, argument)
    regular_file_size(path, max_bytes)
    try:
        return path.read_text(encoding=encoding)
    except OSError as exc:
        raise InputError(path, None, f"cannot read file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(path, None, "is not UTF-8 text") from None


#: Longest dotted key or table header of a TOML file read (``[a.b]`` and ``a.b.c = 1`` are 2 and 3
#: levels).  qsslap's files use at most 3 (``[optimumlap.file]`` + a key); Python's TOML reader
#: takes memory quadratic in a key's depth (a 200 kB key 100,000 levels deep needs ~40 GB), so a
#: deeper key is refused before the file is parsed.
MAX_TOML_KEY_DEPTH = 16

_TOML_SEGMENT = r"""(?:[A-Za-z0-9_-]++|"(?:[^"\\\n]|\\.)*+"|'[^'\n]*+')"""
#: a key segment followed by further ``.segment``s (possessive: linear time on any text)
_TOML_RUN = None


def parse_toml(source, text) -> dict:
    """``text`` (the TOML file ``source``) parsed, or an :class:`InputError` naming the file: not
    valid TOML (with the reader's line and column), a dotted key or table header deeper than
    :data:`MAX_TOML_KEY_DEPTH` (naming its line, refused before parsing), or arrays / inline tables
    nested deeper than Python's recursion allows."""
    import re
    import tomllib

    global _TOML_RUN
    if _TOML_RUN is None:
        _TOML_RUN = (re.compile(rf"(?<![A-Za-z0-9_\-\"']){_TOML_SEGMENT}(?:[ \t]*+\.[ \t]*+{_TOML_SEGMENT})*+"),
                     re.compile(_TOML_SEGMENT))
    run, segment = _TOML_RUN
    if text.count(".") > MAX_TOML_KEY_DEPTH:  # only then can a key be too deep
        for m in run.finditer(text):
            if m.group().count(".") > MAX_TOML_KEY_DEPTH and len(segment.findall(m.group())) > MAX_TOML_KEY_DEPTH:
                line = text.count("\n", 0, m.start()) + 1
                raise InputError(source, f"line {line}", f"a key or table name nested more than "
                                 f"{MAX_TOML_KEY_DEPTH} levels deep (a.b.c...): not a qsslap file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, None, f"not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(source, None, "not valid TOML for qsslap: arrays or inline tables nested too deeply "
                         "to read") from None
