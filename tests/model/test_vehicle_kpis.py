"""Vehicle KPIs (qsslap.model.vehicle_kpis): closed forms, OptimumLap's stored KPIs, the paper's cars."""

from __future__ import annotations

import math

import pytest

import qsslap
from qsslap.model import vehicle_kpis as vk
from tests.helpers import ROOT, shared_path, synthetic_car

V100 = 100 / 3.6
F_ENGINE = 50.0 * 8.0 * 0.9 / 0.25  # synthetic car: constant torque, one gear of 2.0 x 4.0


def test_drag_limited_top_speed_is_the_root_of_force_balance():
    car = synthetic_car(**{"aero.drag_coefficient": 1.0, "tyre.rolling_resistance_coefficient": 0.02})
    expected = math.sqrt((F_ENGINE - 0.02 * 250 * 9.81) / (0.5 * 1.2 * 1.0))
    assert vk.top_speed_mps(car) == pytest.approx(expected, rel=1e-10)
    assert vk.top_speed_mps(car, rolling=False) == pytest.approx(math.sqrt(F_ENGINE / 0.6), rel=1e-10)
    v_rev = 20000 * math.pi / 30 * 0.25 / 8.0
    assert vk.top_speed_mps(car, rolling=False, aero=False) == pytest.approx(v_rev, rel=1e-12)
    assert vk.rev_limited_top_speed_mps(car) == pytest.approx(v_rev, rel=1e-12)


def test_exact_acceleration_and_braking_closed_form():
    car = synthetic_car()
    a = F_ENGINE / 250.0
    t100, t100m = vk.exact_acceleration(car)
    assert t100 == pytest.approx(V100 / a, rel=1e-6)
    assert t100m == pytest.approx(math.sqrt(200.0 / a), rel=1e-6)
    d = 1.4 * 9.81
    dist, t = vk.exact_braking(car)
    assert dist == pytest.approx(V100 ** 2 / (2 * d), rel=1e-6)
    assert t == pytest.approx(V100 / d, rel=1e-6)


def test_euler_kpis_follow_the_explicit_scheme():
    car = synthetic_car()
    d = 1.4 * 9.81
    v, n = V100, 0
    while v > 0:
        v -= d * 0.1 / v
        n += 1
    dist, _ = vk.euler_braking(car)
    assert dist == pytest.approx(n * 0.1, abs=1e-12)
    a = F_ENGINE / 250.0
    v, t, n, t100 = 1.0, 0.0, 0, None  # OptimumLap's start at 1 m/s
    while n < 1000:
        t += 0.1 / v
        v += a * 0.1 / v
        n += 1
        if t100 is None and v >= V100:
            t100 = t
    assert vk.euler_acceleration(car) == pytest.approx((t100, t), rel=1e-12)


def test_traction_limit_speed_and_force():
    car = synthetic_car(**{"engine.torque_Nm": [100.0, 0.0]})
    f_trac = 1.4 * 0.5 * 250 * 9.81
    rpm = 1000 + (1 - f_trac / (100 * 8 * 0.9 / 0.25)) * 19000
    v, f = vk.traction_limit(car)
    assert v == pytest.approx(rpm * math.pi / 30 * 0.25 / 8.0, rel=1e-9)
    assert f == pytest.approx(f_trac, rel=1e-12)
    v, f = vk.traction_limit(synthetic_car())  # engine never beats the tyres
    assert math.isnan(v) and math.isnan(f)


def test_optimumlap_stored_braking_kpis():
    veh = qsslap.load_vehicle(shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh"))
    dist, t = vk.euler_braking(veh)
    assert dist == pytest.approx(veh.stored["decelerationdistanceforspeed"], abs=1e-9)  # 264 steps
    assert t == pytest.approx(veh.stored["decelerationtimeforspeed"], rel=1e-3)
    exact, _ = vk.exact_braking(veh)
    assert exact == pytest.approx(26.175, abs=5e-3)  # MODEL.md: the exact integral is 26.18 m


@pytest.mark.xfail(reason="OptimumLap's stored acceleration KPIs (4.0665 s, 5.1661 s) are not reproduced: with the "
                          "file's torque table (4 N.m below 5000 rpm) our Euler run takes ~11 s; its launch model "
                          "is unknown", strict=False)
def test_optimumlap_stored_acceleration_kpis():
    veh = qsslap.load_vehicle(shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh"))
    t100, t100m = vk.euler_acceleration(veh)
    assert t100 == pytest.approx(veh.stored["accelerationtimetospeed"], rel=1e-3)
    assert t100m == pytest.approx(veh.stored["accelerationtimefordistance"], rel=1e-3)


def test_rs8_table3_order_and_shift_speeds():
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    tops = vk.top_speeds_by_resistance_mps(car)
    order = ["none", "rolling", "aero", "rolling_aero_no_downforce", "rolling_aero"]
    assert all(tops[a] >= tops[b] for a, b in zip(order, order[1:]))
    assert tops["none"] * 3.6 == pytest.approx(133.08, abs=0.005)
    from qsslap_vehicle.powertrain import crossover_shift_speeds_mps

    assert vk.shift_speeds(car)["crossover"] == pytest.approx(list(crossover_shift_speeds_mps(car.params())))
    assert vk.shift_speeds(car)["stored"] is None
    k = vk.vehicle_kpis(car)
    assert k["drag_rolling_100kph_N"] > k["drag_100kph_N"]
