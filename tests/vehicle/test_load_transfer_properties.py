"""Properties of the load-transfer model (hypothesis): a higher CG is never faster on the skid pad, a wider track
never slower.

Two levels.  The model: the steady skid-pad speed (the lateral corner limit, or below it the speed where the
driven axle's remaining grip just covers drag and rolling resistance, a_t(v) = 0) is monotone to round-off.
The lap: the simulated closed lap (0.5 m mesh, midpoint steps in v^2) does not sit exactly at that steady speed
where the acceleration falls steeply with speed near the limit: it starts at the corner limit and its steps
run around the steady speed (up to ~0.4 % of the lap on the bundled skid pad).  That distance from the steady
lap 2 pi R / v is the discretisation's real tolerance: the lap time is monotone within it."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import qsslap
from qsslap.simulation.events import default_track, run_event
from qsslap_vehicle import envelope
from qsslap_vehicle import loadtransfer as lt
from tests.helpers import ROOT

CAR = qsslap.load_vehicle(ROOT / "vehicles" / "rs8_load_transfer.toml")
SKIDPAD = default_track("skidpad")
RADIUS_M = 9.125  #: the bundled skid pad's centre-line radius
KAPPA = 1 / RADIUS_M


def steady_speed(car):
    """The steady skid-pad speed [m/s]: the corner limit, or the root of a_t(v) = 0 below it (bisection)."""
    p = car.params()
    lo, hi = 0.5, float(envelope.corner_speed_limit_mps(p, KAPPA, 0.0))
    if lt.traction_fixed_point_mps2(p, hi * (1 - 1e-12), KAPPA, 0.0) > 0.0:
        return hi
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lt.traction_fixed_point_mps2(p, mid, KAPPA, 0.0) > 0.0 else (lo, mid)
    return lo


def lap(car):
    """(simulated skid-pad time, its distance from the steady lap 2 pi R / v_steady) [s]."""
    t = run_event("skidpad", car, SKIDPAD).kpis["time_s"]
    return t, abs(t - 2 * math.pi * RADIUS_M / steady_speed(car))


@settings(max_examples=30)
@given(h=st.floats(0.0, 0.6), dh=st.floats(1e-4, 0.3), lltd=st.floats(0.3, 0.7))
def test_a_higher_cg_is_never_faster_on_the_skid_pad(h, dh, lltd):
    low = CAR.replace({"chassis.cg_height_m": h, "chassis.lltd_front": lltd})
    high = CAR.replace({"chassis.cg_height_m": h + dh, "chassis.lltd_front": lltd})
    assert steady_speed(high) <= steady_speed(low) * (1 + 1e-12)
    (t_low, e_low), (t_high, e_high) = lap(low), lap(high)
    assert t_high >= t_low - e_low - e_high - 1e-12


@settings(max_examples=30)
@given(t=st.floats(1.0, 1.6), dt=st.floats(1e-4, 0.3), front=st.booleans(), h=st.floats(0.2, 0.5))
def test_a_wider_track_is_never_slower_on_the_skid_pad(t, dt, front, h):
    key = "chassis.track_front_m" if front else "chassis.track_rear_m"
    narrow = CAR.replace({key: t, "chassis.cg_height_m": h})
    wide = CAR.replace({key: t + dt, "chassis.cg_height_m": h})
    assert steady_speed(wide) >= steady_speed(narrow) * (1 - 1e-12)
    (t_n, e_n), (t_w, e_w) = lap(narrow), lap(wide)
    assert t_w <= t_n + e_n + e_w + 1e-12


@pytest.mark.parametrize("key, value", [("chassis.cg_height_m", 0.5), ("chassis.track_rear_m", 1.0)])
def test_the_properties_are_not_empty(key, value):
    """The skid pad moves with both, by more than the discretisation's tolerance (so the properties can fail)."""
    (t0, e0), (t1, e1) = lap(CAR), lap(CAR.replace({key: value}))
    assert t1 - t0 > e0 + e1 + 1e-3
