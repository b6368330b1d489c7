"""The load-transfer vehicle model: its keys, the point mass left bit for bit, the degenerate case, the closed
forms (each asserted with its formula) and TUM laptime-simulation's own answers for the same car."""

from __future__ import annotations

import csv
import hashlib
import json
import math

import numpy as np
import pytest

import qsslap
from qsslap.simulation.events import EVENTS, run_event
from qsslap_vehicle import envelope
from qsslap_vehicle import loadtransfer as lt
from qsslap_vehicle.constants import G_MPS2
from qsslap_vehicle.errors import InputError
from tests.helpers import ROOT, shared_path, synthetic_car

BUNDLED = ("rs8", "rs9", "ev_example")
#: the point mass's KPIs and channels at commit 70c2cb3, before the load-transfer model existed
#: (each KPI as float.hex, the channels' sha256): the point mass must stay bit for bit
BASELINE = ROOT / "tests" / "vehicle" / "data" / "point_mass_baseline.json"


def _car(name):
    return qsslap.load_vehicle(ROOT / "vehicles" / f"{name}.toml")


def _digest(result):
    ch = result.channels
    h = hashlib.sha256()
    for c in sorted(ch.columns):
        h.update(c.encode())
        h.update(np.ascontiguousarray(ch[c].to_numpy(dtype=float)).tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------- the keys

def test_model_key_names_and_index():
    car = _car("rs8")
    assert car["model"] == 0.0
    lt_car = car.replace(model="load_transfer")
    assert lt_car["model"] == 1.0 and lt_car.params().load_transfer == 1.0
    assert car.replace({"model": 1.0})["model"] == 1.0
    with pytest.raises(InputError, match="model.*must be one of 'point_mass', 'load_transfer'"):
        car.replace(model="bicycle")
    with pytest.raises(InputError, match=r"model.*must be one of 0 = 'point_mass', 1 = 'load_transfer', got 0\.5"):
        car.replace(model=0.5)
    awd = lt_car.replace({"drivetrain.layout": "AWD"})
    assert awd["drivetrain.layout"] == 2.0 and awd.params().drive_layout == 2.0


@pytest.mark.parametrize("key, value", [("chassis.cg_height_m", 0.3), ("chassis.wheelbase_m", 1.6),
                                        ("chassis.front_weight_fraction", 0.45), ("chassis.track_front_m", 1.25),
                                        ("chassis.track_rear_m", 1.15), ("chassis.lltd_front", 0.4),
                                        ("aero.balance_front", 0.4), ("drivetrain.layout", "AWD"),
                                        ("brakes.bias_front", 0.6), ("tyre.ellipse_exponent", 2.2)])
def test_load_transfer_keys_refused_on_a_point_mass(key, value):
    with pytest.raises(InputError, match=f'{key}: applies only to model = "load_transfer"'):
        _car("rs8").replace({key: value})
    assert _car("rs8").replace({"model": "load_transfer", key: value})  # accepted with the model


def test_driven_weight_fraction_refused_on_a_load_transfer_car():
    car = _car("rs8").replace(model="load_transfer")
    with pytest.raises(InputError, match='drivetrain.driven_weight_fraction: applies only to model = "point_mass"'):
        car.replace({"drivetrain.driven_weight_fraction": 0.6})


def test_changing_the_model_resets_the_other_models_keys():
    pm = _car("rs8").replace({"drivetrain.driven_weight_fraction": 0.6})
    car = pm.replace(model="load_transfer")  # the point-mass-only key goes back to its default
    assert car["drivetrain.driven_weight_fraction"] == 0.5
    lt_car = car.replace({"chassis.cg_height_m": 0.3, "chassis.front_weight_fraction": 0.45})
    assert lt_car["chassis.lltd_front"] == 0.45  # follows the weight distribution where it did
    back = lt_car.replace(model="point_mass")
    assert back["chassis.cg_height_m"] == 0.0 and back["chassis.front_weight_fraction"] == 0.5


def test_a_load_transfer_file_must_give_its_geometry(tmp_path):
    text = (ROOT / "vehicles" / "rs8.toml").read_text()
    path = tmp_path / "car.toml"
    path.write_text(text.replace('name = "RS8"', 'name = "RS8"\nmodel = "load_transfer"'))
    with pytest.raises(InputError, match='chassis.wheelbase_m: required with model = "load_transfer"'):
        qsslap.load_vehicle(path)
    path.write_text(text.replace('name = "RS8"', 'name = "RS8"\nmodel = "load_transfer"') + (
        "\n[chassis]\nwheelbase_m = 1.55\nfront_weight_fraction = 0.5\ncg_height_m = 0.3\ntrack_front_m = 1.2\n"
        "track_rear_m = 1.2\n"))
    car = qsslap.load_vehicle(path)
    assert car["model"] == 1.0 and car["chassis.cg_height_m"] == 0.3 and car["chassis.lltd_front"] == 0.5


def test_the_load_transfer_keys_are_in_the_fmu_interface_table():
    from qsslap_vehicle import interface

    names = {name for name, _, _ in interface.scalar_names()}
    for key in ("model", "chassis.cg_height_m", "chassis.lltd_front", "aero.balance_front", "drivetrain.layout",
                "brakes.bias_front", "tyre.ellipse_exponent"):
        assert key in names and f"effective.{key}" in names


# ----------------------------------------------------------------------------- point mass and degenerate case

@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize("event", EVENTS)
def test_point_mass_unchanged_bit_for_bit_on_every_bundled_event(name, event):
    want = json.loads(BASELINE.read_text())[f"{name}/{event}"]
    r = run_event(event, _car(name))
    got = {k: float(v).hex() for k, v in sorted(r.kpis.items())
           if isinstance(v, (int, float)) and not isinstance(v, bool)}
    got = {k: v for k, v in got.items() if k in want["kpis"]}
    assert got == want["kpis"]
    assert _digest(r.result) == want["channels_sha256"]


@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize("event", EVENTS)
def test_degenerate_load_transfer_reproduces_the_point_mass_on_every_bundled_event(name, event):
    """h = 0, w_f = 0.5, beta = 0.5, RWD (the point mass's driven share 0.5), ideal braking, exponent 2."""
    pm = _car(name).replace({"drivetrain.driven_weight_fraction": 0.5})
    car = pm.replace({"model": "load_transfer", "chassis.cg_height_m": 0.0, "chassis.front_weight_fraction": 0.5,
                      "aero.balance_front": 0.5, "drivetrain.layout": "RWD", "brakes.bias_front": 0.0,
                      "tyre.ellipse_exponent": 2.0})
    a, b = run_event(event, pm), run_event(event, car)
    for k, v in a.kpis.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            assert b.kpis[k] == pytest.approx(v, rel=1e-12, abs=1e-12), k
    va, vb = a.result.channels["v_mps"].to_numpy(), b.result.channels["v_mps"].to_numpy()
    np.testing.assert_allclose(vb, va, rtol=1e-12, atol=0.0)


# ----------------------------------------------------------------------------- closed forms

def _lt(**changes):
    base = {"model": "load_transfer", "chassis.wheelbase_m": 1.6, "chassis.front_weight_fraction": 0.5,
            "chassis.cg_height_m": 0.3, "chassis.track_front_m": 1.2, "chassis.track_rear_m": 1.2}
    base.update(changes)
    return synthetic_car(**base)


@pytest.mark.parametrize("h", [0.0, 0.2, 0.35, 0.6, 1.0])  # 0.6 and 1.0 m: the inner wheels lift (mu > t / (2 h))
def test_corner_limit_without_load_sensitivity_is_sqrt_mu_g_over_kappa_whatever_the_cg_height(h):
    p = _lt(**{"chassis.cg_height_m": h}).params()
    for kappa in (1 / 9.125, 1 / 30.0):
        assert lt.corner_speed_limit_mps(p, kappa, 0.0) == pytest.approx(math.sqrt(1.5 * G_MPS2 / kappa), rel=1e-13)


def test_inner_wheel_lifts_at_g_t_over_2h_and_the_limit_follows_the_lifted_branch():
    """With load sensitivity s, reference mass M: the lifted axle's grip (A - B F0) F0, F0 = m g / 2 its load,
    A = mu + s M / 4, B = s / g: a_y = g (mu - s (m / 2 - M / 4)), above the lift a_y = g t / (2 h)."""
    m, mu, s, ref, h, t = 250.0, 1.5, 0.004, 200.0, 0.6, 1.2
    car = _lt(**{"tyre.load_sensitivity_lat_per_kgf": s, "tyre.reference_mass_lat_kg": ref,
                 "chassis.cg_height_m": h})
    p = car.params()
    ay_lift = G_MPS2 * t / (2 * h)
    ay = G_MPS2 * (mu - s * (m / 2 - ref / 4))
    assert ay > ay_lift
    kappa = 1 / 9.125
    assert lt.corner_speed_limit_mps(p, kappa, 0.0) == pytest.approx(math.sqrt(ay / kappa), rel=1e-12)
    # the inner wheel carries nothing at the limit, something just below the lift
    v_lift = math.sqrt(ay_lift / kappa)
    d_f, _ = lt.lateral_transfer_N(p, v_lift * 0.999, kappa)
    inner, _ = lt.wheel_loads_N(m * G_MPS2 / 2, d_f)
    assert inner > 0.0
    d_f, _ = lt.lateral_transfer_N(p, v_lift * 1.001, kappa)
    assert lt.wheel_loads_N(m * G_MPS2 / 2, d_f)[0] == 0.0


def test_linear_sensitivity_circle_has_its_closed_form_root():
    """No lift, no aero, w = lambda = 0.5, t_f = t_r = t: each axle's grip A F0 - B (F0^2 / 2 + 2 D^2) with
    F0 = m g / 2, D = m a_y h / (2 t); equal to m a_y / 2: 2 B c^2 a_y^2 + (m / 2) a_y - (A F0 - B F0^2 / 2) = 0,
    c = m h / (2 t)."""
    m, mu, s, ref, h, t = 250.0, 1.5, 0.006, 250.0, 0.3, 1.2
    p = _lt(**{"tyre.load_sensitivity_lat_per_kgf": s, "tyre.reference_mass_lat_kg": ref}).params()
    big_a, big_b, f0, c = mu + s * ref / 4, s / G_MPS2, m * G_MPS2 / 2, m * h / (2 * t)
    qa, qb, qc = 2 * big_b * c * c, m / 2, -(big_a * f0 - big_b * f0 * f0 / 2)
    ay = (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    assert ay < G_MPS2 * t / (2 * h)  # no lift
    kappa = 1 / 15.0
    assert lt.corner_speed_limit_mps(p, kappa, 0.0) == pytest.approx(math.sqrt(ay / kappa), rel=1e-12)


def _launch_car(**changes):
    return _lt(**{"scaling.power_factor": 100.0, "tyre.mu_long": 1.5, **changes})


@pytest.mark.parametrize("wf, h, l", [(0.5, 0.3, 1.6), (0.45, 0.35, 1.55), (0.4, 0.2, 2.0)])
def test_rear_drive_launch_reaches_mu_rear_share_g_over_one_minus_mu_h_over_l(wf, h, l):
    car = _launch_car(**{"chassis.front_weight_fraction": wf, "chassis.cg_height_m": h, "chassis.wheelbase_m": l})
    mu = 1.5
    want = mu * (1 - wf) * G_MPS2 / (1 - mu * h / l)
    assert envelope.accel_available_mps2(car.params(), 0.1, 0.0, 0.0) == pytest.approx(want, rel=1e-13)


def test_front_drive_launch_reaches_mu_front_share_g_over_one_plus_mu_h_over_l():
    car = _launch_car(**{"chassis.front_weight_fraction": 0.6, "drivetrain.layout": "FWD"})
    want = 1.5 * 0.6 * G_MPS2 / (1 + 1.5 * 0.3 / 1.6)
    assert envelope.accel_available_mps2(car.params(), 0.1, 0.0, 0.0) == pytest.approx(want, rel=1e-13)


@pytest.mark.parametrize("h", [0.0, 0.3, 0.5])
def test_ideal_braking_reaches_mu_g(h):
    car = _launch_car(**{"chassis.cg_height_m": h, "chassis.front_weight_fraction": 0.45})
    assert envelope.decel_available_mps2(car.params(), 0.1, 0.0, 0.0) == pytest.approx(1.5 * G_MPS2, rel=1e-13)


@pytest.mark.parametrize("bias", [0.5, 0.65, 0.9])
def test_fixed_brake_bias_locks_the_first_axle(bias):
    """Front locks first: b m d = mu (w m g + m d h / l) -> d = mu w g / (b - mu h / l); rear:
    (1 - b) m d = mu ((1 - w) m g - m d h / l) -> d = mu (1 - w) g / (1 - b + mu h / l); the smaller."""
    w, h, l, mu = 0.45, 0.3, 1.6, 1.5
    car = _launch_car(**{"chassis.front_weight_fraction": w, "brakes.bias_front": bias})
    front = mu * w * G_MPS2 / (bias - mu * h / l) if bias > mu * h / l else math.inf
    rear = mu * (1 - w) * G_MPS2 / (1 - bias + mu * h / l)
    assert envelope.decel_available_mps2(car.params(), 0.1, 0.0, 0.0) == pytest.approx(min(front, rear), rel=1e-13)


# ----------------------------------------------------------------------------- TUM laptime-simulation (car A)

def tum_car_a():
    """TUM's car A (../shared/reference/tum/carA.md) in our keys; the engine is ours (RS8's), only tyre-limited
    values are compared to TUM's exactly."""
    return _car("rs8").replace({
        "model": "load_transfer", "aero.drag_coefficient": 2.54 / 1.134, "aero.lift_coefficient": 3.42 / 1.134,
        "aero.frontal_area_m2": 1.134, "aero.air_density_kgpm3": 1.1035, "tyre.rolling_resistance_coefficient": 0.015,
        "tyre.mu_long": 1.75, "tyre.mu_lat": 1.75,
        "tyre.load_sensitivity_long_per_kgf": 0.000612 * G_MPS2, "tyre.load_sensitivity_lat_per_kgf": 0.000612 * G_MPS2,
        "tyre.reference_mass_long_kg": 4 * 625.0 / G_MPS2, "tyre.reference_mass_lat_kg": 4 * 625.0 / G_MPS2,
        "chassis.wheelbase_m": 1.55, "chassis.front_weight_fraction": 0.5, "chassis.cg_height_m": 0.3,
        "chassis.track_front_m": 1.2, "chassis.track_rear_m": 1.2, "chassis.lltd_front": 0.5,
        "aero.balance_front": 0.5, "drivetrain.layout": "RWD", "brakes.bias_front": 0.0,
        "tyre.ellipse_exponent": 2.0})


def _rows(name):
    with shared_path("reference", "tum", name).open() as f:
        return list(csv.DictReader(f))


def test_lateral_only_corner_limit_equals_tums_to_1e6():
    p = tum_car_a().params()._replace(top_speed_mps=math.inf)
    rows = [r for r in _rows("tum_carA_corner_detail.csv") if float(r["curvature_1pm"]) > 0.0]
    assert len(rows) == 6
    for r in rows:
        got = lt.corner_speed_limit_mps(p, float(r["curvature_1pm"]), 0.0)
        assert got == pytest.approx(float(r["v_lateral_only_fine_mps"]), rel=1e-6), r["curvature_label"]


def test_drag_test_corner_speed_equals_tums_to_1e6():
    """TUM's corner speed: the driven axle's Fx left by the lateral demand covers drag and rolling at a_x = 0,
    i.e. our traction fixed point a_t(v) = 0 (the speed the forward pass settles at in a steady corner)."""
    p = tum_car_a().params()
    for r in _rows("tum_carA_corner_detail.csv"):
        kappa = float(r["curvature_1pm"])
        lo, hi = 1.0, float(r["v_lateral_only_fine_mps"]) if kappa > 0 else 80.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if lt.traction_fixed_point_mps2(p, mid, kappa, 0.0) > 0.0 else (lo, mid)
        assert lo == pytest.approx(float(r["v_corner_fine_mps"]), rel=1e-6), r["curvature_label"]


def test_tyre_limited_acceleration_rows_equal_tums_to_1e6():
    p = tum_car_a().params()
    rows = [r for r in _rows("tum_carA_limits_detail.csv") if r["limiter"] == "tyre" and r["above_v_corner"] == "0"]
    assert len(rows) >= 15
    for r in rows:
        v, kappa = float(r["v_mps"]), float(r["curvature_1pm"])
        got = lt.traction_fixed_point_mps2(p, v, kappa, 0.0)
        assert got == pytest.approx(float(r["ax_max_no_cap_mps2"]), rel=1e-6, abs=1e-9), (v, kappa)


def test_braking_rows_equal_tums_to_1e6_or_tums_iteration_is_in_a_two_cycle():
    """Ideal braking without TUM's weak-side rule (ax_min_none).  Where the rear axle's ellipse is steep,
    phi(d) = (B(-d) + R) / m falls faster than 1:1 and TUM's plain iteration d <- phi(d) (500 steps from 0)
    ends in a 2-cycle instead of the fixed point: there phi(phi(d_TUM)) = d_TUM; ours is the fixed point."""
    p = tum_car_a().params()
    rows = [r for r in _rows("tum_carA_limits_detail.csv") if r["above_v_corner"] == "0"]
    same = cycle = 0
    for r in rows:
        v, kappa, want = float(r["v_mps"]), float(r["curvature_1pm"]), -float(r["ax_min_none_mps2"])
        got = envelope.decel_available_mps2(p, v, kappa, 0.0)
        res = lt._resistance_N(p, v, 0.0)

        def phi(d, v=v, kappa=kappa, res=res):
            return (lt.braking_at_N(p, v, kappa, 0.0, -d) + res) / p.mass_kg

        assert phi(got) == pytest.approx(got, rel=1e-12)  # ours is a fixed point
        if got == pytest.approx(want, rel=1e-6):
            same += 1
        else:
            assert phi(phi(want)) == pytest.approx(want, rel=1e-5), (v, kappa)
            assert abs(phi(want) - want) > 0.1
            cycle += 1
    assert same >= 40 and cycle <= 6
