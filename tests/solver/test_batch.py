"""The batched native solver gives exactly (==) what qsslap.simulate gives setup by setup.

With ``kpis="full"`` every KPI is computed in the compiled batch (the KPI kernel of
qsslap.solver.kpis, inside the parallel loop); the parity tests compare it with
``simulate(vehicle.replace(c), track).kpis`` for random setups.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import qsslap
from qsslap.solver.batch import ParamsBuilder, simulate_batch, solve_params
from tests.helpers import ROOT, shared_path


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


@pytest.mark.parametrize("n", [pytest.param(500, marks=pytest.mark.integration), 100])
def test_500_random_setups_bit_identical_closed(rs8, n):
    """500 setups in the full suite (~3 s: the reference is 500 simulate calls), the first 100 in the fast loop."""
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    changes = _random_changes(500, seed=6)[:n]
    got = simulate_batch(rs8, track, changes, kpis="time")
    ref = [qsslap.simulate(rs8.replace(c), track).lap_time for c in changes]
    assert [g["lap_time_s"] for g in got] == ref  # exact, not approximate
    assert len({round(t, 9) for t in ref}) > 0.8 * n  # the setups really differ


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


def test_shared_shift_speeds_are_the_computed_ones(rs8, monkeypatch):
    """The crossover search (qsslap_vehicle.powertrain.crossover_shift_speeds_mps, its calls counted) runs once
    per distinct set of powertrain values; the records are those simulate builds."""
    from qsslap_vehicle import powertrain

    changes = ({"mass_kg": 260.0}, {"mass_kg": 270.0}, {"drivetrain.final_drive_ratio": 8.0})
    want = [rs8.without_overrides().replace(c).params() for c in changes]
    searched = []
    real = powertrain.crossover_shift_speeds_mps

    def search(p):
        searched.append(p.final_drive_ratio)
        return real(p)

    monkeypatch.setattr(powertrain, "crossover_shift_speeds_mps", search)
    b = ParamsBuilder(rs8)
    for c, q in zip(changes, want):
        p = b.params(b.vehicle(c))
        assert np.array_equal(p.shift_speeds_mps, q.shift_speeds_mps)
        assert p.top_speed_mps == q.top_speed_mps
    assert searched == [rs8["drivetrain.final_drive_ratio"], 8.0]  # the two masses share one search


def test_vehicle_params_is_the_record_of_the_changed_vehicle(rs8):
    """The one-replace path (powertrain untouched) and the two-step path give simulate's record."""
    b = ParamsBuilder(rs8)
    for c in ({"mass_kg": 260.0, "aero.lift_coefficient": 0.0}, {"tyre.mu_lat": 1.7},
              {"drivetrain.final_drive_ratio": 8.0}, {"scaling.power_factor": 0.9, "mass_kg": 250.0}):
        _, p = b.vehicle_params(c)
        q = rs8.without_overrides().replace(c).params()
        for name, a, w in zip(q._fields, p, q):
            assert np.array_equal(a, w), (c, name)


def test_car_that_cannot_move_is_an_error_row(rs8):
    track = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
    got = simulate_batch(rs8, track, [{"scaling.power_factor": 1e-9, "tyre.rolling_resistance_coefficient": 0.5}],
                         kpis="time")
    assert math.isnan(got[0]["lap_time_s"]) and "cannot move" in got[0]["error"]


def test_empty_batch(rs8):
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    res = solve_params([], track.mesh(0.5))
    assert len(res.lap_time_s) == 0


def _assert_kpis_match(got, res):
    """``got`` (a batch row) against ``res`` (a Result): the same keys, == or 1e-12 relative."""
    want = dict(res.kpis, lap_time_s=res.lap_time, error="")
    assert list(got) == list(want)
    for key, w in want.items():
        g = got[key]
        assert type(g) is type(w), key
        if g != w:  # an identical computation gives ==; allow only round-off
            assert abs(g - w) <= 1e-12 * abs(w), (key, g, w)


def _ev_changes(n, seed):
    rng = np.random.default_rng(seed)
    cols = {
        "mass_kg": rng.uniform(250.0, 330.0, n),
        "tyre.mu_long": rng.uniform(1.3, 1.9, n),
        "aero.lift_coefficient": rng.choice([0.0, 1.5, 2.6, 3.5], n),
        "engine.power_limit_W": rng.uniform(50e3, 80e3, n),
        "regen.efficiency": rng.choice([0.0, 0.3, 0.6], n),
        "regen.power_limit_W": rng.uniform(10e3, 60e3, n),
    }
    return [{k: float(v[i]) for k, v in cols.items()} for i in range(n)]


@pytest.mark.parametrize("track_file", ["endurance.csv", "autocross.csv"])
@pytest.mark.parametrize("downforce", [True, False])
def test_full_kpis_equal_simulate_random_setups(rs8, track_file, downforce):
    """Closed (the periodic lap) and open (standing start) track, with and without downforce."""
    track = qsslap.load_track(ROOT / "tracks" / track_file)
    changes = _random_changes(12, seed=11 if downforce else 12)
    if not downforce:
        for c in changes:
            c["aero.lift_coefficient"] = 0.0
    got = simulate_batch(rs8, track, changes, kpis="full")
    for c, g in zip(changes, got):
        _assert_kpis_match(g, qsslap.simulate(rs8.replace(c), track))
    assert len({g["energy_J"] for g in got}) == len(got)  # the setups really differ


@pytest.mark.parametrize("track_file", ["endurance.csv", "autocross.csv"])
def test_full_kpis_equal_simulate_electric(track_file):
    """The electric car: battery, regeneration (on and off, capped) and the power cap."""
    ev = qsslap.load_vehicle(ROOT / "vehicles" / "ev_example.toml")
    track = qsslap.load_track(ROOT / "tracks" / track_file)
    changes = _ev_changes(12, seed=13)
    got = simulate_batch(ev, track, changes, kpis="full")
    for c, g in zip(changes, got):
        _assert_kpis_match(g, qsslap.simulate(ev.replace(c), track))
    assert any(g["regen_energy_J"] > 0.0 for g in got) and any(g["regen_energy_J"] == 0.0 for g in got)
    assert all("battery_used_pct" in g for g in got)


def test_full_kpis_equal_simulate_rolling_start(rs8):
    """A closed track run from a start speed with an end-speed cap (the first lap of endurance)."""
    track = qsslap.load_track(ROOT / "tracks" / "endurance.csv")
    changes = _random_changes(6, seed=14)
    got = simulate_batch(rs8, track, changes, kpis="full", start_speed_mps=0.0, end_speed_mps=15.0)
    for c, g in zip(changes, got):
        _assert_kpis_match(g, qsslap.simulate(rs8.replace(c), track, start_speed_mps=0.0, end_speed_mps=15.0))


@pytest.mark.requires_shared
def test_full_kpis_equal_simulate_michigan(rs8):
    """The benchmark's lap: FSAE Michigan Endurance 2014 at ds 0.25 m."""
    track = qsslap.load_track(shared_path("reference", "optimumlap", "raw", "FSAE Michigan Endurance 2014.OLTra"))
    changes = _random_changes(4, seed=15)
    got = simulate_batch(rs8, track, changes, ds=0.25, kpis="full")
    for c, g in zip(changes, got):
        _assert_kpis_match(g, qsslap.simulate(rs8.replace(c), track, ds=0.25))


def test_full_kpis_with_a_car_that_cannot_move(rs8):
    """A setup that cannot move is an error row; its neighbours' KPIs are unaffected."""
    track = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
    changes = [{"mass_kg": 250.0}, {"scaling.power_factor": 1e-9, "tyre.rolling_resistance_coefficient": 0.5},
               {"mass_kg": 270.0}]
    got = simulate_batch(rs8, track, changes, kpis="full")
    assert math.isnan(got[1]["lap_time_s"]) and "cannot move" in got[1]["error"]
    for i in (0, 2):
        _assert_kpis_match(got[i], qsslap.simulate(rs8.replace(changes[i]), track))


CONCURRENT = """
import sys, threading
import numba, qsslap
from qsslap.solver.batch import simulate_batch
car = qsslap.load_vehicle(sys.argv[1] + "/vehicles/rs8.toml")
track = qsslap.load_track(sys.argv[1] + "/tracks/skidpad.csv")
changes = [{"mass_kg": 230.0 + i} for i in range(64)]
ref = simulate_batch(car, track, changes, kpis="time")
assert numba.threading_layer() == "workqueue", numba.threading_layer()
bad = []
def run():
    for _ in range(8):
        if simulate_batch(car, track, changes, kpis="time") != ref:
            bad.append(1)
threads = [threading.Thread(target=run) for _ in range(3)]
for t in threads:
    t.start()
for t in threads:
    t.join()
print("differ" if bad else "same")
"""


@pytest.mark.integration
def test_batches_from_several_threads_at_once_on_the_workqueue_layer(tmp_path):
    """The compiled loop releases the GIL (a sweep overlaps its Python work with it); numba's
    workqueue threading layer aborts the process (status 134) when two threads launch parallel
    loops at once, so the batches of several threads queue for one lock: each gets its results."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_THREADING_LAYER="workqueue")
    r = subprocess.run([sys.executable, "-c", CONCURRENT, str(ROOT)], capture_output=True, text=True, env=env,
                       timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "same"
