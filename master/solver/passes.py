"""The three-pass speed profile: corner limits, forward (acceleration) pass, backward (braking) pass.

Written once, as plain loops over the mesh nodes that only ask the vehicle through the
capability functions of the backend contract (:class:`.contract.Backend`)::

    corner(p, curvature_1pm, grade_rad) -> v_max [m/s]
    accel(p, v_mps, curvature_1pm, grade_rad) -> a [m/s^2]  (full throttle)
    decel(p, v_mps, curvature_1pm, grade_rad) -> d [m/s^2]  (full braking, > 0)

The native backend compiles these loops with numba, passing the compiled physics functions of
:mod:`qsslap_vehicle.envelope`; the FMU backend runs the very same loops as plain Python with
``p`` an FMU handle and functions that query it.  Both numerics live here:

* default: steps in kinetic energy (u = v^2, a midpoint step: exact for constant
  acceleration, so a standing start from 0 m/s is exact), time by the trapezoid rule on
  speed, dt = 2 ds / (v_i + v_i+1);
* ``*_optimumlap``: OptimumLap 1.0.5's explicit Euler in time (MODEL.md, "Solver" 3-6).
"""

from __future__ import annotations

import math

import numpy as np

from qsslap_vehicle._jit import ENABLED
from qsslap_vehicle._jit import loop_kernel as kernel

# the numerics' parameters (what simulate and the batched solver run the passes with)
DEFAULT_DS_M = 0.5  #: default mesh spacing of the default numerics [m]
OPTIMUMLAP_DS_M = 0.25  #: OptimumLap 1.0.5's spacing on its endurance tracks [m]
OPTIMUMLAP_START_MPS = 1.0  #: OptimumLap starts open tracks at 1 m/s
TOL = 1e-12  #: a closed lap's sweeps stop where its start speed changes by at most this share (of max(v, 1 m/s))
MAX_SWEEPS = 200  #: the most sweeps of a closed lap


def inlined(func, **callees):
    """``func``, a physics function of :mod:`qsslap_vehicle` (a ``kernel``), compiled into the
    numba functions that call it at numba's own level (``inline="always"``), with the kernels
    named in ``callees`` (name -> an :func:`inlined` copy) compiled into it likewise.

    The same source, the same operations in the same order (no fast-math: the same values, bit
    for bit); only the call is gone.  It matters for the capability functions the passes and the
    KPI stages call at every step: a call passes the whole parameter record
    (:class:`~qsslap_vehicle.params.VehicleParams`, some sixty values) by value, which costs as
    much as the arithmetic, and LLVM leaves ``drive_force_N`` (engine force and traction limit)
    out of line.  A name ``func`` does not call is ignored.  Without numba: ``func`` itself.
    """
    if not ENABLED:  # pragma: no cover - QSSLAP_JIT=0
        return func
    import types

    from numba.extending import register_jitable

    scope = dict(func.__globals__)
    scope.update({k: f for k, f in callees.items() if k in func.__code__.co_names})
    copy = types.FunctionType(func.__code__, scope, func.__name__, func.__defaults__, func.__closure__)
    copy.__qualname__, copy.__doc__ = func.__qualname__, func.__doc__
    return register_jitable(inline="always", _nrt=False, error_model="numpy")(copy)


@kernel
def corner_limits(p, corner, kappa, grade):
    """Corner speed limit [m/s] at every node."""
    n = len(kappa)
    out = np.empty(n)
    for i in range(n):
        out[i] = corner(p, kappa[i], grade[i])
    return out


# ----------------------------------------------------------------------------- default numerics

@kernel
def forward_pass_rec(p, accel, s, kappa_cell, grade, vlim, v0, rec):
    """Full throttle from ``v0`` at node 0, never above ``vlim`` (midpoint step in v^2); where
    ``rec`` (4 x steps, or 4 x 0: nothing kept) has columns, also each step's capability queries:
    (v_i, a1 = accel at v_i, the midpoint speed, a2 = accel there), for the KPI stages to take
    instead of asking again at the same speed (:func:`.kpis.native_nodes_rec`)."""
    n = len(s)
    keep = rec.shape[1] > 0
    v = np.empty(n)
    v[0] = min(v0, vlim[0])
    for i in range(n - 1):
        h = s[i + 1] - s[i]
        k = kappa_cell[i]
        g = grade[i]
        a1 = accel(p, v[i], k, g)
        vm = midpoint_speed(v[i], a1, h)
        a2 = accel(p, vm, k, g)
        if keep:
            _keep(rec, i, v[i], a1, vm, a2)
        v[i + 1] = min(end_speed(v[i], a2, h), vlim[i + 1])
    return v


@kernel
def midpoint_speed(v_mps, a_mps2, h_m):
    """A step's midpoint speed [m/s]: sqrt(max(v^2 + a h, 0)), half the step in v^2 from ``v_mps``
    at ``a_mps2`` (the forward pass; the braking pass steps back with the deceleration)."""
    return math.sqrt(max(v_mps * v_mps + a_mps2 * h_m, 0.0))


@kernel
def end_speed(v_mps, a_mps2, h_m):
    """Speed [m/s] after a step of ``h_m`` at ``a_mps2`` from ``v_mps``: sqrt(max(v^2 + 2 a h, 0))."""
    return math.sqrt(max(v_mps * v_mps + 2.0 * a_mps2 * h_m, 0.0))


@kernel
def _keep(rec, i, v_mps, a1, vm, a2):
    rec[0, i] = v_mps
    rec[1, i] = a1
    rec[2, i] = vm
    rec[3, i] = a2


@kernel
def forward_pass_pair(p, q, accel, s, kappa_cell, grade, vlim, v0, rec, s_q, kappa_cell_q, grade_q, vlim_q, v0_q,
                      rec_q):
    """:func:`forward_pass_rec` of two setups at once: ``p`` on (``s``, ``kappa_cell``, ``grade``,
    ``vlim``, ``v0``, ``rec``), ``q`` on the ``*_q`` arrays (of the same length), in one loop.

    Each setup's steps are those of :func:`forward_pass_rec` (the same functions of the same
    values: the same profile, bit for bit).  A forward pass is one chain of dependent
    operations (each step starts from the speed the last one ended at), so the processor waits
    on it; two independent chains side by side fill those waits (the batched solver, about
    1.5 times the speed of one pass after the other).  Returns ``(v, v_q)``.
    """
    n = len(s)
    keep = rec.shape[1] > 0
    keep_q = rec_q.shape[1] > 0
    v = np.empty(n)
    w = np.empty(n)
    v[0] = min(v0, vlim[0])
    w[0] = min(v0_q, vlim_q[0])
    for i in range(n - 1):
        h = s[i + 1] - s[i]
        h_q = s_q[i + 1] - s_q[i]
        a1 = accel(p, v[i], kappa_cell[i], grade[i])
        b1 = accel(q, w[i], kappa_cell_q[i], grade_q[i])
        vm = midpoint_speed(v[i], a1, h)
        wm = midpoint_speed(w[i], b1, h_q)
        a2 = accel(p, vm, kappa_cell[i], grade[i])
        b2 = accel(q, wm, kappa_cell_q[i], grade_q[i])
        if keep:
            _keep(rec, i, v[i], a1, vm, a2)
        if keep_q:
            _keep(rec_q, i, w[i], b1, wm, b2)
        v[i + 1] = min(end_speed(v[i], a2, h), vlim[i + 1])
        w[i + 1] = min(end_speed(w[i], b2, h_q), vlim_q[i + 1])
    return v, w


@kernel
def forward_pass_quad(p0, p1, p2, p3, accel, s0, k0, g0, l0, r0, s1, k1, g1, l1, r1, s2, k2, g2, l2, r2, s3, k3, g3,
                      l3, r3):
    """:func:`forward_pass_rec` of four setups at once, setup ``j`` (``pj``) on its own arrays
    (``sj``, ``kj``, ``gj``, ``lj``: distances, step curvatures, grades, corner limits, all of one
    length; ``rj`` its queries as in :func:`forward_pass_rec`), each from ``lj[0]``, in one loop.

    As :func:`forward_pass_pair`: each setup's steps are those of :func:`forward_pass_rec` (the
    same functions of the same values, the same profile bit for bit); four independent chains
    of dependent operations keep the processor's units busier than two (the batched solver,
    with the physics compiled into the loop: about 1.3 times the speed of pairs).
    Returns ``(v0, v1, v2, v3)``.
    """
    n = len(s0)
    keep0 = r0.shape[1] > 0
    keep1 = r1.shape[1] > 0
    keep2 = r2.shape[1] > 0
    keep3 = r3.shape[1] > 0
    v0 = np.empty(n)
    v1 = np.empty(n)
    v2 = np.empty(n)
    v3 = np.empty(n)
    v0[0] = l0[0]
    v1[0] = l1[0]
    v2[0] = l2[0]
    v3[0] = l3[0]
    for i in range(n - 1):
        h0 = s0[i + 1] - s0[i]
        h1 = s1[i + 1] - s1[i]
        h2 = s2[i + 1] - s2[i]
        h3 = s3[i + 1] - s3[i]
        a0 = accel(p0, v0[i], k0[i], g0[i])
        a1 = accel(p1, v1[i], k1[i], g1[i])
        a2 = accel(p2, v2[i], k2[i], g2[i])
        a3 = accel(p3, v3[i], k3[i], g3[i])
        m0 = midpoint_speed(v0[i], a0, h0)
        m1 = midpoint_speed(v1[i], a1, h1)
        m2 = midpoint_speed(v2[i], a2, h2)
        m3 = midpoint_speed(v3[i], a3, h3)
        b0 = accel(p0, m0, k0[i], g0[i])
        b1 = accel(p1, m1, k1[i], g1[i])
        b2 = accel(p2, m2, k2[i], g2[i])
        b3 = accel(p3, m3, k3[i], g3[i])
        if keep0:
            _keep(r0, i, v0[i], a0, m0, b0)
        if keep1:
            _keep(r1, i, v1[i], a1, m1, b1)
        if keep2:
            _keep(r2, i, v2[i], a2, m2, b2)
        if keep3:
            _keep(r3, i, v3[i], a3, m3, b3)
        v0[i + 1] = min(end_speed(v0[i], b0, h0), l0[i + 1])
        v1[i + 1] = min(end_speed(v1[i], b1, h1), l1[i + 1])
        v2[i + 1] = min(end_speed(v2[i], b2, h2), l2[i + 1])
        v3[i + 1] = min(end_speed(v3[i], b3, h3), l3[i + 1])
    return v0, v1, v2, v3


@kernel
def never(p, curvature_1pm, grade_rad):
    """The ``sure`` of :func:`backward_pass_rec` that knows nothing (every step is computed)."""
    return False


@kernel
def backward_pass_rec(p, decel, sure, s, kappa_cell, grade, v, v_end, rec):
    """Full braking backwards from ``v_end`` at the last node, lowering ``v`` in place where needed;
    keeping each step's queries in ``rec`` as :func:`forward_pass_rec`:
    (v_i+1, d1 = decel at v_i+1, the midpoint speed, d2 = decel there; NaN speeds: not asked).

    ``sure(p, curvature, grade)``: True where ``decel`` is finite and >= 0 at every speed up to
    1e40 m/s (e.g. :func:`qsslap_vehicle.envelope.decel_nonnegative`).  There a step into a
    faster node (v_i below v_i+1 by more than round-off; v_i+1 below 1e4 m/s, the step below
    1e4 m: no overflow) cannot be lowered: braking back from v_i+1 ends at
    sqrt(v_i+1^2 + 2 d h) >= v_i+1 (1 - 2^-52) > v_i.  Such steps are not computed: the same profile.
    """
    n = len(s)
    keep = rec.shape[1] > 0
    v[n - 1] = min(v[n - 1], v_end)
    for i in range(n - 2, -1, -1):
        h = s[i + 1] - s[i]
        k = kappa_cell[i]
        g = grade[i]
        w = v[i + 1]
        if v[i] < w * (1.0 - 1e-12) and 1e-100 < w < 1e4 and 0.0 < h < 1e4 and sure(p, k, g):
            if keep:
                rec[0, i] = np.nan
                rec[2, i] = np.nan
            continue
        d1 = decel(p, v[i + 1], k, g)
        vm = midpoint_speed(v[i + 1], d1, h)
        d2 = decel(p, vm, k, g)
        if keep:
            _keep(rec, i, v[i + 1], d1, vm, d2)
        vb = end_speed(v[i + 1], d2, h)
        if vb < v[i]:
            v[i] = vb
    return v


@kernel
def profile_open(p, accel, decel, s, kappa_cell, grade, vlim, v_start, v_end):
    """Speed at every node of an open track entered at ``v_start`` [m/s] (0 = standing start)
    and left at no more than ``v_end`` [m/s] (``inf``: free)."""
    return profile_open_rec(p, accel, decel, never, s, kappa_cell, grade, vlim, v_start, v_end, np.empty((4, 0)),
                            np.empty((4, 0)))


@kernel
def profile_open_rec(p, accel, decel, sure, s, kappa_cell, grade, vlim, v_start, v_end, rec_fwd, rec_bwd):
    """:func:`profile_open`, keeping the passes' queries (:func:`forward_pass_rec`, :func:`backward_pass_rec`;
    ``sure``: as there)."""
    v = forward_pass_rec(p, accel, s, kappa_cell, grade, vlim, v_start, rec_fwd)
    return backward_pass_rec(p, decel, sure, s, kappa_cell, grade, v, v_end, rec_bwd)


@kernel
def profile_closed(p, accel, decel, s, kappa_cell, grade, vlim, start, tol, max_sweeps):
    """Periodic speed profile of a closed lap (node n-1 is node 0 again).

    The arrays are rotated to begin at node ``start`` (the slowest corner: its speed is known
    to be its corner limit on a flat track); the passes are repeated with the start speed
    lowered until it no longer changes, so braking that begins before the line is included.
    Returns the profile in the original node order and the number of sweeps.
    """
    return profile_closed_rec(p, accel, decel, never, s, kappa_cell, grade, vlim, start, tol, max_sweeps,
                              np.empty((4, 0)), np.empty((4, 0)))


@kernel
def profile_closed_rec(p, accel, decel, sure, s, kappa_cell, grade, vlim, start, tol, max_sweeps, rec_fwd,
                       rec_bwd):
    """:func:`profile_closed`, keeping the last sweep's queries of the passes
    (:func:`forward_pass_rec`, :func:`backward_pass_rec`; ``sure``: as there) in
    ``rec_fwd``/``rec_bwd`` (4 x steps, in the original step order; 4 x 0: nothing kept)."""
    idx, s_r, k_r, g_r, vl_r = rotated(s, kappa_cell, grade, vlim, start)
    rf, rb = _sweep_records(len(s), rec_fwd.shape[1] > 0)
    v = forward_pass_rec(p, accel, s_r, k_r, g_r, vl_r, vl_r[0], rf) if max_sweeps >= 1 else vl_r
    v, v0, sweeps = closed_sweeps(p, accel, decel, sure, s_r, k_r, g_r, vl_r, v, tol, max_sweeps, rf, rb)
    return unrotated(v, v0, idx, rf, rb, rec_fwd, rec_bwd), sweeps


@kernel
def profile_closed_pair(p, q, accel, decel, sure, s, kappa_cell, grade, vlim, vlim_q, start, start_q, tol,
                        max_sweeps, rec_fwd, rec_bwd, rec_fwd_q, rec_bwd_q):
    """:func:`profile_closed_rec` of two setups, ``p`` (``vlim``, ``start``, ``rec_*``) and ``q``
    (the ``*_q`` ones), on one mesh: their first sweeps' forward passes run side by side
    (:func:`forward_pass_pair`), the rest as for one setup.  The same profiles, bit for bit.
    Returns ``(v, sweeps, v_q, sweeps_q)``."""
    n = len(s)
    idx, s_r, k_r, g_r, vl_r = rotated(s, kappa_cell, grade, vlim, start)
    jdx, s_q, k_q, g_q, vl_q = rotated(s, kappa_cell, grade, vlim_q, start_q)
    rf, rb = _sweep_records(n, rec_fwd.shape[1] > 0)
    qf, qb = _sweep_records(n, rec_fwd_q.shape[1] > 0)
    v, w = vl_r, vl_q
    if max_sweeps >= 1:
        v, w = forward_pass_pair(p, q, accel, s_r, k_r, g_r, vl_r, vl_r[0], rf, s_q, k_q, g_q, vl_q, vl_q[0], qf)
    v, v0, sweeps = closed_sweeps(p, accel, decel, sure, s_r, k_r, g_r, vl_r, v, tol, max_sweeps, rf, rb)
    w, w0, sweeps_q = closed_sweeps(q, accel, decel, sure, s_q, k_q, g_q, vl_q, w, tol, max_sweeps, qf, qb)
    return (unrotated(v, v0, idx, rf, rb, rec_fwd, rec_bwd), sweeps,
            unrotated(w, w0, jdx, qf, qb, rec_fwd_q, rec_bwd_q), sweeps_q)


@kernel
def profile_closed_quad(ps, accel, decel, sure, s, kappa_cell, grade, vlims, starts, tol, max_sweeps, recs):
    """:func:`profile_closed_rec` of four setups ``ps`` (a tuple of four records; ``vlims``,
    ``starts`` and ``recs`` (forward, braking) likewise, one per setup) on one mesh: their first
    sweeps' forward passes run side by side (:func:`forward_pass_quad`), the rest as for one
    setup.  The same profiles, bit for bit.  Returns ``((v, sweeps) x 4)``."""
    n = len(s)
    i0, s0, k0, g0, l0 = rotated(s, kappa_cell, grade, vlims[0], starts[0])
    i1, s1, k1, g1, l1 = rotated(s, kappa_cell, grade, vlims[1], starts[1])
    i2, s2, k2, g2, l2 = rotated(s, kappa_cell, grade, vlims[2], starts[2])
    i3, s3, k3, g3, l3 = rotated(s, kappa_cell, grade, vlims[3], starts[3])
    f0, b0 = _sweep_records(n, recs[0][0].shape[1] > 0)
    f1, b1 = _sweep_records(n, recs[1][0].shape[1] > 0)
    f2, b2 = _sweep_records(n, recs[2][0].shape[1] > 0)
    f3, b3 = _sweep_records(n, recs[3][0].shape[1] > 0)
    v0, v1, v2, v3 = l0, l1, l2, l3
    if max_sweeps >= 1:
        v0, v1, v2, v3 = forward_pass_quad(ps[0], ps[1], ps[2], ps[3], accel, s0, k0, g0, l0, f0, s1, k1, g1, l1, f1,
                                           s2, k2, g2, l2, f2, s3, k3, g3, l3, f3)
    v0, e0, n0 = closed_sweeps(ps[0], accel, decel, sure, s0, k0, g0, l0, v0, tol, max_sweeps, f0, b0)
    v1, e1, n1 = closed_sweeps(ps[1], accel, decel, sure, s1, k1, g1, l1, v1, tol, max_sweeps, f1, b1)
    v2, e2, n2 = closed_sweeps(ps[2], accel, decel, sure, s2, k2, g2, l2, v2, tol, max_sweeps, f2, b2)
    v3, e3, n3 = closed_sweeps(ps[3], accel, decel, sure, s3, k3, g3, l3, v3, tol, max_sweeps, f3, b3)
    return ((unrotated(v0, e0, i0, f0, b0, recs[0][0], recs[0][1]), n0),
            (unrotated(v1, e1, i1, f1, b1, recs[1][0], recs[1][1]), n1),
            (unrotated(v2, e2, i2, f2, b2, recs[2][0], recs[2][1]), n2),
            (unrotated(v3, e3, i3, f3, b3, recs[3][0], recs[3][1]), n3))


@kernel
def rotated(s, kappa_cell, grade, vlim, start):
    """The closed lap's arrays rotated to begin at node ``start``: ``(idx, s, kappa_cell, grade,
    vlim)``, ``idx[j]`` the original node of rotated node j (the distances re-accumulated from
    the original steps)."""
    n = len(s)
    m = n - 1  # distinct nodes
    idx = np.empty(n, dtype=np.int64)
    for j in range(n):
        idx[j] = (start + j) % m
    s_r = np.empty(n)
    s_r[0] = 0.0
    for j in range(n - 1):
        s_r[j + 1] = s_r[j] + (s[idx[j] + 1] - s[idx[j]])
    k_r = np.empty(n - 1)
    g_r = np.empty(n)
    vl_r = np.empty(n)
    for j in range(n):
        g_r[j] = grade[idx[j]]
        vl_r[j] = vlim[idx[j]]
    for j in range(n - 1):
        k_r[j] = kappa_cell[idx[j]]
    return idx, s_r, k_r, g_r, vl_r


@kernel
def _sweep_records(n, keep):
    width = n - 1 if keep else 0
    return np.empty((4, width)), np.empty((4, width))


@kernel
def closed_sweeps(p, accel, decel, sure, s_r, k_r, g_r, vl_r, v_first, tol, max_sweeps, rf, rb):
    """The sweeps of :func:`profile_closed` on the rotated arrays, the first sweep's forward pass
    (from ``vl_r[0]``) given as ``v_first`` (changed in place): the passes are repeated with the
    start speed lowered until it no longer changes.  Returns ``(v, v0, sweeps)``: the rotated
    profile (its ends not yet set to ``v0``), the start speed and the number of sweeps."""
    n = len(s_r)
    v0 = vl_r[0]
    sweeps = 0
    v = vl_r.copy() if max_sweeps < 1 else v_first
    for it in range(max_sweeps):
        sweeps += 1
        if it > 0:
            v = forward_pass_rec(p, accel, s_r, k_r, g_r, vl_r, v0, rf)
        v = backward_pass_rec(p, decel, sure, s_r, k_r, g_r, v, v0, rb)
        new_v0 = min(v[0], v[n - 1])
        if abs(new_v0 - v0) <= tol * max(v0, 1.0):
            v0 = new_v0
            break
        v0 = new_v0
    return v, v0, sweeps


@kernel
def unrotated(v, v0, idx, rf, rb, rec_fwd, rec_bwd):
    """The rotated profile ``v`` (ends set to ``v0``) and its queries ``rf``/``rb`` in the original
    node order (the queries into ``rec_fwd``/``rec_bwd``, where they have columns)."""
    n = len(v)
    v[0] = v0
    v[n - 1] = v0
    out = np.empty(n)
    for j in range(n - 1):
        out[idx[j]] = v[j]
    out[n - 1] = out[0]
    for j in range(rec_fwd.shape[1]):  # rotated step j is step idx[j] of the original order
        for r in range(4):
            rec_fwd[r, idx[j]] = rf[r, j]
            rec_bwd[r, idx[j]] = rb[r, j]
    return out


@kernel
def profile_open_pair(p, q, accel, decel, sure, s, kappa_cell, grade, vlim, vlim_q, v_start, v_end, rec_fwd,
                      rec_bwd, rec_fwd_q, rec_bwd_q):
    """:func:`profile_open_rec` of two setups on one mesh (``q``: ``vlim_q``, ``rec_*_q``), their
    forward passes side by side (:func:`forward_pass_pair`).  Returns ``(v, v_q)``."""
    v, w = forward_pass_pair(p, q, accel, s, kappa_cell, grade, vlim, v_start, rec_fwd, s, kappa_cell, grade,
                             vlim_q, v_start, rec_fwd_q)
    return (backward_pass_rec(p, decel, sure, s, kappa_cell, grade, v, v_end, rec_bwd),
            backward_pass_rec(q, decel, sure, s, kappa_cell, grade, w, v_end, rec_bwd_q))


@kernel
def profile_open_quad(ps, accel, decel, sure, s, kappa_cell, grade, vlims, v_start, v_end, recs):
    """:func:`profile_open_rec` of four setups on one mesh (``ps``, ``vlims``, ``recs``: one per
    setup, as :func:`profile_closed_quad`), their forward passes side by side
    (:func:`forward_pass_quad`).  Returns the four profiles."""
    l0 = _capped_start(vlims[0], v_start)
    l1 = _capped_start(vlims[1], v_start)
    l2 = _capped_start(vlims[2], v_start)
    l3 = _capped_start(vlims[3], v_start)
    v0, v1, v2, v3 = forward_pass_quad(ps[0], ps[1], ps[2], ps[3], accel, s, kappa_cell, grade, l0, recs[0][0], s,
                                       kappa_cell, grade, l1, recs[1][0], s, kappa_cell, grade, l2, recs[2][0], s,
                                       kappa_cell, grade, l3, recs[3][0])
    return (backward_pass_rec(ps[0], decel, sure, s, kappa_cell, grade, v0, v_end, recs[0][1]),
            backward_pass_rec(ps[1], decel, sure, s, kappa_cell, grade, v1, v_end, recs[1][1]),
            backward_pass_rec(ps[2], decel, sure, s, kappa_cell, grade, v2, v_end, recs[2][1]),
            backward_pass_rec(ps[3], decel, sure, s, kappa_cell, grade, v3, v_end, recs[3][1]))


@kernel
def _capped_start(vlim, v_start):
    """``vlim`` with its first entry min(``v_start``, vlim[0]): the forward pass's start (:func:`forward_pass_quad`
    starts each setup from its limits' first entry)."""
    out = vlim.copy()
    out[0] = min(v_start, vlim[0])
    return out


@kernel
def step_times(s, v):
    """Time [s] of each step by the trapezoid rule on speed: 2 ds / (v_i + v_i+1)."""
    n = len(s)
    dt = np.empty(n - 1)
    for i in range(n - 1):
        vs = v[i] + v[i + 1]
        dt[i] = 2.0 * (s[i + 1] - s[i]) / vs if vs > 0.0 else np.inf
    return dt


# ----------------------------------------------------------------------------- OptimumLap numerics

@kernel
def forward_pass_optimumlap(p, accel, s, kappa, straight, grade, vlim, v0):
    """OptimumLap's forward pass: v[i+1] = min(v[i] + a ds / v[i], v_max[i+1]).

    ``a`` is taken at node i's curvature, except that where node i+1 is on a straight the
    straight-line capability is used.
    """
    n = len(s)
    v = np.empty(n)
    v[0] = v0
    for i in range(n - 1):
        h = s[i + 1] - s[i]
        k = 0.0 if straight[i + 1] else kappa[i]
        a = accel(p, v[i], k, grade[i])
        v[i + 1] = min(v[i] + a * h / v[i], vlim[i + 1])
    return v


@kernel
def backward_pass_optimumlap(p, decel, s, kappa, straight, grade, v):
    """OptimumLap's backward pass: v[i] = min(v[i], v[i+1] + d ds / v[i+1]), in place.

    ``d`` is taken at node i+1's curvature, except where node i is on a straight.
    Returns a flag per node: 1 where the pass lowered it.
    """
    n = len(s)
    lowered = np.zeros(n, dtype=np.int8)
    for i in range(n - 2, -1, -1):
        h = s[i + 1] - s[i]
        k = 0.0 if straight[i] else kappa[i + 1]
        d = decel(p, v[i + 1], k, grade[i + 1])
        vb = v[i + 1] + d * h / v[i + 1]
        if vb < v[i]:
            v[i] = vb
            lowered[i] = 1
    return v, lowered


@kernel
def profile_optimumlap(p, accel, decel, s, kappa, straight, grade, vlim, closed, v_start, tol, max_sweeps):
    """OptimumLap's sweeps: closed circuits set v[0] to the previous sweep's v[N-1] until converged."""
    n = len(s)
    v0 = v_start if not closed else vlim[0]
    v = vlim.copy()
    lowered = np.zeros(n, dtype=np.int8)
    sweeps = 0
    for _ in range(max_sweeps):
        sweeps += 1
        v = forward_pass_optimumlap(p, accel, s, kappa, straight, grade, vlim, v0)
        v, lowered = backward_pass_optimumlap(p, decel, s, kappa, straight, grade, v)
        if not closed or not np.all(v > 0.0):  # a speed through 0 (or NaN): the car cannot move, no sweep helps
            break
        if abs(v[n - 1] - v0) <= tol * max(v0, 1.0) and abs(v[0] - v0) <= tol * max(v0, 1.0):
            break
        v0 = v[n - 1]
    return v, lowered, sweeps
