"""Issue 15, the numerics: every example of the issue in the solver's scope, with its expected outcome.

A refusal is an InputError (ArgumentError / ArgumentTypeError for API arguments) on one line naming
the argument or the input; a result is finite (no NaN/inf time, speed, energy, fuel, CO2)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

import qsslap
from qsslap import ArgumentError, InputError, Segment, Track
from qsslap.model.track import MAX_MESH_STEPS, MIN_SEGMENT_M, mesh_optimumlap
from qsslap.simulation.simulate import make_backend
from qsslap.solver.contract import MEMBERS
from qsslap_vehicle import envelope
from qsslap_vehicle.errors import ArgumentTypeError
from tests.helpers import ROOT

CAR = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
ACCELERATION = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
SKIDPAD = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
ENDURANCE = qsslap.load_track(ROOT / "tracks" / "endurance.csv")
FINITE_KPIS = ("lap_time_s", "v_max_mps", "v_min_mps", "v_avg_mps", "energy_J", "fuel_kg", "fuel_l", "co2_kg",
               "wheel_energy_J", "braking_energy_J", "resistance_energy_J", "tank_energy_J")


def _one_line(exc_info, *words):
    msg = str(exc_info.value)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


def _assert_finite(res):
    for key in FINITE_KPIS:
        assert math.isfinite(res.kpis[key]), (key, res.kpis[key])
    assert math.isfinite(res.lap_time)
    for ch in ("t_s", "v_mps", "ax_mps2", "power_W", "fuel_rate_kgps"):
        assert np.all(np.isfinite(res.channels[ch].to_numpy())), ch


class _Walked:
    """The native physics behind another backend name: simulate() walks it with the plain-Python
    passes, as it walks the FMU backend."""

    backend = "walked"

    def __init__(self, inner):
        for name in MEMBERS:
            if name != "backend":
                setattr(self, name, getattr(inner, name))


# ----------------------------------------------------------------------------- a car that cannot move

STUCK = {
    "zero torque": {"engine.torque_Nm": (0.0,) * len(CAR["engine.torque_Nm"])},
    "power factor 1e-6": {"scaling.power_factor": 1e-6},
    "power limit 1 W": {"engine.power_limit_W": 1.0},
    "drivetrain efficiency 1e-9": {"drivetrain.efficiency": 1e-9},
}


@pytest.mark.parametrize("walked", [False, True], ids=["native", "python passes (as the FMU backend)"])
@pytest.mark.parametrize("track", [ACCELERATION, SKIDPAD, ENDURANCE], ids=lambda t: t.name)
@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("case", list(STUCK))
def test_a_car_that_cannot_move_is_refused_in_both_numerics(case, compat, track, walked):
    """compat returned lap_time_s -2.546 and v_min -74.4 m/s with status 0."""
    car = CAR.replace(STUCK[case])
    caps = _Walked(make_backend(car, compat=compat)) if walked else None
    with pytest.raises(InputError) as info:
        qsslap.simulate(car, track, compat=compat, caps=caps)
    _one_line(info, str(car.source), "the car cannot move on this track")


@pytest.mark.parametrize("changes", [{"tyre.radius_m": 1e6}, {"mass_kg": 1e30}, {"mass_kg": 1e-300},
                                     {"engine.rev_limit_rpm": 1.0}, {"tyre.mu_long": 1e300}])
def test_magnitudes_that_made_a_car_unable_to_move_are_refused_before_any_work(changes):
    with pytest.raises(InputError) as info:
        CAR.replace(changes)
    _one_line(info, next(iter(changes)))


def test_a_top_speed_below_optimumlaps_start_is_refused_in_compat():
    slow = CAR.replace({"top_speed_mps": 0.5})
    with pytest.raises(InputError) as info:
        qsslap.simulate(slow, ACCELERATION, compat="optimumlap")
    _one_line(info, "top_speed_mps", "0.5 m/s", "1 m/s")
    with pytest.raises(InputError):
        qsslap.simulate(CAR, ACCELERATION, compat="optimumlap", start_speed_mps=40.0)  # above 36.97 m/s
    _assert_finite(qsslap.simulate(slow.without_overrides(), ACCELERATION, compat="optimumlap"))


# ----------------------------------------------------------------------------- speeds and arguments

@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("argument", ["start_speed_mps", "end_speed_mps"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, -1.0, 10**400])
def test_bad_start_and_end_speeds_name_the_argument(compat, argument, value):
    with pytest.raises(ArgumentError) as info:
        qsslap.simulate(CAR, ACCELERATION, compat=compat, **{argument: value})
    assert info.value.argument == argument
    _one_line(info, argument, "finite speed >= 0")


@pytest.mark.parametrize("value", ["3", [1.0], True])
def test_a_speed_that_is_not_a_number_is_a_type_error(value):
    with pytest.raises(ArgumentTypeError) as info:
        qsslap.simulate(CAR, ACCELERATION, start_speed_mps=value)
    assert isinstance(info.value, TypeError) and info.value.argument == "start_speed_mps"


@pytest.mark.parametrize(("args", "argument", "words"), [
    ((None, ACCELERATION), "vehicle", ("Vehicle", "None")),
    (("vehicles/rs8.toml", ACCELERATION), "vehicle", ("load_vehicle", "'vehicles/rs8.toml'")),
    ((CAR, "path.csv"), "track", ("Track", "'path.csv'")),
    ((CAR, None), "track", ("None",)),
    ((CAR, ACCELERATION.segments), "track", ("tuple",)),
])
def test_simulate_names_an_argument_of_the_wrong_type(args, argument, words):
    with pytest.raises(ArgumentTypeError) as info:
        qsslap.simulate(*args)
    assert isinstance(info.value, TypeError) and info.value.argument == argument
    _one_line(info, f"{argument}: ", *words)


def test_compat_of_the_wrong_type_is_a_type_error():
    with pytest.raises(ArgumentTypeError) as info:
        qsslap.simulate(CAR, ACCELERATION, compat=1)
    assert info.value.argument == "compat"


# ----------------------------------------------------------------------------- meshes

def test_ds_100_on_the_acceleration_track():
    """run --ds 100 --compat optimumlap on the 75 m track was an IndexError."""
    with pytest.raises(ArgumentError) as info:
        qsslap.simulate(CAR, ACCELERATION, ds=100.0, compat="optimumlap")
    assert info.value.argument == "ds"
    _one_line(info, "100 m", "75 m")
    with pytest.raises(ArgumentError):
        qsslap.simulate(CAR, ACCELERATION, ds=75.0, compat="optimumlap")
    _assert_finite(qsslap.simulate(CAR, ACCELERATION, ds=100.0))  # one step per segment
    _assert_finite(qsslap.simulate(CAR, ACCELERATION, ds=74.0, compat="optimumlap"))


@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("ds", [1e-300, 5e-324, 1e-12])
def test_a_spacing_too_small_for_the_arithmetic_is_refused(compat, ds):
    """ds = 1e-300 overflowed ceil(L/ds) and silently fell back to one step per segment: now the limits
    (qsslap.model.limits: the smallest spacing) refuse it before any mesh is built, and the mesh arithmetic's
    own step-count check stays as a backstop (below)."""
    with pytest.raises(ArgumentError) as info:
        qsslap.simulate(CAR, SKIDPAD, ds=ds, compat=compat)
    assert info.value.argument == "ds"
    _one_line(info, "smallest allowed")


@pytest.mark.parametrize("ds", [1e-300, 5e-324, 1e-12])
def test_the_step_count_backstop_of_the_mesh_arithmetic(ds):
    from qsslap.model.track import _step_counts

    with pytest.raises(ArgumentError) as info:
        _step_counts(np.array([57.3, 20.0]), ds)
    assert info.value.argument == "ds"
    _one_line(info, "steps", f"{MAX_MESH_STEPS:.0e}")


def test_station_mesh_refuses_a_spacing_too_small_for_the_arithmetic():
    track = Track("st", False, station_s_m=np.array([0.0, 50.0]), station_curvature_1pm=np.array([0.0, 0.01]))
    with pytest.raises(ArgumentError, match="^ds: "):
        track.mesh(1e-300)
    assert track.mesh(0.5).n == 101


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
    """a 1e-15 m segment between two normal ones gave NaN energy, fuel and CO2 with status 0."""
    track = Track(name, closed, SLIVER_TRACKS[name])
    res = qsslap.simulate(CAR, track, compat=compat)
    _assert_finite(res)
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
    with pytest.raises(InputError) as info:
        qsslap.simulate(CAR, track)
    _one_line(info, "segments", f"{MIN_SEGMENT_M:g} m")


@pytest.mark.parametrize("path", sorted((ROOT / "tracks").glob("*.csv")), ids=lambda p: p.stem)
def test_the_default_mesh_of_the_bundled_tracks_has_no_merged_segment(path):
    track = qsslap.load_track(path)
    assert all(g.length_m >= MIN_SEGMENT_M for g in track.segments)  # the merge never runs on them
    mesh = track.mesh(0.5)
    assert np.all(np.diff(mesh.s_m) > 0.0)
    assert mesh_optimumlap(track, 0.25).n > 2


# ----------------------------------------------------------------------------- OptimumLap files

def test_olveh_with_mu_1e300_is_refused_when_read(tmp_path):
    """μ 1e300 in compat was a ZeroDivisionError."""
    from tests.io.test_readers import olveh_bytes, resign, value_offset

    body = bytearray(olveh_bytes())
    off = value_offset(bytes(body), "longfriction")
    body[off:off + 8] = struct.pack("<d", 1e300)
    path = tmp_path / "mu.OLVeh"
    path.write_bytes(resign(bytes(body)))
    with pytest.raises(InputError) as info:
        qsslap.load_vehicle(path)
    _one_line(info, str(path), "tyre.mu_long", "<= 10")


@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("track", [ACCELERATION, SKIDPAD, ENDURANCE], ids=lambda t: t.name)
def test_normal_runs_are_finite(compat, track):
    _assert_finite(qsslap.simulate(CAR, track, compat=compat))


def test_a_non_finite_profile_never_reaches_a_result():
    """The backstop after the passes: NaN/inf speeds or times, speeds through 0, zero-length steps."""
    from qsslap.simulation.simulate import _check_profile

    mesh = ACCELERATION.mesh(25.0)
    ok = np.array([1.0, 2.0, 3.0, 4.0])
    _check_profile(CAR, ACCELERATION, mesh, ok, np.ones(3))
    for v, dt, words in ((np.array([1.0, np.nan, 3.0, 4.0]), np.ones(3), "not finite"),
                         (np.array([1.0, np.inf, 3.0, 4.0]), np.ones(3), "not finite"),
                         (np.array([1.0, -2.0, 3.0, 4.0]), np.ones(3), "cannot move"),
                         (ok, np.array([1.0, np.nan, 1.0]), "cannot move")):
        with pytest.raises(InputError) as info:
            _check_profile(CAR, ACCELERATION, mesh, v, dt)
        _one_line(info, str(CAR.source), words)
    flat = Track("z", False, (Segment(1.0),))
    zero = flat.mesh(0.5)
    zero = type(zero)(np.array([0.0, 0.5, 0.5]), zero.curvature_1pm, zero.straight, zero.grade_rad, False,
                      zero.cell_curvature_1pm)
    with pytest.raises(InputError, match="zero length"):
        _check_profile(CAR, flat, zero, np.ones(3), np.ones(2))
