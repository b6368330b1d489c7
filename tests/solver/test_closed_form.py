"""Closed-form physics on a synthetic one-gear, constant-torque car: references from algebra, not the code."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import qsslap
from qsslap_vehicle import envelope
from tests.helpers import synthetic_car

G = 9.81


def tractive_force(car):
    v = car.values
    return (v["engine.torque_Nm"][0] * v["drivetrain.gear_ratios"][0] * v["drivetrain.final_drive_ratio"]
            * v["drivetrain.efficiency"] / v["tyre.radius_m"])


def test_top_speed_where_tractive_force_meets_resistance():
    car = synthetic_car(**{"aero.drag_coefficient": 0.8, "tyre.rolling_resistance_coefficient": 0.02,
                           "tyre.mu_long": 5.0, "engine.rev_limit_rpm": 60000.0, "engine.speed_rpm": [1.0, 60000.0]})
    p = car.params()
    f = tractive_force(car)
    half_rho_cda = 0.5 * 1.2 * 0.8 * 1.0
    v_top = math.sqrt((f - 0.02 * 250.0 * G) / half_rho_cda)
    assert abs(envelope.accel_available_mps2(p, v_top, 0.0, 0.0)) < 1e-9
    # the solver reaches it on a long straight, from rest
    res = qsslap.simulate(car, qsslap.Track("long", False, (qsslap.Segment(20000.0),)), ds=1.0)
    assert res.kpis["v_max_mps"] == pytest.approx(v_top, rel=1e-6)
    assert res.kpis["v_max_mps"] <= v_top * (1 + 1e-12)


def test_braking_distance_with_constant_deceleration():
    car = synthetic_car(**{"engine.torque_Nm": [1e-6, 1e-6], "tyre.rolling_resistance_coefficient": 0.015})
    p = car.params()
    d = (1.4 + 0.015) * G  # no aero: mu g + Crr g, constant
    assert envelope.decel_available_mps2(p, 20.0, 0.0, 0.0) == pytest.approx(d, rel=1e-12)
    v0 = 100 / 3.6
    x_brake = v0 * v0 / (2 * d)
    length = 60.0
    res = qsslap.simulate(car, qsslap.Track("stop", False, (qsslap.Segment(length),)), ds=0.1,
                          start_speed_mps=v0, end_speed_mps=0.0)
    ch = res.channels
    s, v = ch["s_m"].to_numpy(), ch["v_mps"].to_numpy()
    braking = s >= length - x_brake + 0.5  # past the node where coasting meets the braking curve
    np.testing.assert_allclose(v[braking], np.sqrt(2 * d * (length - s[braking])), rtol=1e-6, atol=1e-9)
    # braking from v0 takes v0^2 / (2 d): before that the car still coasts near v0
    assert v[s <= length - x_brake - 0.5].min() > v0 * 0.99


def skidpad_lap(car, radius=9.125):
    track = qsslap.Track("circle", True, (qsslap.Segment(2 * math.pi * radius, radius, 1),))
    return qsslap.simulate(car, track, ds=0.25)


def test_skidpad_no_aero_no_load_sensitivity():
    r = 9.125
    res = skidpad_lap(synthetic_car(), r)
    v = math.sqrt(1.5 * G * r)
    assert res.lap_time == pytest.approx(2 * math.pi * r / v, rel=1e-6)


def test_skidpad_with_downforce():
    r = 9.125
    car = synthetic_car(**{"aero.lift_coefficient": 3.0})
    k = 0.5 * 1.2 * 3.0 * 1.0
    v = math.sqrt(1.5 * G * r / (1 - 1.5 * k * r / 250.0))
    assert skidpad_lap(car, r).lap_time == pytest.approx(2 * math.pi * r / v, rel=1e-6)


def test_skidpad_with_drag_runs_at_the_traction_equilibrium():
    # with drag the car cannot sit at the lateral limit (no grip left to push against drag):
    # it runs where the friction ellipse leaves just enough longitudinal grip for the drag
    r = 9.125
    car = synthetic_car(**{"aero.lift_coefficient": 3.0, "aero.drag_coefficient": 1.0,
                           "tyre.rolling_resistance_coefficient": 0.015})
    k_l, k_d = 0.5 * 1.2 * 3.0, 0.5 * 1.2 * 1.0

    def surplus(v):
        fz = 250.0 * G + k_l * v * v
        ratio = (v * v / r) / (1.5 * fz / 250.0)
        return 1.4 * 0.5 * fz * math.sqrt(max(1 - ratio * ratio, 0.0)) - k_d * v * v - 0.015 * fz

    v_lim = math.sqrt(1.5 * G * r / (1 - 1.5 * k_l * r / 250.0))
    v = brentq(surplus, 1.0, v_lim * (1 - 1e-12), xtol=1e-14, rtol=1e-15)
    assert skidpad_lap(car, r).lap_time == pytest.approx(2 * math.pi * r / v, rel=1e-6)


@pytest.mark.parametrize("lift", [0.0, 3.0])
def test_skidpad_with_load_sensitivity(lift):
    r = 9.125
    s, m_ref = 0.006, 200.0
    car = synthetic_car(**{"aero.lift_coefficient": lift, "tyre.load_sensitivity_lat_per_kgf": s,
                           "tyre.reference_mass_lat_kg": m_ref})
    k = 0.5 * 1.2 * lift

    def balance(v):  # m v^2 / R - mu(Fz) Fz, OptimumLap's load sensitivity
        fz = 250.0 * G + k * v * v
        mu = 1.5 - s * (fz / (4 * G) - m_ref / 4)
        return 250.0 * v * v / r - mu * fz

    v = brentq(balance, 1.0, 60.0, xtol=1e-14, rtol=1e-15)
    assert skidpad_lap(car, r).lap_time == pytest.approx(2 * math.pi * r / v, rel=1e-6)


def test_standing_start_is_exact_for_constant_acceleration():
    # traction-limited with a flat torque far above the grip: a = mu_long w g exactly
    car = synthetic_car(**{"engine.torque_Nm": [500.0, 500.0]})
    a = 1.4 * 0.5 * G
    res = qsslap.simulate(car, qsslap.Track("accel", False, (qsslap.Segment(75.0),)), ds=0.5)
    assert res.lap_time == pytest.approx(math.sqrt(2 * 75.0 / a), rel=1e-9)
