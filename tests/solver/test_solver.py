"""The three-pass solver: periodic laps, open runs, grade, and both backends of the same passes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qsslap
from qsslap.model.track import Segment, Track, mesh_optimumlap
from qsslap_vehicle import envelope
from tests.helpers import ROOT, synthetic_car

CAR = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
SEGS = (Segment(15.0, 6.0, 1), Segment(80.0), Segment(30.0, 15.0, -1), Segment(50.0), Segment(20.0, 8.0, 1),
        Segment(60.0), Segment(25.0, 20.0, 1))


def test_periodic_lap_is_periodic_and_brakes_before_the_line():
    # the lap starts in a hairpin: the car brakes for it at the end of the previous lap
    res = qsslap.simulate(CAR, Track("t", True, SEGS), ds=0.25)
    v = res.channels["v_mps"].to_numpy()
    assert v[0] == v[-1]
    vlim = res.channels["v_limit_mps"].to_numpy()
    assert v[0] == pytest.approx(vlim[0], rel=1e-12)
    ax = res.channels["ax_mps2"].to_numpy()
    assert np.all(ax[-20:-1] < 0)  # braking into the line


@pytest.mark.parametrize("shift", [1, 3, 5])
def test_lap_time_does_not_depend_on_where_the_lap_starts(shift):
    base = qsslap.simulate(CAR, Track("t", True, SEGS), ds=0.25).lap_time
    rotated = qsslap.simulate(CAR, Track("t", True, SEGS[shift:] + SEGS[:shift]), ds=0.25).lap_time
    assert rotated == pytest.approx(base, rel=1e-9)


def test_open_run_from_a_given_speed():
    track = Track("t", False, SEGS)
    v0 = 10.0
    res = qsslap.simulate(CAR, track, start_speed_mps=v0)
    assert res.channels["v_mps"].iloc[0] == pytest.approx(min(v0, res.channels["v_limit_mps"].iloc[0]))
    standing = qsslap.simulate(CAR, track)
    assert standing.channels["v_mps"].iloc[0] == 0.0 and standing.lap_time > res.lap_time


def test_grade():
    # engine-limited synthetic car (1440 N at the wheels < 1717 N of traction), no aero
    p = synthetic_car().params()
    theta = math.radians(5.0)
    f_engine = 50.0 * 2.0 * 4.0 * 0.9 / 0.25
    assert envelope.accel_available_mps2(p, 3.0, 0.0, theta) == pytest.approx(
        (f_engine - 250.0 * 9.81 * math.sin(theta)) / 250.0, rel=1e-12)
    assert envelope.decel_available_mps2(p, 3.0, 0.0, theta) == pytest.approx(
        1.4 * 9.81 * math.cos(theta) + 9.81 * math.sin(theta), rel=1e-12)
    assert envelope.corner_speed_limit_mps(p, 0.1, theta) == pytest.approx(
        math.sqrt(1.5 * 9.81 * math.cos(theta) / 0.1), rel=1e-12)


def test_compat_mesh_reproduces_the_carry_rule():
    # 3 segments of 1.1 m at ds 0.5: nodes at 0.5, 1.0 | 1.5, 2.0 | 2.5, 3.0 and a last one at 3.3
    track = Track("t", True, (Segment(1.1), Segment(1.1, 10.0, 1), Segment(1.1, 20.0, 1)))
    mesh = mesh_optimumlap(track, 0.5)
    np.testing.assert_allclose(mesh.s_m, [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.3])
    r = 1 / mesh.curvature_1pm[2:4]
    np.testing.assert_allclose(r, [10.0 + 10.0 * 0.5 / 1.1, 10.0 + 10.0 * 1.0 / 1.1])  # ramped to 20 m


def test_default_mesh_has_nodes_on_every_boundary():
    track = Track("t", False, SEGS)
    mesh = track.mesh(0.7)
    ends = np.cumsum([s.length_m for s in SEGS])
    for e in ends:
        assert np.min(np.abs(mesh.s_m - e)) < 1e-9
    assert np.all(np.diff(mesh.s_m) <= 0.7 + 1e-12)


@pytest.mark.parametrize("ds", [0, -0.5, math.nan, math.inf, "0.5", None, True])
@pytest.mark.parametrize("mesh", ["segments", "stations", "optimumlap"])
def test_every_mesh_checks_ds_once_naming_the_argument(ds, mesh):
    from qsslap.model.track import check_ds, mesh_segments, mesh_stations

    seg_track = Track("t", True, SEGS)
    station_track = Track("s", False, station_s_m=np.array([0.0, 10.0, 20.0]),
                          station_curvature_1pm=np.array([0.0, 0.05, 0.0]))
    make = {"segments": lambda: mesh_segments(seg_track, ds), "stations": lambda: mesh_stations(station_track, ds),
            "optimumlap": lambda: mesh_optimumlap(seg_track, ds)}[mesh]
    with pytest.raises(qsslap.ArgumentError, match="^ds: mesh spacing must be a positive number of metres") as e:
        make()
    assert e.value.argument == "ds"
    with pytest.raises(qsslap.ArgumentError):
        check_ds(ds)


def test_check_ds_accepts_numbers():
    from qsslap.model.track import check_ds

    assert check_ds(1) == 1.0 and check_ds(np.float64(0.25)) == 0.25 and check_ds(0.5) == 0.5
    with pytest.raises(qsslap.ArgumentError, match="^ds: mesh spacing"):
        qsslap.simulate(CAR, Track("t", True, SEGS), ds=-1.0)
