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


def read_text_file(path, encoding="utf-8") -> str:
    """The text of an input file, or an :class:`InputError` naming it (unreadable, not UTF-8)."""
    from pathlib import Path

    try:
        return Path(path).read_text(encoding=encoding)
    except OSError as exc:
        raise InputError(path, None, f"cannot read file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(path, None, "is not UTF-8 text") from None
