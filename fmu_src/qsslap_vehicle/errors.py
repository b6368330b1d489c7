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
