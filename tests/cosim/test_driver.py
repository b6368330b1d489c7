"""The driver's pure functions: profile file, lookup, pedal split, PI command (no FMU)."""

from __future__ import annotations

import pytest
from qsslap_driver import ControllerState, command, load_profile, preview_distance_m, profile_text
from qsslap_driver.controller import DEFAULTS, pedal

COLS = {"s_m": [0.0, 1.0, 2.0], "v_mps": [10.0, 12.0, 14.0], "curvature_1pm": [0.0, 0.1, 0.2],
        "grade_rad": [0.0, 0.0, 0.01], "throttle": [1.0, 0.5, 0.0], "brake": [0.0, 0.0, 1.0]}


@pytest.fixture
def profile(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text(profile_text(COLS, 2.0, True, comment="test"), encoding="utf-8")
    return load_profile(path)


def test_profile_round_trip_and_lookup(profile):
    assert profile.length_m == 2.0 and profile.closed
    at = profile.at(0.5)
    assert at["v_mps"] == pytest.approx(11.0)  # speed: linear
    assert at["curvature_1pm"] == 0.0 and at["throttle"] == 1.0  # geometry and pedal: held from the node before
    assert profile.at(1.0)["curvature_1pm"] == 0.1
    assert profile.at(2.5)["v_mps"] == pytest.approx(11.0)  # closed: wraps
    assert profile.lap_distance_m(4.25) == pytest.approx(0.25)


def test_bad_profile_names_the_problem(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("s_m,v_mps\n0,1\n1,2\n")
    with pytest.raises(ValueError, match="missing column"):
        load_profile(path)


def test_pedal_and_command():
    assert pedal(0.3) == (0.3, 0.0) and pedal(-2.0) == (0.0, 1.0)
    st = ControllerState()
    target = {"v_mps": 20.0, "throttle": 0.2, "brake": 0.0}
    th, br, err = command(target, 19.8, st, 0.01, **DEFAULTS)
    assert err == pytest.approx(0.2) and br == 0.0
    assert th == pytest.approx(0.2 + DEFAULTS["kp_per_mps"] * 0.2 + DEFAULTS["ki_per_m"] * 0.002)
    th, br, _ = command({"v_mps": 10.0, "throttle": 0.0, "brake": 0.5}, 10.1, ControllerState(), 0.0, **DEFAULTS)
    assert th == 0.0 and br == pytest.approx(0.5 + DEFAULTS["kp_per_mps"] * 0.1)


def test_integral_is_clamped():
    st = ControllerState()
    for _ in range(10000):
        command({"v_mps": 30.0, "throttle": 0.0, "brake": 0.0}, 0.0, st, 0.01, **DEFAULTS)
    assert st.integral_m * DEFAULTS["ki_per_m"] == pytest.approx(DEFAULTS["integral_limit"])


def test_preview_covers_the_communication_delay():
    assert preview_distance_m(20.0, 0.01, 1.5, 0.0) == pytest.approx(0.3)
    assert preview_distance_m(-1.0, 0.01, 1.5, 0.1) == 0.0


def test_braking_reserve_takes_the_lowest_speed_ahead(profile):
    from qsslap_driver.controller import reference

    # nodes 0, 1 m at 10 and 12 m/s (see the fixture); min over a span, wrapping on the closed track
    assert profile.min_speed_mps(0.2, 0.2) == pytest.approx(profile.at(0.2)["v_mps"])
    assert profile.min_speed_mps(0.5, 1.9) == pytest.approx(min(profile.at(0.5)["v_mps"], *profile.v_mps[1:]))
    assert profile.min_speed_mps(1.5, 2.5) == pytest.approx(min(profile.at(1.5)["v_mps"], profile.v_mps[0]))
    plain = reference(profile, 0.5, 11.0, brake_lookahead_s=0.0)
    assert plain == profile.at(0.5)
    ahead = reference(profile, 0.5, 11.0, brake_lookahead_s=0.1)  # 1.1 m ahead
    assert ahead["v_mps"] == pytest.approx(profile.min_speed_mps(0.5, 1.6))
    assert ahead["curvature_1pm"] == plain["curvature_1pm"] and DEFAULTS["brake_lookahead_s"] == 0.01


def test_feed_forward_is_the_mean_pedal_over_the_interval_the_command_acts_on(profile, tmp_path):
    from qsslap_driver.controller import reference

    # pedal (throttle - brake) held per node: +1 on [0, 1), +0.5 on [1, 2); closed at 2 m back to +1
    assert profile.mean_pedal(0.2, 0.8) == pytest.approx(1.0)
    assert profile.mean_pedal(0.8, 1.2) == pytest.approx((0.2 * 1.0 + 0.2 * 0.5) / 0.4)
    assert profile.mean_pedal(1.5, 2.5) == pytest.approx((0.5 * 0.5 + 0.5 * 1.0) / 1.0)  # wraps past the line
    assert profile.mean_pedal(0.3, 0.3) == 1.0  # empty interval: the pedal at its start
    brake_after = {**COLS, "throttle": [1.0, 0.0, 0.0], "brake": [0.0, 1.0, 1.0]}
    path = tmp_path / "open.csv"
    path.write_text(profile_text(brake_after, 2.0, False), encoding="utf-8")
    open_profile = load_profile(path)
    assert open_profile.mean_pedal(0.9, 1.3) == pytest.approx((0.1 * 1.0 - 0.3 * 1.0) / 0.4)
    assert open_profile.mean_pedal(1.8, 2.6) == pytest.approx(-1.0)  # clipped at the end of an open track
    # a braking point 0.1 m into the 0.4 m the command acts on: a quarter of full throttle, three quarters braking
    target = reference(open_profile, 1.1, 20.0, window_m=0.4)
    assert (target["throttle"], target["brake"]) == (0.0, pytest.approx(0.5))
    assert reference(open_profile, 0.5, 20.0, window_m=0.4)["throttle"] == 1.0


def test_drive_previews_and_commands(profile):
    from qsslap_driver import ControllerState, drive

    gains = {**DEFAULTS, "kp_per_mps": 0.0, "ki_per_m": 0.0, "brake_lookahead_s": 0.0}
    # at 20 m/s, h = 0.01 s: preview 1.5 steps = 0.3 m ahead, window 0.2 m: [0.75, 0.95] from s = 0.55
    throttle, brake, error, target = drive(profile, 0.55, 20.0, ControllerState(), 0.01, 0.0, **gains)
    assert target["s_m"] == pytest.approx(0.85) and (throttle, brake) == (1.0, 0.0)
    throttle, brake, _, _ = drive(profile, 0.65, 20.0, ControllerState(), 0.01, 0.0, **gains)  # [0.85, 1.05]
    assert throttle == pytest.approx((0.15 * 1.0 + 0.05 * 0.5) / 0.2) and brake == 0.0
    assert error == pytest.approx(profile.at(0.85)["v_mps"] - 20.0)
