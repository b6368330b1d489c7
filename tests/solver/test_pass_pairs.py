"""Two setups' passes side by side (passes.*_pair, the batched solver) give each setup's profile
of the one-setup passes, bit for bit: in plain Python with any start node (so also laps of
several sweeps), and compiled through the batch (odd counts, open and closed, a car that
cannot move paired with one that can)."""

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


@pytest.fixture(scope="module")
def rs8():
    return qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")


def _small_track(closed=True):
    return Track("pairs", closed, (Segment(30.0), Segment(12.0, 8.0, 1), Segment(25.0), Segment(20.0, 15.0, -1),
                                   Segment(8.0), Segment(15.0, 6.0, 1), Segment(20.0), Segment(10.0, 20.0, 1)))


def _same_records(a, b):
    """The same queries: speeds (rows 0, 2; NaN: a step the braking pass skipped, whose rows 1, 3
    are never written nor read) and, where asked, the answers (rows 1, 3)."""
    asked = ~np.isnan(a[0])
    return (np.array_equal(a[[0, 2]], b[[0, 2]], equal_nan=True)
            and np.array_equal(a[1][asked], b[1][asked]) and np.array_equal(a[3][asked], b[3][asked]))


def _records(n, keep):
    return np.empty((4, n - 1 if keep else 0)), np.empty((4, n - 1 if keep else 0))


@pytest.mark.parametrize("keep", [True, False])
def test_closed_pair_equals_two_single_laps_from_any_start(rs8, keep):
    mesh = _small_track().mesh(1.0)
    p, q = rs8.params(), rs8.replace({"mass_kg": 300.0, "aero.lift_coefficient": 0.5}).params()
    args = (mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad)
    vl_p = passes.corner_limits(p, envelope.corner_speed_limit_mps, mesh.curvature_1pm, mesh.grade_rad)
    vl_q = passes.corner_limits(q, envelope.corner_speed_limit_mps, mesh.curvature_1pm, mesh.grade_rad)
    n = mesh.n
    sweeps_seen = set()
    for start_p, start_q in ((0, 0), (int(np.argmin(vl_p[:-1])), 5), (17, n - 3), (40, 1)):
        rp, bp = _records(n, keep)
        rq, bq = _records(n, keep)
        v, sw, w, sw_q = passes.profile_closed_pair(p, q, ACCEL, DECEL, SURE, *args, vl_p, vl_q, start_p, start_q,
                                                    TOL, MAX_SWEEPS, rp, bp, rq, bq)
        for par, vl, start, got, got_sw, rec in ((p, vl_p, start_p, v, sw, (rp, bp)), (q, vl_q, start_q, w, sw_q,
                                                                                       (rq, bq))):
            r1, b1 = _records(n, keep)
            ref, ref_sw = passes.profile_closed_rec(par, ACCEL, DECEL, SURE, *args, vl, start, TOL, MAX_SWEEPS, r1, b1)
            assert np.array_equal(got, ref) and got_sw == ref_sw
            assert _same_records(rec[0], r1) and _same_records(rec[1], b1)
            sweeps_seen.add(ref_sw)
    assert max(sweeps_seen) > 1  # some starts need more than one sweep: the later sweeps are compared too


def test_open_pair_equals_two_single_runs(rs8):
    mesh = _small_track(closed=False).mesh(1.0)
    p, q = rs8.params(), rs8.replace({"tyre.mu_long": 1.2, "mass_kg": 240.0}).params()
    args = (mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad)
    vl_p = passes.corner_limits(p, envelope.corner_speed_limit_mps, mesh.curvature_1pm, mesh.grade_rad)
    vl_q = passes.corner_limits(q, envelope.corner_speed_limit_mps, mesh.curvature_1pm, mesh.grade_rad)
    for v0, v_end in ((0.0, np.inf), (12.0, 9.0)):
        recs = [*_records(mesh.n, True), *_records(mesh.n, True)]
        v, w = passes.profile_open_pair(p, q, ACCEL, DECEL, SURE, *args, vl_p, vl_q, v0, v_end, *recs)
        for par, vl, got, (rf, rb) in ((p, vl_p, v, recs[:2]), (q, vl_q, w, recs[2:])):
            r1, b1 = _records(mesh.n, True)
            ref = passes.profile_open_rec(par, ACCEL, DECEL, SURE, *args, vl, v0, v_end, r1, b1)
            assert np.array_equal(got, ref)
            assert _same_records(rf, r1) and _same_records(rb, b1)


@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("count", [1, 2, 5])
def test_batched_profiles_equal_the_native_one_setup_profiles(rs8, closed, count):
    track = qsslap.load_track(ROOT / "tracks" / ("skidpad.csv" if closed else "autocross.csv"))
    mesh = track.mesh(0.5)
    assert mesh.closed == closed
    rng = np.random.default_rng(count)
    vehicles = [rs8.replace({"mass_kg": float(rng.uniform(220, 320)), "tyre.mu_lat": float(rng.uniform(1.2, 2.0)),
                             "aero.lift_coefficient": float(rng.uniform(0.0, 4.0))}) for _ in range(count)]
    if count == 5:  # one that cannot move, paired with one that can
        vehicles[2] = rs8.replace({"scaling.power_factor": 1e-9, "tyre.rolling_resistance_coefficient": 0.5})
    params = [v.params() for v in vehicles]
    got = solve_params(params, mesh, keep_profiles=True)
    for i, p in enumerate(params):
        vlim = native.corner_limits(p, mesh.curvature_1pm, mesh.grade_rad)
        if closed:
            v, _ = native.profile_closed(p, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad, vlim,
                                         int(np.argmin(vlim[:-1])), TOL, MAX_SWEEPS)
        else:
            v = native.profile_open(p, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad, vlim, 0.0, np.inf)
        assert np.array_equal(got.v_mps[i], v) and np.array_equal(got.v_limit_mps[i], vlim)
        assert got.ok[i] == (i != 2 or count != 5)
