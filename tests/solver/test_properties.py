"""Physics invariants of the default numerics, searched by hypothesis."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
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


@SETTINGS
@given(length=st.floats(10.0, 200.0), extra=st.floats(0.0, 100.0))
def test_longer_straight_never_shorter_in_time(length, extra):
    def t(L):
        return lap(CAR, qsslap.Track("s", False, (qsslap.Segment(L), qsslap.Segment(20.0, 9.0, 1))))

    assert t(length + extra) >= t(length) * (1 - 1e-9)


@settings(max_examples=10, deadline=None)
@given(ds=st.floats(0.1, 1.0))
def test_lap_time_independent_of_ds(ds):
    ref = lap(CAR, ds=0.1)
    assert abs(lap(CAR, ds=ds) / ref - 1) < 0.005
