"""The one error type for bad input files and bad parameters."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: names the file (or source), the field and what is wrong, on one line."""

    def __init__(self, source, field, problem):
        self.source = str(source) if source is not None else "<input>"
        self.field = field
        self.problem = problem
        where = f"{self.source}: {field}" if field else self.source
        super().__init__(f"{where}: {problem}")


class ArgumentError(InputError):
    """A bad argument of a Python API call, raised where the call enters the library.

    ``argument`` is the API parameter's name (``ds``, ``start_speed_mps``, ...); the message is
    ``"<argument>: <problem>"``.  The command line shows it under the flag that set the
    parameter (``qsslap.cli`` maps parameters to flags in one place), so library code never
    names a flag.
    """

    def __init__(self, argument, problem, source=None):
        self.argument = argument
        super().__init__(argument if source is None else source, None if source is None else argument, problem)


class ArgumentTypeError(ArgumentError, TypeError):
    """An argument of the wrong type (a path where a Track is expected, None for a vehicle ...)."""


def read_text_file(path, encoding="utf-8") -> str:
    """The text of an input file, or an :class:`InputError` naming it (unreadable, not UTF-8)."""
    from pathlib import Path

    try:
        return Path(path).read_text(encoding=encoding)
    except OSError as exc:
        raise InputError(path, None, f"cannot read file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(path, None, "is not UTF-8 text") from None
