"""The native backend: the pass loops of :mod:`.passes` compiled by numba around the compiled
physics of :mod:`qsslap_vehicle.envelope` (plain Python where numba is switched off)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qsslap_vehicle import envelope
from qsslap_vehicle._jit import ENABLED

from . import compiled as _compiled
from . import passes

_MASTER = Path(__file__).resolve().parents[1]  #: the package qsslap's folder (master/ in a checkout)


def _source_digest():
    """:func:`.compiled.source_digest` (what the compiled code is made of)."""
    return _compiled.source_digest()


def _cache_dir(base=None):
    """numba's on-disk cache for qsslap's compiled functions, keyed by the source they are made of.

    numba checks only the file of a compiled function (its modification time or its content,
    by version), not the files of the functions compiled into it; a directory per source digest
    never serves stale code.  ``base``: the parent directory (default :func:`qsslap.io.cache.cache_root`).
    """
    if base is None:
        from ..io.cache import cache_root

        base = cache_root()
    return _compiled.cache_dir(base)


def _is_qsslap_source(py_file) -> bool:
    """True for a source file of the master (``qsslap``) or the physics (``qsslap_vehicle``)."""
    import qsslap_vehicle

    path = Path(py_file).resolve()
    return any(path.is_relative_to(root) for root in (_MASTER, Path(qsslap_vehicle.__file__).resolve().parent))


if ENABLED:
    import numba
    from numba.core import caching

    class _QsslapCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """Where numba caches qsslap's own compiled functions (this module's, ``qsslap.solver.batch``'s).

        It claims functions defined in qsslap's source files only, so every other numba user in
        the process keeps numba's own choice, and it never writes ``numba.config.CACHE_DIR``.
        The directory is :func:`_cache_dir`: under the user's cache directory where one is set
        (``NUMBA_CACHE_DIR``: ``$NUMBA_CACHE_DIR/qsslap/numba-<digest>``), else under qsslap's one cache root
        (:func:`qsslap.io.cache.cache_root`).  ``NUMBA_CACHE_LOCATOR_CLASSES`` (in numba versions that read it) replaces
        numba's locator list, this one included.
        """

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            user = numba.config.CACHE_DIR
            base = _cache_dir(Path(user) / "qsslap" if user else None)
            self._cache_path = str(base / self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _is_qsslap_source(py_file):
                return None
            return super().from_function(py_func, py_file)

    # numba's list of locators, tried in order (the class is CacheImpl in numba 0.68, _CacheImpl in older versions)
    _LOCATORS = (caching.CacheImpl if hasattr(caching, "CacheImpl") else caching._CacheImpl)._locator_classes
    if _QsslapCacheLocator not in _LOCATORS:
        _LOCATORS.insert(0, _QsslapCacheLocator)

    def _compile(f):
        return numba.njit(cache=True)(f)

    def _note_first_compile():
        """Where the command line asked for it (:func:`.compiled.choose_solver`), one note on stderr at the first
        compile of one of qsslap's functions in this process (a compile happens only where numba's cache has
        none: the first run, or the first after an update)."""
        import os

        from numba.core import event

        if os.environ.get(_compiled.NOTE_ENV) != "1":
            return

        class _Note(event.Listener):
            said = False

            def on_start(self, ev):
                if not self.said and _is_qsslap_source(ev.data["dispatcher"].py_func.__code__.co_filename):
                    self.said = True
                    _compiled.compile_note(_cache_dir(Path(numba.config.CACHE_DIR) / "qsslap"
                                                      if numba.config.CACHE_DIR else None))

            def on_end(self, ev):
                pass

        event.register("numba:compile", _Note())

    _note_first_compile()
else:  # pragma: no cover - QSSLAP_JIT=0

    def _compile(f):
        return f


_corner = envelope.corner_speed_limit_mps
_accel = envelope.accel_available_mps2
_decel = envelope.decel_available_mps2
_sure = envelope.decel_nonnegative  # the braking pass skips the steps it cannot lower


# The entry points bind the physics as globals: numba keys its cache on the argument types, and
# a compiled function passed as an argument has a new type in every process (never a cache hit).
def _corner_limits(p, kappa, grade):
    return passes.corner_limits(p, _corner, kappa, grade)


def _profile_open(p, s, kappa_cell, grade, vlim, v_start, v_end):
    return passes.profile_open_rec(p, _accel, _decel, _sure, s, kappa_cell, grade, vlim, v_start, v_end,
                                   np.empty((4, 0)), np.empty((4, 0)))


def _profile_closed(p, s, kappa_cell, grade, vlim, start, tol, max_sweeps):
    return passes.profile_closed_rec(p, _accel, _decel, _sure, s, kappa_cell, grade, vlim, start, tol, max_sweeps,
                                     np.empty((4, 0)), np.empty((4, 0)))


def _profile_open_kept(p, s, kappa_cell, grade, vlim, v_start, v_end, rec_fwd, rec_bwd):
    return passes.profile_open_rec(p, _accel, _decel, _sure, s, kappa_cell, grade, vlim, v_start, v_end,
                                   rec_fwd, rec_bwd)


def _profile_closed_kept(p, s, kappa_cell, grade, vlim, start, tol, max_sweeps, rec_fwd, rec_bwd):
    return passes.profile_closed_rec(p, _accel, _decel, _sure, s, kappa_cell, grade, vlim, start, tol, max_sweeps,
                                     rec_fwd, rec_bwd)


def _profile_optimumlap(p, s, kappa, straight, grade, vlim, closed, v_start, tol, max_sweeps):
    return passes.profile_optimumlap(p, _accel, _decel, s, kappa, straight, grade, vlim, closed, v_start, tol,
                                     max_sweeps)


corner_limits = _compile(_corner_limits)
profile_open = _compile(_profile_open)
profile_closed = _compile(_profile_closed)
#: the same passes keeping their capability queries (4 x steps each) for the KPI stage (Result.kpis)
profile_open_kept = _compile(_profile_open_kept)
profile_closed_kept = _compile(_profile_closed_kept)
profile_optimumlap = _compile(_profile_optimumlap)
step_times = _compile(passes.step_times)


class NativeVehicle:
    """The capability interface (:class:`~.contract.Backend`) over :mod:`qsslap_vehicle.envelope`
    for one parameter record ``params`` (:class:`~qsslap_vehicle.params.VehicleParams`)."""

    backend = "native"

    def __init__(self, params):
        self.p = params
        self.corner = _corner
        self.accel = _accel
        self.decel = _decel

    def operating_points(self, v, kappa, grade, ax):
        """Arrays of the operating point at every node (see ``envelope.operating_point``)."""
        return envelope.operating_point(self.p, v, kappa, grade, ax)

    def corner_many(self, kappa, grade):
        """Corner speed limit [m/s] at arrays of curvature and grade."""
        return envelope.corner_speed_limit_mps(self.p, np.asarray(kappa, dtype=float), np.asarray(grade, dtype=float))

    def accel_many(self, v, kappa, grade):
        """Full-throttle acceleration [m/s^2] at arrays of speed, curvature and grade."""
        return envelope.accel_available_mps2(self.p, v, kappa, grade)

    def decel_many(self, v, kappa, grade):
        """Full-braking deceleration [m/s^2], positive, at arrays of speed, curvature and grade."""
        return envelope.decel_available_mps2(self.p, v, kappa, grade)

    def forces(self, v, grade):
        """(drag [N], downforce [N], normal load [N]) at speeds ``v`` on grades ``grade``."""
        from qsslap_vehicle import aero, tyre

        return aero.drag_force_N(self.p, v), aero.downforce_N(self.p, v), tyre.normal_load_N(self.p, v, grade)

    def resistance(self, v, grade):
        """Drag + rolling resistance + grade force [N]."""
        return envelope.resistance_N(self.p, v, grade)

    @property
    def mass_kg(self):
        """Vehicle mass [kg]."""
        return self.p.mass_kg

    @property
    def efficiency(self):
        """Drivetrain efficiency [1]."""
        return self.p.drivetrain_efficiency

    @property
    def fuel_energy_density_Jpkg(self):
        """Fuel lower heating value [J/kg]."""
        return self.p.fuel_energy_density_Jpkg

    @property
    def thermal_efficiency(self):
        """Engine thermal efficiency [1]."""
        return self.p.thermal_efficiency

    @property
    def n_gears(self):
        """Number of gears."""
        return len(self.p.gear_ratios)
