"""Compile the physics with numba where it is installed; run it as plain Python elsewhere.

The same source runs in both: the native backend calls the numba-compiled functions, the FMU
runs them as plain Python (its bundled copy carries a ``_bundled`` marker module, and
``QSSLAP_JIT=0`` switches compilation off everywhere, for debugging).
"""

from __future__ import annotations

import os

try:  # a bundled copy inside an FMU never compiles: the FMU host may not have numba
    from . import _bundled  # noqa: F401

    ENABLED = False
except ImportError:
    if os.environ.get("QSSLAP_JIT", "1") == "0":
        ENABLED = False
    else:
        try:
            from numba.extending import register_jitable

            ENABLED = True
        except ImportError:  # pragma: no cover - numba is a dependency of the package
            ENABLED = False


def kernel(func):
    """Mark a physics function as compilable.

    Called from Python it is the plain function (numpy arrays or scalars); referenced from a
    numba-compiled function (the native solver's loops) it is compiled into it
    (``numba.extending.register_jitable``).  Without numba it is returned unchanged.
    """
    if ENABLED:
        return register_jitable(func)
    return func
