"""The vehicle in the time domain: speed and distance integrated from throttle, brake, curvature and grade.

The same longitudinal force balance as the envelope (:func:`.envelope.drive_force_N`,
:func:`.envelope.brake_force_N`, :func:`.envelope.longitudinal_accel_mps2`), with the inputs a
driver gives: throttle and brake in [0, 1] (clipped), the path's curvature (friction ellipse)
and the road grade.  The rev limiter holds the top speed (``p.top_speed_mps``: the
rev-limited speed in top gear unless stored): at or above it the drive force is cut to what
holds the speed, and an integration step that would pass it ends at it.  The car does not roll
backwards: at rest the acceleration is not negative.

Scalars only (one car, one instant); compiled by numba like the envelope where it is installed.
"""

from __future__ import annotations

from typing import NamedTuple

from ._jit import kernel
from .envelope import (
    accel_available_mps2,
    brake_force_N,
    corner_speed_limit_mps,
    decel_available_mps2,
    drive_force_N,
    longitudinal_accel_mps2,
    operating_point,
    resistance_N,
)


@kernel
def wheel_forces_N(p, v_mps, curvature_1pm, grade_rad, throttle, brake):
    """(drive, brake, resistance) [N] at ``v_mps`` for the driver's ``throttle`` and ``brake``
    (clipped to [0, 1]); at or above the top speed the drive force holds the speed at most."""
    throttle = min(max(throttle, 0.0), 1.0)
    brake = min(max(brake, 0.0), 1.0)
    drive = drive_force_N(p, v_mps, curvature_1pm, grade_rad, throttle)
    braking = brake_force_N(p, v_mps, curvature_1pm, grade_rad, brake)
    resist = resistance_N(p, v_mps, grade_rad)
    if v_mps >= p.top_speed_mps:  # the rev limiter
        drive = min(drive, max(braking + resist, 0.0))
    return drive, braking, resist


@kernel
def accel_mps2(p, v_mps, curvature_1pm, grade_rad, throttle, brake):
    """Longitudinal acceleration [m/s^2] (not below 0 at rest)."""
    drive, braking, resist = wheel_forces_N(p, v_mps, curvature_1pm, grade_rad, throttle, brake)
    a = longitudinal_accel_mps2(p, drive, braking, resist)
    if v_mps <= 0.0 and a < 0.0:
        return 0.0
    return a


@kernel
def rk4_step(p, v_mps, s_m, h_s, n, curvature_1pm, grade_rad, throttle, brake):
    """(speed, distance) after ``n`` classical Runge-Kutta sub-steps of ``h_s`` with the inputs held."""
    top = p.top_speed_mps
    v, s = v_mps, s_m
    for _ in range(n):
        a1 = accel_mps2(p, v, curvature_1pm, grade_rad, throttle, brake)
        v2 = max(v + 0.5 * h_s * a1, 0.0)
        a2 = accel_mps2(p, v2, curvature_1pm, grade_rad, throttle, brake)
        v3 = max(v + 0.5 * h_s * a2, 0.0)
        a3 = accel_mps2(p, v3, curvature_1pm, grade_rad, throttle, brake)
        v4 = max(v + h_s * a3, 0.0)
        a4 = accel_mps2(p, v4, curvature_1pm, grade_rad, throttle, brake)
        s += h_s * (v + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
        v_new = max(v + h_s * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0, 0.0)
        if v <= top < v_new:  # the rev limiter: the step ends at the top speed
            v_new = top
        v = v_new
    return v, s


class DriveState(NamedTuple):
    """The car's outputs at one instant of the time domain (see :func:`drive_state`)."""

    accel_mps2: float
    drive_force_N: float
    brake_force_N: float
    resistance_N: float
    gear: int
    engine_speed_radps: float
    torque_Nm: float
    power_W: float
    fuel_rate_kgps: float
    grip_used: float
    corner_speed_limit_mps: float
    accel_available_mps2: float
    decel_available_mps2: float


#: DriveState's fields in the three groups computed apart (a host that reads one output pays for its group only)
DRIVE_GROUPS = {"forces": ("accel_mps2", "drive_force_N", "brake_force_N", "resistance_N"),
                "op": ("gear", "engine_speed_radps", "torque_Nm", "power_W", "fuel_rate_kgps", "grip_used"),
                "caps": ("corner_speed_limit_mps", "accel_available_mps2", "decel_available_mps2")}


def drive_forces(p, v_mps, curvature_1pm, grade_rad, throttle, brake):
    """(acceleration, drive, brake, resistance) of :class:`DriveState` at ``v_mps`` with the inputs as set."""
    drive, braking, resist = wheel_forces_N(p, v_mps, curvature_1pm, grade_rad, throttle, brake)
    a = longitudinal_accel_mps2(p, drive, braking, resist)  # accel_mps2 from the same forces, computed once
    if v_mps <= 0.0 and a < 0.0:
        a = 0.0
    return float(a), float(drive), float(braking), float(resist)


def drive_operating_point(p, v_mps, curvature_1pm, grade_rad, a):
    """(gear, engine speed, torque, power, fuel rate, grip used) of :class:`DriveState` at acceleration ``a``."""
    op = operating_point(p, v_mps, curvature_1pm, grade_rad, a)
    return (int(op.gear), float(op.engine_speed_radps), float(op.torque_Nm), float(op.power_W),
            float(op.fuel_rate_kgps), float(op.grip_used))


def drive_capabilities(p, v_mps, curvature_1pm, grade_rad):
    """(corner limit, acceleration and deceleration available) of :class:`DriveState`."""
    return (float(corner_speed_limit_mps(p, curvature_1pm, grade_rad)),
            float(accel_available_mps2(p, v_mps, curvature_1pm, grade_rad)),
            float(decel_available_mps2(p, v_mps, curvature_1pm, grade_rad)))


def drive_state(p, v_mps, curvature_1pm, grade_rad, throttle, brake):
    """The time domain's outputs at speed ``v_mps`` with the inputs as they are now: the forces,
    the operating point at the resulting acceleration (gear, engine speed, torque, power, fuel
    rate, grip used) and the capabilities at this speed, curvature and grade."""
    forces = drive_forces(p, v_mps, curvature_1pm, grade_rad, throttle, brake)
    return DriveState(*forces, *drive_operating_point(p, v_mps, curvature_1pm, grade_rad, forces[0]),
                      *drive_capabilities(p, v_mps, curvature_1pm, grade_rad))


def time_to_distance_s(p, distance_m, v_start_mps=0.0, dt_s=1e-3, t_max_s=60.0):
    """Time [s] of a full-throttle run on a flat straight from ``v_start_mps`` to ``distance_m``
    (None if not reached within ``t_max_s``), interpolated within the last step."""
    t, v, s = 0.0, v_start_mps, 0.0
    while t < t_max_s:
        v, s_new = rk4_step(p, v, s, dt_s, 1, 0.0, 0.0, 1.0, 0.0)
        t += dt_s
        if s_new >= distance_m:
            return t - dt_s * (s_new - distance_m) / (s_new - s)
        s = s_new
    return None
