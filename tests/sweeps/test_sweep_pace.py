"""A sweep's time estimate comes from the rate measured after its warm-up (the first chunk: compiling
or loading the solver, starting workers), is said once, and not at all where little time is left."""

from __future__ import annotations

from qsslap.sweeps.run import Pace


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_the_warm_up_chunk_is_not_a_rate_and_the_estimate_is_said_once():
    clock = Clock()
    pace = Pace(10_000, clock=clock)
    clock.t = 30.0  # a first chunk of 100 setups that took 30 s (compiling): no estimate from it
    assert pace.update(100) is None
    clock.t = 31.0  # 100 more in 1 s: not yet 2 s measured
    assert pace.update(100) is None
    clock.t = 32.0  # 200 setups in 2 s after the warm-up: 100 setups/s, 9,700 left
    assert pace.update(100) == "100 setups/s after warm-up: about 97 s left"
    clock.t = 40.0
    assert pace.update(800) is None  # said once


def test_a_sweep_about_to_end_gets_no_estimate():
    clock = Clock()
    pace = Pace(1_000, clock=clock)
    clock.t = 5.0
    pace.update(500)
    clock.t = 7.0
    assert pace.update(400) is None  # 100 left at 200 setups/s: 0.5 s, not worth saying
    clock.t = 20.0
    assert pace.update(100) is None


def test_long_estimates_are_in_minutes_and_hours():
    clock = Clock()
    pace = Pace(1_000_000, clock=clock)
    pace.update(256)
    clock.t = 4.0
    assert pace.update(2_000) == "500 setups/s after warm-up: about 33 min left"
    pace = Pace(10_000_000, clock=clock)
    clock.t = 0.0
    pace.update(256)
    clock.t = 4.0
    assert pace.update(2_000) == "500 setups/s after warm-up: about 5.6 h left"
