"""The slave refuses what it cannot run: every non-finite or out-of-range input, parameter, step and
experiment, a value of the wrong type and a non-finite output, with one line naming the variable (the slave's
RefusedCall, fmi2Error through the native layer); a refused set changes nothing."""

from __future__ import annotations

import math

import pytest

from tests.fmu.slave_helpers import get_value, make_resources, new_slave, set_value, slave_module

pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")

NAN, INF = math.nan, math.inf


@pytest.fixture(scope="module")
def resources(tmp_path_factory):
    return make_resources(tmp_path_factory.mktemp("resources"))


@pytest.fixture
def make(resources):
    def new(initialise=True, **start):
        return new_slave(resources, initialise, **start)

    return new


def _refused(call, name, *words):
    with pytest.raises(slave_module().RefusedCall) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(name), msg
    for w in words:
        assert w in msg, msg
    return msg


def _outputs(s, names):
    return {n: get_value(s, n) for n in names}


QUERY_OUT = ("corner_speed_limit_mps", "accel_available_mps2", "decel_available_mps2", "op.torque_Nm")
TD_OUT = ("v_mps", "s_m", "ax_mps2", "td.drive_force_N", "td.corner_speed_limit_mps")


@pytest.mark.parametrize(("name", "value", "words"), [
    ("throttle", NAN, ("finite",)),
    ("throttle", INF, ("finite",)),
    ("brake", NAN, ("finite",)),
    ("brake", -INF, ("finite",)),
    ("curvature_1pm", NAN, ("finite",)),  # dropped the traction limit (faster than on a straight)
    ("curvature_1pm", 1e300, ("-10 .. 10",)),
    ("curvature_1pm", -11.0, ("-10 .. 10",)),
    ("grade_rad", NAN, ("finite",)),
    ("grade_rad", -3.0, ("-1 .. 1",)),
    ("query.v_mps", NAN, ("finite",)),
    ("query.v_mps", -1.0, ("0 .. 1000",)),
    ("query.v_mps", 1e300, ("0 .. 1000",)),
    ("query.grade_rad", -3.0, ("-1 .. 1",)),
    ("query.grade_rad", INF, ("finite",)),
    ("query.curvature_1pm", 1e300, ("-10 .. 10",)),
    ("query.curvature_1pm", NAN, ("finite",)),
    ("query.ax_mps2", NAN, ("finite",)),
    ("query.ax_mps2", 1e6, ("-1000 .. 1000",)),
    ("batch.v_mps[3]", NAN, ("finite",)),
    ("batch.v_mps[3]", -2.0, ("0 .. 1000",)),
    ("batch.grade_rad[1]", 3.0, ("-1 .. 1",)),
    ("batch.curvature_1pm[32]", -1e300, ("-10 .. 10",)),
])
def test_bad_inputs_are_refused_and_change_nothing(make, name, value, words):
    s = make()
    set_value(s, "query.v_mps", 12.0)
    set_value(s, "query.curvature_1pm", 0.05)
    for i in range(5):
        s.do_step(i * 0.1, 0.1)
    before = _outputs(s, QUERY_OUT + TD_OUT + (name,))
    _refused(lambda: set_value(s, name, value), name, *words)
    assert _outputs(s, QUERY_OUT + TD_OUT + (name,)) == before
    s.do_step(0.5, 0.1)  # the time domain goes on, finite
    assert all(math.isfinite(x) for x in _outputs(s, TD_OUT).values())


def test_a_refused_set_of_several_inputs_changes_none(make):
    s = make()
    vrs = [s.vr["query.v_mps"], s.vr["query.curvature_1pm"]]
    _refused(lambda: s.set_real(vrs, [20.0, NAN]), "query.curvature_1pm", "finite")
    assert get_value(s, "query.v_mps") == 0.0
    vrs = [s.vr["throttle"], s.vr["grade_rad"]]
    _refused(lambda: s.set_real(vrs, [0.5, -3.0]), "grade_rad")
    assert get_value(s, "throttle") == 1.0


def test_a_refused_batch_block_changes_none(make):
    s = make()
    lo = s.vr["batch.curvature_1pm[1]"]
    vrs = list(range(lo, lo + 4 * 32))
    values = [0.0] * len(vrs)
    values[32 + 5] = NAN  # batch.v_mps[6]
    _refused(lambda: s.set_real(vrs, values), "batch.v_mps[6]", "finite")
    values[32 + 5] = -1.0
    _refused(lambda: s.set_real(vrs, values), "batch.v_mps[6]", "0 .. 1000")
    values[32 + 5] = 10.0
    s.set_real(vrs, values)
    assert get_value(s, "batch.v_mps[6]") == 10.0


@pytest.mark.parametrize("h", [NAN, INF, -INF, 0.0, -0.01, "0.1", None, True])
def test_do_step_refuses_a_bad_step(make, h):
    s = make()
    s.do_step(0.0, 0.1)
    v, x = get_value(s, "v_mps"), get_value(s, "s_m")
    _refused(lambda: s.do_step(0.1, h), "fmi2DoStep", "step size")
    assert (get_value(s, "v_mps"), get_value(s, "s_m")) == (v, x)


@pytest.mark.parametrize("t", [NAN, INF, None])
def test_do_step_refuses_a_bad_time(make, t):
    _refused(lambda: make().do_step(t, 0.1), "fmi2DoStep", "currentCommunicationPoint")


def test_a_step_beyond_the_sub_step_budget_is_taken_as_far_as_it_reaches_and_discarded(make):
    """max_substep_s = 1e-9 hung the host: a doStep needing more than MAX_SUBSTEPS_PER_STEP sub-steps takes
    that many, returns False (fmi2Discard) with the time reached in last_successful_time (the native layer's
    fmi2LastSuccessfulTime), logs a warning naming the budget, and the next step goes on from there."""
    mod = slave_module()
    s = make(max_substep_s=1e-9)
    assert s.do_step(0.0, 1.0) is False
    reached = mod.MAX_SUBSTEPS_PER_STEP * 1e-9
    assert s.last_successful_time == reached and get_value(s, "s_m") > 0.0
    assert any("fmi2DoStep" in m.msg and str(mod.MAX_SUBSTEPS_PER_STEP) in m.msg and int(m.status) == 1
               for m in s._get_log_queue()), [m.msg for m in s._get_log_queue()]
    assert s.do_step(reached, mod.MAX_SUBSTEPS_PER_STEP * 1e-9 / 10) is True  # within the budget: whole
    assert s.last_successful_time == reached + mod.MAX_SUBSTEPS_PER_STEP * 1e-9 / 10
    for h in (1e300, 1.797693134862316e+305):  # h / max_substep_s overflows to inf: the budget's 10 s
        t = make(max_substep_s=1e-3)
        assert t.do_step(0.0, h) is False
        assert t.last_successful_time == mod.MAX_SUBSTEPS_PER_STEP * 1e-3


@pytest.mark.parametrize(("start", "stop", "tol", "words"), [
    (0.0, NAN, None, ("stopTime",)),  # hung the host
    (0.0, INF, None, ("stopTime",)),
    (5.0, 1.0, None, ("stopTime", ">= startTime")),
    (NAN, 10.0, None, ("startTime",)),
    (0.0, 10.0, NAN, ("tolerance",)),
    (0.0, 10.0, -1.0, ("tolerance",)),
])
def test_setup_experiment_refuses_non_finite_times(resources, start, stop, tol, words):
    s = slave_module().QSSVehicle(instance_name="x", resources=str(resources))
    _refused(lambda: s.setup_experiment(start, stop, tol), "fmi2SetupExperiment", *words)


def test_setup_experiment_accepts_an_undefined_stop_time(resources):
    s = slave_module().QSSVehicle(instance_name="x", resources=str(resources))
    s.setup_experiment(0.0, None, None)
    s.setup_experiment(0.0, 10.0, 1e-6)


@pytest.mark.parametrize(("name", "value", "words"), [
    ("mass_kg", 1e-300, (">= 1",)),  # covered 1.5e292 m in 6 s
    ("mass_kg", 1e30, ("<= 10000",)),
    ("tyre.mu_long", 1e300, ("<= 10",)),
    ("tyre.radius_m", 1e6, ("<= 5",)),
    ("engine.rev_limit_rpm", 1.0, (">= 500",)),
    ("max_substep_s", NAN, ("finite",)),
    ("v_start_mps", -1.0, ("0 .. 200",)),
])
def test_parameter_magnitudes_are_refused(make, name, value, words):
    s = make(initialise=False)
    _refused(lambda: set_value(s, name, value), name, *words)


def test_reversed_gear_ratios_are_refused_at_initialisation(make):
    s = make(initialise=False, **{"drivetrain.gear_ratios[1]": 0.9})
    _refused(s.exit_initialization_mode, "drivetrain.gear_ratios[2]", "decrease")


def test_a_start_speed_above_the_top_speed_is_refused(make):
    s = make(initialise=False, v_start_mps=60.0)
    _refused(s.exit_initialization_mode, "v_start_mps", "top speed")


def test_a_non_finite_output_is_refused_naming_it(make):
    """A car whose lift pulls its tyres off the road (CL A = -400 m2, 1 kg) at a query far beyond its
    grip: the physics' combined friction use is inf; the get is refused, naming the output and the inputs."""
    s = make(**{"aero.lift_coefficient": -20.0, "aero.frontal_area_m2": 20.0, "mass_kg": 1.0})
    for name, value in (("query.curvature_1pm", 10.0), ("query.v_mps", 10.0), ("query.ax_mps2", 1000.0)):
        set_value(s, name, value)
    assert math.isfinite(get_value(s, "corner_speed_limit_mps"))
    _refused(lambda: get_value(s, "op.torque_Nm"), "op.grip_used", "non-finite", "query.v_mps = 10")


@pytest.mark.parametrize(("name", "value"), [("mass_kg", "heavy"), ("mass_kg", None), ("drivetrain.n_gears", INF),
                                             ("batch.n", NAN), ("throttle", "full"), ("query.v_mps", None)])
def test_a_value_of_the_wrong_type_is_refused(make, name, value):
    s = make(initialise=False)
    _refused(lambda: s._set[s.vr[name]](value), name, "must be")


def _declared_limits():
    """(name, min, max) of every Real parameter and input the interface table declares limits for."""
    iface = slave_module().interface
    out = []
    for name, var, index in iface.scalar_names():
        if var.type == "Real" and var.causality in ("parameter", "input") and var.min is not None and index <= 0:
            out.append((name, var.min, var.max))
    return out


@pytest.mark.parametrize(("name", "low", "high"), _declared_limits(), ids=lambda x: x if isinstance(x, str) else "")
def test_declared_min_and_max_are_the_refusals(make, name, low, high):
    """Declarations equal behaviour: a Real parameter or input accepts its declared min and max and refuses the
    next double beyond each (mass_kg: min 1 kg, the floor; curvature_1pm: +-10 1/m; grade_rad: +-1 rad)."""
    s = make(initialise=False)
    for x in (low, high):
        set_value(s, name, x)
        assert get_value(s, name) == x
    if name in ("throttle", "brake"):  # pedals: declared [0, 1], a value beyond is clipped (documented), not refused
        return
    for x in (math.nextafter(low, -INF), math.nextafter(high, INF)):
        _refused(lambda x=x: set_value(s, name, x), name)


def test_mass_curvature_and_grade_declare_their_refusals():
    iface = slave_module().interface
    by = iface.BY_VARIABLE
    assert (by["mass_kg"].min, by["curvature_1pm"].min, by["curvature_1pm"].max) == (1.0, -10.0, 10.0)
    assert (by["grade_rad"].min, by["grade_rad"].max, by["query.curvature_1pm"].max) == (-1.0, 1.0, 10.0)
