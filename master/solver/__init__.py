"""The solver: the passes (:mod:`.passes`), the backend contract (:mod:`.contract`), the native
backend (:mod:`.native`), the KPI kernels (:mod:`.kpis`), the batched solver (:mod:`.batch`) and the
plain-Python solver (:mod:`.python`) that walks any other backend (the FMU's: :mod:`qsslap.fmu.backend`)."""

from .contract import Backend

__all__ = ["Backend"]
