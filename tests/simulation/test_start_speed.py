"""A start speed above what the car can reach is refused naming the car's top speed (it was clipped to
the top speed silently); up to it, the run is the one the passes give."""

from __future__ import annotations

import pytest

import qsslap
from qsslap import ArgumentError
from qsslap.simulation.simulate import START_SPEED_TOLERANCE, make_backend, top_speed_mps
from tests.helpers import ROOT, run_cli

RS8 = ROOT / "vehicles" / "rs8.toml"
CAR = qsslap.load_vehicle(RS8)
ACCELERATION = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
SKIDPAD = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
TOP = top_speed_mps(make_backend(CAR))


def test_the_top_speed_is_the_cap_of_the_passes():
    """RS8: 133.08 km/h at the rev limit in 5th (its file's comment), the corner limit of a straight."""
    assert TOP * 3.6 == pytest.approx(133.08, abs=0.01)
    assert TOP == CAR.without_overrides().params().top_speed_mps


@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("speed", [1e9, 50.0, TOP * (1 + 2 * START_SPEED_TOLERANCE)])
@pytest.mark.parametrize("track", [ACCELERATION, SKIDPAD], ids=lambda t: t.name)
def test_a_start_speed_above_the_top_speed_is_refused(speed, track, compat):
    with pytest.raises(ArgumentError) as info:
        qsslap.simulate(CAR, track, start_speed_mps=speed, compat=compat)
    assert info.value.argument == "start_speed_mps"
    msg = str(info.value)
    top = top_speed_mps(make_backend(CAR, compat=compat))
    assert msg.startswith("start_speed_mps: ") and "\n" not in msg
    assert f"{speed:g} m/s is above the top speed of RS8, {top:.4g} m/s ({top * 3.6:.4g} km/h)" in msg


def test_a_start_speed_within_the_tolerance_starts_at_the_top_speed():
    at_top = qsslap.simulate(CAR, ACCELERATION, start_speed_mps=TOP)
    above = qsslap.simulate(CAR, ACCELERATION, start_speed_mps=TOP * (1 + 0.5 * START_SPEED_TOLERANCE))
    assert above.lap_time == at_top.lap_time
    assert above.channels["v_mps"].iloc[0] == TOP


def test_the_command_names_the_flag_and_the_top_speed(capsys):
    code, out, err = run_cli(capsys, "run", RS8, ROOT / "tracks" / "acceleration.csv", "--start-speed", "1e9")
    assert code == 2 and out == ""
    assert err == ("qsslap: error: --start-speed: 1e+09 m/s is above the top speed of RS8, 36.97 m/s (133.1 km/h): "
                   "the car cannot enter the track that fast\n")
    code, out, _ = run_cli(capsys, "run", RS8, ROOT / "tracks" / "acceleration.csv", "--start-speed", "36.97")
    assert code == 0 and "lap_time" in out
