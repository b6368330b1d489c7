"""The per-node arrays and the KPI sums of a solved speed profile, written once, compiled.

One definition serves every caller:

* :func:`kpi_values` reduces the per-node arrays (speeds, accelerations, gears, throttle, step
  times, the work of each step) to the KPI figures; :func:`kpis_from_values` names them (the KPI dict of
  :mod:`qsslap.simulation.results` and of the batched solver).  It runs
  for ``simulate()`` (native and FMU backends, default and OptimumLap numerics) and inside the
  batched solver's parallel loop (:mod:`.batch`), so the batched KPIs are those of ``simulate``.
* the stages of the default numerics (:func:`kinematics`, :func:`midpoint_speeds`,
  :func:`full_throttle_demand`, :func:`step_work`) are pure arithmetic on arrays; the physics
  they need (full-throttle acceleration, operating points, forces) comes from the vehicle:
  :func:`native_nodes` asks the compiled functions of :mod:`qsslap_vehicle` node by node, the
  FMU backend answers the same questions with its arrays (``caps.accel_many`` ...,
  :func:`qsslap.simulation.results.node_arrays`), and both hand the answers to the same stages.

Sums are numpy's pairwise summation (:func:`pairwise_sum`, the algorithm of ``np.sum`` on a
contiguous float64 array), so the compiled KPIs are bit-identical to the numpy expressions
they replace.  Compiled with numba where it is enabled, plain Python otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from qsslap_vehicle import aero, envelope, powertrain, tyre
from qsslap_vehicle._jit import loop_kernel as kernel  # compiled into numba callers, plain Python elsewhere
from qsslap_vehicle._jit import sin
from qsslap_vehicle.constants import CO2_ELECTRIC_KGPKWH, G_MPS2
from qsslap_vehicle.units import J_PER_KWH

from . import passes  # the passes' own steps: midpoint_speed, end_speed
from .native import ENABLED  # also sets numba's cache directory

#: channel rows of :func:`native_nodes`'s node matrix (besides s, t, v, v_limit, ax, ay, curvature)
#: (throttle, brake, traction_limited, grip_used and full_throttle are step values: those of the step
#: that starts at the node, see :func:`step_states`; the others are node values)
NODE_ROWS = ("gear", "engine_speed_radps", "torque_Nm", "power_W", "fuel_rate_kgps", "throttle", "brake",
             "traction_limited", "grip_used", "drag_N", "downforce_N", "normal_load_N", "full_throttle")
#: entries of :func:`kpi_values`; ``nodes_in_gear_<g>_pct`` (g = 1 ... n_gears) follow them
VALUES = ("lap_time_s", "distance_m", "v_max_mps", "v_min_mps", "v_mean_nodes_mps", "wheel_energy_J",
          "braking_energy_J", "resistance_energy_J", "drag_energy_J", "rolling_energy_J", "grade_energy_J",
          "gear_shifts", "ay_max_mps2", "ax_max_mps2", "ax_min_mps2", "time_in_corners_pct",
          "time_accelerating_pct", "time_braking_pct", "time_constant_speed_pct", "time_full_throttle_pct",
          "time_traction_limited_pct", "regen_energy_J", "time_part_throttle_pct", "time_coasting_pct",
          "time_decelerating_pct", "optimumlap_time_in_corners_pct", "optimumlap_time_accelerating_pct",
          "optimumlap_time_braking_pct", "optimumlap_time_constant_speed_pct",
          "optimumlap_time_full_throttle_pct")
#: a step is in a corner where its curvature exceeds this [1/m] (radius below 500 m)
CORNER_CURVATURE_1PM = 1.0 / 500.0
N_VALUES = len(VALUES)

#: the capabilities the passes ask at every step, compiled into the loops that call them
#: (:func:`.passes.inlined`: the same functions, without the call); the batched solver's too
accel_inlined = passes.inlined(envelope.accel_available_mps2, drive_force_N=passes.inlined(envelope.drive_force_N))
decel_inlined = passes.inlined(envelope.decel_available_mps2)
_accel = accel_inlined
_decel = decel_inlined
_powertrain = envelope.powertrain_state  # the halves of envelope.operating_point
_control = envelope.control_state
_pedals = passes.inlined(envelope.pedal_state)  # control_state without the grip used (a channel only)
_gear_index = powertrain.gear_index
_resistance = envelope.resistance_N
_drag = aero.drag_force_N
_downforce = aero.downforce_N
_fz = tyre.normal_load_N


@kernel
def _leaf_sum(a, lo, n):
    """numpy's pairwise summation of at most 128 values ``a[lo:lo + n]``: eight running sums."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    m = n - n % 8
    i = 8
    while i < m:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@kernel
def _pairwise(a, lo, n):
    """numpy's pairwise summation of ``a[lo:lo + n]`` (``pairwise_sum`` in numpy's loops): above
    128 values the sum of the halves, split at a multiple of 8.  The recursion runs on an
    explicit stack (numba's cache does not keep recursive functions)."""
    if n <= 128:
        return _leaf_sum(a, lo, n)
    f_lo = np.empty(130, dtype=np.int64)
    f_n = np.empty(130, dtype=np.int64)
    f_stage = np.empty(130, dtype=np.int64)
    vals = np.empty(130)
    sp = 1
    f_lo[0] = lo
    f_n[0] = n
    f_stage[0] = 0
    vp = 0
    while sp > 0:
        top = sp - 1
        b = f_lo[top]
        c = f_n[top]
        if c <= 128:
            vals[vp] = _leaf_sum(a, b, c)
            vp += 1
            sp -= 1
            continue
        half = c // 2
        half -= half % 8
        stage = f_stage[top]
        if stage == 2:
            vals[vp - 2] = vals[vp - 2] + vals[vp - 1]
            vp -= 1
            sp -= 1
            continue
        f_stage[top] = stage + 1
        f_lo[sp] = b if stage == 0 else b + half
        f_n[sp] = half if stage == 0 else c - half
        f_stage[sp] = 0
        sp += 1
    return vals[0]


@kernel
def pairwise_sum(a):
    """``np.sum(a)`` of a 1-D float64 array, the same rounding."""
    return _pairwise(a, 0, len(a))


@kernel
def masked_time_pct(dt, mask, total):
    """Share [%] of ``total`` in the steps where ``mask`` holds: 100 sum(dt[mask]) / total."""
    sel = np.empty(len(dt))
    k = 0
    for i in range(len(dt)):
        if mask[i]:
            sel[k] = dt[i]
            k += 1
    return 100.0 * _pairwise(sel, 0, k) / total


# ----------------------------------------------------------------------------- default numerics: stages

@kernel
def kinematics(s, v, grade, closed):
    """Per step: length ``h``, mean speed and grade; per node ``ax``: the constant acceleration
    (v_i+1^2 - v_i^2) / (2 h) of the step that starts there (the last node: that of the first
    step on a closed track, of the last step on an open one)."""
    n = len(s)
    h = np.empty(n - 1)
    ax = np.empty(n)
    v_mid = np.empty(n - 1)
    g_mid = np.empty(n - 1)
    for i in range(n - 1):
        h[i] = s[i + 1] - s[i]
        ax[i] = (v[i + 1] * v[i + 1] - v[i] * v[i]) / (2.0 * h[i])
        v_mid[i] = 0.5 * (v[i + 1] + v[i])
        g_mid[i] = 0.5 * (grade[i + 1] + grade[i])
    ax[n - 1] = ax[0] if closed else ax[n - 2]
    return h, ax, v_mid, g_mid


@kernel
def midpoint_speeds(v, h, a1):
    """The forward pass's midpoint speed of each step from v_i with full-throttle acceleration ``a1``."""
    out = np.empty(len(h))
    for i in range(len(h)):
        out[i] = passes.midpoint_speed(v[i], a1[i], h[i])
    return out


@kernel
def full_throttle_demand(v, h, a1, a2, ax):
    """The demanded acceleration at every node and the steps taken at full throttle.

    A step was taken at full throttle where the forward pass's midpoint step from v_i (``a1``
    at v_i, ``a2`` at the midpoint speed) reproduces v_i+1 and accelerates; there the demand is
    the full-throttle acceleration at the node (not the step's mean acceleration, a little
    below it), elsewhere ``ax``.
    """
    n = len(v)
    demand = ax.copy()
    full = np.zeros(n - 1, dtype=np.bool_)
    for i in range(n - 1):
        v0 = v[i]
        v1 = passes.end_speed(v0, a2[i], h[i])
        if abs(v[i + 1] - v1) <= 1e-12 * max(v1, 1.0) and a1[i] > 0.0:
            full[i] = True
            demand[i] = a1[i]
    return demand, full


@kernel
def forward_steps(v, h, a2):
    """Where each step stands against the forward pass's midpoint step from v_i (``a2`` at its
    midpoint speed): 2 where it reproduces v_i+1 (the step is the forward pass's, gaining
    speed or, the tyres saturated by the corner, losing it), 1 where v_i+1 is below its reach
    (capped by a corner limit, or lowered by the braking pass), 0 above it."""
    n = len(v)
    out = np.zeros(n - 1, dtype=np.int8)
    for i in range(n - 1):
        v0 = v[i]
        v1 = passes.end_speed(v0, a2[i], h[i])
        if abs(v[i + 1] - v1) <= 1e-12 * max(v1, 1.0):
            out[i] = 2
        elif v[i + 1] < v1:
            out[i] = 1
    return out


@kernel
def full_braking_steps(v, h, d2):
    """The steps the braking pass took at full braking: its midpoint step back from v_i+1
    (``d2`` at its midpoint speed) reproduces v_i."""
    n = len(v)
    out = np.zeros(n - 1, dtype=np.bool_)
    for i in range(n - 1):
        v1 = v[i + 1]
        v0 = passes.end_speed(v1, d2[i], h[i])
        out[i] = abs(v[i] - v0) <= 1e-12 * max(v0, 1.0) and v[i] > v1
    return out


@kernel
def step_speeds(v, vlim, ax, fwd, vm_fwd, braked, vm_bwd):
    """The speed at which each step's operating point is taken: the state of the pass that made
    the step, where the step asks at most the capability at that speed.

    The braking pass's midpoint speed ``vm_bwd`` on its full-braking steps (``braked``); the
    forward pass's midpoint speed ``vm_fwd`` on its own steps (``fwd`` 2) and on those below
    its reach that end at the corner limit ``vlim`` or do not decelerate (capped by the corner
    limit); else (a step between the passes: v_i the forward pass's, v_i+1 lowered by the
    braking pass, less than full braking; or one above the forward pass's reach) the speed at
    the middle of the constant-acceleration step, sqrt((v_i^2 + v_i+1^2) / 2).
    """
    m = len(v) - 1
    out = np.empty(m)
    for i in range(m):
        if braked[i]:
            out[i] = vm_bwd[i]
        elif fwd[i] == 2 or (fwd[i] == 1 and (ax[i] >= 0.0 or v[i + 1] >= vlim[i + 1])):
            out[i] = vm_fwd[i]
        else:
            out[i] = math.sqrt(0.5 * (v[i] * v[i] + v[i + 1] * v[i + 1]))
    return out


@kernel
def step_work(mass_kg, ax, h, resistance_mid, drag_mid, g_mid):
    """Work of each step [J]: at the wheels m a h + resistance x h (< 0: braking), of the
    resistance, of drag and of the grade, with the forces at the step's mean speed and grade."""
    n = len(h)
    wheel = np.empty(n)
    res_work = np.empty(n)
    drag_work = np.empty(n)
    grade_work = np.empty(n)
    for i in range(n):
        res_work[i] = resistance_mid[i] * h[i]
        wheel[i] = mass_kg * ax[i] * h[i] + res_work[i]
        drag_work[i] = drag_mid[i] * h[i]
        grade_work[i] = mass_kg * G_MPS2 * sin(g_mid[i]) * h[i]
    return wheel, res_work, drag_work, grade_work


@kernel
def step_rows(nodes, st, full, v, closed):
    """Write the step values (rows throttle, brake, traction_limited, grip_used of ``st``; the
    full-throttle flag: a full-throttle step, ``full``, that gains speed, by more than 1e-10
    relative, so that a steady corner at the tyres' limit, where round-off leaves ~1e-15, is
    part throttle)
    into ``nodes`` at each step's start node; the last node carries the first step's on a
    closed track, the last step's on an open one."""
    n = nodes.shape[1]
    for j in range(n):
        i = j if j < n - 1 else (0 if closed else n - 2)
        nodes[5, j] = st[0, i]
        nodes[6, j] = st[1, i]
        nodes[7, j] = st[2, i]
        nodes[8, j] = st[3, i]
        nodes[12, j] = 1.0 if full[i] and v[i + 1] - v[i] > 1e-10 * v[i] else 0.0


@kernel
def native_nodes(p, s, kappa, kappa_cell, grade, v, vlim, closed, channels):
    """The stages above with the compiled physics of :mod:`qsslap_vehicle`, node by node.

    Returns ``(h, ax, nodes, wheel, res_work, drag_work, grade_work)``: ``nodes`` holds the
    rows :data:`NODE_ROWS` (the step rows from :func:`step_speeds`' operating points);
    the rows no KPI reads (engine speed, torque, power, fuel rate, grip used, drag, downforce,
    normal load: channels only) are filled where ``channels`` holds, else 0.
    """
    return native_nodes_rec(p, s, kappa, kappa_cell, grade, v, vlim, closed, channels, np.empty((4, 0)),
                            np.empty((4, 0)))


@kernel
def same_float(a, b):
    """``a`` and ``b`` are the same float (equal and of the same sign: 0.0 is not -0.0; NaN never)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@kernel
def native_nodes_rec(p, s, kappa, kappa_cell, grade, v, vlim, closed, channels, rec_fwd, rec_bwd):
    """:func:`native_nodes`, taking the full-throttle and full-braking capabilities of each step
    from the passes' own queries (``rec_fwd``, ``rec_bwd`` of :func:`.passes.profile_closed_rec`,
    4 x steps; 4 x 0: none) where they were asked at the very same speed (the same function of
    the same arguments: the same value), asking the physics only elsewhere (the braking zones).
    The full-braking capability is not asked at all on a step that gains speed (it cannot have
    been a full-braking step: :func:`full_braking_steps` and :func:`step_speeds` do not read it)."""
    n = len(s)
    h, ax, v_mid, g_mid = kinematics(s, v, grade, closed)
    keep = rec_fwd.shape[1] > 0
    a1 = np.empty(n - 1)
    for i in range(n - 1):
        if keep and same_float(rec_fwd[0, i], v[i]):
            a1[i] = rec_fwd[1, i]
        else:
            a1[i] = _accel(p, v[i], kappa_cell[i], grade[i])
    vm = midpoint_speeds(v, h, a1)
    a2 = np.empty(n - 1)
    for i in range(n - 1):
        if keep and same_float(rec_fwd[2, i], vm[i]):
            a2[i] = rec_fwd[3, i]
        else:
            a2[i] = _accel(p, vm[i], kappa_cell[i], grade[i])
    demand, full = full_throttle_demand(v, h, a1, a2, ax)
    d1 = np.empty(n - 1)
    for i in range(n - 1):
        if v[i] < v[i + 1]:
            d1[i] = math.nan  # not read
        elif keep and same_float(rec_bwd[0, i], v[i + 1]):
            d1[i] = rec_bwd[1, i]
        else:
            d1[i] = _decel(p, v[i + 1], kappa_cell[i], grade[i])
    vb = midpoint_speeds(v[1:], h, d1)
    d2 = np.empty(n - 1)
    for i in range(n - 1):
        if v[i] < v[i + 1]:
            d2[i] = math.nan  # not read
        elif keep and same_float(rec_bwd[2, i], vb[i]):
            d2[i] = rec_bwd[3, i]
        else:
            d2[i] = _decel(p, vb[i], kappa_cell[i], grade[i])
    braked = full_braking_steps(v, h, d2)
    vs = step_speeds(v, vlim, ax, forward_steps(v, h, a2), vm, braked, vb)
    nodes = np.empty((len(NODE_ROWS), n))
    for j in range(n):
        if channels:
            gear, omega, torque, power, fuel_rate = _powertrain(p, v[j], grade[j], demand[j])
            nodes[0, j] = gear
            nodes[1, j] = omega
            nodes[2, j] = torque
            nodes[3, j] = power
            nodes[4, j] = fuel_rate
            nodes[9, j] = _drag(p, v[j])
            nodes[10, j] = _downforce(p, v[j])
            nodes[11, j] = _fz(p, v[j], grade[j])
        else:
            nodes[0, j] = _gear_index(p, v[j]) + 1  # the gear of _powertrain
            for r in (1, 2, 3, 4, 9, 10, 11):
                nodes[r, j] = 0.0
    st = np.empty((4, n - 1))
    for i in range(n - 1):
        if channels:
            st[0, i], st[1, i], st[2, i], st[3, i] = _control(p, vs[i], kappa_cell[i], grade[i], ax[i])
        else:
            st[0, i], st[1, i], st[2, i] = _pedals(p, vs[i], kappa_cell[i], grade[i], ax[i])
            st[3, i] = 0.0
    step_rows(nodes, st, full, v, closed)
    res_mid = np.empty(n - 1)
    drag_mid = np.empty(n - 1)
    for i in range(n - 1):
        res_mid[i] = _resistance(p, v_mid[i], g_mid[i])
        drag_mid[i] = _drag(p, v_mid[i])
    wheel, res_work, drag_work, grade_work = step_work(p.mass_kg, ax, h, res_mid, drag_mid, g_mid)
    return h, ax, nodes, wheel, res_work, drag_work, grade_work


# ----------------------------------------------------------------------------- the KPI sums

@kernel
def regen_args(p, compat):
    """(driven weight share, regeneration efficiency, regeneration power cap [W]) of ``p`` for
    :func:`kpi_values`: the efficiency is 0 (none) for a combustion car and with OptimumLap's
    numerics (``compat``)."""
    on = p.electric != 0.0 and not compat and p.regen_efficiency > 0.0
    return p.driven_weight_fraction, p.regen_efficiency if on else 0.0, p.regen_power_limit_W


@kernel
def kpi_values(h, dt, v, vlim, ax, kappa, kappa_step, gear, throttle, brake, limited, flat, wheel, res_work,
               drag_work, grade_work, step_offset, compat, n_gears, regen_weight_fraction, regen_efficiency,
               regen_power_limit_W):
    """The KPI figures :data:`VALUES`, then the node share [%] of each gear 1 ... ``n_gears``.

    Each step's time counts for node ``i + step_offset`` (0: its start node, default numerics;
    1: its end node, OptimumLap's); ``kappa_step`` is each step's curvature.  The time shares
    (docs/results.md): braking (brake > 0), full throttle (``flat`` > 0.5: the driver flat out,
    engine- or traction-limited), part throttle (throttle > 0) and coasting (neither), taken in
    that order so that they are exclusive and add up to 100; traction-limited (a part of full
    throttle); accelerating / constant speed / decelerating by the sign of ``ax``; in corners
    where |``kappa_step``| > :data:`CORNER_CURVATURE_1PM`.  With ``compat`` also OptimumLap's
    own shares (its export's): corners where the node curvature is not 0, braking ax < 0 or a
    step at constant speed below the corner limit (OptimumLap's round-off leaves it at
    ax ~ -4e-14 m/s^2 there), full throttle where throttle >= 1 - 1e-9.
    ``regen_efficiency`` > 0: the regenerated energy, ``regen_efficiency`` of the braking work
    of the driven wheels (their share ``regen_weight_fraction``) capped at
    ``regen_power_limit_W`` x dt (0: none).
    """
    n = len(v)
    m = n - 1
    out = np.zeros(N_VALUES + n_gears)
    total = pairwise_sum(dt)
    out[0] = total
    out[1] = pairwise_sum(h)
    vmax = v[0]
    vmin = v[0]
    aymax = 0.0
    axmax = ax[0]
    axmin = ax[0]
    shifts = 0
    for j in range(n):
        vmax = max(vmax, v[j])
        vmin = min(vmin, v[j])
        aymax = max(aymax, abs(v[j] * v[j] * kappa[j]))
        axmax = max(axmax, ax[j])
        axmin = min(axmin, ax[j])
        if j > 0 and gear[j] != gear[j - 1]:
            shifts += 1
    out[2] = vmax
    out[3] = vmin
    out[4] = pairwise_sum(v) / n
    pos = np.empty(m)
    neg = np.empty(m)
    rolling = np.empty(m)
    regen = np.empty(m)
    for i in range(m):
        pos[i] = max(wheel[i], 0.0)
        neg[i] = max(-wheel[i], 0.0)
        rolling[i] = res_work[i] - drag_work[i] - grade_work[i]
        regen[i] = min(neg[i] * regen_weight_fraction * regen_efficiency, regen_power_limit_W * dt[i])
    out[5] = pairwise_sum(pos)
    out[6] = pairwise_sum(neg)
    out[7] = pairwise_sum(res_work)
    out[8] = pairwise_sum(drag_work)
    out[9] = pairwise_sum(rolling)
    out[10] = pairwise_sum(grade_work)
    out[11] = shifts
    out[12] = aymax
    out[13] = max(axmax, 0.0)
    out[14] = min(axmin, 0.0)
    sel = np.empty((11, m), dtype=np.bool_)
    for i in range(m):
        k = i + step_offset
        a = ax[k]
        ol_braking = a < 0.0 or (compat and a == 0.0 and v[k] < vlim[k])
        sel[0, i] = abs(kappa_step[i]) > CORNER_CURVATURE_1PM
        sel[1, i] = a > 0.0
        full_i = flat[k] > 0.5
        braking_i = brake[k] > 0.0 and not full_i
        sel[3, i] = a == 0.0
        sel[4, i] = full_i
        sel[2, i] = braking_i
        sel[5, i] = limited[k] > 0.5
        sel[6, i] = throttle[k] > 0.0 and not full_i and not braking_i
        sel[7, i] = not full_i and not braking_i and not sel[6, i]
        sel[8, i] = a < 0.0
        sel[9, i] = kappa[k] != 0.0
        sel[10, i] = ol_braking
    out[15] = masked_time_pct(dt, sel[0], total)
    out[16] = masked_time_pct(dt, sel[1], total)
    out[17] = masked_time_pct(dt, sel[2], total)
    out[18] = masked_time_pct(dt, sel[3], total)
    out[19] = masked_time_pct(dt, sel[4], total)
    out[20] = masked_time_pct(dt, sel[5], total)
    out[22] = masked_time_pct(dt, sel[6], total)
    out[23] = masked_time_pct(dt, sel[7], total)
    out[24] = masked_time_pct(dt, sel[8], total)
    if compat:
        ol_steady = np.empty(m, dtype=np.bool_)
        ol_flat = np.empty(m, dtype=np.bool_)
        for i in range(m):
            k = i + step_offset
            ol_steady[i] = ax[k] == 0.0 and not sel[10, i]
            ol_flat[i] = throttle[k] >= 1.0 - 1e-9
        out[25] = masked_time_pct(dt, sel[9], total)
        out[26] = out[16]
        out[27] = masked_time_pct(dt, sel[10], total)
        out[28] = masked_time_pct(dt, ol_steady, total)
        out[29] = masked_time_pct(dt, ol_flat, total)
    out[21] = pairwise_sum(regen) if regen_efficiency > 0.0 else 0.0
    for g in range(1, n_gears + 1):
        c = 0
        for j in range(n):
            if gear[j] == g:
                c += 1
        out[N_VALUES + g - 1] = 100.0 * (c / n)
    return out


if ENABLED:
    import numba

    # entry points for calls from Python (the numba callers compile the kernels into themselves)
    native_nodes_c = numba.njit(cache=True)(native_nodes)
    native_nodes_rec_c = numba.njit(cache=True)(native_nodes_rec)
    kpi_values_c = numba.njit(cache=True)(kpi_values)
    kinematics_c = numba.njit(cache=True)(kinematics)
    midpoint_speeds_c = numba.njit(cache=True)(midpoint_speeds)
    full_throttle_demand_c = numba.njit(cache=True)(full_throttle_demand)
    step_work_c = numba.njit(cache=True)(step_work)
    full_braking_steps_c = numba.njit(cache=True)(full_braking_steps)
    forward_steps_c = numba.njit(cache=True)(forward_steps)
    step_speeds_c = numba.njit(cache=True)(step_speeds)
    step_rows_c = numba.njit(cache=True)(step_rows)
else:  # pragma: no cover - QSSLAP_JIT=0
    native_nodes_c, kpi_values_c, kinematics_c = native_nodes, kpi_values, kinematics
    native_nodes_rec_c = native_nodes_rec
    midpoint_speeds_c, full_throttle_demand_c, step_work_c = midpoint_speeds, full_throttle_demand, step_work
    full_braking_steps_c, step_speeds_c, step_rows_c = full_braking_steps, step_speeds, step_rows
    forward_steps_c = forward_steps


def kpis_from_values(vals, caps, p, compat, sweeps) -> dict:
    """The KPI dict (SI, unit-suffixed keys) from the figures of the KPI kernel.

    OptimumLap's KPIs (MODEL.md "Solver" 7) and the honest ones beside them: time shares count
    each step's time for its start node (OptimumLap: its end node); ``energy_J`` is the work
    at the wheels over the drivetrain efficiency (OptimumLap: its "energy spent").
    """
    from ..solver.kpis import N_VALUES

    x = vals.tolist()
    T, wheel_J = x[0], x[5]
    energy_J = wheel_J / caps.efficiency
    kp = {
        "lap_time_s": T,
        "distance_m": x[1],
        "v_max_mps": x[2],
        "v_min_mps": x[3],
        "v_avg_mps": x[1] / T,
        "v_mean_nodes_mps": x[4],
        "energy_J": energy_J,
        "fuel_kg": energy_J / (caps.fuel_energy_density_Jpkg * caps.thermal_efficiency),
        "gear_shifts": int(x[11]),
        "ay_max_mps2": x[12],
        "ax_max_mps2": x[13],
        "ax_min_mps2": x[14],
        "time_in_corners_pct": x[15],
        "time_accelerating_pct": x[16],
        "time_braking_pct": x[17],
        "time_constant_speed_pct": x[18],
        "time_full_throttle_pct": x[19],
        "time_traction_limited_pct": x[20],
        "time_part_throttle_pct": x[22],
        "time_coasting_pct": x[23],
        "time_decelerating_pct": x[24],
    }
    if compat == "optimumlap":  # OptimumLap's own definitions, those of its export
        for j, name in enumerate(("time_in_corners_pct", "time_accelerating_pct", "time_braking_pct",
                                  "time_constant_speed_pct", "time_full_throttle_pct")):
            kp["optimumlap_" + name] = x[25 + j]
    kp["ay_max_g"] = kp["ay_max_mps2"] / G_MPS2
    for g in range(1, len(x) - N_VALUES + 1):
        kp[f"nodes_in_gear_{g}_pct"] = x[N_VALUES + g - 1]
    kp["wheel_energy_J"] = wheel_J
    kp["braking_energy_J"] = x[6]
    kp["resistance_energy_J"] = x[7]
    if compat != "optimumlap":
        kp["drag_energy_J"] = x[8]
        kp["rolling_energy_J"] = x[9]
        kp["grade_energy_J"] = x[10]
    kp.update(energy_kpis(p, energy_J, x[21], compat))
    kp["sweeps"] = int(sweeps)
    return kp


def energy_kpis(p, energy_J, regen_J, compat=None) -> dict:
    """Energy at the tank or battery, fuel volume and CO2 from the shaft energy ``energy_J`` [J].

    Combustion: tank energy = shaft energy / thermal efficiency, fuel mass = tank energy /
    energy density, CO2 = fuel volume x ``engine.fuel_co2_kgpl``.  Electric: battery energy =
    shaft energy / motor efficiency - the regenerated energy ``regen_J`` [J] (the KPI kernel's:
    ``regen.efficiency`` of the braking work of the driven wheels, their share of the braking
    being ``drivetrain.driven_weight_fraction``, capped at ``regen.power_limit_W`` at the
    battery); CO2 = battery energy [kWh] x 0.65 kg/kWh.  With ``compat="optimumlap"`` the shaft
    energy is OptimumLap's "energy spent" and no energy is regenerated.
    """
    k = {}
    if p.electric:
        out = energy_J / p.motor_efficiency
        regen_J = regen_J if compat != "optimumlap" else 0.0
        batt = out - regen_J
        k.update(tank_energy_J=0.0, battery_out_energy_J=out, regen_energy_J=regen_J, battery_energy_J=batt,
                 fuel_l=0.0, co2_kg=batt / J_PER_KWH * CO2_ELECTRIC_KGPKWH)
        k["fuel_kg"] = 0.0  # an electric car burns no fuel, in either numerics
        if p.battery_energy_J > 0.0:
            k["battery_used_pct"] = 100.0 * batt / p.battery_energy_J
    else:
        tank = energy_J / p.thermal_efficiency
        fuel_l = tank / p.fuel_energy_density_Jpkg / p.fuel_density_kgpl
        k.update(tank_energy_J=tank, battery_out_energy_J=0.0, regen_energy_J=0.0, battery_energy_J=0.0,
                 fuel_l=fuel_l, co2_kg=fuel_l * p.fuel_co2_kgpl)
    return k
