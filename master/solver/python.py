"""The plain-Python solver: the pass functions of :mod:`.passes`, uncompiled, over any backend.

The FMU backend (and any backend whose ``backend`` name is not "native") is walked this way:
the very loops the native backend compiles, calling the backend's capability functions
``corner``/``accel``/``decel`` with its handle ``p`` (see :mod:`.contract`).
"""

from __future__ import annotations

from . import passes
from .contract import Backend


class PythonSolver:
    """The solver interface of :mod:`.native` (``corner_limits``, ``profile_open``,
    ``profile_closed``, ``profile_optimumlap``, ``step_times``) as plain Python over ``caps``."""

    def __init__(self, caps: Backend):
        self.caps = caps

    def corner_limits(self, p, kappa, grade):
        """Corner speed limit [m/s] at every node, asked as one array (an FMU answers it in batches)."""
        return self.caps.corner_many(kappa, grade)

    def profile_open(self, p, *args):
        return passes.profile_open(p, self.caps.accel, self.caps.decel, *args)

    def profile_closed(self, p, *args):
        return passes.profile_closed(p, self.caps.accel, self.caps.decel, *args)

    def profile_optimumlap(self, p, *args):
        return passes.profile_optimumlap(p, self.caps.accel, self.caps.decel, *args)

    step_times = staticmethod(passes.step_times)
