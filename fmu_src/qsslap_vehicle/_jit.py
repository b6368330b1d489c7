"""Compile the physics with numba in the installed package; run it as plain Python in the FMU.

The same source runs in both: the native backend calls the numba-compiled functions, the FMU
runs them as plain Python (its bundled copy carries a ``_bundled`` marker module, and
``QSSLAP_JIT=0`` switches compilation off everywhere, for debugging).
"""

from __future__ import annotations

import os

import numpy as np

try:  # a bundled copy inside an FMU never compiles: the FMU host may not have numba
    from . import _bundled  # noqa: F401

    BUNDLED = True
except ImportError:  # the installed package: no marker
    BUNDLED = False

#: compile with numba: always in the installed package (numba is a dependency, imported
#: unguarded), never in the FMU's bundled copy, and not with ``QSSLAP_JIT=0``
ENABLED = not BUNDLED and os.environ.get("QSSLAP_JIT", "1") != "0"

if ENABLED:
    from numba.extending import register_jitable


def kernel(func):
    """Mark a physics function as compilable.

    Called from Python it is the plain function (numpy arrays or scalars); referenced from a
    numba-compiled function (the native solver's loops) it is compiled into it
    (``numba.extending.register_jitable``), without numba's reference counting (a physics
    function allocates nothing, and counting the parameter record's arrays at every call costs
    more than the arithmetic) and with numpy's error model (no zero test before each division:
    every divisor here is a validated positive parameter or guarded by a floor).  Without numba
    it is returned unchanged.
    """
    if ENABLED:
        return register_jitable(_nrt=False, error_model="numpy")(func)
    return func


def loop_kernel(func):
    """Like :func:`kernel`, for loops that allocate their result arrays (the solver's passes)."""
    if ENABLED:
        return register_jitable(func)
    return func


def interp(x, xp, fp):
    """Linear interpolation in a table, held at the end values: ``np.interp``.

    Compiled into the native solver as a binary search for scalar ``x`` (numba's own
    ``np.interp`` allocates on every scalar call, ten times slower), with numpy's arithmetic:
    ``slope * (x - xp[j]) + fp[j]``.
    """
    return np.interp(x, xp, fp)


if ENABLED:
    from numba import types
    from numba.extending import overload

    @overload(interp)
    def _interp_compiled(x, xp, fp):
        if isinstance(x, types.Float):
            def scalar(x, xp, fp):
                n = len(xp)
                if x <= xp[0]:
                    return fp[0]
                if x >= xp[n - 1]:
                    return fp[n - 1]
                lo = 0
                hi = n - 1
                while hi - lo > 1:
                    mid = (lo + hi) >> 1
                    if xp[mid] <= x:
                        lo = mid
                    else:
                        hi = mid
                return (fp[hi] - fp[lo]) / (xp[hi] - xp[lo]) * (x - xp[lo]) + fp[lo]

            return scalar
        return lambda x, xp, fp: np.interp(x, xp, fp)


def select(condition, a, b):
    """``np.where(condition, a, b)``; compiled for scalars as a plain conditional (numba's
    ``np.where`` on scalars allocates a 0-d array on every call)."""
    return np.where(condition, a, b)


if ENABLED:

    @overload(select)
    def _select_compiled(condition, a, b):
        if isinstance(condition, types.Boolean):
            return lambda condition, a, b: a if condition else b
        return lambda condition, a, b: np.where(condition, a, b)


def all_within(x, tol):
    """True where every ``|x| <= tol`` (numpy arrays or scalars); compiled for scalars as one comparison."""
    return bool(np.all(np.abs(x) <= tol))


if ENABLED:

    @overload(all_within)
    def _all_within_compiled(x, tol):
        if isinstance(x, types.Float):
            return lambda x, tol: abs(x) <= tol
        return lambda x, tol: np.all(np.abs(x) <= tol)


def cos(x):
    """``np.cos(x)``; compiled for scalars with ``cos(0) = 1`` taken without the call (a flat
    track's grade is 0 at every node: the same value, exactly, for a fraction of the cost)."""
    return np.cos(x)


def sin(x):
    """``np.sin(x)``; compiled for scalars with ``sin(+-0) = +-0`` taken without the call."""
    return np.sin(x)


if ENABLED:
    import math

    @overload(cos)
    def _cos_compiled(x):
        if isinstance(x, types.Float):
            return lambda x: 1.0 if x == 0.0 else math.cos(x)
        return lambda x: np.cos(x)

    @overload(sin)
    def _sin_compiled(x):
        if isinstance(x, types.Float):
            return lambda x: x if x == 0.0 else math.sin(x)
        return lambda x: np.sin(x)
