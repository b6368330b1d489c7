"""Track.mesh keeps the meshes of a track of segments (read-only), not those of a track of stations: a mesh
kept is not meshed again (the calls of the mesh functions are counted), the last MESHES_KEPT spacings and at
most MESH_NODES_KEPT nodes are kept, a pickled track or a copy carries none."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import qsslap
from qsslap.model import track as track_module
from qsslap.model.track import MESHES_KEPT, Segment, Track, mesh_segments
from qsslap_vehicle.errors import ArgumentError

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def _track():
    return Track("kept", True, (Segment(40.0), Segment(25.0, 12.0, 1), Segment(30.0), Segment(25.0, 12.0, 1),
                                Segment(10.0), Segment(30.0, 9.0, -1), Segment(20.0), Segment(20.0, 9.0, 1)))


def _same(a, b):
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))


@pytest.fixture
def meshed(monkeypatch):
    """The spacings meshed afresh, in order: each call of the mesh functions Track.mesh uses
    (:func:`mesh_segments`, :func:`mesh_stations`); a mesh kept is not meshed again."""
    calls = []

    def counted(real):
        def mesh(track, ds):
            calls.append(float(ds))
            return real(track, ds)

        return mesh

    monkeypatch.setattr(track_module, "mesh_segments", counted(track_module.mesh_segments))
    monkeypatch.setattr(track_module, "mesh_stations", counted(track_module.mesh_stations))
    return calls


def test_a_track_of_segments_meshes_once_per_spacing_and_the_mesh_is_the_computed_one(meshed):
    tr = _track()
    m1 = tr.mesh(0.5)
    assert _same(tr.mesh(0.5), m1) and _same(tr.mesh(np.float64(0.5)), m1)
    assert meshed == [0.5]  # asked three times, meshed once
    assert _same(m1, mesh_segments(tr, 0.5))  # what the mesh function computes afresh
    m2 = tr.mesh(0.25)
    assert m2.n > m1.n and _same(tr.mesh(0.5), m1)
    assert meshed == [0.5, 0.25]


def test_kept_meshes_are_read_only():
    m = _track().mesh(0.5)
    for name in ("s_m", "curvature_1pm", "straight", "grade_rad", "cell_curvature_1pm"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(m, name)[0] = 1.0


def test_only_the_last_spacings_are_kept(meshed):
    tr = _track()
    first = tr.mesh(1.0)
    later = [0.5 + 0.01 * k for k in range(MESHES_KEPT)]
    for ds in later:
        tr.mesh(ds)
    for ds in later:  # the last MESHES_KEPT spacings asked: kept
        tr.mesh(ds)
    assert meshed == [1.0, *later]
    assert _same(tr.mesh(1.0), first)  # the one asked before them: gone, meshed again (the same values)
    assert meshed == [1.0, *later, 1.0]


def test_the_meshes_kept_hold_at_most_the_node_budget(monkeypatch, meshed):
    tr = _track()
    n_half = tr.mesh(0.5).n  # 1 of 4 kept
    monkeypatch.setattr(track_module, "MESH_NODES_KEPT", n_half + 10)
    fine = tr.mesh(0.05)  # more nodes than the budget: meshed, not kept
    assert fine.n > n_half + 10
    tr.mesh(0.05)
    tr.mesh(0.5)  # still kept
    assert meshed == [0.5, 0.05, 0.05]
    tr.mesh(1.0)  # 0.5 and 1.0 together exceed the budget: the older one goes
    tr.mesh(1.0)
    assert meshed == [0.5, 0.05, 0.05, 1.0]
    tr.mesh(0.5)
    assert meshed == [0.5, 0.05, 0.05, 1.0, 0.5]


def test_a_bad_spacing_is_refused_every_time():
    tr = _track()
    for _ in range(2):
        with pytest.raises(ArgumentError, match="mesh spacing"):
            tr.mesh(0.0)


def test_a_track_of_stations_is_meshed_on_every_call(meshed):
    s = np.linspace(0.0, 100.0, 51)
    tr = Track("stations", False, station_s_m=s, station_curvature_1pm=np.zeros_like(s))
    tr.mesh(0.5)
    tr.mesh(0.5)
    assert meshed == [0.5, 0.5]
    tr.station_curvature_1pm[10:20] = 0.05  # the caller changes its arrays: the next mesh sees it
    assert tr.mesh(0.5).curvature_1pm.max() > 0.0


def test_a_pickled_track_travels_without_its_meshes_and_a_copy_keeps_none(meshed):
    tr = _track()
    plain = pickle.dumps(tr)
    tr.mesh(0.5)
    assert pickle.dumps(tr) == plain  # the mesh kept is not in the pickle
    back = pickle.loads(plain)
    assert back == tr
    back.mesh(0.5)
    dataclasses.replace(tr).mesh(0.5)
    assert meshed == [0.5, 0.5, 0.5]  # the unpickled track and the copy mesh afresh


def test_results_are_the_same_from_a_kept_mesh_and_their_channels_are_the_callers():
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    tr = qsslap.load_track(ROOT / "tracks" / "autocross.csv")
    a = qsslap.simulate(car, dataclasses.replace(tr), ds=0.5)
    tr.mesh(0.5)
    b = qsslap.simulate(car, tr, ds=0.5)
    assert a.lap_time == b.lap_time and a.kpis == b.kpis
    ch = b.channels
    ch.loc[0, "s_m"] = 99.0  # the caller's copy: writable, and the kept mesh is not changed
    assert tr.mesh(0.5).s_m[0] == 0.0
    assert qsslap.simulate(car, tr, ds=0.5).lap_time == a.lap_time
