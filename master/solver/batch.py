"""The batched native solver: many setups of one vehicle on one track in one call.

The setups' parameter records (:class:`~qsslap_vehicle.params.VehicleParams`, one per setup)
go into a numba typed list; one numba entry function, compiled with ``parallel=True``, runs a
``prange`` loop over the setups, four at a time, that calls the pass functions of
:mod:`qsslap.solver.passes` with the very same compiled physics as the one-at-a-time native
backend (:mod:`qsslap.solver.native`), compiled into the loop (:func:`.passes.inlined`): the
forward passes of the four setups run side by side in one loop
(:func:`~qsslap.solver.passes.forward_pass_quad`, each step made of the same step functions as
one setup's; the last two or one: :func:`~qsslap.solver.passes.forward_pass_pair`, one setup's),
the rest as for one setup.  No physics is written twice and every
setup's profile is that of one setup alone, so every setup's lap time is bit-identical (``==``)
to ``qsslap.simulate(vehicle.replace(changes), track)`` (tests/solver/test_pass_pairs.py);
with ``kpis="full"`` the per-node arrays and KPI figures come from the very kernels
``simulate`` uses (:mod:`qsslap.solver.kpis`), inside the parallel loop, and are named by the
same :func:`qsslap.solver.kpis.kpis_from_values`, so they are identical too.

These things make a batch cheaper than a loop of ``simulate`` calls, without changing a result:

* the capability functions compiled into the loop (:func:`.passes.inlined`): a call passes the
  whole parameter record by value, as costly as the physics (passes -30 %);
* four setups' forward passes side by side: each is one chain of dependent operations that keeps
  the processor waiting; four chains fill each other's waits (1.4 times the speed of one after
  the other, with the physics inlined; 1.85 times);
* the corner speed limit is a pure function of (curvature, grade), so it is evaluated once per
  distinct (curvature, grade) pair of the mesh and scattered to the nodes (the pairs are found
  once per sweep: :meth:`ParamsBuilder.mesh`);
* the up-shift speeds (the tractive-force crossover, computed in Python by ``Vehicle.params``)
  depend only on the powertrain keys, so setups that share them share one computation;
* with ``kpis``, the passes keep each step's capability queries (``passes.profile_*_rec``) and
  the KPI stages take them where they ask at the very same speed
  (:func:`.kpis.native_nodes_rec`), and compute only the node rows a KPI reads (no channels).

Only the default numerics run batched; ``compat="optimumlap"`` and the FMU backend run setup by
setup (:func:`qsslap.sweeps.evaluate.evaluate_setup`).
"""

from __future__ import annotations

import math
import threading
import warnings
from dataclasses import dataclass

import numpy as np

from qsslap_vehicle import envelope
from qsslap_vehicle._jit import loop_kernel
from qsslap_vehicle.errors import ArgumentError, InputError

from . import kpis as kpi_kernels
from . import passes
from .native import ENABLED
from .passes import DEFAULT_DS_M, MAX_SWEEPS, TOL

#: canonical keys that the up-shift speeds (tractive-force crossover) depend on
#: the keys the tractive-force crossover (the shift speeds) depends on
POWERTRAIN_KEYS = ("drivetrain.gear_ratios", "drivetrain.final_drive_ratio", "tyre.radius_m", "engine.speed_rpm",
                   "engine.torque_Nm", "engine.rev_limit_rpm", "scaling.power_factor", "drivetrain.efficiency",
                   "engine.power_limit_W", "engine.electric", "engine.motor_efficiency")
SHIFT_KEY = "drivetrain.shift_speeds_mps"
#: keys whose change needs the crossover computed for the changed vehicle
_FIXED_POWERTRAIN = frozenset(POWERTRAIN_KEYS + (SHIFT_KEY, "engine.kind"))


#: groups of setups (four, or the last pair / one) per scheduling chunk of the parallel loop
PARALLEL_CHUNK = 1

#: one parallel loop at a time in the process: the loop runs without the GIL, and numba's
#: ``workqueue`` threading layer (the one left where neither TBB nor OpenMP is installed) aborts
#: the process when two threads launch parallel loops at once; the others queue here
_ONE_AT_A_TIME = threading.Lock()

_corner = envelope.corner_speed_limit_mps
_accel = kpi_kernels.accel_inlined  # envelope.accel_available_mps2, compiled into the loop
_decel = kpi_kernels.decel_inlined
_sure = envelope.decel_nonnegative  # the braking pass skips the steps it cannot lower


def _entry(plist, ku, gu, inv, s, kappa, kappa_cell, grade, closed, periodic, v_start, v_end, tol,
           max_sweeps, out_t, out_sweeps, out_ok, keep, out_v, out_vlim, want_kpis, out_k):
    """The setups loop (parallel with numba), four setups at a time (the last ones two or one at a
    time): corner limits, the passes (:func:`.passes.profile_closed_quad` /
    :func:`.passes.profile_open_quad`, ``*_pair``: their forward passes side by side, the same
    profiles as one at a time) and the lap time per setup; with
    ``want_kpis`` also the per-node arrays and the KPI figures of :mod:`.kpis` (one row of
    ``out_k`` per setup, the very kernel ``simulate`` uses).

    The compiled physics are globals here, not arguments: a function taking dispatchers as
    arguments is compiled anew in every process (numba cannot find it in its cache).
    """
    n_setups = len(plist)
    n = len(inv)
    width = n - 1 if want_kpis else 0  # the passes' queries, for the KPI stages to reuse
    n_quads = n_setups // 4
    rest = n_setups - 4 * n_quads  # the last 0-3 setups: a pair and / or one
    for j in _prange(n_quads + (rest + 1) // 2):
        if j < n_quads:
            i = 4 * j
            ps = (plist[i], plist[i + 1], plist[i + 2], plist[i + 3])
            vlims = (_node_limits(ps[0], ku, gu, inv), _node_limits(ps[1], ku, gu, inv),
                     _node_limits(ps[2], ku, gu, inv), _node_limits(ps[3], ku, gu, inv))
            recs = ((np.empty((4, width)), np.empty((4, width))), (np.empty((4, width)), np.empty((4, width))),
                    (np.empty((4, width)), np.empty((4, width))), (np.empty((4, width)), np.empty((4, width))))
            if periodic:
                starts = (np.argmin(vlims[0][:-1]), np.argmin(vlims[1][:-1]), np.argmin(vlims[2][:-1]),
                          np.argmin(vlims[3][:-1]))
                r = passes.profile_closed_quad(ps, _accel, _decel, _sure, s, kappa_cell, grade, vlims, starts, tol,
                                               max_sweeps, recs)
                vs = (r[0][0], r[1][0], r[2][0], r[3][0])
                sw = (r[0][1], r[1][1], r[2][1], r[3][1])
            else:
                vs = passes.profile_open_quad(ps, _accel, _decel, _sure, s, kappa_cell, grade, vlims, v_start, v_end,
                                              recs)
                sw = (1, 1, 1, 1)
            _finish(i, ps[0], s, kappa, kappa_cell, grade, closed, vs[0], vlims[0], sw[0], recs[0][0], recs[0][1],
                    out_t, out_sweeps, out_ok, keep, out_v, out_vlim, want_kpis, out_k)
            _finish(i + 1, ps[1], s, kappa, kappa_cell, grade, closed, vs[1], vlims[1], sw[1], recs[1][0],
                    recs[1][1], out_t, out_sweeps, out_ok, keep, out_v, out_vlim, want_kpis, out_k)
            _finish(i + 2, ps[2], s, kappa, kappa_cell, grade, closed, vs[2], vlims[2], sw[2], recs[2][0],
                    recs[2][1], out_t, out_sweeps, out_ok, keep, out_v, out_vlim, want_kpis, out_k)
            _finish(i + 3, ps[3], s, kappa, kappa_cell, grade, closed, vs[3], vlims[3], sw[3], recs[3][0],
                    recs[3][1], out_t, out_sweeps, out_ok, keep, out_v, out_vlim, want_kpis, out_k)
            continue
        i = 4 * n_quads + 2 * (j - n_quads)
        p = plist[i]
        vlim = _node_limits(p, ku, gu, inv)
        rec_fwd = np.empty((4, width))
        rec_bwd = np.empty((4, width))
        if i + 1 < n_setups:
            q = plist[i + 1]
            vlim_q = _node_limits(q, ku, gu, inv)
            rec_fwd_q = np.empty((4, width))
            rec_bwd_q = np.empty((4, width))
            if periodic:
                v, sweeps, v_q, sweeps_q = passes.profile_closed_pair(
                    p, q, _accel, _decel, _sure, s, kappa_cell, grade, vlim, vlim_q, np.argmin(vlim[:-1]),
                    np.argmin(vlim_q[:-1]), tol, max_sweeps, rec_fwd, rec_bwd, rec_fwd_q, rec_bwd_q)
            else:
                v, v_q = passes.profile_open_pair(p, q, _accel, _decel, _sure, s, kappa_cell, grade, vlim, vlim_q,
                                                  v_start, v_end, rec_fwd, rec_bwd, rec_fwd_q, rec_bwd_q)
                sweeps = 1
                sweeps_q = 1
            _finish(i + 1, q, s, kappa, kappa_cell, grade, closed, v_q, vlim_q, sweeps_q, rec_fwd_q, rec_bwd_q,
                    out_t, out_sweeps, out_ok, keep, out_v, out_vlim, want_kpis, out_k)
        elif periodic:
            v, sweeps = passes.profile_closed_rec(p, _accel, _decel, _sure, s, kappa_cell, grade, vlim,
                                                  np.argmin(vlim[:-1]), tol, max_sweeps, rec_fwd, rec_bwd)
        else:
            v = passes.profile_open_rec(p, _accel, _decel, _sure, s, kappa_cell, grade, vlim, v_start, v_end,
                                        rec_fwd, rec_bwd)
            sweeps = 1
        _finish(i, p, s, kappa, kappa_cell, grade, closed, v, vlim, sweeps, rec_fwd, rec_bwd, out_t, out_sweeps,
                out_ok, keep, out_v, out_vlim, want_kpis, out_k)


@loop_kernel
def _node_limits(p, ku, gu, inv):
    """The corner speed limit at every node: computed once per distinct (curvature, grade) pair."""
    vu = passes.corner_limits(p, _corner, ku, gu)
    n = len(inv)
    vlim = np.empty(n)
    for j in range(n):
        vlim[j] = vu[inv[j]]
    return vlim


@loop_kernel
def _finish(i, p, s, kappa, kappa_cell, grade, closed, v, vlim, sweeps, rec_fwd, rec_bwd, out_t, out_sweeps, out_ok,
            keep, out_v, out_vlim, want_kpis, out_k):
    """Setup ``i``'s row of the outputs from its profile ``v``: the lap time, the sweeps, whether it
    moves, the profiles (``keep``) and the KPI figures (``want_kpis``)."""
    n = len(s)
    dt = passes.step_times(s, v)
    t = 0.0  # sequential, as np.cumsum in build_result
    ok = True
    for j in range(n - 1):
        t += dt[j]
        if not math.isfinite(dt[j]):
            ok = False
    out_t[i] = t
    out_sweeps[i] = sweeps
    out_ok[i] = ok
    if keep:
        for j in range(n):
            out_v[i, j] = v[j]
            out_vlim[i, j] = vlim[j]
    if want_kpis and ok:
        h, ax, nodes, wheel, res_work, drag_work, grade_work = kpi_kernels.native_nodes_rec_c(
            p, s, kappa, kappa_cell, grade, v, vlim, closed, False, rec_fwd, rec_bwd)
        dwf, reff, rlim = kpi_kernels.regen_args(p, False)
        vals = kpi_kernels.kpi_values_c(h, dt, v, vlim, ax, kappa, kappa_cell, nodes[0], nodes[5], nodes[6],
                                        nodes[7], nodes[12], wheel, res_work, drag_work, grade_work, 0, False,
                                        len(p.gear_ratios), dwf, reff, rlim)
        for j in range(len(vals)):
            out_k[i, j] = vals[j]


if ENABLED:
    import numba
    from numba.core.errors import NumbaTypeSafetyWarning

    def _compile_parallel(f):
        """``numba.njit(parallel=True, cache=True, nogil=True)``: cached, like every compiled function
        of qsslap, in the directory keyed by the source it is made of (:func:`.native._cache_dir`: the
        physics, the passes, the KPI kernels and this module), so an edit there cannot leave a stale
        loop; without the GIL, so that a sweep writes one chunk's rows while the next is solved
        (:class:`BatchJob`)."""
        return numba.njit(parallel=True, cache=True, nogil=True)(f)

    _prange = numba.prange
    _solve = _compile_parallel(_entry)
else:  # pragma: no cover - QSSLAP_JIT=0: the same loop as plain Python
    _prange = range
    _solve = _entry
    NumbaTypeSafetyWarning = Warning


def _typed_list(params):
    if not ENABLED:  # pragma: no cover
        return list(params)
    from numba.typed import List

    out = List()
    for p in params:
        out.append(p)
    return out


@dataclass
class BatchResult:
    """Per setup: ``lap_time_s``, ``sweeps``, ``ok`` (False where the car cannot move) and,
    with ``keep_profiles``, ``v_mps`` and ``v_limit_mps`` (setups x nodes); with ``kpis``,
    ``kpi_values``: the figures of :func:`.kpis.kpi_values` (setups x (N_VALUES + most gears);
    a setup with fewer gears leaves its last columns 0)."""

    lap_time_s: np.ndarray
    sweeps: np.ndarray
    ok: np.ndarray
    v_mps: np.ndarray | None = None
    v_limit_mps: np.ndarray | None = None
    kpi_values: np.ndarray | None = None


def mesh_arrays(mesh):
    """What the setups loop takes of ``mesh``, the same for every setup: the distinct
    (curvature, grade) pairs ``ku``, ``gu`` and each node's pair ``inv``, then the node arrays
    (s, curvature, step curvature, grade) as contiguous float arrays."""
    key = np.stack([mesh.curvature_1pm, mesh.grade_rad], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    return (np.ascontiguousarray(uniq[:, 0]), np.ascontiguousarray(uniq[:, 1]),
            np.ascontiguousarray(inv.ravel(), dtype=np.int64),
            *(np.ascontiguousarray(a, dtype=float)
              for a in (mesh.s_m, mesh.curvature_1pm, mesh.cell_curvature_1pm, mesh.grade_rad)))


def solve_params(params, mesh, *, start_speed_mps=None, end_speed_mps=None, keep_profiles=False,
                 kpis=False, threads=None, arrays=None) -> BatchResult:
    """Run the setups ``params`` (a sequence of VehicleParams of one shape) on ``mesh``.

    ``start_speed_mps``/``end_speed_mps`` as in :func:`qsslap.simulate` (default numerics):
    a closed mesh without a start speed runs the periodic lap, anything else one run from
    ``start_speed_mps`` (default 0) capped at ``end_speed_mps`` at the end.
    ``kpis``: also the KPI figures of every setup that moves (default numerics).
    ``threads``: numba threads for this call (default: numba's, i.e. all cores).
    ``arrays``: :func:`mesh_arrays` of ``mesh`` where the caller has them already.
    """
    params = list(params)
    m = len(params)
    n = mesh.n
    periodic = bool(mesh.closed and start_speed_mps is None)
    v0 = 0.0 if start_speed_mps is None else float(start_speed_mps)
    v_end = math.inf if end_speed_mps is None else float(end_speed_mps)
    if not (v0 >= 0.0 and v_end >= 0.0):
        raise InputError("start_speed_mps", "start_speed_mps", "speeds must be >= 0 m/s")
    out_t = np.empty(m)
    out_sw = np.zeros(m, dtype=np.int64)
    out_ok = np.zeros(m, dtype=np.bool_)
    shape = (m, n) if keep_profiles else (0, n)
    out_v = np.empty(shape)
    out_vl = np.empty(shape)
    width = kpi_kernels.N_VALUES + max((len(p.gear_ratios) for p in params), default=0)
    out_k = np.zeros((m, width) if kpis else (0, width))

    def result():
        return BatchResult(out_t, out_sw, out_ok, out_v if keep_profiles else None,
                           out_vl if keep_profiles else None, out_k if kpis else None)

    if m == 0:
        return result()
    arrays = mesh_arrays(mesh) if arrays is None else arrays
    args = (_typed_list(params), *arrays, bool(mesh.closed), periodic, v0, v_end, TOL, MAX_SWEEPS,
            out_t, out_sw, out_ok, bool(keep_profiles), out_v, out_vl, bool(kpis), out_k)
    with _ONE_AT_A_TIME:
        old = None
        if ENABLED and threads is not None:
            old = numba.get_num_threads()
            numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        # setups handed out a few at a time, not in one block per thread: a thread that the machine's
        # other work holds up does not leave the others waiting (and spinning) at the end
        old_chunk = numba.set_parallel_chunksize(PARALLEL_CHUNK) if ENABLED else None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", NumbaTypeSafetyWarning)  # prange's unsigned index into the list
                _solve(*args)
        finally:
            if old is not None:
                numba.set_num_threads(old)
            if old_chunk is not None:
                numba.set_parallel_chunksize(old_chunk)
    return result()


class ParamsBuilder:
    """``Vehicle.replace(changes)`` and its parameter record, sharing the up-shift speeds.

    The record of a setup is exactly what ``simulate`` builds (``Vehicle.params()`` of the
    changed vehicle, without stored overrides unless ``compat="optimumlap"``); the crossover
    search runs once per distinct set of powertrain values and is handed to the others as the
    shift-speed override, which ``Vehicle.params()`` copies unchanged.
    """

    def __init__(self, vehicle, compat=None):
        self.base = vehicle if compat == "optimumlap" else vehicle.without_overrides()
        self.has_override = self.base.values.get(SHIFT_KEY) is not None
        self.cache = {}
        self._mesh = None

    def mesh(self, track, ds):
        """``(track.mesh(ds), mesh_arrays(mesh))``, made once for the chunks of a sweep (a Track is
        immutable: the last one asked is kept, by identity)."""
        if self._mesh is None or self._mesh[0] is not track or self._mesh[1] != ds:
            mesh = track.mesh(ds)
            self._mesh = (track, ds, mesh, mesh_arrays(mesh))
        return self._mesh[2], self._mesh[3]

    def vehicle(self, changes):
        return self.base.replace(dict(changes))

    def params(self, vehicle):
        if self.has_override:
            return vehicle.params()
        key = tuple(vehicle.values[k] for k in POWERTRAIN_KEYS)
        shifts = self.cache.get(key)
        if shifts is not None:
            try:
                return vehicle.replace({SHIFT_KEY: shifts}).params()
            except InputError:  # a crossover the override's validation refuses (e.g. 0 m/s): the slow way
                pass
        p = vehicle.params()
        self.cache[key] = tuple(float(x) for x in p.shift_speeds_mps)
        return p

    def vehicle_params(self, changes):
        """``(vehicle, params(vehicle))`` of the setup ``changes``, the same record as
        ``params(vehicle(changes))``.

        Where ``changes`` leave the powertrain keys alone (most sweeps), the changes go onto
        the base vehicle with its own crossover already set as the shift-speed override: one
        ``replace`` (validation) per setup instead of two.  The vehicle returned then carries
        that override; only its ``source`` is used (error messages).
        """
        changes = dict(changes)
        if not self.has_override and _FIXED_POWERTRAIN.isdisjoint(changes):
            shifted = self._shifted_base()
            if shifted is not None:
                vehicle = shifted.replace(changes)
                return vehicle, vehicle.params()
        vehicle = self.vehicle(changes)
        return vehicle, self.params(vehicle)

    def _shifted_base(self):
        shifted = self.__dict__.get("_shifted", False)
        if shifted is False:
            shifts = tuple(float(x) for x in self.base.params().shift_speeds_mps)
            self.cache[tuple(self.base.values[k] for k in POWERTRAIN_KEYS)] = shifts
            try:
                shifted = self.base.replace({SHIFT_KEY: shifts})
            except InputError:  # a crossover the override's validation refuses: the two-step way
                shifted = None
            self._shifted = shifted
        return shifted


class BatchJob:
    """One batch in three steps, so that a caller can overlap them across batches:
    :meth:`prepare` (this thread, Python: the setups' vehicles and parameter records),
    :meth:`solve` (the compiled loop; it releases the GIL, so it may run in another thread) and
    :meth:`results` (Python: one dict per setup).  :func:`simulate_batch` runs the three in a row.
    """

    def __init__(self, vehicles, params, mesh, arrays, solve_kw, full):
        self.vehicles, self.params, self.mesh, self.arrays = vehicles, params, mesh, arrays
        self.solve_kw, self.full = solve_kw, full
        self.res = None

    @classmethod
    def prepare(cls, vehicle, track, changes_list, *, ds=None, start_speed_mps=None, end_speed_mps=None,
                kpis="full", threads=None, builder=None):
        """The arguments of :func:`simulate_batch`; checks them and builds the setups' records."""
        if kpis not in ("full", "time"):
            raise ArgumentError("kpis", f"must be full or time, got {kpis!r}")
        builder = builder or ParamsBuilder(vehicle)
        ds = DEFAULT_DS_M if ds is None else ds
        mesh, arrays = builder.mesh(track, ds)
        pairs = [builder.vehicle_params(c) for c in changes_list]
        full = kpis == "full"
        kw = dict(start_speed_mps=start_speed_mps, end_speed_mps=end_speed_mps, kpis=full, threads=threads)
        return cls([v for v, _ in pairs], [p for _, p in pairs], mesh, arrays, kw, full)

    def solve(self):
        """Run the compiled loop over the setups (:func:`solve_params`); returns ``self``."""
        self.res = solve_params(self.params, self.mesh, arrays=self.arrays, **self.solve_kw)
        return self

    def results(self):
        """One dict per setup, as :func:`simulate_batch` returns them (after :meth:`solve`)."""
        from .native import NativeVehicle

        res = self.res
        out = []
        for i, (veh, p) in enumerate(zip(self.vehicles, self.params)):
            if not res.ok[i]:
                err = InputError(veh.source, None, "the car cannot move on this track (speed stays 0)")
                out.append({"lap_time_s": math.nan, "error": str(err)})
                continue
            if not self.full:
                out.append({"lap_time_s": float(res.lap_time_s[i]), "sweeps": int(res.sweeps[i]), "error": ""})
                continue
            # the KPI dict of simulate(): the same figures (same kernel), named by the same function
            vals = res.kpi_values[i, :kpi_kernels.N_VALUES + len(p.gear_ratios)]
            k = kpi_kernels.kpis_from_values(vals, NativeVehicle(p), p, None, int(res.sweeps[i]))
            k["lap_time_s"] = float(res.lap_time_s[i])
            k["error"] = ""
            out.append(k)
        return out


def simulate_batch(vehicle, track, changes_list, *, ds=None, start_speed_mps=None, end_speed_mps=None,
                   kpis="full", threads=None, builder=None):
    """``[qsslap.simulate(vehicle.replace(c), track, ds=ds, ...) for c in changes_list]``, batched.

    Returns one dict per setup: ``lap_time_s`` and ``sweeps`` (``kpis="time"``) or all of the
    result's KPIs (``kpis="full"``), plus ``error`` ("" or the message ``simulate`` raises).
    (:class:`BatchJob`'s three steps in a row.)
    """
    return BatchJob.prepare(vehicle, track, changes_list, ds=ds, start_speed_mps=start_speed_mps,
                            end_speed_mps=end_speed_mps, kpis=kpis, threads=threads,
                            builder=builder).solve().results()
