"""The solver's shortcuts change no result (==, bit for bit).

* the braking pass skips the steps into a faster node where the deceleration is sure to be
  >= 0 (``envelope.decel_nonnegative``): the same profile as computing every step;
* the batched KPIs take the passes' own capability queries where they were asked at the same
  speed (``profile_*_rec``, ``kpis.native_nodes_rec``): the same node arrays as asking again.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

import qsslap
from qsslap.solver import kpis as K
from qsslap.solver import native, passes
from qsslap_vehicle import envelope
from tests.helpers import ROOT

_accel = envelope.accel_available_mps2
_decel = envelope.decel_available_mps2
_sure = envelope.decel_nonnegative
_never = passes.never


@numba.njit(cache=False)
def _backward(p, s, kc, g, v, v_end, skip):
    if skip:
        return passes.backward_pass_rec(p, _decel, _sure, s, kc, g, v.copy(), v_end, np.empty((4, 0)))
    return passes.backward_pass_rec(p, _decel, _never, s, kc, g, v.copy(), v_end, np.empty((4, 0)))


def _closed(p, s, kc, g, vlim, start, keep):
    """The periodic profile through the native backend's compiled (and cached) entries: keeping the
    passes' queries (``profile_closed_kept``) or not (``profile_closed``)."""
    if not keep:
        v, sw = native.profile_closed(p, s, kc, g, vlim, start, 1e-12, 200)
        return v, sw, None, None
    n = len(s)
    rf, rb = np.empty((4, n - 1)), np.empty((4, n - 1))
    v, sw = native.profile_closed_kept(p, s, kc, g, vlim, start, 1e-12, 200, rf, rb)
    return v, sw, rf, rb


@pytest.fixture(scope="module", params=["rs8.toml", "ev_example.toml"])
def params(request):
    return qsslap.load_vehicle(ROOT / "vehicles" / request.param).without_overrides().params()


def _profile(rng, n):
    """Speeds that rise, fall, jump and hold (equal neighbours), with a few exact zeros."""
    v = np.abs(np.cumsum(rng.normal(0.0, 1.5, n))) + rng.uniform(0.0, 30.0)
    v[rng.integers(0, n, n // 10)] = 0.0
    hold = rng.integers(1, n, n // 10)
    v[hold] = v[hold - 1]
    return v


@pytest.mark.parametrize("seed", range(6))
def test_braking_pass_skip_is_exact(params, seed):
    rng = np.random.default_rng(seed)
    n = 3000
    s = np.cumsum(np.r_[0.0, rng.uniform(0.05, 2.0, n - 1)])
    kc = rng.normal(0.0, 0.05, n - 1) * (rng.random(n - 1) < 0.6)
    g = rng.normal(0.0, 0.08, n) * (rng.random(n) < 0.5)  # flat, uphill and downhill steps
    for case in range(3):
        p = params
        if case == 1:
            p = p._replace(lift_coefficient=-1.5)  # lift: the shortcut must not hold
        elif case == 2:
            p = p._replace(mass_kg=80.0, drag_coefficient=0.0, rolling_resistance_coefficient=0.0)
        v = _profile(rng, n)
        for v_end in (np.inf, 5.0):
            a = _backward(p, s, kc, g, v, v_end, False)
            b = _backward(p, s, kc, g, v, v_end, True)
            assert np.array_equal(a, b, equal_nan=True)
            assert np.array_equal(np.signbit(a), np.signbit(b))


def test_decel_nonnegative_holds_where_it_says(params):
    rng = np.random.default_rng(7)
    for _ in range(200):
        k = float(rng.normal(0.0, 0.2))
        g = float(rng.uniform(-0.3, 1.6))
        sure = _sure(params, k, g)
        assert sure == (0.0 <= g <= 1.5)
        if sure:
            v = rng.uniform(0.0, 200.0, 50)
            assert np.all(_decel(params, v, k, g) >= 0.0)
    assert not _sure(params._replace(lift_coefficient=-0.1), 0.0, 0.0)
    assert not _sure(params._replace(mass_kg=np.nan), 0.0, 0.0)
    assert not _sure(params._replace(mu_long=np.inf), 0.0, 0.0)


@pytest.mark.parametrize("track_file", ["endurance.csv", "autocross.csv"])
def test_reused_queries_give_the_same_node_arrays(params, track_file):
    mesh = qsslap.load_track(ROOT / "tracks" / track_file).mesh(0.25)
    s, k, kc, g = (np.ascontiguousarray(a, dtype=float)
                   for a in (mesh.s_m, mesh.curvature_1pm, mesh.cell_curvature_1pm, mesh.grade_rad))
    vlim = passes.corner_limits(params, envelope.corner_speed_limit_mps, k, g)
    start = int(np.argmin(vlim[:-1]))
    v, sweeps, rf, rb = _closed(params, s, kc, g, vlim, start, True)
    v0, sweeps0, _, _ = _closed(params, s, kc, g, vlim, start, False)
    assert np.array_equal(v, v0) and sweeps == sweeps0
    fresh = K.native_nodes_c(params, s, k, kc, g, v, vlim, True, False)
    reused = K.native_nodes_rec_c(params, s, k, kc, g, v, vlim, True, False, rf, rb)
    for a, b in zip(fresh, reused):
        assert np.array_equal(a, b, equal_nan=True)
