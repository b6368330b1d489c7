"""What simulate() and run_event() refuse, and that what they return is finite: a car that cannot move on the
track, a start or end speed that is not a finite speed >= 0, an argument of the wrong type, a spacing too
coarse for the track or too fine for the arithmetic, in both numerics (and through the plain-Python passes
the FMU backend uses).

A refusal is an InputError (ArgumentError / ArgumentTypeError for API arguments) on one line naming
the argument or the input; a result is finite (no NaN/inf time, speed, energy, fuel, CO2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qsslap
from qsslap import ArgumentError, InputError, Segment, Track
from qsslap.simulation.simulate import make_backend
from qsslap.solver.contract import MEMBERS
from qsslap_vehicle.errors import ArgumentTypeError
from tests.helpers import ROOT, assert_finite_result

CAR = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
ACCELERATION = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
SKIDPAD = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
ENDURANCE = qsslap.load_track(ROOT / "tracks" / "endurance.csv")


def _one_line(exc_info, *words):
    msg = str(exc_info.value)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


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
    """OptimumLap's numerics returned lap_time_s -2.546 and v_min -74.4 m/s with status 0."""
    car = CAR.replace(STUCK[case])
    caps = _Walked(make_backend(car, compat=compat)) if walked else None
    with pytest.raises(InputError) as info:
        qsslap.simulate(car, track, compat=compat, caps=caps)
    _one_line(info, str(car.source), "the car cannot move on this track")


def test_a_top_speed_below_optimumlaps_start_is_refused_in_compat():
    slow = CAR.replace({"top_speed_mps": 0.5})
    with pytest.raises(InputError) as info:
        qsslap.simulate(slow, ACCELERATION, compat="optimumlap")
    _one_line(info, "top_speed_mps", "0.5 m/s", "1 m/s")
    with pytest.raises(InputError):
        qsslap.simulate(CAR, ACCELERATION, compat="optimumlap", start_speed_mps=40.0)  # above 36.97 m/s
    assert_finite_result(qsslap.simulate(CAR, ACCELERATION, compat="optimumlap"))  # without the override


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


@pytest.mark.parametrize("kwargs, argument", [
    ({"staged_m": "0.3"}, "staged_m"),
    ({"laps": "2"}, "laps"),
    ({"laps": float("nan")}, "laps"),
    ({"start": "flying"}, "start"),
    ({"start": ["standing"]}, "start"),
    ({"track": 3}, "track"),
])
def test_run_event_names_the_bad_argument(kwargs, argument):
    from qsslap.simulation.events import run_event

    car = CAR
    event = "endurance" if "laps" in kwargs else "acceleration"
    with pytest.raises(ArgumentError) as e:
        run_event(event, car, **kwargs)
    assert e.value.argument == argument and str(e.value).startswith(f"{argument}: ")


def test_run_event_needs_a_vehicle():
    from qsslap.simulation.events import run_event

    with pytest.raises(ArgumentTypeError, match="^vehicle: must be a Vehicle"):
        run_event("skidpad", str(ROOT / "vehicles" / "rs8.toml"))



# ----------------------------------------------------------------------------- spacings

def test_a_spacing_longer_than_the_track_is_refused_in_compat_only():
    """``run --ds 100 --compat optimumlap`` on the 75 m track was an IndexError; the default numerics take one
    step per segment."""
    with pytest.raises(ArgumentError) as info:
        qsslap.simulate(CAR, ACCELERATION, ds=100.0, compat="optimumlap")
    assert info.value.argument == "ds"
    _one_line(info, "100 m", "75 m")
    with pytest.raises(ArgumentError):
        qsslap.simulate(CAR, ACCELERATION, ds=75.0, compat="optimumlap")
    assert_finite_result(qsslap.simulate(CAR, ACCELERATION, ds=100.0))  # one step per segment
    assert_finite_result(qsslap.simulate(CAR, ACCELERATION, ds=74.0, compat="optimumlap"))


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


# ----------------------------------------------------------------------------- finite results


@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("track", [ACCELERATION, SKIDPAD, ENDURANCE], ids=lambda t: t.name)
def test_normal_runs_are_finite(compat, track):
    assert_finite_result(qsslap.simulate(CAR, track, compat=compat))


def test_a_non_finite_profile_never_reaches_a_result():
    """The backstop after the passes: NaN/inf speeds or times, speeds through 0, zero-length steps.  The checks
    before the passes refuse every input known to produce such a profile, so the backstop is called directly."""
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
