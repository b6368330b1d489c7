"""The channel and KPI definitions of docs/results.md, as properties.

References from outside the KPI kernel: the tyre's friction ellipse (grip_used <= 1 is what a
quasi-steady profile can use), the longitudinal force balance m a + resistance of
qsslap_vehicle.envelope, the forward pass's midpoint step written out here, the steady skid pad
(a constant corner at its speed limit: part throttle, no braking) and a straight from rest
(full throttle).  Random vehicles: the bundled cars with mass, power, grip and downforce scaled.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import qsslap
from qsslap.solver import kpis as K
from qsslap_vehicle import envelope
from qsslap_vehicle.powertrain import engine_force_N
from tests.helpers import ROOT, shared_path

CARS = {name: qsslap.load_vehicle(ROOT / "vehicles" / f"{name}.toml") for name in ("rs8", "rs9", "ev_example")}
BUNDLED = {name: qsslap.load_track(ROOT / "tracks" / f"{name}.csv")
           for name in ("endurance", "autocross", "skidpad", "acceleration")}
OLTRA = ("FSAE Michigan Endurance 2014.OLTra", "FSAE Endurance Michigan 2012.OLTra")
SETTINGS = settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SHARES = ("time_braking_pct", "time_full_throttle_pct", "time_part_throttle_pct", "time_coasting_pct")


@st.composite
def vehicles(draw):
    car = CARS[draw(st.sampled_from(sorted(CARS)))]
    return car.replace({
        "mass_kg": car.params().mass_kg * draw(st.floats(0.8, 1.25)),
        "scaling.power_factor": draw(st.floats(0.5, 2.0)),
        "tyre.mu_long": car.params().mu_long * draw(st.floats(0.7, 1.3)),
        "tyre.mu_lat": car.params().mu_lat * draw(st.floats(0.7, 1.3)),
        "aero.lift_coefficient": car.params().lift_coefficient * draw(st.floats(0.0, 1.5)),
    })


def _oltra(name):
    return qsslap.load_track(shared_path("reference", "optimumlap", "raw", name))


def _steps(res):
    """Per step (the channel rows 0 ... n-2: each step's values sit at its start node)."""
    ch = res.channels
    return {c: ch[c].to_numpy()[:-1] for c in ch.columns}


def grip_excess(car, track, ds):
    """Largest excess of a step's grip use over 1."""
    grip = _steps(qsslap.simulate(car, track, ds=ds))["grip_used"]
    return max(float(np.max(grip)) - 1.0, 0.0)


# ----------------------------------------------------------------------------- grip_used

@pytest.mark.parametrize("track", ["endurance", "autocross", "skidpad", "acceleration"])
@SETTINGS
@given(car=vehicles(), ds=st.sampled_from([0.25, 0.5, 1.0]))
def test_grip_used_at_most_one_plus_discretisation(track, car, ds):
    """Each step's grip use from its own curvature, speed and acceleration: <= 1 + 0.02 ds [m]."""
    assert grip_excess(car, BUNDLED[track], ds) <= 0.02 * ds


@pytest.mark.parametrize("car", sorted(CARS))
@pytest.mark.parametrize("track", ["endurance", "autocross", "skidpad", "acceleration"])
def test_grip_used_is_one_on_the_bundled_cars(track, car):
    """Every step is judged at the state of the pass that made it (the forward pass's or the
    braking pass's midpoint speed, the cell's curvature), so on the bundled cars and tracks no
    step uses more than the tyre: <= 1 + 1e-9 (was 1.41 = sqrt(2): node against cell curvature)."""
    for ds in (0.25, 0.5, 1.0):
        assert grip_excess(CARS[car], BUNDLED[track], ds) <= 1e-9, ds


@pytest.mark.parametrize("track", ["endurance", "autocross"])
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(car=vehicles())
def test_grip_used_excess_is_first_order_in_ds(track, car):
    """Random cars: where a pass evaluates a midpoint speed above the cell's corner limit (a
    braking step that ends just below it), the excess is the discretisation's, first order:
    <= 0.02 ds and falling with ds at the first-order rate (0.6 allowed against the ideal
    0.5: first order gives 0.5 only asymptotically; measured 0.44 ... 0.54)."""
    excess = {ds: grip_excess(car, BUNDLED[track], ds) for ds in (0.5, 0.25)}
    assert all(e <= 0.02 * ds for ds, e in excess.items()), excess
    assert excess[0.25] <= 0.6 * excess[0.5] + 1e-9, excess


@pytest.mark.parametrize("name", OLTRA)
def test_grip_used_on_optimumlap_tracks(name):
    """OptimumLap's tracks ramp the radius between corners: a node's curvature (the corner
    limit's) is then a little below the tighter of its two cells, so a node's speed can exceed
    the next cell's limit by O(ds).  The excess is first order in ds: <= 0.02 ds, and it falls
    with ds at the first-order rate (ratio 0.50 ... 0.54 from 0.25 m to 0.125 m measured; 0.6
    allowed, not the ideal 0.5: see docs/results.md)."""
    track = _oltra(name)
    for car in CARS.values():
        excess = {ds: grip_excess(car, track, ds) for ds in (0.5, 0.25, 0.125)}
        assert all(e <= 0.02 * ds for ds, e in excess.items()), excess
        assert excess[0.25] <= 0.6 * excess[0.5] + 1e-9 and excess[0.125] <= 0.6 * excess[0.25] + 1e-9, excess


# ----------------------------------------------------------------------------- time shares

def _predicates(res):
    """The per-step predicates of docs/results.md from the channels (and the full-throttle flag)."""
    st_ = _steps(res)
    full = res._solution.nodes.nodes[K.NODE_ROWS.index("full_throttle")][:-1] > 0.5
    braking = (st_["brake"] > 0.0) & ~full
    part = (st_["throttle"] > 0.0) & ~full & ~braking
    coasting = ~full & ~braking & ~part
    return st_, {"time_braking_pct": braking, "time_full_throttle_pct": full, "time_part_throttle_pct": part,
                 "time_coasting_pct": coasting}


def _check_shares(res):
    st_, pred = _predicates(res)
    dt = np.diff(st_["t_s"].tolist() + [res.channels["t_s"].iloc[-1]])
    stack = np.array(list(pred.values()))
    assert np.all(stack.sum(axis=0) == 1)  # exclusive and exhaustive, step by step
    k = res.kpis
    assert sum(k[s] for s in SHARES) == pytest.approx(100.0, abs=1e-9)
    for name, mask in pred.items():
        assert k[name] == pytest.approx(100.0 * dt[mask].sum() / dt.sum(), abs=1e-9), name
    # the brakes are on only where the throttle is shut, and never at full throttle
    assert np.all(st_["throttle"][pred["time_braking_pct"]] == 0.0)
    assert np.all(st_["brake"][pred["time_full_throttle_pct"]] <= 1e-9)
    # full throttle: delivered = full-throttle force (engine-limited) or the tyres' cap (traction-limited)
    full = pred["time_full_throttle_pct"]
    assert np.all((st_["throttle"][full] >= 1.0 - 1e-9) | (st_["traction_limited"][full] == 1.0))
    corner = np.abs(res._solution.mesh.cell_curvature_1pm) > 1.0 / 500.0
    assert k["time_in_corners_pct"] == pytest.approx(100.0 * dt[corner].sum() / dt.sum(), abs=1e-9)
    assert k["time_accelerating_pct"] + k["time_constant_speed_pct"] + k["time_decelerating_pct"] == pytest.approx(
        100.0, abs=1e-9)


@pytest.mark.parametrize("track", ["endurance", "autocross", "acceleration"])
@SETTINGS
@given(car=vehicles())
def test_time_shares_partition_the_lap(track, car):
    _check_shares(qsslap.simulate(car, BUNDLED[track]))


@pytest.mark.parametrize("name", OLTRA)
def test_time_shares_on_optimumlap_tracks(name):
    _check_shares(qsslap.simulate(CARS["rs8"], _oltra(name)))


@pytest.mark.parametrize("car", sorted(CARS))
def test_steady_skid_pad_is_part_throttle(car):
    """A constant corner at its speed limit: the throttle holds the speed against the resistance."""
    res = qsslap.simulate(CARS[car], BUNDLED["skidpad"])
    k = res.kpis
    assert k["time_part_throttle_pct"] == pytest.approx(100.0, abs=1e-9)
    assert k["time_braking_pct"] == 0.0 and k["time_full_throttle_pct"] == 0.0 and k["time_coasting_pct"] == 0.0
    assert k["time_in_corners_pct"] == pytest.approx(100.0, abs=1e-9)
    assert np.all(_steps(res)["throttle"] < 1.0)
    _check_shares(res)


def test_straight_from_rest_is_full_throttle():
    res = qsslap.simulate(CARS["rs8"], BUNDLED["acceleration"])
    assert res.kpis["time_full_throttle_pct"] == pytest.approx(100.0, abs=1e-9)
    assert res.kpis["time_in_corners_pct"] == 0.0


# ----------------------------------------------------------------------------- throttle

@pytest.mark.parametrize("track", ["endurance", "autocross", "skidpad"])
@SETTINGS
@given(car=vehicles())
def test_throttle_times_full_force_is_the_force_balance(track, car):
    """Steps neither braking nor traction-limited: throttle x full-throttle force = m a + resistance,
    at the step's speed (the forward pass's midpoint speed on its own steps and those a corner
    limit capped, else the middle of the constant-acceleration step)."""
    res = qsslap.simulate(car, BUNDLED[track])
    st_, pred = _predicates(res)
    p, mesh = res._solution.caps.p, res._solution.mesh
    v, s, kc, g = res.channels["v_mps"].to_numpy(), mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad[:-1]
    h = np.diff(s)
    a = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * h)
    a1 = envelope.accel_available_mps2(p, v[:-1], kc, g)
    vm = np.sqrt(np.maximum(v[:-1] ** 2 + a1 * h, 0.0))  # the forward pass's midpoint step
    v1 = np.sqrt(np.maximum(v[:-1] ** 2 + 2.0 * envelope.accel_available_mps2(p, vm, kc, g) * h, 0.0))
    own = np.abs(v[1:] - v1) <= 1e-12 * np.maximum(v1, 1.0)  # the forward pass's own step
    vl = res.channels["v_limit_mps"].to_numpy()
    capped = ~own & (v[1:] < v1) & ((a >= 0.0) | (v[1:] >= vl[1:]))  # below its reach, at the corner limit
    vs = np.where(own | capped, vm, np.sqrt(0.5 * (v[:-1] ** 2 + v[1:] ** 2)))
    sel = ~pred["time_braking_pct"] & (st_["traction_limited"] == 0.0)
    want = np.maximum(p.mass_kg * a + envelope.resistance_N(p, vs, g), 0.0)
    got = st_["throttle"] * engine_force_N(p, vs)
    scale = np.maximum(engine_force_N(p, vs), 1.0)
    assert np.all(np.abs(got - want)[sel] <= 1e-9 * scale[sel])
    assert sel.any() or track == "skidpad"  # the skid pad: every step at the tyres' limit


def test_throttle_is_delivered_over_full_even_where_traction_limited():
    """Not forced to 1 where the tyres cap the drive: there it is the traction limit over the engine's force."""
    res = qsslap.simulate(CARS["rs8"], BUNDLED["endurance"])
    st_, pred = _predicates(res)
    limited = pred["time_full_throttle_pct"] & (st_["traction_limited"] == 1.0)
    assert limited.any() and np.all(st_["throttle"][limited] < 1.0)
    assert math.isclose(res.kpis["time_traction_limited_pct"] > 0.0, True)


# ----------------------------------------------------------------------------- compat

def test_compat_carries_optimumlaps_shares_beside_the_plain_ones():
    res = qsslap.simulate(CARS["rs8"], BUNDLED["autocross"], compat="optimumlap")
    k = res.kpis
    for name in ("in_corners", "accelerating", "braking", "constant_speed", "full_throttle"):
        assert f"optimumlap_time_{name}_pct" in k
    # OptimumLap's accelerating, braking and constant-speed shares partition its lap
    assert (k["optimumlap_time_accelerating_pct"] + k["optimumlap_time_braking_pct"]
            + k["optimumlap_time_constant_speed_pct"]) == pytest.approx(100.0, abs=1e-9)
    assert sum(k[s] for s in SHARES) == pytest.approx(100.0, abs=1e-9)
    assert "optimumlap_time_braking_pct" not in qsslap.simulate(CARS["rs8"], BUNDLED["autocross"]).kpis
