"""The batched native solver gives exactly (==) what qsslap.simulate gives setup by setup."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qsslap
from qsslap.solver.batch import ParamsBuilder, simulate_batch, solve_params
from tests.helpers import ROOT


@pytest.fixture(scope="module")
def rs8():
    return qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")


def _random_changes(n, seed):
    rng = np.random.default_rng(seed)
    cols = {
        "mass_kg": rng.uniform(200.0, 320.0, n),
        "tyre.mu_lat": rng.uniform(1.2, 2.0, n),
        "tyre.mu_long": rng.uniform(1.2, 2.0, n),
        "aero.lift_coefficient": rng.uniform(0.0, 4.0, n),
        "aero.drag_coefficient": rng.uniform(0.5, 2.5, n),
        "drivetrain.final_drive_ratio": rng.choice([6.5, 7.0, 7.669, 8.2], n),
        "scaling.power_factor": rng.uniform(0.8, 1.2, n),
    }
    return [{k: float(v[i]) for k, v in cols.items()} for i in range(n)]


def test_500_random_setups_bit_identical_closed(rs8):
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    changes = _random_changes(500, seed=6)
    got = simulate_batch(rs8, track, changes, kpis="time")
    ref = [qsslap.simulate(rs8.replace(c), track).lap_time for c in changes]
    assert [g["lap_time_s"] for g in got] == ref  # exact, not approximate
    assert len({round(t, 9) for t in ref}) > 400  # the setups really differ


def test_open_track_full_kpis_identical(rs8):
    track = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
    changes = _random_changes(60, seed=7)
    got = simulate_batch(rs8, track, changes, kpis="full")
    for c, g in zip(changes, got):
        res = qsslap.simulate(rs8.replace(c), track)
        want = dict(res.kpis, lap_time_s=res.lap_time, error="")
        assert g == want


def test_rolling_start_and_threads(rs8):
    track = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
    changes = _random_changes(20, seed=8)
    got = simulate_batch(rs8, track, changes, kpis="time", start_speed_mps=10.0, threads=1)
    ref = [qsslap.simulate(rs8.replace(c), track, start_speed_mps=10.0).lap_time for c in changes]
    assert [g["lap_time_s"] for g in got] == ref


def test_shared_shift_speeds_are_the_computed_ones(rs8):
    b = ParamsBuilder(rs8)
    for c in ({"mass_kg": 260.0}, {"mass_kg": 270.0}, {"drivetrain.final_drive_ratio": 8.0}):
        v = b.vehicle(c)
        p = b.params(v)
        q = rs8.without_overrides().replace(c).params()
        assert np.array_equal(p.shift_speeds_mps, q.shift_speeds_mps)
        assert p.top_speed_mps == q.top_speed_mps
    assert len(b.cache) == 2


def test_car_that_cannot_move_is_an_error_row(rs8):
    track = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
    got = simulate_batch(rs8, track, [{"scaling.power_factor": 1e-9, "tyre.rolling_resistance_coefficient": 0.5}],
                         kpis="time")
    assert math.isnan(got[0]["lap_time_s"]) and "cannot move" in got[0]["error"]


def test_empty_batch(rs8):
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    res = solve_params([], track.mesh(0.5))
    assert len(res.lap_time_s) == 0
