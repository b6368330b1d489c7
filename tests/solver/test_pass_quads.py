"""Four setups' passes side by side (passes.*_quad, the batched solver's groups of four) give each
setup's profile of the one-setup passes, bit for bit: in plain Python from any start node (laps of
several sweeps too), and compiled through the batch with the physics compiled into the loop
(passes.inlined) for counts that leave a pair and a single setup over."""

from __future__ import annotations

import numpy as np
import pytest

import qsslap
from qsslap.model.track import Segment, Track
from qsslap.solver import native, passes
from qsslap.solver.batch import solve_params
from qsslap.solver.passes import MAX_SWEEPS, TOL
from qsslap_vehicle import envelope
from tests.helpers import ROOT

ACCEL, DECEL, SURE = envelope.accel_available_mps2, envelope.decel_available_mps2, envelope.decel_nonnegative
CORNER = envelope.corner_speed_limit_mps


@pytest.fixture(scope="module")
def rs8():
    return qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")


def _track(closed=True):
    return Track("quads", closed, (Segment(30.0), Segment(12.0, 8.0, 1), Segment(25.0), Segment(20.0, 15.0, -1),
                                   Segment(8.0), Segment(15.0, 6.0, 1), Segment(20.0), Segment(10.0, 20.0, 1)))


def _four(rs8):
    return [rs8.params(), rs8.replace({"mass_kg": 300.0, "aero.lift_coefficient": 0.5}).params(),
            rs8.replace({"tyre.mu_long": 1.2, "mass_kg": 240.0}).params(),
            rs8.replace({"tyre.mu_lat": 2.1, "aero.drag_coefficient": 2.0}).params()]


def _records(n):
    return np.empty((4, n - 1)), np.empty((4, n - 1))


def _same_records(a, b):
    asked = ~np.isnan(a[0])  # NaN speeds: a step the braking pass skipped (rows 1, 3 never written)
    return (np.array_equal(a[[0, 2]], b[[0, 2]], equal_nan=True)
            and np.array_equal(a[1][asked], b[1][asked]) and np.array_equal(a[3][asked], b[3][asked]))


def test_closed_quad_equals_four_single_laps_from_any_start(rs8):
    mesh = _track().mesh(1.0)
    ps = _four(rs8)
    args = (mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad)
    vlims = tuple(passes.corner_limits(p, CORNER, mesh.curvature_1pm, mesh.grade_rad) for p in ps)
    n = mesh.n
    sweeps_seen = set()
    for starts in ((0, 0, 0, 0), tuple(int(np.argmin(v[:-1])) for v in vlims), (17, n - 3, 5, 40), (40, 1, 2, 3)):
        recs = tuple(_records(n) for _ in ps)
        got = passes.profile_closed_quad(tuple(ps), ACCEL, DECEL, SURE, *args, vlims, starts, TOL, MAX_SWEEPS, recs)
        for p, vl, start, (v, sw), (rf, rb) in zip(ps, vlims, starts, got, recs):
            r1, b1 = _records(n)
            ref, ref_sw = passes.profile_closed_rec(p, ACCEL, DECEL, SURE, *args, vl, start, TOL, MAX_SWEEPS, r1, b1)
            assert np.array_equal(v, ref) and sw == ref_sw
            assert _same_records(rf, r1) and _same_records(rb, b1)
            sweeps_seen.add(ref_sw)
    assert max(sweeps_seen) > 1  # later sweeps compared too


def test_open_quad_equals_four_single_runs(rs8):
    mesh = _track(closed=False).mesh(1.0)
    ps = _four(rs8)
    args = (mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad)
    vlims = tuple(passes.corner_limits(p, CORNER, mesh.curvature_1pm, mesh.grade_rad) for p in ps)
    for v0, v_end in ((0.0, np.inf), (12.0, 9.0), (1e3, 0.0)):
        recs = tuple(_records(mesh.n) for _ in ps)
        got = passes.profile_open_quad(tuple(ps), ACCEL, DECEL, SURE, *args, vlims, v0, v_end, recs)
        for p, vl, v, (rf, rb) in zip(ps, vlims, got, recs):
            r1, b1 = _records(mesh.n)
            ref = passes.profile_open_rec(p, ACCEL, DECEL, SURE, *args, vl, v0, v_end, r1, b1)
            assert np.array_equal(v, ref)
            assert _same_records(rf, r1) and _same_records(rb, b1)


@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("count", [4, 7, 9])
def test_batched_groups_of_four_equal_the_one_setup_profiles(rs8, closed, count):
    track = qsslap.load_track(ROOT / "tracks" / ("skidpad.csv" if closed else "autocross.csv"))
    mesh = track.mesh(0.5)
    rng = np.random.default_rng(count)
    vehicles = [rs8.replace({"mass_kg": float(rng.uniform(220, 320)), "tyre.mu_lat": float(rng.uniform(1.2, 2.0)),
                             "aero.lift_coefficient": float(rng.uniform(0.0, 4.0))}) for _ in range(count)]
    vehicles[1] = rs8.replace({"scaling.power_factor": 1e-9, "tyre.rolling_resistance_coefficient": 0.5})  # stuck
    params = [v.params() for v in vehicles]
    got = solve_params(params, mesh, keep_profiles=True)
    for i, p in enumerate(params):
        vlim = native.corner_limits(p, mesh.curvature_1pm, mesh.grade_rad)
        if closed:
            v, sweeps = native.profile_closed(p, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad, vlim,
                                              int(np.argmin(vlim[:-1])), TOL, MAX_SWEEPS)
            assert got.sweeps[i] == sweeps
        else:
            v = native.profile_open(p, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad, vlim, 0.0, np.inf)
        assert np.array_equal(got.v_mps[i], v) and np.array_equal(got.v_limit_mps[i], vlim)
        assert got.ok[i] == (i != 1)
