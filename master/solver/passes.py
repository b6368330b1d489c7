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

from qsslap_vehicle._jit import loop_kernel as kernel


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
def forward_pass(p, accel, s, kappa_cell, grade, vlim, v0):
    """Full throttle from ``v0`` at node 0, never above ``vlim`` (midpoint step in v^2)."""
    return forward_pass_rec(p, accel, s, kappa_cell, grade, vlim, v0, np.empty((4, 0)))


@kernel
def forward_pass_rec(p, accel, s, kappa_cell, grade, vlim, v0, rec):
    """:func:`forward_pass`, and where ``rec`` (4 x steps, or 4 x 0: nothing kept) has columns,
    each step's capability queries: (v_i, a1 = accel at v_i, the midpoint speed, a2 = accel there),
    for the KPI stages to take instead of asking again at the same speed (:func:`.kpis.native_nodes_rec`)."""
    n = len(s)
    keep = rec.shape[1] > 0
    v = np.empty(n)
    v[0] = min(v0, vlim[0])
    for i in range(n - 1):
        h = s[i + 1] - s[i]
        k = kappa_cell[i]
        g = grade[i]
        u0 = v[i] * v[i]
        a1 = accel(p, v[i], k, g)
        u_mid = max(u0 + a1 * h, 0.0)
        vm = math.sqrt(u_mid)
        a2 = accel(p, vm, k, g)
        if keep:
            rec[0, i] = v[i]
            rec[1, i] = a1
            rec[2, i] = vm
            rec[3, i] = a2
        u1 = max(u0 + 2.0 * a2 * h, 0.0)
        v[i + 1] = min(math.sqrt(u1), vlim[i + 1])
    return v


@kernel
def never(p, curvature_1pm, grade_rad):
    """The ``sure`` of :func:`backward_pass_rec` that knows nothing (every step is computed)."""
    return False


@kernel
def backward_pass(p, decel, s, kappa_cell, grade, v, v_end):
    """Full braking backwards from ``v_end`` at the last node; lowers ``v`` in place where needed."""
    return backward_pass_rec(p, decel, never, s, kappa_cell, grade, v, v_end, np.empty((4, 0)))


@kernel
def backward_pass_rec(p, decel, sure, s, kappa_cell, grade, v, v_end, rec):
    """:func:`backward_pass`, keeping each step's queries in ``rec`` as :func:`forward_pass_rec`:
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
        u0 = v[i + 1] * v[i + 1]
        d1 = decel(p, v[i + 1], k, g)
        u_mid = max(u0 + d1 * h, 0.0)
        vm = math.sqrt(u_mid)
        d2 = decel(p, vm, k, g)
        if keep:
            rec[0, i] = v[i + 1]
            rec[1, i] = d1
            rec[2, i] = vm
            rec[3, i] = d2
        vb = math.sqrt(max(u0 + 2.0 * d2 * h, 0.0))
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
    n = len(s)
    keep = rec_fwd.shape[1] > 0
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
    v0 = vl_r[0]
    sweeps = 0
    v = vl_r.copy()
    width = n - 1 if keep else 0
    rf = np.empty((4, width))
    rb = np.empty((4, width))
    for _ in range(max_sweeps):
        sweeps += 1
        v = forward_pass_rec(p, accel, s_r, k_r, g_r, vl_r, v0, rf)
        v = backward_pass_rec(p, decel, sure, s_r, k_r, g_r, v, v0, rb)
        new_v0 = min(v[0], v[n - 1])
        if abs(new_v0 - v0) <= tol * max(v0, 1.0):
            v0 = new_v0
            break
        v0 = new_v0
    v[0] = v0
    v[n - 1] = v0
    out = np.empty(n)
    for j in range(n - 1):
        out[idx[j]] = v[j]
    out[n - 1] = out[0]
    for j in range(width):  # rotated step j is step idx[j] of the original order
        for r in range(4):
            rec_fwd[r, idx[j]] = rf[r, j]
            rec_bwd[r, idx[j]] = rb[r, j]
    return out, sweeps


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
