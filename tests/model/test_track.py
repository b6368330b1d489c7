"""Tracks and their meshes (qsslap.model.track): a segment that is not a straight or an arc, a ``closed`` that is
not a bool and station arrays that are not a line are refused naming the field; a mesh too large or too fine
for the arithmetic is refused up front with a spacing that works; a sliver segment (shorter than
MIN_SEGMENT_M) is merged into the boundary node with its curvature and gives finite results; the bundled
tracks need no merge."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import qsslap
from qsslap.model import limits
from qsslap.model.track import MAX_MESH_STEPS, MIN_SEGMENT_M, Segment, Track, mesh_optimumlap
from qsslap_vehicle import envelope
from qsslap_vehicle.errors import ArgumentError, ArgumentTypeError
from tests.helpers import ROOT, assert_finite_result, examples, refused

CAR = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")


# ----------------------------------------------------------------------------- segments, closed: no silent nonsense

@pytest.mark.parametrize("args, field, words", [
    ((20.0, 10.0, 5), "direction", ["+1 (left), -1 (right) or 0", "got 5"]),     # scaled the curvature 5 x
    ((20.0, 10.0, -7), "direction", ["got -7"]),
    ((20.0, 10.0, 0.5), "direction", ["got 0.5"]),
    ((20.0, 10.0, True), "direction", ["got True"]),
    ((20.0, 10.0, "1"), "direction", ["got '1'"]),
    ((20.0, -10.0, 1), "radius_m", ["finite number of metres > 0", "got -10"]),     # was accepted
    ((20.0, math.nan, 1), "radius_m", ["got nan"]),                                  # "the car cannot move"
    ((20.0, math.inf, -1), "radius_m", ["got inf"]),
    ((20.0, 0.0, 1), "radius_m", ["needs a radius > 0 m"]),
    ((20.0, 10.0), "direction", ["is 0 (a straight) but radius_m is 10"]),
    ((math.nan, 10.0, 1), "length_m", ["got nan"]),                                  # "use ds >= nan m"
    ((math.inf,), "length_m", ["got inf"]),
    ((0.0,), "length_m", ["> 0", "got 0.0"]),
    ((-5.0,), "length_m", ["got -5.0"]),
    (("20",), "length_m", ["number of metres", "str"]),
])
def test_a_segment_that_is_not_a_straight_or_an_arc_is_refused(args, field, words):
    refused(lambda: Segment(*args), f"{field}: ", *words, error=ArgumentError, argument=field)


def test_valid_segments_keep_their_curvature():
    assert Segment(20.0, 10.0, 1).curvature_1pm == 0.1
    assert Segment(20.0, 10.0, -1.0).curvature_1pm == -0.1
    assert Segment(20.0, 10.0, np.int64(-1)).kind == "right"
    assert Segment(20.0).curvature_1pm == 0.0 and Segment(20.0, 0.0, 0).kind == "straight"


def test_a_track_names_the_index_of_a_bad_segment():
    bad = Segment(20.0, 10.0, 1)
    object.__setattr__(bad, "radius_m", math.nan)           # past its own check (as an old pickle could)
    refused(lambda: Track("t", True, (Segment(50.0), bad)), "segments[1].radius_m", "got nan",
            error=ArgumentError, argument="segments[1].radius_m")
    refused(lambda: Track("t", True, (Segment(50.0), (20.0, 10.0, 1))), "segments[1]", "must be a Segment",
            error=ArgumentTypeError, argument="segments[1]")


@pytest.mark.parametrize("closed", ["no", "false", 0, 1, None, 1.0])
def test_closed_must_be_a_bool(closed):
    """``Track(..., closed='no')`` was a closed track."""
    refused(lambda: Track("t", closed, (Segment(50.0),)), "closed", "True (a lap) or False", error=ArgumentTypeError,
            argument="closed")
    refused(lambda: Track("t", closed, (), np.array([0.0, 10.0]), np.zeros(2)), "closed", error=ArgumentTypeError,
            argument="closed")


def test_a_numpy_bool_is_a_bool():
    track = Track("t", np.bool_(False), (Segment(50.0),))
    assert track.closed is False and track.mesh(1.0).closed is False


wild_number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10),
                        st.sampled_from([0.0, -0.0, 1.0, -1.0, 5e-324, 1e300]), st.booleans(), st.text(max_size=3),
                        st.none())


@settings(max_examples=examples(300), deadline=None)
@given(length=wild_number, radius=wild_number, direction=wild_number)
def test_fuzz_segments(length, radius, direction):
    """Any Segment(length, radius, direction): a straight or an arc with the curvature it says, or an
    ArgumentError naming the field."""
    try:
        g = Segment(length, radius, direction)
    except ArgumentError as exc:
        assert exc.argument in ("length_m", "radius_m", "direction") and "\n" not in str(exc)
        return
    assert math.isfinite(g.length_m) and g.length_m > 0
    assert direction in (-1, 0, 1) and not isinstance(direction, bool)
    if direction == 0:
        assert radius == 0 and g.curvature_1pm == 0.0 and g.kind == "straight"
    else:
        assert math.isfinite(radius) and radius > 0 and g.curvature_1pm == direction / radius
        assert g.kind == ("left" if direction > 0 else "right")


# ----------------------------------------------------------------------------- station arrays, mesh sizes

@pytest.mark.parametrize("track, ds", [
    (Track("huge", False, (Segment(2e9),)), 0.5),                 # a 2e9 m segment built in Python
    (Track("lap", True, (Segment(1000.0),)), 1e-6),                # ds 1e-6
    (Track("lap", True, (Segment(1000.0),)), 1e-4),                # below the smallest ds
    (Track("long", False, (Segment(99e3),) * 10), 0.1),            # 1e7 nodes
    (Track("st", False, (), np.array([0.0, 1e6]), np.zeros(2)), 0.01),
])
def test_mesh_size_is_refused_up_front(track, ds):
    msg = refused(lambda: track.mesh(ds), "ds", error=ArgumentError, argument="ds")
    assert "limit" in msg or "smallest" in msg
    if track.segments:
        refused(lambda: mesh_optimumlap(track, ds), "ds", error=ArgumentError, argument="ds")


def test_mesh_limit_message_gives_a_spacing_that_works():
    track = Track("long", False, (Segment(99e3),) * 10)
    msg = refused(lambda: track.mesh(0.1), "ds >=", error=ArgumentError, argument="ds")
    ds = float(msg.rsplit("ds >= ", 1)[1].split()[0]) * 1.001
    assert limits.check_mesh_size(track.length, ds) <= limits.MAX_MESH_NODES
    assert track.mesh(5.0).n == 198_001                      # well inside the limit: meshed


@pytest.mark.parametrize("s, k, field", [
    ([0.0, 1.0, 2.0], [0.0, 0.0], "station_curvature_1pm"),
    ([0.0, 2.0, 1.0], [0.0, 0.0, 0.0], "station_s_m"),
    ([0.0, 1.0, 1.0], [0.0, 0.0, 0.0], "station_s_m"),
    ([0.0, math.nan, 2.0], [0.0, 0.0, 0.0], "station_s_m"),
    ([0.0, 1.0, 2.0], [0.0, math.inf, 0.0], "station_curvature_1pm"),
    ([[0.0, 1.0]], [[0.0, 0.0]], "station_s_m"),
    ([0.0], [0.0], "station_s_m"),
    (["a", "b"], [0.0, 0.0], "station_s_m"),
])
def test_station_track_arrays_name_the_field(s, k, field):
    refused(lambda: Track("t", False, (), s, k, source="<api>"), "<api>", field, error=ArgumentError,
            argument=field)


@pytest.mark.parametrize("ds", [1e-300, 5e-324, 1e-12])
def test_the_step_count_backstop_of_the_mesh_arithmetic(ds):
    """The limits (qsslap.model.limits: the smallest spacing) refuse such a spacing before any mesh is built, so
    no public call reaches this check: the mesh arithmetic's own step count, a backstop, is called directly."""
    from qsslap.model.track import _step_counts

    refused(lambda: _step_counts(np.array([57.3, 20.0]), ds), "steps", f"{MAX_MESH_STEPS:.0e}", error=ArgumentError,
            argument="ds")


def test_station_mesh_refuses_a_spacing_too_small_for_the_arithmetic():
    track = Track("st", False, station_s_m=np.array([0.0, 50.0]), station_curvature_1pm=np.array([0.0, 0.01]))
    with pytest.raises(ArgumentError, match="^ds: "):
        track.mesh(1e-300)
    assert track.mesh(0.5).n == 101


# ----------------------------------------------------------------------------- sliver segments

SLIVER_TRACKS = {
    "straight sliver": (Segment(50.0), Segment(1e-15), Segment(50.0)),
    "corner sliver": (Segment(50.0), Segment(1e-15, 10.0, 1), Segment(50.0)),
    "first": (Segment(1e-15, 10.0, 1), Segment(50.0), Segment(30.0, 15.0, -1)),
    "last": (Segment(50.0), Segment(30.0, 15.0, -1), Segment(1e-12, 8.0, 1)),
    "two": (Segment(50.0), Segment(1e-15, 10.0, 1), Segment(5e-324), Segment(40.0, 20.0, 1), Segment(20.0)),
}


@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("name", list(SLIVER_TRACKS))
def test_a_sliver_segment_gives_finite_results(name, closed, compat):
    """A 1e-15 m segment between two normal ones gave NaN energy, fuel and CO2 with status 0."""
    track = Track(name, closed, SLIVER_TRACKS[name])
    res = qsslap.simulate(CAR, track, compat=compat)
    assert_finite_result(res)
    kept = Track(name, closed, tuple(g for g in track.segments if g.length_m >= MIN_SEGMENT_M))
    assert res.kpis["distance_m"] == pytest.approx(qsslap.simulate(CAR, kept, compat=compat).kpis["distance_m"],
                                                   abs=1e-9)


def test_a_sliver_is_merged_into_the_boundary_node_with_its_curvature():
    segs = SLIVER_TRACKS["corner sliver"]
    mesh = Track("s", False, segs).mesh(0.5)
    plain = Track("p", False, (segs[0], segs[2])).mesh(0.5)
    np.testing.assert_array_equal(mesh.s_m, plain.s_m)
    assert np.all(np.diff(mesh.s_m) > 0.0)
    at = int(np.searchsorted(mesh.s_m, 50.0))
    assert mesh.curvature_1pm[at] == 0.1 and plain.curvature_1pm[at] == 0.0  # the corner still limits the speed
    np.testing.assert_array_equal(np.delete(mesh.curvature_1pm, at), np.delete(plain.curvature_1pm, at))
    res = qsslap.simulate(CAR, Track("s", False, segs))
    vlim = float(envelope.corner_speed_limit_mps(CAR.without_overrides().params(), 0.1, 0.0))
    assert res.channels["v_mps"].iloc[at] == pytest.approx(vlim, rel=1e-9)


def test_a_track_of_slivers_only_is_refused():
    track = Track("tiny", False, (Segment(1e-9), Segment(1e-9, 5.0, 1)))
    refused(lambda: qsslap.simulate(CAR, track), "segments", f"{MIN_SEGMENT_M:g} m")


@pytest.mark.parametrize("path", sorted((ROOT / "tracks").glob("*.csv")), ids=lambda p: p.stem)
def test_the_default_mesh_of_the_bundled_tracks_has_no_merged_segment(path):
    track = qsslap.load_track(path)
    assert all(g.length_m >= MIN_SEGMENT_M for g in track.segments)  # the merge never runs on them
    mesh = track.mesh(0.5)
    assert np.all(np.diff(mesh.s_m) > 0.0)
    assert mesh_optimumlap(track, 0.25).n > 2
