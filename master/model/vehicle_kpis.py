"""Vehicle KPIs: what a car can do on a flat straight, as pure functions of a :class:`Vehicle`.

The seed paper's Tables 2, 3 and 5 (SAE 2016-36-0164) and OptimumLap's "Vehicle KPIs":

* top speed: rev-limited in top gear, and drag-limited (where full-throttle acceleration
  reaches 0, by root finding), also with the resistive forces switched on one by one (Table 3);
* up-shift speeds: the tractive-force crossover, and what an ``.OLVeh`` stored (Table 2);
* traction limit: the speed at which the engine's wheel force falls to the tyres' traction
  limit, and that force (Table 5);
* 0-100 km/h time, 0-100 m time, 100-0 km/h braking distance and time: OptimumLap's
  definition (explicit Euler in distance at ds = 0.1 m, starting at 1 m/s; MODEL.md "vehicle
  KPIs") with the exact values (integration of dv/ds on a fine speed grid) beside them;
* downforce and drag at 100 km/h: aerodynamic drag alone, and drag + rolling resistance
  (the paper's Table 5 "drag" is the latter).

All results are SI with unit-suffixed keys; display units belong to the command line.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from qsslap_vehicle import envelope, loadtransfer
from qsslap_vehicle.aero import downforce_N, drag_force_N
from qsslap_vehicle.constants import G_MPS2
from qsslap_vehicle.powertrain import crossover_shift_speeds_mps, engine_force_N, rev_limit_speed_mps
from qsslap_vehicle.tyre import traction_limit_N
from qsslap_vehicle.units import MPS_TO_KMH

if TYPE_CHECKING:  # pandas is imported where a DataFrame is made (start-up of the command line)
    import pandas as pd

V100_MPS = 100.0 / MPS_TO_KMH  #: 100 km/h
EULER_DS_M = 0.1  #: OptimumLap's step of the vehicle KPIs
EULER_V0_MPS = 1.0  #: explicit Euler in distance cannot start at rest: OptimumLap's 1 m/s start
GRID = 200_001  #: speed-grid points of the exact integrals

#: Table 3's resistive-force cases: name -> (rolling resistance, aerodynamic drag, downforce)
RESISTANCE_CASES = {
    "none": (False, False, False),
    "rolling": (True, False, False),
    "aero": (False, True, False),
    "rolling_aero_no_downforce": (True, True, False),
    "rolling_aero": (True, True, True),
}


def _root(f, a, b):
    """The root of ``f`` between ``a`` and ``b`` (where it changes sign), by bisection to round-off.

    A root finder of a few lines, so that the vehicle KPIs need no scipy at run time (it stays a
    test dependency); bracketed, it cannot fail to converge.
    """
    fa = f(a)
    if fa == 0.0:
        return float(a)
    for _ in range(200):
        m = 0.5 * (a + b)
        if m == a or m == b:  # the bracket is two adjacent floats
            break
        fm = f(m)
        if fm == 0.0:
            return float(m)
        if (fm < 0.0) == (fa < 0.0):
            a, fa = m, fm
        else:
            b = m
    return float(0.5 * (a + b))


def _params(vehicle):
    return vehicle.params() if hasattr(vehicle, "params") else vehicle


def resistance_N(p, v, rolling=True, aero=True, downforce=True):
    """Resistive force on the flat [N] with rolling resistance, drag and downforce switched."""
    v = np.asarray(v, dtype=float)
    fz = p.mass_kg * G_MPS2 + (downforce_N(p, v) if downforce else 0.0)
    return (p.rolling_resistance_coefficient * fz if rolling else 0.0) + (drag_force_N(p, v) if aero else 0.0)


def drive_force_N(p, v):
    """Full-throttle driving force on a straight [N]: min(engine force, traction limit)
    (the envelope's force balance, :func:`qsslap_vehicle.envelope.drive_force_N`)."""
    v = np.asarray(v, dtype=float)
    return envelope.drive_force_N(p, v, 0.0 * v, 0.0 * v, 1.0)


def accel_mps2(p, v):
    """Full-throttle acceleration on a flat straight [m/s^2] (all resistances): the envelope's."""
    v = np.asarray(v, dtype=float)
    return envelope.accel_available_mps2(p, v, 0.0 * v, 0.0 * v)


def decel_mps2(p, v):
    """Full-braking deceleration on a flat straight [m/s^2], positive: the envelope's."""
    v = np.asarray(v, dtype=float)
    return envelope.decel_available_mps2(p, v, 0.0 * v, 0.0 * v)


def rev_limited_top_speed_mps(vehicle) -> float:
    """Speed at the rev limit in top gear [m/s] (OptimumLap's "top speed")."""
    p = _params(vehicle)
    return float(rev_limit_speed_mps(p, len(p.gear_ratios) - 1))


def top_speed_mps(vehicle, rolling=True, aero=True, downforce=True) -> float:
    """Highest speed reached from rest at full throttle [m/s]: the first speed at which
    drive force = resistance (found by bracketing on a fine grid, then bisection to round-off), capped at
    the rev-limited speed in top gear."""
    p = _params(vehicle)
    v_cap = rev_limited_top_speed_mps(p)

    def net(v):
        return float(drive_force_N(p, v) - resistance_N(p, v, rolling, aero, downforce))

    vs = np.linspace(0.0, v_cap, 4001)[1:]
    f = drive_force_N(p, vs) - resistance_N(p, vs, rolling, aero, downforce)
    bad = np.nonzero(f <= 0.0)[0]
    if len(bad) == 0:
        return v_cap
    j = bad[0]
    if j == 0:
        return 0.0
    return _root(net, vs[j - 1], vs[j])


def top_speeds_by_resistance_mps(vehicle) -> dict:
    """Table 3: top speed [m/s] with the resistive forces switched on one by one."""
    p = _params(vehicle)
    return {name: top_speed_mps(p, *flags) for name, flags in RESISTANCE_CASES.items()}


def shift_speeds(vehicle) -> dict:
    """Up-shift speeds [m/s]: ``crossover`` (computed) and ``stored`` (what an .OLVeh stored, or None)."""
    fresh = vehicle.without_overrides().params() if hasattr(vehicle, "without_overrides") else vehicle
    stored = vehicle.values.get("drivetrain.shift_speeds_mps") if hasattr(vehicle, "values") else None
    return {"crossover": [float(x) for x in crossover_shift_speeds_mps(fresh)],
            "stored": None if stored is None else [float(x) for x in stored]}


def traction_limit(vehicle) -> tuple[float, float]:
    """(speed [m/s], force [N]) where the engine's wheel force falls to the tyres' traction limit.

    The first speed at which the engine force passes from above the traction limit to below it
    (below that speed the tyres limit full throttle, above it the engine); (nan, nan) if the
    engine never exceeds the traction limit below the rev-limited top speed, or never falls
    back under it.
    """
    p = _params(vehicle)
    v_cap = rev_limited_top_speed_mps(p)

    def diff(v):
        v = np.asarray(v, dtype=float)
        return engine_force_N(p, v) - traction_limit_N(p, v, 0.0 * v, 0.0 * v)

    vs = np.linspace(0.0, v_cap, 4001)[1:]
    above = diff(vs) > 0.0
    down = np.nonzero(above[:-1] & ~above[1:])[0]
    if len(down) == 0:
        return math.nan, math.nan
    j = down[0]
    v = _root(lambda x: float(diff(x)), vs[j], vs[j + 1])
    return v, float(traction_limit_N(p, v, 0.0, 0.0))


# ----------------------------------------------------------------------------- accelerating and braking

def euler_acceleration(vehicle, v_target_mps=V100_MPS, distance_m=100.0, ds=EULER_DS_M, v0=EULER_V0_MPS,
                       max_steps=1_000_000) -> tuple[float, float]:
    """OptimumLap's acceleration KPIs by explicit Euler in distance: v <- v + a(v) ds / v,
    t <- t + ds / v, from ``v0``.  Returns (time to ``v_target_mps``, time for ``distance_m``)
    [s]; the time to speed is inf if the car never gets there."""
    p = _params(vehicle)
    v, t, n = float(v0), 0.0, 0
    t_speed = t_dist = None
    n_dist = int(round(distance_m / ds))
    while (t_speed is None or t_dist is None) and n < max_steps:
        a = float(accel_mps2(p, v))
        if t_speed is None and a <= 0.0:
            t_speed = math.inf
        t += ds / v
        v += a * ds / v
        n += 1
        if t_speed is None and v >= v_target_mps:
            t_speed = t
        if t_dist is None and n >= n_dist:
            t_dist = t
    return (math.inf if t_speed is None else t_speed), (math.inf if t_dist is None else t_dist)


def euler_braking(vehicle, v_start_mps=V100_MPS, ds=EULER_DS_M) -> tuple[float, float]:
    """OptimumLap's braking KPIs by explicit Euler in distance from ``v_start_mps`` until the
    speed reaches 0: (distance = steps x ds [m], time = sum of ds / v [s])."""
    p = _params(vehicle)
    v, t, n = float(v_start_mps), 0.0, 0
    while v > 0.0:
        t += ds / v
        v -= float(decel_mps2(p, v)) * ds / v
        n += 1
    return n * ds, t


def exact_acceleration(vehicle, v_target_mps=V100_MPS, distance_m=100.0) -> tuple[float, float]:
    """Exact (to ~1e-5 s) time from rest to ``v_target_mps`` and for ``distance_m`` [s]:
    t(v) = int dv / a, s(v) = int v dv / a on a fine speed grid (trapezoids; the 1/a
    singularity at the top speed is never reached because the grid stops at the target)."""
    p = _params(vehicle)
    v_top = top_speed_mps(p)
    v_end = min(v_target_mps, v_top * (1.0 - 1e-9))
    v = np.linspace(0.0, v_end, GRID)
    a = accel_mps2(p, v)
    if np.any(a <= 0.0):
        return math.inf, math.inf
    inv = 1.0 / a
    t = np.concatenate(([0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(v))))
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] * inv[1:] + v[:-1] * inv[:-1]) * np.diff(v))))
    t_speed = float(t[-1]) if v_target_mps <= v_top else math.inf
    if s[-1] >= distance_m:
        t_dist = float(np.interp(distance_m, s, t))
    else:  # beyond the target speed: integrate on to the top speed, then cruise
        v2 = np.linspace(v_end, v_top * (1.0 - 1e-9), GRID)
        inv2 = 1.0 / accel_mps2(p, v2)
        t2 = t[-1] + np.concatenate(([0.0], np.cumsum(0.5 * (inv2[1:] + inv2[:-1]) * np.diff(v2))))
        s2 = s[-1] + np.concatenate(([0.0], np.cumsum(0.5 * (v2[1:] * inv2[1:] + v2[:-1] * inv2[:-1])
                                                      * np.diff(v2))))
        t_dist = (float(np.interp(distance_m, s2, t2)) if s2[-1] >= distance_m
                  else float(t2[-1] + (distance_m - s2[-1]) / v_top))
    return t_speed, t_dist


def exact_braking(vehicle, v_start_mps=V100_MPS) -> tuple[float, float]:
    """Exact braking distance [m] and time [s] from ``v_start_mps`` to rest."""
    p = _params(vehicle)
    v = np.linspace(0.0, v_start_mps, GRID)
    inv = 1.0 / decel_mps2(p, v)
    dv = np.diff(v)
    return (float(np.sum(0.5 * (v[1:] * inv[1:] + v[:-1] * inv[:-1]) * dv)),
            float(np.sum(0.5 * (inv[1:] + inv[:-1]) * dv)))


# ----------------------------------------------------------------------------- all of them

def vehicle_kpis(vehicle) -> dict:
    """All vehicle KPIs (SI, unit-suffixed keys).  ``*_euler_*``: OptimumLap's definition;
    ``*_exact_*``: the exact value.  Shift speeds are lists, ``shift_speeds_stored_mps``
    None unless the vehicle file stored them."""
    p = _params(vehicle)
    tops = top_speeds_by_resistance_mps(p)
    v_tl, f_tl = traction_limit(p)
    t100_e, t100m_e = euler_acceleration(p)
    t100_x, t100m_x = exact_acceleration(p)
    bd_e, bt_e = euler_braking(p)
    bd_x, bt_x = exact_braking(p)
    sh = shift_speeds(vehicle)
    return {
        "top_speed_mps": tops["rolling_aero"],
        "top_speed_rev_limit_mps": rev_limited_top_speed_mps(p),
        **{f"top_speed_{name}_mps": val for name, val in tops.items()},
        "shift_speeds_crossover_mps": sh["crossover"],
        "shift_speeds_stored_mps": sh["stored"],
        "traction_limit_speed_mps": v_tl,
        "traction_limit_force_N": f_tl,
        "time_0_100kph_euler_s": t100_e,
        "time_0_100kph_exact_s": t100_x,
        "time_0_100m_euler_s": t100m_e,
        "time_0_100m_exact_s": t100m_x,
        "braking_distance_100_0kph_euler_m": bd_e,
        "braking_distance_100_0kph_exact_m": bd_x,
        "braking_time_100_0kph_euler_s": bt_e,
        "braking_time_100_0kph_exact_s": bt_x,
        "downforce_100kph_N": float(downforce_N(p, V100_MPS)),
        "drag_100kph_N": float(drag_force_N(p, V100_MPS)),
        "drag_rolling_100kph_N": float(resistance_N(p, V100_MPS)),
    }


# ----------------------------------------------------------------------------- the load-transfer model

#: a node is at its corner speed limit within this share
LT_AT_LIMIT_REL = 1e-6
#: the load-transfer model's channels (``model = "load_transfer"``; names, units, meanings: the registry), in order
LOAD_TRANSFER_CHANNELS = ("fz_front_inner_N", "fz_front_outer_N", "fz_rear_inner_N", "fz_rear_outer_N", "limiting_axle")


def is_load_transfer(vehicle) -> bool:
    """True for a car with model = "load_transfer"."""
    return getattr(vehicle, "values", {}).get("model", 0.0) == 1.0


def load_transfer_channels(p, channels_df: pd.DataFrame, grade_rad) -> pd.DataFrame:
    """The load-transfer channels at every node of a run's channels (``v_mps``, ``curvature_1pm``, ``ax_mps2``)."""
    v = channels_df["v_mps"].to_numpy(dtype=float)
    kappa = channels_df["curvature_1pm"].to_numpy(dtype=float)
    ax = channels_df["ax_mps2"].to_numpy(dtype=float)
    grade = np.broadcast_to(np.asarray(grade_rad, dtype=float), v.shape)
    fi, fo, ri, ro = loadtransfer.wheel_loads_all_N(p, v, kappa, grade, ax)
    axle = loadtransfer.limiting_axle(p, kappa, grade)
    import pandas as pd

    return pd.DataFrame({"fz_front_inner_N": fi, "fz_front_outer_N": fo, "fz_rear_inner_N": ri,
                         "fz_rear_outer_N": ro, "limiting_axle": np.asarray(axle, dtype=float)},
                        index=channels_df.index)


def load_transfer_kpis(channels_df: pd.DataFrame) -> dict:
    """Time and distance with an inner wheel lifted, and time at the corner limit by the axle that sets it."""
    t = channels_df["t_s"].to_numpy(dtype=float)
    s = channels_df["s_m"].to_numpy(dtype=float)
    dt, ds = np.diff(t), np.diff(s)
    w_t = np.concatenate(([0.0], dt)) * 0.5 + np.concatenate((dt, [0.0])) * 0.5
    w_s = np.concatenate(([0.0], ds)) * 0.5 + np.concatenate((ds, [0.0])) * 0.5
    loads = channels_df[list(LOAD_TRANSFER_CHANNELS[:4])].to_numpy(dtype=float)
    lifted = np.any(loads <= 0.0, axis=1)
    v = channels_df["v_mps"].to_numpy(dtype=float)
    at_limit = (channels_df["curvature_1pm"].to_numpy() != 0.0) & (
        v >= channels_df["v_limit_mps"].to_numpy(dtype=float) * (1.0 - LT_AT_LIMIT_REL))
    axle = channels_df["limiting_axle"].to_numpy()
    return {"time_inner_wheel_lifted_s": float(w_t[lifted].sum()),
            "distance_inner_wheel_lifted_m": float(w_s[lifted].sum()),
            "time_front_limited_s": float(w_t[at_limit & (axle == 1.0)].sum()),
            "time_rear_limited_s": float(w_t[at_limit & (axle == 2.0)].sum())}
