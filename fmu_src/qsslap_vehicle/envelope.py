"""The vehicle's performance envelope: what the master asks of the vehicle.

The capability interface (also the FMU's queries):

* :func:`corner_speed_limit_mps` - the highest steady speed on a curvature;
* :func:`accel_available_mps2` - full-throttle acceleration at (speed, curvature);
* :func:`decel_available_mps2` - full-braking deceleration at (speed, curvature), positive;
* :func:`operating_point` - gear, engine speed, torque, power, fuel rate and grip used for a
  demanded acceleration (an :class:`OperatingPoint`).

One longitudinal force balance serves the envelope, the vehicle KPIs and the time domain
(:mod:`.timedomain`): :func:`drive_force_N` (throttle x engine force, capped by traction),
:func:`brake_force_N` (brake x braking limit) and :func:`longitudinal_accel_mps2`
((drive - brake - resistance) / m); full-throttle acceleration and full-braking deceleration are
its two extremes.

Curvature is signed (left positive) [1/m]; only its magnitude matters here.  Grade [rad] is
positive uphill.  All functions take scalars or numpy arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import loadtransfer
from ._jit import cos, kernel, select, sin
from .aero import downforce_per_speed2_kgpm, drag_force_N
from .params import G_MPS2
from .powertrain import engine_force_N, engine_speed_radps, gear_index, overall_ratio, power_limited_force_N
from .tyre import braking_limit_N, lateral_limit_mps2, mu_long, normal_load_N, rolling_resistance_N, traction_limit_N


@kernel
def corner_speed_limit_mps(p, curvature_1pm, grade_rad):
    """Highest speed [m/s] at which the tyres hold the curvature: m v^2 |k| = mu_lat(Fz) Fz.

    With Fz = m g cos(grade) + k_a v^2 and mu_lat linear in Fz this is a quadratic in v^2,
    solved exactly (without load sensitivity it reduces to
    v = sqrt(mu g R / (1 - mu k_a R / m))).  Capped at the top speed, also on straights and
    where downforce outgrows the lateral demand (no root).  The load-transfer model: the smaller of
    its axles' closed forms (:func:`.loadtransfer.corner_speed_limit_mps`).
    """
    if p.load_transfer:
        return loadtransfer.corner_speed_limit_mps(p, curvature_1pm, grade_rad)
    kappa = np.abs(curvature_1pm)
    ka = downforce_per_speed2_kgpm(p)
    f0 = p.mass_kg * G_MPS2 * cos(grade_rad)
    b = p.load_sensitivity_lat_per_kgf / (4.0 * G_MPS2)
    a = p.mu_lat + 0.25 * p.load_sensitivity_lat_per_kgf * p.reference_mass_lat_kg
    # (a - b Fz) Fz - m kappa u = 0 with Fz = f0 + ka u  ->  c2 u^2 + c1 u + c0 = 0
    c2 = b * ka * ka
    c1 = 2.0 * b * ka * f0 - a * ka + p.mass_kg * kappa
    c0 = f0 * (b * f0 - a)
    disc = c1 * c1 - 4.0 * c2 * c0
    den = c1 + np.sqrt(np.maximum(disc, 0.0))
    ok = (disc >= 0.0) & (den > 0.0) & (c0 < 0.0)
    u = select(ok, -2.0 * c0 / select(ok, den, 1.0), np.inf)
    return np.minimum(np.sqrt(u), p.top_speed_mps)


@kernel
def resistance_N(p, v_mps, grade_rad):
    """Drag + rolling resistance + grade force [N] at speed ``v_mps``."""
    fz = normal_load_N(p, v_mps, grade_rad)
    return (drag_force_N(p, v_mps) + rolling_resistance_N(p, fz)
            + p.mass_kg * G_MPS2 * sin(grade_rad))


@kernel
def drive_force_N(p, v_mps, curvature_1pm, grade_rad, throttle):
    """Driving force at the wheels [N]: throttle x full-throttle engine force, capped by the traction limit."""
    return np.minimum(throttle * engine_force_N(p, v_mps), traction_limit_N(p, v_mps, curvature_1pm, grade_rad))


@kernel
def brake_force_N(p, v_mps, curvature_1pm, grade_rad, brake):
    """Braking force of the tyres [N]: brake x the braking limit (friction ellipse)."""
    return brake * braking_limit_N(p, v_mps, curvature_1pm, grade_rad)


@kernel
def longitudinal_accel_mps2(p, drive_N, brake_N, resistance_force_N):
    """The longitudinal force balance: (drive - brake - resistance) / m [m/s^2]."""
    return (drive_N - brake_N - resistance_force_N) / p.mass_kg


@kernel
def accel_available_mps2(p, v_mps, curvature_1pm, grade_rad):
    """Full-throttle acceleration [m/s^2]: (min(engine force, traction limit) - resistance) / m (the
    load-transfer model: :func:`.loadtransfer.accel_available_mps2`, the same where the engine limits)."""
    if p.load_transfer:
        return loadtransfer.accel_available_mps2(p, v_mps, curvature_1pm, grade_rad, engine_force_N(p, v_mps),
                                                 resistance_N(p, v_mps, grade_rad))
    return longitudinal_accel_mps2(p, drive_force_N(p, v_mps, curvature_1pm, grade_rad, 1.0), 0.0,
                                   resistance_N(p, v_mps, grade_rad))


@kernel
def decel_available_mps2(p, v_mps, curvature_1pm, grade_rad):
    """Full-braking deceleration [m/s^2], positive: (braking limit + resistance) / m."""
    if p.load_transfer:
        return loadtransfer.decel_available_mps2(p, v_mps, curvature_1pm, grade_rad, resistance_N(p, v_mps, grade_rad))
    return -longitudinal_accel_mps2(p, 0.0, brake_force_N(p, v_mps, curvature_1pm, grade_rad, 1.0),
                                    resistance_N(p, v_mps, grade_rad))


@kernel
def decel_nonnegative(p, curvature_1pm, grade_rad):
    """True where :func:`decel_available_mps2` is sure to be finite and >= 0 (or -0.0) at every
    speed in [0, 1e40] m/s on this curvature and grade: a positive mass, non-negative drag,
    downforce (CL >= 0: the normal load stays >= 0) and rolling resistance, a grade in
    [0, 1.5] rad (uphill or flat: cos >= 0, sin >= 0), and every value the braking force and the
    resistance use below 1e6 in magnitude (the mass above 1e-6), so that nothing overflows.
    Then the braking limit (max(mu, 0) Fz f, f in [0, 1]) and the resistance are both >= 0.
    False says nothing.  The backward pass skips the steps this makes sure it does not lower."""
    big = 1e6
    return (1e-6 < p.mass_kg < big and 0.0 <= p.drag_coefficient < big and 0.0 <= p.lift_coefficient < big
            and 0.0 <= p.frontal_area_m2 < big and 0.0 <= p.air_density_kgpm3 < big
            and 0.0 <= p.rolling_resistance_coefficient < big and abs(p.mu_long) < big and abs(p.mu_lat) < big
            and abs(p.load_sensitivity_long_per_kgf) < big and abs(p.load_sensitivity_lat_per_kgf) < big
            and abs(p.reference_mass_long_kg) < big and abs(p.reference_mass_lat_kg) < big
            and abs(curvature_1pm) < big and 0.0 <= grade_rad <= 1.5)


class OperatingPoint(NamedTuple):
    """What :func:`operating_point` returns (a tuple: positional unpacking works too)."""

    gear: object  #: engaged gear, 1 = first
    engine_speed_radps: object
    torque_Nm: object  #: delivered for the demanded acceleration (0 when braking)
    power_W: object  #: engine power delivered
    fuel_rate_kgps: object
    throttle: object  #: delivered over full-throttle torque [0..1]
    brake: object  #: braking force over the braking limit [0..1]
    traction_limited: object  #: 1.0 where the tyres cap full throttle and the demand reaches that cap
    grip_used: object  #: combined friction use


@kernel
def operating_point(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """The vehicle's state when it runs at ``v_mps`` on ``curvature_1pm`` with acceleration ``ax_mps2``.

    Returns an :class:`OperatingPoint`
    ``(gear, engine_speed_radps, torque_Nm, power_W, fuel_rate_kgps, throttle, brake,
    traction_limited, grip_used)``:
    gear is 1-based; torque and power are what the engine delivers for the demanded
    acceleration (0 when the brakes work); throttle is that torque over the full-throttle
    torque [0..1]; brake is the braking force over the braking limit [0..1];
    traction_limited is 1.0 where the tyres, not the engine, cap full throttle and the demand
    reaches that cap; grip_used is the combined friction use sqrt((Fx/Fx_max)^2 + (ay/ay_max)^2).
    The powertrain half is :func:`powertrain_state`, the driver's and the tyres' half
    :func:`control_state` (callers that need only one half ask only it).
    """
    gear, omega, torque, power, fuel_rate = powertrain_state(p, v_mps, grade_rad, ax_mps2)
    throttle, brake, limited, grip = control_state(p, v_mps, curvature_1pm, grade_rad, ax_mps2)
    return OperatingPoint(gear, omega, torque, power, fuel_rate, throttle, brake, limited, grip)


@kernel
def wheel_forces_N(p, v_mps, grade_rad, ax_mps2):
    """``(f_wheel, f_drive)`` [N] for a demanded acceleration: the force the tyres put down
    (m a + resistance) and the part the engine delivers (>= 0, within the power cap)."""
    f_wheel = p.mass_kg * ax_mps2 + resistance_N(p, v_mps, grade_rad)  # force the tyres put down
    # the power cap holds at the node (inf for a car without one)
    f_drive = np.minimum(np.maximum(f_wheel, 0.0), power_limited_force_N(p, v_mps))
    return f_wheel, f_drive


@kernel
def powertrain_state(p, v_mps, grade_rad, ax_mps2):
    """``(gear, engine_speed_radps, torque_Nm, power_W, fuel_rate_kgps)`` of :func:`operating_point`
    (no curvature: the powertrain does not see it)."""
    g = gear_index(p, v_mps)
    omega = engine_speed_radps(p, v_mps, g)
    f_wheel, f_drive = wheel_forces_N(p, v_mps, grade_rad, ax_mps2)
    ratio = overall_ratio(p, g)
    torque = f_drive * p.tyre_radius_m / (ratio * p.drivetrain_efficiency)
    power = f_drive * v_mps / p.drivetrain_efficiency
    fuel_rate = power / (p.fuel_energy_density_Jpkg * p.thermal_efficiency) * (1.0 - p.electric)
    return g + 1, omega, torque, power, fuel_rate


@kernel
def control_state(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """``(throttle, brake, traction_limited, grip_used)`` of :func:`operating_point`:
    :func:`pedal_state` and :func:`grip_used`."""
    throttle, brake, limited = pedal_state(p, v_mps, curvature_1pm, grade_rad, ax_mps2)
    return throttle, brake, limited, grip_used(p, v_mps, curvature_1pm, grade_rad, ax_mps2)


@kernel
def pedal_state(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """``(throttle, brake, traction_limited)`` of :func:`operating_point`."""
    f_wheel, f_drive = wheel_forces_N(p, v_mps, grade_rad, ax_mps2)
    f_brake = np.maximum(-f_wheel, 0.0)
    full = engine_force_N(p, v_mps)
    throttle = np.minimum(f_drive / np.maximum(full, 1e-300), 1.0)
    fx_trac = traction_limit_N(p, v_mps, curvature_1pm, grade_rad)
    fx_brake = braking_limit_N(p, v_mps, curvature_1pm, grade_rad)
    brake = np.minimum(f_brake / np.maximum(fx_brake, 1e-300), 1.0)
    limited = select((fx_trac < full) & (f_drive >= fx_trac * (1.0 - 1e-9)) & (f_drive > 0.0), 1.0, 0.0)
    return throttle, brake, limited


@kernel
def grip_used(p, v_mps, curvature_1pm, grade_rad, ax_mps2):
    """``grip_used`` of :func:`operating_point`: the combined friction use (the load-transfer model: of
    its more used axle, :func:`.loadtransfer.grip_used`)."""
    f_wheel, _ = wheel_forces_N(p, v_mps, grade_rad, ax_mps2)
    if p.load_transfer:
        return loadtransfer.grip_used(p, v_mps, curvature_1pm, grade_rad, ax_mps2, f_wheel)
    fz = normal_load_N(p, v_mps, grade_rad)
    fx_max = np.maximum(mu_long(p, fz), 0.0) * fz * select(f_wheel > 0.0, p.driven_weight_fraction, 1.0)
    ay = v_mps * v_mps * np.abs(curvature_1pm)
    ay_max = lateral_limit_mps2(p, v_mps, grade_rad)
    fx_ratio = np.abs(f_wheel) / np.maximum(fx_max, 1e-300)
    ay_ratio = ay / np.maximum(ay_max, 1e-300)
    return np.sqrt(fx_ratio * fx_ratio + ay_ratio * ay_ratio)
