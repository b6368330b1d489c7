"""The native backend: the pass loops of :mod:`.passes` compiled by numba around the compiled
physics of :mod:`qsslap_vehicle.envelope` (plain Python where numba is switched off)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from qsslap_vehicle import envelope
from qsslap_vehicle._jit import ENABLED

from . import passes


def _cache_dir():
    """numba's on-disk cache, keyed by the source of the physics and the passes.

    numba checks only the modification time of the file of the compiled function, not of the
    functions compiled into it; a directory per source digest never serves stale code.
    """
    import numba

    import qsslap_vehicle

    h = hashlib.sha1(numba.__version__.encode())
    for f in sorted(Path(qsslap_vehicle.__file__).parent.glob("*.py")) + [Path(passes.__file__)]:
        h.update(f.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "qsslap"
    return base / f"numba-{h.hexdigest()[:16]}"


if ENABLED:
    import numba

    numba.config.CACHE_DIR = str(_cache_dir())

    def _compile(f):
        return numba.njit(cache=True)(f)
else:  # pragma: no cover - QSSLAP_JIT=0

    def _compile(f):
        return f


_corner = envelope.corner_speed_limit_mps
_accel = envelope.accel_available_mps2
_decel = envelope.decel_available_mps2


# The entry points bind the physics as globals: numba keys its cache on the argument types, and
# a compiled function passed as an argument has a new type in every process (never a cache hit).
def _corner_limits(p, kappa, grade):
    return passes.corner_limits(p, _corner, kappa, grade)


def _profile_open(p, s, kappa_cell, grade, vlim, v_start, v_end):
    return passes.profile_open(p, _accel, _decel, s, kappa_cell, grade, vlim, v_start, v_end)


def _profile_closed(p, s, kappa_cell, grade, vlim, start, tol, max_sweeps):
    return passes.profile_closed(p, _accel, _decel, s, kappa_cell, grade, vlim, start, tol, max_sweeps)


def _profile_optimumlap(p, s, kappa, straight, grade, vlim, closed, v_start, tol, max_sweeps):
    return passes.profile_optimumlap(p, _accel, _decel, s, kappa, straight, grade, vlim, closed, v_start, tol,
                                     max_sweeps)


corner_limits = _compile(_corner_limits)
profile_open = _compile(_profile_open)
profile_closed = _compile(_profile_closed)
profile_optimumlap = _compile(_profile_optimumlap)
step_times = _compile(passes.step_times)


class PythonSolver:
    """The same passes as plain Python over a backend's capability functions (the FMU backend)."""

    def __init__(self, caps):
        self.caps = caps

    def corner_limits(self, p, kappa, grade):
        many = getattr(self.caps, "corner_many", None)
        if many is not None:  # a backend that answers many curvatures at once (the FMU's batch block)
            return many(kappa, grade)
        return passes.corner_limits(p, self.caps.corner, kappa, grade)

    def profile_open(self, p, *args):
        return passes.profile_open(p, self.caps.accel, self.caps.decel, *args)

    def profile_closed(self, p, *args):
        return passes.profile_closed(p, self.caps.accel, self.caps.decel, *args)

    def profile_optimumlap(self, p, *args):
        return passes.profile_optimumlap(p, self.caps.accel, self.caps.decel, *args)

    step_times = staticmethod(passes.step_times)


class NativeVehicle:
    """The capability interface over :mod:`qsslap_vehicle.envelope` for one parameter record."""

    backend = "native"

    def __init__(self, params):
        self.p = params
        self.corner = _corner
        self.accel = _accel
        self.decel = _decel

    def operating_points(self, v, kappa, grade, ax):
        """Arrays of the operating point at every node (see ``envelope.operating_point``)."""
        return envelope.operating_point(self.p, v, kappa, grade, ax)

    def accel_many(self, v, kappa, grade):
        """Full-throttle acceleration [m/s^2] at arrays of speed, curvature and grade."""
        return envelope.accel_available_mps2(self.p, v, kappa, grade)

    def forces(self, v, grade):
        """(drag [N], downforce [N], normal load [N]) at speeds ``v`` on grades ``grade``."""
        from qsslap_vehicle import aero, tyre

        return aero.drag_force_N(self.p, v), aero.downforce_N(self.p, v), tyre.normal_load_N(self.p, v, grade)

    def resistance(self, v, grade):
        """Drag + rolling resistance + grade force [N]."""
        return envelope.resistance_N(self.p, v, grade)

    @property
    def mass_kg(self):
        return self.p.mass_kg

    @property
    def efficiency(self):
        return self.p.drivetrain_efficiency

    @property
    def fuel_energy_density_Jpkg(self):
        return self.p.fuel_energy_density_Jpkg

    @property
    def thermal_efficiency(self):
        return self.p.thermal_efficiency

    @property
    def n_gears(self):
        return len(self.p.gear_ratios)
