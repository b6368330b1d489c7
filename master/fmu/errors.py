"""The error the FMU modules raise: qsslap's :class:`~qsslap_vehicle.errors.InputError`, imported only when
there is an error to report (the type lives beside the physics, which the FMU side of the master does not load
otherwise), or a stand-in of the same attributes where ``qsslap_vehicle`` cannot be imported."""

from __future__ import annotations


class FMUInputError(ValueError):
    """Stand-in for qsslap's InputError where ``qsslap_vehicle`` cannot be imported (same attributes)."""

    def __init__(self, source, field, problem):
        self.source, self.field, self.problem = str(source), field, problem
        super().__init__(f"{self.source}: {field}: {problem}" if field else f"{self.source}: {problem}")


def input_error(source, field, problem):
    """qsslap's InputError, imported only when there is an error to report: the type lives beside
    the physics, which this module does not load otherwise."""
    try:
        from qsslap_vehicle.errors import InputError
    except ImportError:
        return FMUInputError(source, field, problem)
    return InputError(source, field, problem)
