"""Physics invariants of the default numerics, searched by hypothesis."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import qsslap
from tests.helpers import ROOT

CAR = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
TRACK = qsslap.Track("test lap", True, (
    qsslap.Segment(60.0), qsslap.Segment(25.0, 12.0, 1), qsslap.Segment(30.0), qsslap.Segment(40.0, 20.0, -1),
    qsslap.Segment(45.0), qsslap.Segment(20.0, 6.0, 1), qsslap.Segment(15.0), qsslap.Segment(35.0, 30.0, 1),
))
OPEN = qsslap.Track("sprint", False, TRACK.segments)
# 1e-9: round-off of a lap sum over thousands of steps
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
factor = st.floats(0.5, 2.0)


def lap(car, track=TRACK, ds=0.5):
    return qsslap.simulate(car, track, ds=ds).lap_time


@SETTINGS
@given(f=factor, more=st.floats(1.0, 1.5), closed=st.booleans())
def test_more_power_never_slower(f, more, closed):
    track = TRACK if closed else OPEN
    base = lap(CAR.replace({"scaling.power_factor": f}), track)
    assert lap(CAR.replace({"scaling.power_factor": f * more}), track) <= base * (1 + 1e-9)


@SETTINGS
@given(m=st.floats(150.0, 350.0), more=st.floats(1.0, 1.5), closed=st.booleans())
def test_more_mass_never_faster_on_flat_track(m, more, closed):
    track = TRACK if closed else OPEN
    base = lap(CAR.replace({"mass_kg": m}), track)
    assert lap(CAR.replace({"mass_kg": m * more}), track) >= base * (1 - 1e-9)


@SETTINGS
@given(f=factor, more=st.floats(1.0, 1.5), closed=st.booleans())
def test_more_grip_never_slower(f, more, closed):
    track = TRACK if closed else OPEN
    base = lap(CAR.replace({"scaling.grip_factor": f}), track)
    assert lap(CAR.replace({"scaling.grip_factor": f * more}), track) <= base * (1 + 1e-9)


def straight_into_corner(length_m):
    """A straight of ``length_m`` into a 20 m left-hander of radius 9 m, from a standing start."""
    return qsslap.Track("s", False, (qsslap.Segment(length_m), qsslap.Segment(20.0, 9.0, 1)))


#: The discretisation bound the straight-line property relies on [s]: the default numerics'
#: (ds = 0.5 m) lap-time error on straight_into_corner(L), 10 m <= L <= 300 m, against
#: ds = 0.01 m (itself within 1e-7 s of ds = 0.005 m at the worst L).  Measured on a scan of L (every 0.0137 m
#: up to 40 m, every 0.1 m up to 300 m): from -5.3e-5 s (L = 21.44 m) to +3.4e-4 s (L = 10.99 m,
#: 1.1e-4 of the lap); at most 4.7e-5 s from L = 40 m on.  test_straight_discretisation_error
#: checks the bound at the worst points found.
DISCRETISATION_S = 5e-4


@SETTINGS
@given(length=st.floats(10.0, 200.0), extra=st.floats(0.0, 100.0))
@example(length=10.0, extra=5.960464477539063e-08)  # found by hypothesis: 20 -> 21 steps, 2.7e-6 s faster
def test_longer_straight_never_shorter_in_time(length, extra):
    """A longer straight never makes the run shorter, to within the discretisation of the mesh.

    In the continuum it holds exactly here: the car reaches the corner's limit speed (13.0 m/s)
    10.1 m from rest, so from there on it brakes into the corner at that speed and a longer
    straight only adds distance; just below (10-10.3 m, ds = 0.01 m) the run time grows by
    >= 0.072 s per metre.  The mesh cuts each segment into ceil(L / ds) equal steps, so
    a longer straight can get one step more and its discretisation error changes with the
    step: measured jumps of up to 8.9e-5 s either way (L = 17 m: 34 -> 35 steps, the lap
    8.9e-5 s faster; the case hypothesis found: 2.7e-6 s).  No rounding rule for the step
    count removes the jump (it only moves where the count changes), so the property states the
    bound: both laps are within DISCRETISATION_S of the continuum, which is monotonic.
    """
    def t(length_m):
        return lap(CAR, straight_into_corner(length_m))

    assert t(length + extra) >= t(length) - 2.0 * DISCRETISATION_S


@pytest.mark.parametrize("length", [10.0, 10.0 + 5.960464477539063e-08, 10.9864, 15.0, 17.0, 17.0 + 1e-6, 21.4395,
                                    20.0, 21.5, 49.18, 122.79, 200.0, 300.0])
def test_straight_discretisation_error(length):
    """The bound test_longer_straight_never_shorter_in_time relies on, at the worst points found."""
    track = straight_into_corner(length)
    assert abs(lap(CAR, track) - lap(CAR, track, ds=0.01)) <= DISCRETISATION_S


@settings(max_examples=10, deadline=None)
@given(ds=st.floats(0.1, 1.0))
def test_lap_time_independent_of_ds(ds):
    ref = lap(CAR, ds=0.1)
    assert abs(lap(CAR, ds=ds) / ref - 1) < 0.005
