"""Engine, gearbox and final drive: gear choice, engine speed, torque and tractive force.

Gears are chosen by speed: gear n+1 from the n-th up-shift speed on (same thresholds up and
down, instantaneous shifts).  The up-shift speeds default to the tractive-force crossover of
adjacent gears, capped at the rev limit (:func:`crossover_shift_speeds_mps`).
"""

from __future__ import annotations

import numpy as np

from ._jit import interp, kernel


@kernel
def gear_index(p, v_mps):
    """0-based gear engaged at speed ``v_mps`` [m/s] (0 = first gear)."""
    return np.searchsorted(p.shift_speeds_mps, v_mps, side="right")


@kernel
def overall_ratio(p, gear_idx):
    """Overall ratio gearbox x final drive [-] in gear ``gear_idx`` (0-based)."""
    return p.gear_ratios[gear_idx] * p.final_drive_ratio


@kernel
def engine_speed_radps(p, v_mps, gear_idx):
    """Engine speed [rad/s] at road speed ``v_mps`` in gear ``gear_idx``, capped at the rev limit."""
    return np.minimum(v_mps * overall_ratio(p, gear_idx) / p.tyre_radius_m, p.rev_limit_radps)


@kernel
def engine_torque_Nm(p, omega_radps):
    """Full-throttle engine torque [N.m] at ``omega_radps``: linear in the table, held outside it."""
    return interp(omega_radps, p.engine_speed_radps, p.engine_torque_Nm)


@kernel
def shaft_power_limit_W(p):
    """Cap on the engine/motor shaft power [W] (inf = none): the battery power cap x the motor
    and inverter efficiency for an electric car, the shaft power cap for a combustion engine."""
    return p.power_limit_W * (1.0 - p.electric + p.electric * p.motor_efficiency)


@kernel
def power_limited_force_N(p, v_mps):
    """Largest wheel force [N] the power cap allows at ``v_mps``: P_shaft x eta / v (inf = none)."""
    return shaft_power_limit_W(p) * p.drivetrain_efficiency / np.maximum(v_mps, 1e-9)


@kernel
def engine_force_in_gear_N(p, v_mps, gear_idx):
    """Full-throttle tractive force at the wheels [N] in gear ``gear_idx`` at ``v_mps`` (power cap applied)."""
    omega = engine_speed_radps(p, v_mps, gear_idx)
    return np.minimum(engine_torque_Nm(p, omega) * overall_ratio(p, gear_idx)
                      * p.drivetrain_efficiency / p.tyre_radius_m, power_limited_force_N(p, v_mps))


@kernel
def engine_force_N(p, v_mps):
    """Full-throttle tractive force at the wheels [N] in the gear engaged at ``v_mps``."""
    return engine_force_in_gear_N(p, v_mps, gear_index(p, v_mps))


def rev_limit_speed_mps(p, gear_idx):
    """Road speed [m/s] at which gear ``gear_idx`` reaches the rev limit."""
    return p.rev_limit_radps * p.tyre_radius_m / (p.gear_ratios[gear_idx] * p.final_drive_ratio)


def crossover_shift_speeds_mps(p):
    """Up-shift speeds [m/s]: where gear n+1's full-throttle wheel force first reaches gear n's.

    Exact for the piecewise-linear torque table: the force difference of two gears is linear
    in speed between the speeds at which either gear passes a table point or the rev limit,
    so the first sign change is found on those breakpoints and interpolated linearly.
    Where gear n stays stronger up to its rev limit, the shift is at the rev limit.
    ``p.shift_speeds_mps`` is not used.
    """
    n = len(p.gear_ratios)
    out = np.empty(max(n - 1, 0))
    for k in range(n - 1):
        v_rev = rev_limit_speed_mps(p, k)
        pts = [0.0, v_rev]
        for g in (k, k + 1):
            scale = p.tyre_radius_m / (p.gear_ratios[g] * p.final_drive_ratio)
            pts.extend(float(w) * scale for w in p.engine_speed_radps)
            pts.append(rev_limit_speed_mps(p, g))
        vs = np.unique(np.clip(np.asarray(pts), 0.0, v_rev))
        diff = np.array([float(engine_force_in_gear_N(p, v, k) - engine_force_in_gear_N(p, v, k + 1))
                         for v in vs])
        shift = v_rev
        below = np.nonzero(diff <= 0.0)[0]
        if len(below):
            j = below[0]
            shift = 0.0 if j == 0 else vs[j - 1] + (vs[j] - vs[j - 1]) * diff[j - 1] / (diff[j - 1] - diff[j])
        out[k] = shift
    return out
