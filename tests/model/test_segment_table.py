"""The default mesh cuts a track's segments from their arrays (model.track.segment_table, made once
per track): the arrays are the segments' own values, slivers merged as before, and the mesh is the
one the per-segment reading gives (its arrays computed here from the segments, independently)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from qsslap.model.track import MIN_SEGMENT_M, Segment, Track, segment_table


def _track(closed=True, sliver_first=False):
    segs = [Segment(30.0), Segment(12.0, 8.0, 1), Segment(5e-7, 3.0, -1), Segment(25.0), Segment(20.0, 15.0, -1),
            Segment(10.0, 20.0, -1), Segment(8.0)]
    if sliver_first:
        segs.insert(0, Segment(1e-7, 2.0, 1))
    return Track("t", closed, tuple(segs), blend_radii=True)


def test_the_table_holds_each_segments_values_and_the_curvature_of_its_property():
    t = Track("t", True, (Segment(30.0), Segment(12.0, 8.0, 1), Segment(20.0, 15.0, -1), Segment(9.0, 3.0, 1.0)))
    table = segment_table(t)
    assert table.length_m.tolist() == [g.length_m for g in t.segments]
    assert table.radius_m.tolist() == [g.radius_m for g in t.segments]
    assert table.direction.tolist() == [float(g.direction) for g in t.segments]
    assert table.curvature_1pm.tolist() == [g.curvature_1pm for g in t.segments]
    assert np.signbit(table.curvature_1pm).tolist() == [math.copysign(1, g.curvature_1pm) < 0 for g in t.segments]
    assert table.total_m == t.length and table.slivers == {}


@pytest.mark.parametrize("sliver_first", [False, True])
def test_slivers_are_merged_as_the_segment_by_segment_reading_merges_them(sliver_first):
    t = _track(sliver_first=sliver_first)
    table = segment_table(t)
    assert np.all(table.length_m >= MIN_SEGMENT_M) and len(table.length_m) == len(t.segments) - 1 - sliver_first
    assert math.fsum(table.length_m.tolist()) == pytest.approx(t.length, rel=1e-15)
    assert table.total_m == t.length  # the track's own length, not the merged one's
    assert set(table.slivers.values()) >= {-1 / 3.0}


@pytest.mark.parametrize("closed", [True, False])
def test_the_mesh_of_a_track_is_the_one_its_segments_give(closed):
    t = Track("t", closed, (Segment(30.0), Segment(12.0, 8.0, 1), Segment(25.0), Segment(20.0, 15.0, -1)))
    mesh = t.mesh(0.7)
    s, k = [0.0], []
    start = 0.0
    for g in t.segments:  # ceil(L / ds) equal steps, the node curvature the step's
        n = math.ceil(g.length_m / 0.7 - 1e-9)
        h = g.length_m / n
        s += [start + (j + 1) * h for j in range(n - 1)] + [start + g.length_m]
        k += [g.curvature_1pm] * n
        start += g.length_m
    assert np.array_equal(mesh.s_m, np.array(s))
    assert mesh.cell_curvature_1pm.tolist() == k


def test_a_track_makes_its_table_once_and_a_pickle_travels_without_it():
    t = _track()
    t.mesh(0.5)
    first = t._segment_table
    t.mesh(0.3)
    assert t._segment_table is first
    back = pickle.loads(pickle.dumps(t))
    assert "_segment_table" not in back.__dict__
    assert np.array_equal(back.mesh(0.5).s_m, t.mesh(0.5).s_m)
