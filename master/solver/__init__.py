"""The solver: the passes (:mod:`.passes`), the backend contract (:mod:`.contract`), the native
backend (:mod:`.native`), the plain-Python solver (:mod:`.python`) and the FMU backend (:mod:`.fmu`)."""

from .contract import Backend

__all__ = ["Backend"]
