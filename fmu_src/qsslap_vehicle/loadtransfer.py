"""The load-transfer vehicle (``model = "load_transfer"``): axle and wheel loads, per-axle grip.

The same three capabilities as the point mass (corner speed limit, full-throttle acceleration,
full-braking deceleration), with the loads of four wheels.  Notation: m mass, g gravity,
N = m g cos(grade), k = 1/2 rho C_L A (so downforce k v^2), w = front weight fraction,
beta = aero front balance, h CG height, l wheelbase, t_f, t_r tracks, lambda = front share of
the roll moment, a_y = v^2 |kappa|, a_x the car's acceleration, theta the grade:

* axle loads: Fz_f = w N + beta k v^2 - m (a_x + g sin theta) h / l,
  Fz_r = (1 - w) N + (1 - beta) k v^2 + m (a_x + g sin theta) h / l (each kept within [0, total]);
  the grade's pull acts at the CG like an acceleration; drag's pitch moment is taken as part of
  the aero balance;
* lateral transfer per wheel: dF_f = lambda m a_y h / t_f, dF_r = (1 - lambda) m a_y h / t_r;
  wheel loads Fz/2 +- dF, the transfer capped at Fz/2 (the inner wheel lifts, the outer carries the axle);
* each wheel's friction is OptimumLap's load law per wheel, mu(F) = mu_ref - s (F / g - M_ref / 4)
  (>= 0): the point mass's law at its mean wheel load N/4 when all four wheels carry N/4;
  an axle's grip is the sum over its wheels of mu(F_i) F_i (lateral and longitudinal alike);
* lateral demand by the yaw balance: front w m a_y, rear (1 - w) m a_y; each axle's
  longitudinal capacity from its friction ellipse with exponent n:
  F_x = F_x,max (1 - (F_y / F_y,max)^n)^(1/n);
* traction on the driven axle(s) (RWD, FWD; AWD: both, each up to its grip), braking on both
  axles, ideal (each up to its grip) or with a fixed front share b: min(F_x,f / b, F_x,r / (1 - b)).

The corner speed limit is closed form (a quadratic in v^2 per axle and branch, see
:func:`corner_speed_limit_mps`); the traction and braking limits depend on a_x through the loads
and are the fixed point of a = (T(a) - R) / m (and d = (B(-d) + R) / m), found by the secant
method to round-off (:func:`traction_limit_N`, :func:`braking_limit_N`).

Called by :mod:`.tyre` and :mod:`.envelope` where ``p.load_transfer`` is set; scalars or numpy
arrays alike (compiled for scalars).
"""

from __future__ import annotations

import numpy as np

from ._jit import all_within, cos, kernel, select, sin
from .aero import downforce_per_speed2_kgpm
from .constants import G_MPS2

#: the fixed points stop where the residual is at most this share of max(1 m/s^2, |a|)
FIXED_POINT_TOL = 1e-14
#: ... or where a secant step is at most this share of max(1 m/s^2, |a|) (its error is about the square)
FIXED_POINT_STEP = 1e-9
#: the most secant steps of a fixed point (it converges in 4-8 on the bundled cars)
FIXED_POINT_MAX_STEPS = 60


@kernel
def _static(p, v_mps, curvature_1pm, grade_rad):
    """What the loads need that does not depend on a_x: ``(base_f, whole, g_sin, d_f, d_r, a_y)``: the front
    axle's load before the longitudinal transfer, the total normal load, g sin(grade), the lateral transfers."""
    total = p.mass_kg * G_MPS2 * cos(grade_rad)
    down = downforce_per_speed2_kgpm(p) * v_mps * v_mps
    base_f = p.front_weight_fraction * total + p.aero_balance_front * down
    d_f, d_r = lateral_transfer_N(p, v_mps, curvature_1pm)
    return base_f, total + down, G_MPS2 * sin(grade_rad), d_f, d_r, v_mps * v_mps * np.abs(curvature_1pm)


@kernel
def _axles(p, base_f, whole, g_sin, ax_mps2):
    """``(Fz_f, Fz_r)`` from :func:`_static`'s parts at acceleration ``ax_mps2``."""
    shift = p.mass_kg * (ax_mps2 + g_sin) * p.cg_height_m / p.wheelbase_m
    front = np.minimum(np.maximum(base_f - shift, 0.0), np.maximum(whole, 0.0))
    return front, whole - front


@kernel
def axle_loads_N(p, v_mps, grade_rad, ax_mps2):
    """``(Fz_f, Fz_r)`` [N]: static weight, downforce by the aero balance, longitudinal transfer."""
    base_f, whole, g_sin, _, _, _ = _static(p, v_mps, 0.0 * v_mps, grade_rad)
    return _axles(p, base_f, whole, g_sin, ax_mps2)


@kernel
def lateral_transfer_N(p, v_mps, curvature_1pm):
    """``(dF_f, dF_r)`` [N]: load moved to each outer wheel (and off each inner) by the roll moment."""
    moment = p.mass_kg * v_mps * v_mps * np.abs(curvature_1pm) * p.cg_height_m
    return p.lltd_front * moment / p.track_front_m, (1.0 - p.lltd_front) * moment / p.track_rear_m


@kernel
def wheel_loads_N(axle_N, transfer_N):
    """``(inner, outer)`` wheel loads [N] of an axle: half the axle load -+ the transfer, inner >= 0."""
    half = 0.5 * axle_N
    d = np.minimum(transfer_N, np.maximum(half, 0.0))
    return half - d, half + d


@kernel
def wheel_mu(mu_ref, sensitivity_per_kgf, reference_mass_kg, fz_N):
    """OptimumLap's load law for one wheel: mu_ref - s (Fz / g - M_ref / 4), >= 0."""
    return np.maximum(mu_ref - sensitivity_per_kgf * (fz_N / G_MPS2 - 0.25 * reference_mass_kg), 0.0)


@kernel
def axle_grip_N(p, inner_N, outer_N):
    """``(longitudinal, lateral)`` grip [N] of an axle: the sum over its wheels of mu(F_i) F_i."""
    gx = (wheel_mu(p.mu_long, p.load_sensitivity_long_per_kgf, p.reference_mass_long_kg, inner_N) * inner_N
          + wheel_mu(p.mu_long, p.load_sensitivity_long_per_kgf, p.reference_mass_long_kg, outer_N) * outer_N)
    gy = (wheel_mu(p.mu_lat, p.load_sensitivity_lat_per_kgf, p.reference_mass_lat_kg, inner_N) * inner_N
          + wheel_mu(p.mu_lat, p.load_sensitivity_lat_per_kgf, p.reference_mass_lat_kg, outer_N) * outer_N)
    return gx, gy


@kernel
def ellipse(p, ratio):
    """The share of an axle's longitudinal grip left at lateral use ``ratio`` (clipped to [0, 1])."""
    r = np.minimum(np.maximum(ratio, 0.0), 1.0)
    if p.ellipse_exponent == 2.0:
        return np.sqrt(1.0 - r * r)
    n = p.ellipse_exponent
    return (1.0 - r ** n) ** (1.0 / n)


@kernel
def _use(p, ay, gy, share):
    """An axle's lateral use: a_y / (F_y,max / (share m)) (the point mass's a_y / a_y,max, operation for
    operation, where the share is 1/2)."""
    return ay / np.maximum(gy / (share * p.mass_kg), 1e-300)


@kernel
def _axle_fx(p, fz, d, ay, share):
    """``(Fx, use)``: an axle's longitudinal force left by its lateral demand share m a_y [N], and that use."""
    inner, outer = wheel_loads_N(fz, d)
    gx, gy = axle_grip_N(p, inner, outer)
    use = _use(p, ay, gy, share)
    return gx * ellipse(p, use), use


@kernel
def axle_capacity_N(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """``(Fx_f, Fx_r, use_f, use_r)``: each axle's longitudinal force left by its lateral demand [N] at
    acceleration ``ax_mps2``, and each axle's lateral use F_y / F_y,max."""
    base_f, whole, g_sin, d_f, d_r, ay = _static(p, v_mps, curvature_1pm, grade_rad)
    fz_f, fz_r = _axles(p, base_f, whole, g_sin, ax_mps2)
    fx_f, use_f = _axle_fx(p, fz_f, d_f, ay, p.front_weight_fraction)
    fx_r, use_r = _axle_fx(p, fz_r, d_r, ay, 1.0 - p.front_weight_fraction)
    return fx_f, fx_r, use_f, use_r


@kernel
def brake_capacity_N(p, fx_f, fx_r):
    """The braking force of both axles: ideal (each to its grip), or a fixed front share b."""
    b = p.brake_bias_front
    if b == 0.0:
        return fx_f + fx_r
    if b == 1.0:
        return fx_f
    return np.minimum(fx_f / b, fx_r / (1.0 - b))


@kernel
def _axle_fx_flat(mu_x, s_x, m_x, mu_y, s_y, m_y, mass_kg, n, fz, d, ay, share):
    """:func:`_axle_fx`'s force with scalar arguments only (the fixed point's inner loop: no parameter record
    passed), operation for operation the same."""
    half = 0.5 * fz
    dd = np.minimum(d, np.maximum(half, 0.0))
    inner, outer = half - dd, half + dd
    gx = (np.maximum(mu_x - s_x * (inner / G_MPS2 - 0.25 * m_x), 0.0) * inner
          + np.maximum(mu_x - s_x * (outer / G_MPS2 - 0.25 * m_x), 0.0) * outer)
    gy = (np.maximum(mu_y - s_y * (inner / G_MPS2 - 0.25 * m_y), 0.0) * inner
          + np.maximum(mu_y - s_y * (outer / G_MPS2 - 0.25 * m_y), 0.0) * outer)
    r = np.minimum(np.maximum(ay / np.maximum(gy / (share * mass_kg), 1e-300), 0.0), 1.0)
    if n == 2.0:
        return gx * np.sqrt(1.0 - r * r)
    return gx * (1.0 - r ** n) ** (1.0 / n)


@kernel
def _cap(k, base_f, whole, g_sin, d_f, d_r, ay, ax_mps2, braking):
    """:func:`_capacity` on the scalars ``k`` of :func:`_scalars` (the fixed point's inner loop passes no
    parameter record)."""
    m, h_l, mu_x, s_x, m_x, mu_y, s_y, m_y, n, w, layout, b = k
    shift = m * (ax_mps2 + g_sin) * h_l[0] / h_l[1]
    fz_f = np.minimum(np.maximum(base_f - shift, 0.0), np.maximum(whole, 0.0))
    fz_r = whole - fz_f
    if braking or layout != 0.0:
        fx_f = _axle_fx_flat(mu_x, s_x, m_x, mu_y, s_y, m_y, m, n, fz_f, d_f, ay, w)
    else:
        fx_f = 0.0 * fz_f
    if braking or layout != 1.0:
        fx_r = _axle_fx_flat(mu_x, s_x, m_x, mu_y, s_y, m_y, m, n, fz_r, d_r, ay, 1.0 - w)
    else:
        fx_r = 0.0 * fz_r
    if braking:
        if b == 0.0:
            return fx_f + fx_r
        if b == 1.0:
            return fx_f
        return np.minimum(fx_f / b, fx_r / (1.0 - b))
    if layout == 0.0:
        return fx_r
    if layout == 1.0:
        return fx_f
    return fx_f + fx_r


@kernel
def _scalars(p):
    """The parameters :func:`_cap` reads, as one tuple of floats."""
    return (p.mass_kg, (p.cg_height_m, p.wheelbase_m), p.mu_long, p.load_sensitivity_long_per_kgf,
            p.reference_mass_long_kg, p.mu_lat, p.load_sensitivity_lat_per_kgf, p.reference_mass_lat_kg,
            p.ellipse_exponent, p.front_weight_fraction, p.drive_layout, p.brake_bias_front)


@kernel
def _capacity(p, base_f, whole, g_sin, d_f, d_r, ay, ax_mps2, braking):
    """The driven axles' traction (``braking`` False) or the braking capacity [N] at ``ax_mps2``; only the
    axles it needs."""
    return _cap(_scalars(p), base_f, whole, g_sin, d_f, d_r, ay, ax_mps2, braking)


@kernel
def traction_at_N(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """The driven axles' longitudinal capacity [N] with the loads of acceleration ``ax_mps2``."""
    base_f, whole, g_sin, d_f, d_r, ay = _static(p, v_mps, curvature_1pm, grade_rad)
    return _capacity(p, base_f, whole, g_sin, d_f, d_r, ay, ax_mps2, False)


@kernel
def braking_at_N(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """The braking capacity [N] with the loads of acceleration ``ax_mps2`` (< 0 when braking)."""
    base_f, whole, g_sin, d_f, d_r, ay = _static(p, v_mps, curvature_1pm, grade_rad)
    return _capacity(p, base_f, whole, g_sin, d_f, d_r, ay, ax_mps2, True)


@kernel
def _resistance_N(p, v_mps, grade_rad):
    """Drag + rolling resistance (on the total normal load) + grade force [N] (as the point mass's)."""
    total = p.mass_kg * G_MPS2 * cos(grade_rad) + downforce_per_speed2_kgpm(p) * v_mps * v_mps
    drag = 0.5 * p.air_density_kgpm3 * p.drag_coefficient * p.frontal_area_m2 * v_mps * v_mps
    return drag + p.rolling_resistance_coefficient * total + p.mass_kg * G_MPS2 * sin(grade_rad)


@kernel
def _fixed_point(p, v_mps, curvature_1pm, grade_rad, braking):
    """:func:`_solve` for a query (its own resistance and loads)."""
    res = _resistance_N(p, v_mps, grade_rad)
    base_f, whole, g_sin, d_f, d_r, ay = _static(p, v_mps, curvature_1pm, grade_rad)
    return _solve(_scalars(p), base_f, whole, g_sin, d_f, d_r, ay, res, 0.0 * v_mps, braking)


@kernel
def _solve(k, base_f, whole, g_sin, d_f, d_r, ay, res, x0, braking):
    """``(x, capacity)``: the first root of phi(x) - x from x = 0 the way its sign points (where the plain
    iteration x <- phi(x) from 0 goes where phi rises), phi(x) = (T(x) - R) / m for traction (x = a_x) or
    (B(-x) + R) / m for braking (x = d), and the capacity there: secant steps that go that way (else a
    fixed-point step), kept inside the sign change once one is known (bisection where the secant leaves
    it), to a residual of FIXED_POINT_TOL max(1, |x|).  ``x0``: 0 (a scalar or an array of zeros); ``k``:
    :func:`_scalars`."""
    mass = k[0]
    sign = -1.0 if braking else 1.0
    c0 = _cap(k, base_f, whole, g_sin, d_f, d_r, ay, sign * x0, braking)
    g0 = (c0 - sign * res) / mass - x0
    pos_x, neg_x = x0, x0
    has_pos, has_neg = g0 > 0.0, g0 < 0.0
    xp, gp = x0, g0
    x, cap = x0 + g0, c0  # one fixed-point step: phi(0)
    for _ in range(FIXED_POINT_MAX_STEPS):
        cap = _cap(k, base_f, whole, g_sin, d_f, d_r, ay, sign * x, braking)
        gx = (cap - sign * res) / mass - x
        if all_within(gx, FIXED_POINT_TOL * np.maximum(np.abs(x), 1.0)):
            break
        up = gx > 0.0
        pos_x = select(up, x, pos_x)
        neg_x = select(up, neg_x, x)
        has_pos = has_pos | up
        has_neg = has_neg | (gx < 0.0)
        dg = gx - gp
        sec = select(dg != 0.0, x - gx * (x - xp) / select(dg != 0.0, dg, 1.0), x + gx)
        # before a sign change: only steps the way the residual points (a secant that turns back, where phi
        # rises faster than 1:1, would jump past the first root); the fixed-point step x + g never passes it
        # where phi rises (the driven axle gains load as it accelerates)
        sec = select((sec - x) * gx > 0.0, sec, x + gx)
        inside = (sec - pos_x) * (sec - neg_x) < 0.0
        xp, gp = x, gx
        x = select(has_pos & has_neg, select(inside, sec, 0.5 * (pos_x + neg_x)), sec)
        if all_within(x - xp, FIXED_POINT_STEP * np.maximum(np.abs(x), 1.0)):
            # a secant step this small leaves an error of about its square: round-off; the capacity at
            # the root is m x + sign R (phi(x) = x)
            return x, mass * x + sign * res
    return x, cap


@kernel
def traction_fixed_point_mps2(p, v_mps, curvature_1pm, grade_rad):
    """The acceleration a with a = (T(a) - R) / m: the tyre-limited acceleration, T at its own loads."""
    return _fixed_point(p, v_mps, curvature_1pm, grade_rad, False)[0]


@kernel
def braking_fixed_point_mps2(p, v_mps, curvature_1pm, grade_rad):
    """The deceleration d > 0 with d = (B(-d) + R) / m: the tyre-limited deceleration."""
    return _fixed_point(p, v_mps, curvature_1pm, grade_rad, True)[0]


@kernel
def traction_limit_N(p, v_mps, curvature_1pm, grade_rad):
    """Largest driving force [N] of the driven axle(s), with the loads of the acceleration it gives."""
    return _fixed_point(p, v_mps, curvature_1pm, grade_rad, False)[1]


@kernel
def braking_limit_N(p, v_mps, curvature_1pm, grade_rad):
    """Largest braking force [N] of the four tyres, with the loads of the deceleration it gives."""
    return _fixed_point(p, v_mps, curvature_1pm, grade_rad, True)[1]


@kernel
def _first_root_above(c2, c1, c0, u0):
    """Smallest root above ``u0`` of c2 u^2 + c1 u + c0 (positive at u0), inf where there is none."""
    disc = c1 * c1 - 4.0 * c2 * c0
    sq = np.sqrt(np.maximum(disc, 0.0))
    q = -0.5 * (c1 + select(c1 >= 0.0, sq, -sq))
    qs = select(q != 0.0, q, 1.0)
    c2s = select(c2 != 0.0, c2, 1.0)
    ra = select(c2 != 0.0, q / c2s, np.inf)
    rb = select(q != 0.0, c0 / qs, np.inf)
    lo = np.minimum(ra, rb)
    hi = np.maximum(ra, rb)
    quad = select(lo > u0, lo, select(hi > u0, hi, np.inf))
    c1s = select(c1 != 0.0, c1, -1.0)
    lin = select(c1 < 0.0, -c0 / c1s, np.inf)
    return select(c2 == 0.0, lin, select(disc >= 0.0, quad, np.inf))


@kernel
def axle_corner_limit_u(p, kappa, f0, ka, c, share):
    """Largest v^2 the axle holds at a_x = 0: its grip sum_i mu(F_i) F_i = share m kappa v^2.

    Axle load F = f0 + ka u, transfer per wheel D = c kappa u, mu(F) = A - B F per wheel.  Below the
    lift (D < F / 2): grip = A F - B (F^2 / 2 + 2 D^2); above (inner wheel lifted): (A - B F) F.
    Each branch is a quadratic in u = v^2, solved exactly; the lift at u_L = f0 / (2 c kappa - ka).
    """
    big_a = p.mu_lat + 0.25 * p.load_sensitivity_lat_per_kgf * p.reference_mass_lat_kg
    big_b = p.load_sensitivity_lat_per_kgf / G_MPS2
    demand = share * p.mass_kg * kappa
    ck = c * kappa
    # no lift: -B (ka^2/2 + 2 ck^2) u^2 + (A ka - B f0 ka - demand) u + (A f0 - B f0^2 / 2)
    u1 = _first_root_above(-big_b * (0.5 * ka * ka + 2.0 * ck * ck), big_a * ka - big_b * f0 * ka - demand,
                           big_a * f0 - 0.5 * big_b * f0 * f0, 0.0)
    slope = 2.0 * ck - ka
    u_lift = select(slope > 0.0, f0 / select(slope > 0.0, slope, 1.0), np.inf)
    # lifted: -B ka^2 u^2 + (A ka - 2 B f0 ka - demand) u + (A f0 - B f0^2)
    u2 = _first_root_above(-big_b * ka * ka, big_a * ka - 2.0 * big_b * f0 * ka - demand,
                           big_a * f0 - big_b * f0 * f0, u_lift)
    return select(u1 <= u_lift, u1, u2)


@kernel
def corner_speed_limit_mps(p, curvature_1pm, grade_rad):
    """Highest speed [m/s] at which both axles hold the curvature at a_x = 0 (capped at the top speed).

    Per axle (``axle_corner_limit_u``) a closed form: a quadratic in v^2 below the inner wheel's
    lift and another above it; the car's limit is the smaller axle's.
    """
    kappa = np.abs(curvature_1pm)
    total = p.mass_kg * G_MPS2 * cos(grade_rad)
    shift = p.mass_kg * G_MPS2 * sin(grade_rad) * p.cg_height_m / p.wheelbase_m
    k = downforce_per_speed2_kgpm(p)
    w = p.front_weight_fraction
    m_h = p.mass_kg * p.cg_height_m
    u_f = axle_corner_limit_u(p, kappa, w * total - shift, p.aero_balance_front * k,
                              p.lltd_front * m_h / p.track_front_m, w)
    u_r = axle_corner_limit_u(p, kappa, (1.0 - w) * total + shift, (1.0 - p.aero_balance_front) * k,
                              (1.0 - p.lltd_front) * m_h / p.track_rear_m, 1.0 - w)
    return np.minimum(np.sqrt(np.minimum(u_f, u_r)), p.top_speed_mps)


@kernel
def limiting_axle(p, curvature_1pm, grade_rad):
    """The axle that sets the corner limit: 1.0 front (understeer), 2.0 rear (oversteer), 0.0 neither
    (a straight, or the top speed below both)."""
    kappa = np.abs(curvature_1pm)
    total = p.mass_kg * G_MPS2 * cos(grade_rad)
    shift = p.mass_kg * G_MPS2 * sin(grade_rad) * p.cg_height_m / p.wheelbase_m
    k = downforce_per_speed2_kgpm(p)
    w = p.front_weight_fraction
    m_h = p.mass_kg * p.cg_height_m
    u_f = axle_corner_limit_u(p, kappa, w * total - shift, p.aero_balance_front * k,
                              p.lltd_front * m_h / p.track_front_m, w)
    u_r = axle_corner_limit_u(p, kappa, (1.0 - w) * total + shift, (1.0 - p.aero_balance_front) * k,
                              (1.0 - p.lltd_front) * m_h / p.track_rear_m, 1.0 - w)
    top = p.top_speed_mps * p.top_speed_mps
    return select((kappa == 0.0) | (np.minimum(u_f, u_r) >= top), 0.0, select(u_f <= u_r, 1.0, 2.0))


@kernel
def grip_used(p, v_mps, curvature_1pm, grade_rad, ax_mps2, f_wheel_N):
    """The combined friction use of the more used axle, ((F_x / F_x,max)^n + (F_y / F_y,max)^n)^(1/n).

    ``f_wheel_N`` (m a + resistance) goes to the driven axle(s) when > 0 and to both axles when < 0,
    split as the limits split it (AWD and ideal braking: in proportion to the axles' grip; a fixed
    bias by its shares).
    """
    fz_f, fz_r = axle_loads_N(p, v_mps, grade_rad, ax_mps2)
    d_f, d_r = lateral_transfer_N(p, v_mps, curvature_1pm)
    in_f, out_f = wheel_loads_N(fz_f, d_f)
    in_r, out_r = wheel_loads_N(fz_r, d_r)
    gx_f, gy_f = axle_grip_N(p, in_f, out_f)
    gx_r, gy_r = axle_grip_N(p, in_r, out_r)
    ay = v_mps * v_mps * np.abs(curvature_1pm)
    use_f = _use(p, ay, gy_f, p.front_weight_fraction)
    use_r = _use(p, ay, gy_r, 1.0 - p.front_weight_fraction)
    fx = np.abs(f_wheel_N)
    drive = f_wheel_N > 0.0
    grip_sum = np.maximum(gx_f + gx_r, 1e-300)
    if p.drive_layout == 0.0:
        drive_f = 0.0 * fx
    elif p.drive_layout == 1.0:
        drive_f = fx
    else:
        drive_f = fx * (gx_f / grip_sum)
    if p.brake_bias_front == 0.0:
        brake_f = fx * (gx_f / grip_sum)
    else:
        brake_f = fx * p.brake_bias_front
    x_f = select(drive, drive_f, brake_f)
    x_r = fx - x_f
    rx_f = x_f / np.maximum(gx_f, 1e-300)
    rx_r = x_r / np.maximum(gx_r, 1e-300)
    if p.ellipse_exponent == 2.0:
        return np.maximum(np.sqrt(rx_f * rx_f + use_f * use_f), np.sqrt(rx_r * rx_r + use_r * use_r))
    n = p.ellipse_exponent
    return np.maximum((rx_f ** n + use_f ** n) ** (1.0 / n), (rx_r ** n + use_r ** n) ** (1.0 / n))


@kernel
def wheel_loads_all_N(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """``(front inner, front outer, rear inner, rear outer)`` wheel loads [N] at acceleration ``ax_mps2``."""
    fz_f, fz_r = axle_loads_N(p, v_mps, grade_rad, ax_mps2)
    d_f, d_r = lateral_transfer_N(p, v_mps, curvature_1pm)
    in_f, out_f = wheel_loads_N(fz_f, d_f)
    in_r, out_r = wheel_loads_N(fz_r, d_r)
    return in_f, out_f, in_r, out_r


@kernel
def accel_available_mps2(p, v_mps, curvature_1pm, grade_rad, engine_N, resistance_N):
    """Full-throttle acceleration [m/s^2] with the engine force ``engine_N`` and the resistance ``resistance_N``.

    Engine-limited where the driven axles carry the engine force both at a_x = 0 and at the engine's own
    a_e = (F_e - R) / m (then a_e is the first fixed point from 0: two capacity evaluations), else
    (min(F_e, T(a_t)) - R) / m with the traction fixed point a_t.
    """
    base_f, whole, g_sin, d_f, d_r, ay = _static(p, v_mps, curvature_1pm, grade_rad)
    a_e = (engine_N - 0.0 - resistance_N) / p.mass_kg
    k = _scalars(p)
    t0 = _cap(k, base_f, whole, g_sin, d_f, d_r, ay, 0.0 * v_mps, False)
    t1 = _cap(k, base_f, whole, g_sin, d_f, d_r, ay, a_e, False)
    ok = (t0 >= engine_N) & (t1 >= engine_N)
    if all_within(select(ok, 0.0, 1.0), 0.5):
        return a_e
    t = _solve(k, base_f, whole, g_sin, d_f, d_r, ay, resistance_N, 0.0 * v_mps, False)[1]
    return select(ok, a_e, (np.minimum(engine_N, t) - 0.0 - resistance_N) / p.mass_kg)


@kernel
def decel_available_mps2(p, v_mps, curvature_1pm, grade_rad, resistance_N):
    """Full-braking deceleration [m/s^2], positive, with the resistance ``resistance_N``: (B + R) / m at the
    braking fixed point (as the point mass's ``-(0 - B - R) / m``)."""
    base_f, whole, g_sin, d_f, d_r, ay = _static(p, v_mps, curvature_1pm, grade_rad)
    b = _solve(_scalars(p), base_f, whole, g_sin, d_f, d_r, ay, resistance_N, 0.0 * v_mps, True)[1]
    return -((0.0 - 1.0 * b - resistance_N) / p.mass_kg)
