"""The fuzz test of the FMU's inputs: random sequences of sets (inputs, parameters, batch), steps and
gets on the in-process slave.  Each call is accepted, with every output finite, or refused with one
line naming the variable (or the FMI call), raised as the slave's RefusedCall; each case finishes
within the deadline."""

from __future__ import annotations

import math
import os

import pytest

pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")
hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from qsslap_vehicle import interface  # noqa: E402
from tests.fmu.slave_helpers import make_resources, new_slave, slave_module  # noqa: E402
from tests.helpers import examples  # noqa: E402

INPUTS = list(interface.QUERY_INPUTS + interface.DRIVE_INPUTS) + ["batch.v_mps[1]", "batch.curvature_1pm[2]",
                                                                  "batch.grade_rad[1]", "batch.ax_mps2[3]"]
PARAMETERS = ["mass_kg", "tyre.radius_m", "tyre.mu_long", "tyre.mu_lat", "aero.lift_coefficient",
              "aero.drag_coefficient", "engine.rev_limit_rpm", "engine.power_limit_W", "scaling.power_factor",
              "drivetrain.final_drive_ratio", "drivetrain.gear_ratios[1]", "drivetrain.gear_ratios[5]",
              "engine.torque_Nm[2]", "engine.speed_rpm[1]", "top_speed_mps", "drivetrain.shift_speeds_mps[1]",
              "v_start_mps", "max_substep_s", "tyre.load_sensitivity_long_per_kgf", "tyre.reference_mass_lat_kg"]
INTEGERS = ["drivetrain.n_gears", "engine.n_points", "batch.n"]
BOOLEANS = ["time_domain", "use_stored_shift_speeds", "engine.electric"]
OUTPUTS = ["v_mps", "s_m", "ax_mps2", "engine_speed_radps", "td.drive_force_N", "td.brake_force_N",
           "td.resistance_N", "td.power_W", "td.fuel_rate_kgps", "td.grip_used", "td.corner_speed_limit_mps",
           "td.accel_available_mps2", "td.decel_available_mps2", "corner_speed_limit_mps", "accel_available_mps2",
           "decel_available_mps2", "op.torque_Nm", "op.power_W", "op.fuel_rate_kgps", "op.grip_used",
           "op.resistance_N", "batch.v_mps[1]", "batch.accel_available_mps2[1]", "batch.corner_speed_limit_mps[2]",
           "batch.power_W[3]", "effective.top_speed_mps"]

reals = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2.0, max_value=2.0),
    st.floats(min_value=0.0, max_value=60.0),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e300, -1e300, 1e30, 0.5, 1.0, 1e-9, 3.0, -3.0]),
)
# steps longer than 1 s are valid and take up to MAX_SUBSTEPS_PER_STEP sub-steps each (longer ones are taken as far
# as that reaches and discarded: test_slave_refusals.py): left out to keep a case short
steps = st.one_of(st.floats(allow_nan=True, allow_infinity=True).filter(lambda h: not h > 1.0),
                  st.floats(min_value=1e-4, max_value=0.5),
                  st.sampled_from([0.0, -0.01, 1e-300, 0.01, 0.1]))
operations = st.one_of(
    st.tuples(st.just("real"), st.sampled_from(INPUTS), reals),
    st.tuples(st.just("real"), st.sampled_from(INPUTS), reals),
    st.tuples(st.just("real"), st.sampled_from(PARAMETERS), reals),
    st.tuples(st.just("integer"), st.sampled_from(INTEGERS), st.integers(-3, 70)),
    st.tuples(st.just("boolean"), st.sampled_from(BOOLEANS), st.booleans()),
    st.tuples(st.just("step"), st.just(""), steps),
    st.tuples(st.just("init"), st.just(""), st.just(0)),
    st.tuples(st.just("get"), st.just(""), st.just(0)),
)


@pytest.fixture(scope="module")
def resources(tmp_path_factory):
    return make_resources(tmp_path_factory.mktemp("fuzz_resources"))


def _clean_refusal(exc, name):
    msg = str(exc)
    assert "\n" not in msg and len(msg) < 400, msg
    assert msg.startswith(name) or msg.startswith("fmi2"), (name, msg)


def _outputs_finite(s, refused):
    for name in OUTPUTS:
        try:
            x = s.get_real([s.vr[name]])[0]
        except refused as exc:  # an invalid combination of parameters, named by the getter's configuration
            _clean_refusal(exc, exc.args[0].split(":")[0])
            return
        assert math.isfinite(x), (name, x)


@settings(max_examples=int(os.environ.get("QSSLAP_FUZZ_EXAMPLES", examples(60))), deadline=5000)
@given(ops=st.lists(operations, max_size=10))
def test_random_calls_are_accepted_with_finite_outputs_or_refused_in_one_line(resources, ops):
    refused = slave_module().RefusedCall
    s = new_slave(resources, initialise=False)
    t = 0.0
    for kind, name, value in ops:
        try:
            if kind in ("real", "integer", "boolean"):
                getattr(s, f"set_{kind}")([s.vr[name]], [value])
            elif kind == "step":
                if s._mode != "step":
                    s.exit_initialization_mode()
                s.do_step(t, value)
                t += value
            elif kind == "init" and s._mode != "step":
                s.exit_initialization_mode()
            else:
                _outputs_finite(s, refused)
        except refused as exc:
            _clean_refusal(exc, name or "")
    _outputs_finite(s, refused)
