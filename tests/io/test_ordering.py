"""qsslap.io.importers.ordering: shortest tours through scattered points, DTW pairing, the 2-means split."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from qsslap.io.importers import geometry as geo
from qsslap.io.importers import ordering as od


def circle_points(n, r=10.0, centre=(0.0, 0.0)):
    th = np.arange(n) * 2 * math.pi / n
    return np.column_stack([centre[0] + r * np.cos(th), centre[1] + r * np.sin(th)])


def tour_length(p, tour, closed=True):
    q = p[tour]
    return geo.polyline_length(q[:, 0], q[:, 1], closed=closed)


def test_distance_matrix():
    d = od.distance_matrix([[0, 0], [3, 4], [0, 1]])
    assert d.shape == (3, 3)
    assert d[0, 1] == d[1, 0] == 5.0 and d[0, 2] == 1.0
    assert np.all(np.diag(d) == 0)


def test_nearest_neighbour_walks_a_line_from_its_start():
    x = np.array([0.0, 4.0, 1.0, 3.0, 2.0])
    p = np.column_stack([x, np.zeros_like(x)])
    tour = od.nearest_neighbour_tour(od.distance_matrix(p), 0)
    assert x[tour].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_two_opt_uncrosses_a_bow_tie():
    p = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    crossed = [0, 2, 1, 3]                       # the two diagonals: length 2 + 2 sqrt 2
    better = od.two_opt(od.distance_matrix(p), crossed)
    assert sorted(better.tolist()) == [0, 1, 2, 3] and better[0] == 0
    assert tour_length(p, better) == pytest.approx(4.0)


def test_shortest_tour_of_shuffled_circle_is_the_circle():
    p = circle_points(40)
    perm = np.random.default_rng(1).permutation(40)
    tour = od.shortest_tour(p[perm], closed=True)
    assert sorted(tour.tolist()) == list(range(40))
    assert tour_length(p[perm], tour) == pytest.approx(geo.polyline_length(*p.T, closed=True))
    # neighbours along the tour are neighbours on the circle
    steps = np.diff(perm[tour]) % 40
    assert set(steps.tolist()) <= {1, 39}


def test_shortest_tour_keeps_an_order_that_is_already_shortest():
    p = circle_points(12)
    assert od.shortest_tour(p, closed=True).tolist() == list(range(12))


def test_open_tour_runs_from_the_end_nearest_the_start():
    s = np.linspace(0.0, 50.0, 26)
    p = np.column_stack([s, 0.01 * s**2])
    perm = np.random.default_rng(2).permutation(len(s))
    tour = od.shortest_tour(p[perm], closed=False, start=(50.0, 25.0))
    assert perm[tour].tolist() == list(range(len(s)))[::-1]
    tour = od.shortest_tour(p[perm], closed=False, start=(-1.0, 0.0))
    assert perm[tour].tolist() == list(range(len(s)))


def test_dtw_pairs_two_parallel_lines_pair_point_for_point():
    a = np.column_stack([np.arange(10.0), np.zeros(10)])
    b = a + [0.0, 3.0]
    assert od.dtw_pairs(a, b).tolist() == [[i, i] for i in range(10)]


def test_dtw_pairs_unequal_spacing():
    a = np.column_stack([np.arange(0.0, 10.0, 1.0), np.zeros(10)])
    b = np.column_stack([np.arange(0.0, 10.0, 2.0), np.full(5, 1.0)])
    pairs = od.dtw_pairs(a, b)
    # every a point goes to the b point nearest it along x (ties to the earlier one)
    assert pairs[:, 0].tolist() == list(range(10))
    assert pairs[:, 1].tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]


@given(st.integers(1, 15), st.integers(1, 15), st.integers(0, 10_000))
def test_dtw_pairs_is_a_monotone_path_from_corner_to_corner(n, m, seed):
    rng = np.random.default_rng(seed)
    pairs = od.dtw_pairs(rng.normal(size=(n, 2)), rng.normal(size=(m, 2)))
    assert pairs[0].tolist() == [0, 0] and pairs[-1].tolist() == [n - 1, m - 1]
    step = np.diff(pairs, axis=0)
    assert {tuple(s) for s in step.tolist()} <= {(0, 1), (1, 0), (1, 1)}


@given(st.integers(3, 30), st.booleans(), st.integers(0, 10_000))
def test_shortest_tour_is_a_permutation_no_longer_than_the_listed_order(n, closed, seed):
    p = np.random.default_rng(seed).uniform(0, 100, size=(n, 2))
    tour = od.shortest_tour(p, closed=closed)
    assert sorted(tour.tolist()) == list(range(n))
    assert tour_length(p, tour, closed) <= tour_length(p, np.arange(n), closed) + 1e-9


def test_two_means_splits_two_clusters():
    a, b = circle_points(20, 9.0, (0.0, 15.0)), circle_points(15, 9.0, (0.0, -15.0))
    p = np.vstack([a, b])
    lab = od.two_means(p[::-1])[::-1]
    assert len(set(lab[:20])) == 1 and len(set(lab[20:])) == 1 and lab[0] != lab[-1]


def test_circle_residuals_broadcast():
    p = circle_points(8, r=5.0, centre=(1.0, 2.0))
    assert geo.circle_residuals(p[:, 0], p[:, 1], 1.0, 2.0, 5.0) == pytest.approx(0.0, abs=1e-12)
    assert geo.circle_residuals([0.0, 0.0], [0.0, 0.0], [3.0, 0.0], [4.0, 0.0], [4.0, 2.0]).tolist() == [1.0, 2.0]
