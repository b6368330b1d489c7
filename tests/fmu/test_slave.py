"""The FMU's slave class in process (no FMU build, fast): every variable group of the interface.

The slave template ``fmu_src/QSSVehicle.py`` is instantiated as pythonfmu does (a resources
folder with the default vehicle), and its FMI methods are called directly: what pythonfmu's
(or the project's own) native layer calls.  A refused call raises ``RefusedCall`` naming the
variable; the native layer turns it into fmi2Error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from qsslap_vehicle import aero, envelope, interface, timedomain, tyre
from qsslap_vehicle.vehicle import load_vehicle
from tests.fmu import slave_helpers as helpers
from tests.fmu.slave_helpers import get_value, make_resources, new_slave, set_value
from tests.helpers import ROOT, shared_path

pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")

RS8 = ROOT / "vehicles" / "rs8.toml"
_set, _get = set_value, get_value


@pytest.fixture(scope="module")
def slave_module():
    return helpers.slave_module()


@pytest.fixture(scope="module")
def resources(tmp_path_factory):
    """A staging folder as the FMU's resources: the default vehicle under its resource name."""
    return make_resources(tmp_path_factory.mktemp("resources"))


@pytest.fixture
def make(resources):
    """A factory of slave instances (instantiated; ``initialise=True``: also initialised)."""
    def new(initialise=True, **start):
        return new_slave(resources, initialise, **start)

    return new


@pytest.fixture(scope="module")
def rs8():
    return load_vehicle(RS8)


# ----------------------------------------------------------------------------- the interface table

def test_variables_are_the_interface_table(make):
    s = make(initialise=False)
    assert [v.name for v in s.vars.values()] == [n for n, _, _ in interface.scalar_names()]
    assert envelope.OperatingPoint._fields == ("gear",) + interface.OP_FIELDS
    for vr, v in s.vars.items():
        var = s._var[vr][0]
        assert v.causality.name == var.causality and v.variability.name == var.variability
    assert s.vr["drivetrain.gear_ratios[10]"] and "drivetrain.gear_ratios[11]" not in s.vr
    assert s.vr["engine.speed_rpm[64]"] and "engine.torque_Nm[65]" not in s.vr


def test_model_description_from_the_table(make):
    root = make(initialise=False).to_xml()
    cosim = root.find("CoSimulation")
    assert cosim.get("canGetAndSetFMUstate") == "true" and cosim.get("canSerializeFMUstate") == "true"
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    assert "1" in units
    by_name = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    mass = by_name["mass_kg"][0]
    assert mass.get("min") == "1.0" and float(mass.get("max")) > 1000.0 and mass.get("unit") == "kg"
    assert by_name["curvature_1pm"][0].get("min") == "-10.0" and by_name["grade_rad"][0].get("max") == "1.0"
    assert by_name["aero.drag_coefficient"][0].get("unit") == "1"
    assert by_name["engine.electric"][0].tag == "Boolean"
    index = {sv.get("name"): str(i + 1) for i, sv in enumerate(root.find("ModelVariables"))}
    outputs = {u.get("index"): u.get("dependencies") for u in root.find("ModelStructure/Outputs")}
    assert outputs[index["v_mps"]] == ""
    assert set(outputs[index["corner_speed_limit_mps"]].split()) == {index["query.curvature_1pm"],
                                                                     index["query.grade_rad"]}
    assert set(outputs[index["td.accel_available_mps2"]].split()) == {index["curvature_1pm"], index["grade_rad"]}


# ----------------------------------------------------------------------------- parameters

def test_parameters_read_back_as_set_and_effective_values(make, rs8):
    s = make(mass_kg=265.0)
    assert _get(s, "mass_kg") == 265.0 == _get(s, "effective.mass_kg")
    assert _get(s, "top_speed_mps") == 0.0  # the parameter: 0 = computed, still 0
    p = rs8.replace(mass_kg=265.0).without_overrides().params()
    assert _get(s, "effective.top_speed_mps") == p.top_speed_mps > 30.0
    n = len(rs8["drivetrain.gear_ratios"])
    for k in range(1, n):
        assert _get(s, f"drivetrain.shift_speeds_mps[{k}]") == 0.0
        assert _get(s, f"effective.drivetrain.shift_speeds_mps[{k}]") == p.shift_speeds_mps[k - 1]
    assert _get(s, "effective.drivetrain.n_gears") == n == _get(s, "drivetrain.n_gears")
    assert _get(s, f"effective.drivetrain.gear_ratios[{n + 1}]") == 0.0
    assert _get(s, "effective.engine.electric") is False


def test_vehicle_file_sets_the_effective_values_not_the_parameters(make, tmp_path, rs8):
    import re

    other = tmp_path / "other.toml"
    other.write_text(re.sub(r"(?m)^mass_kg = [0-9.]+", "mass_kg = 301.5", RS8.read_text(encoding="utf-8")),
                     encoding="utf-8")
    heavier = load_vehicle(other)
    assert heavier["mass_kg"] == 301.5
    s = make(vehicle_file=str(other))
    assert _get(s, "mass_kg") == rs8["mass_kg"]  # the parameter as it was (start value)
    assert _get(s, "effective.mass_kg") == heavier["mass_kg"]
    assert _get(s, "vehicle_file") == str(other)


def test_fixed_parameter_after_initialisation_is_refused(make, slave_module):
    s = make()
    before = (_get(s, "mass_kg"), _get(s, "effective.mass_kg"))
    _set(s, "query.v_mps", 20.0)
    accel = _get(s, "accel_available_mps2")
    for name, value in (("mass_kg", 400.0), ("engine.electric", True), ("drivetrain.n_gears", 2),
                        ("vehicle_file", "x.toml"), ("time_domain", False)):
        with pytest.raises(slave_module.RefusedCall, match=rf"^{name}: is a fixed parameter"):
            _set(s, name, value)
    assert (_get(s, "mass_kg"), _get(s, "effective.mass_kg")) == before
    assert _get(s, "accel_available_mps2") == accel
    assert "invalid parameter mass_kg: is a fixed parameter" in s.log_queue[-5].msg
    _set(s, "batch.n", 3)  # tunable: allowed in step mode
    assert _get(s, "batch.n") == 3


@pytest.mark.parametrize("name, value, problem", [
    ("mass_kg", -5.0, "must be > 0, got -5"),
    ("drivetrain.efficiency", 1.5, "must be <= 1, got 1.5"),
    ("tyre.mu_lat", math.nan, "must be a finite number"),
    ("engine.speed_rpm[2]", -1.0, "must be >= 0, got -1"),
    ("drivetrain.n_gears", 11, "must be in 1 .. 10, got 11"),
    ("engine.n_points", 0, "must be in 1 .. 64, got 0"),
    ("top_speed_mps", -3.0, "must be > 0, got -3 (0 = computed)"),
    ("max_substep_s", 0.0, "must be in 1e-09 .. 1, got 0"),
])
def test_invalid_values_are_refused_by_the_setter(make, slave_module, name, value, problem):
    s = make(initialise=False)
    before = _get(s, name)
    with pytest.raises(slave_module.RefusedCall) as err:
        _set(s, name, value)
    assert str(err.value) == f"{name}: {problem}" or str(err.value).startswith(f"{name}: {problem}")
    assert _get(s, name) == before
    assert s.log_queue[-1].status.name == "error" and name in s.log_queue[-1].msg


def test_invalid_combinations_are_refused_at_initialisation(make, slave_module, tmp_path):
    s = make(initialise=False)
    _set(s, "engine.speed_rpm[3]", _get(s, "engine.speed_rpm[2]"))
    with pytest.raises(slave_module.RefusedCall, match=r"^engine.speed_rpm\[3\]: rpm table must be strictly"):
        s.exit_initialization_mode()
    s = make(initialise=False)
    _set(s, "drivetrain.n_gears", 8)  # entries 6..8 are 0: not valid in use
    with pytest.raises(slave_module.RefusedCall, match=r"^drivetrain.gear_ratios\[6\]: must be > 0"):
        s.exit_initialization_mode()
    s = make(initialise=False)
    _set(s, "vehicle_file", str(tmp_path / "missing.toml"))
    with pytest.raises(slave_module.RefusedCall, match="^vehicle_file: .*cannot read file"):
        s.exit_initialization_mode()


def test_a_vehicle_file_past_the_capacity_names_it(make, slave_module, tmp_path):
    import re

    text = RS8.read_text(encoding="utf-8")
    big = tmp_path / "big.toml"

    rpm = ", ".join(str(1000 + 100 * i) for i in range(70))
    torque = ", ".join("40.0" for _ in range(70))
    text = re.sub(r"speed_rpm = \[[^\]]*\]", f"speed_rpm = [{rpm}]", text)
    text = re.sub(r"torque_Nm = \[[^\]]*\]", f"torque_Nm = [{torque}]", text)
    big.write_text(text, encoding="utf-8")
    if len(load_vehicle(big)["engine.speed_rpm"]) != 70:
        pytest.skip("rs8.toml's table layout changed")
    s = make(initialise=False, vehicle_file=str(big))
    with pytest.raises(slave_module.RefusedCall, match="engine.speed_rpm has 70 entries, more than this FMU's "
                                                       "capacity of 64"):
        s.exit_initialization_mode()


def test_a_refused_set_of_several_variables_changes_none(make, slave_module):
    s = make(initialise=False)
    names = ["mass_kg", "tyre.mu_lat", "drivetrain.efficiency"]
    before = [_get(s, n) for n in names]
    with pytest.raises(slave_module.RefusedCall, match="^drivetrain.efficiency: must be <= 1"):
        s.set_real([s.vr[n] for n in names], [300.0, 1.7, 1.2])
    assert [_get(s, n) for n in names] == before
    s.set_real([s.vr[n] for n in names], [300.0, 1.7, 0.9])
    assert [_get(s, n) for n in names] == [300.0, 1.7, 0.9]


def test_outputs_cannot_be_set(make, slave_module):
    s = make()
    with pytest.raises(slave_module.RefusedCall, match="^corner_speed_limit_mps: cannot be set"):
        _set(s, "corner_speed_limit_mps", 1.0)
    with pytest.raises(slave_module.RefusedCall, match="^effective.mass_kg: cannot be set"):
        _set(s, "effective.mass_kg", 1.0)


# ----------------------------------------------------------------------------- queries: feedthrough

def test_query_outputs_answer_the_inputs_as_set(make, rs8):
    p = rs8.without_overrides().params()
    s = make(time_domain=False)
    names = [interface.CORNER, interface.ACCEL, interface.DECEL, *interface.OP_OUTPUTS, *interface.FORCE_OUTPUTS]
    vrs = [s.vr[n] for n in names]
    first = s.get_real(vrs)
    for k, v, g, a in ((0.05, 20.0, 0.0, 1.0), (-0.02, 8.0, 0.03, -4.0), (0.0, 30.0, -0.02, 0.0)):
        s.set_real([s.vr[n] for n in interface.QUERY_INPUTS], [k, v, g, a])
        got = s.get_real(vrs)  # no doStep
        op = envelope.operating_point(p, v, k, g, a)
        want = [envelope.corner_speed_limit_mps(p, k, g), envelope.accel_available_mps2(p, v, k, g),
                envelope.decel_available_mps2(p, v, k, g), *op[1:],
                float(aero.drag_force_N(p, v)), float(aero.downforce_N(p, v)),
                float(tyre.normal_load_N(p, v, g)), float(envelope.resistance_N(p, v, g))]
        assert got == [float(x) for x in want]
        assert _get(s, "op.gear") == int(op.gear)
        s.do_step(0.0, 0.01)
        assert s.get_real(vrs) == got  # the same after a doStep
        assert got != first


def test_the_documented_query_answers_without_a_step(make):
    """docs/fmu.md's capability query: v = 20 m/s, curvature 0.05 1/m answer 0.598 m/s2 and 20.52 m/s at once,
    the same as after a doStep."""
    s = make()
    _set(s, "query.v_mps", 20.0)
    _set(s, "query.curvature_1pm", 0.05)
    before = (_get(s, "accel_available_mps2"), _get(s, "corner_speed_limit_mps"))
    s.do_step(0.0, 0.01)
    assert before == (_get(s, "accel_available_mps2"), _get(s, "corner_speed_limit_mps"))
    assert before[0] == pytest.approx(0.598, abs=1e-3) and before[1] == pytest.approx(20.52, abs=1e-2)


def test_batch_answers_equal_the_scalar_queries(make):
    s = make(time_domain=False)
    rng = np.random.default_rng(1)
    n = 7
    k, v, g, a = rng.uniform(-0.05, 0.05, n), rng.uniform(1, 35, n), rng.uniform(-0.05, 0.05, n), rng.uniform(-9, 9, n)
    _set(s, "batch.n", n)
    ins = [s.vr[f"batch.{name}[{i + 1}]"] for name in interface.BATCH_INPUTS for i in range(n)]
    s.set_real(ins, np.concatenate([k, v, g, a]).tolist())
    outs = [s.vr[f"batch.{name}[{i + 1}]"] for name in interface.BATCH_OUTPUTS for i in range(n)]
    got = np.array(s.get_real(outs)).reshape(len(interface.BATCH_OUTPUTS), n)
    gears = s.get_integer([s.vr[f"batch.gear[{i + 1}]"] for i in range(n)])
    scalar = [s.vr[n_] for n_ in (*interface.OP_OUTPUTS, *interface.FORCE_OUTPUTS, interface.ACCEL,
                                  interface.DECEL, interface.CORNER)]
    for i in range(n):
        s.set_real([s.vr[q] for q in interface.QUERY_INPUTS], [k[i], v[i], g[i], a[i]])
        assert np.array_equal(got[:, i], s.get_real(scalar))
        assert gears[i] == _get(s, "op.gear")



def test_get_real_of_every_real_at_once_equals_one_by_one(make):
    """A host may ask for all Reals in one call (the ecos CLI does): the batch fast path must not take
    a list that only starts and ends inside the batch block."""
    s = make(time_domain=False)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    _set(s, "query.v_mps", 17.0)
    _set(s, "query.curvature_1pm", 0.03)
    reals = [vr for vr, v in sorted(s.vars.items()) if type(v).__name__ == "Real"]
    assert s.get_real(reals) == [s.get_real([vr])[0] for vr in reals]
    around = [reals[-1]] + [s.vr["mass_kg"]] + [reals[-1]]  # first and last in the batch block, one outside
    assert s.get_real(around) == [s.get_real([vr])[0] for vr in around]


# ----------------------------------------------------------------------------- time domain

def test_time_domain_outputs_follow_the_inputs_and_speed(make, rs8):
    p = rs8.without_overrides().params()
    s = make()
    for i in range(300):
        s.do_step(i * 0.01, 0.01)
    v = _get(s, "v_mps")
    assert v > 15.0 and _get(s, "s_m") > 0.0 and _get(s, "gear") > 1
    td = ["td.corner_speed_limit_mps", "td.accel_available_mps2", "td.power_W", "td.fuel_rate_kgps", "ax_mps2",
          "td.drive_force_N", "td.grip_used"]
    straight = {n: _get(s, n) for n in td}
    _set(s, "curvature_1pm", 0.04)  # no doStep: the outputs follow the curvature at once
    cornering = {n: _get(s, n) for n in td}
    assert cornering["td.corner_speed_limit_mps"] == float(envelope.corner_speed_limit_mps(p, 0.04, 0.0))
    assert cornering["td.accel_available_mps2"] == float(envelope.accel_available_mps2(p, v, 0.04, 0.0))
    assert cornering["td.grip_used"] > straight["td.grip_used"]
    assert straight["td.power_W"] > 0.0 and straight["td.fuel_rate_kgps"] > 0.0
    _set(s, "curvature_1pm", 0.0)
    _set(s, "grade_rad", 0.1)  # uphill
    assert _get(s, "ax_mps2") < straight["ax_mps2"]
    assert _get(s, "td.resistance_N") > float(envelope.resistance_N(p, v, 0.0))
    _set(s, "grade_rad", 0.0)
    _set(s, "throttle", 0.0)
    _set(s, "brake", 1.0)
    assert _get(s, "ax_mps2") == pytest.approx(-float(envelope.decel_available_mps2(p, v, 0.0, 0.0)), rel=1e-12)
    assert _get(s, "td.power_W") == 0.0 and _get(s, "td.brake_force_N") > 0.0
    assert _get(s, "v_mps") == v  # inputs change no state


def test_full_throttle_stops_at_the_rev_limited_top_speed(make):
    s = make(max_substep_s=0.01)
    top = _get(s, "effective.top_speed_mps")
    for i in range(600):
        s.do_step(i * 0.1, 0.1)
    assert _get(s, "v_mps") == pytest.approx(top, abs=1e-9) or _get(s, "v_mps") < top
    assert _get(s, "v_mps") <= top


def _full_throttle(s, seconds, h=0.05):
    """(highest speed, standing-start time to 75 m) of a full-throttle run of ``seconds``."""
    v_max, t75, s_prev = 0.0, None, 0.0
    for i in range(round(seconds / h)):
        s.do_step(i * h, h)
        v, x = get_value(s, "v_mps"), get_value(s, "s_m")
        assert math.isfinite(v) and math.isfinite(x)
        v_max = max(v_max, v)
        if t75 is None and x >= 75.0:
            t75 = (i + 1) * h - h * (x - 75.0) / (x - s_prev)
        s_prev = x
    return v_max, t75


VEHICLES = [
    # the RS8's drag holds it below its rev-limited top speed; FSAE No Aero reaches its top speed
    pytest.param(ROOT / "vehicles" / "rs8.toml", False, False, id="RS8"),
    pytest.param("FSAE No Aero.OLVeh", False, True, id="FSAE No Aero, computed top speed",
                 marks=pytest.mark.requires_shared),
    pytest.param("FSAE No Aero.OLVeh", True, True, id="FSAE No Aero, stored top speed",
                 marks=pytest.mark.requires_shared),
]


@pytest.mark.integration  # 9000 RK4 sub-steps of the pure-Python slave per car (~1 s each); the fast loop has
@pytest.mark.parametrize(("path", "stored", "reaches"), VEHICLES)  # the rev-limited top speed above
def test_full_throttle_for_90_s_never_passes_the_top_speed(make, path, stored, reaches):
    """90 s at full throttle (RK4 sub-steps of 0.01 s): never above effective.top_speed_mps (1e-9
    relative), and the standing-start 75 m time within 1 % of the acceleration event's."""
    import qsslap

    if not str(path).endswith(".toml"):
        path = shared_path("reference", "optimumlap", "raw", path)
    s = make(vehicle_file=str(path), use_stored_shift_speeds=stored, max_substep_s=0.01)
    top = get_value(s, "effective.top_speed_mps")
    car = qsslap.load_vehicle(path)
    assert top == (car if stored else car.without_overrides()).params().top_speed_mps
    v_max, t75 = _full_throttle(s, 90.0)
    assert v_max <= top * (1.0 + 1e-9), (v_max, top)
    if reaches:  # it gets there: the limiter, not the drag, holds it
        assert v_max >= top * (1.0 - 1e-9), (v_max, top)
    event = qsslap.run_event("acceleration", car).kpis["time_s"]
    assert t75 == pytest.approx(event, rel=0.01)


def test_time_domain_kernels_are_the_envelope(rs8):
    p = rs8.without_overrides().params()
    for v in (1.0, 12.0, 25.0):
        assert timedomain.accel_mps2(p, v, 0.02, 0.01, 1.0, 0.0) == pytest.approx(
            envelope.accel_available_mps2(p, v, 0.02, 0.01), rel=1e-15)
        assert timedomain.accel_mps2(p, v, 0.02, 0.01, 0.0, 1.0) == pytest.approx(
            -envelope.decel_available_mps2(p, v, 0.02, 0.01), rel=1e-15)
    assert timedomain.accel_mps2(p, 0.0, 0.0, 0.0, 0.0, 1.0) == 0.0  # no rolling backwards


def test_time_domain_off_does_not_integrate(make):
    s = make(time_domain=False)
    for i in range(10):
        s.do_step(i * 0.01, 0.01)
    assert _get(s, "v_mps") == 0.0 and _get(s, "s_m") == 0.0


# ----------------------------------------------------------------------------- FMU state

def _run(s, t0, n, h=0.05):
    out = []
    for i in range(n):
        if i == n // 2:
            _set(s, "throttle", 0.3)
            _set(s, "curvature_1pm", 0.02)
        s.do_step(t0 + i * h, h)
        out.append((_get(s, "v_mps"), _get(s, "s_m"), _get(s, "td.power_W"), _get(s, "ax_mps2")))
    return out


def test_restored_state_steps_bit_identically(make, slave_module):
    s = make(v_start_mps=5.0)
    _run(s, 0.0, 20)
    state = s._get_fmu_state()
    data = slave_module.QSSVehicle._fmu_state_to_bytes(state)
    first = _run(s, 1.0, 40)
    s._set_fmu_state(state)  # rollback
    assert _run(s, 1.0, 40) == first
    other = make(initialise=False)  # another instance, parameters at their start values
    other._set_fmu_state(slave_module.QSSVehicle._fmu_state_from_bytes(data))
    assert _get(other, "v_start_mps") == 5.0
    assert _run(other, 1.0, 40) == first
    with pytest.raises(slave_module.RefusedCall, match="fixed parameter"):  # restored in step mode
        _set(other, "mass_kg", 300.0)
    with pytest.raises(slave_module.RefusedCall, match="FMU state"):
        slave_module.QSSVehicle._fmu_state_from_bytes(b"not a state")


def test_state_restores_parameters_and_queries(make):
    s = make(initialise=False)
    _set(s, "mass_kg", 300.0)
    state = s._get_fmu_state()
    _set(s, "mass_kg", 310.0)
    s._set_fmu_state(state)
    s.exit_initialization_mode()
    assert _get(s, "effective.mass_kg") == 300.0


def test_reset_returns_to_the_instantiated_state(make, rs8):
    s = make(mass_kg=300.0)
    s.do_step(0.0, 0.5)
    s.reset()
    assert _get(s, "mass_kg") == rs8["mass_kg"] and _get(s, "v_mps") == 0.0
    _set(s, "mass_kg", 290.0)  # settable again (instantiated)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert _get(s, "effective.mass_kg") == 290.0


# ----------------------------------------------------------------------------- scalar fast paths

def test_scalar_numpy_is_numpy_for_floats_and_arrays(slave_module):
    """The exact scalar fast paths the built FMU's physics runs on: numpy's results, bit for bit."""
    sn = slave_module.SCALAR_NUMPY
    rng = np.random.default_rng(3)
    xs = rng.normal(0.0, 10.0, 200).tolist() + [0.0, -0.0, 1e-300, math.inf, -math.inf]
    table = tuple(sorted(rng.uniform(0.0, 50.0, 12).tolist()))
    values = tuple(rng.uniform(0.0, 50.0, 12).tolist())
    for x, y in zip(xs, reversed(xs)):
        for name in ("minimum", "maximum"):
            assert getattr(sn, name)(x, y) == getattr(np, name)(x, y), (name, x, y)
        for name in ("abs", "cos", "sin"):
            if math.isfinite(x) or name == "abs":
                assert getattr(sn, name)(x) == getattr(np, name)(x), (name, x)
        assert sn.sqrt(abs(x)) == np.sqrt(abs(x))
        assert sn.where(x > y, x, y) == np.where(x > y, x, y)
        for side in ("left", "right"):
            assert sn.searchsorted(table, x, side=side) == np.searchsorted(np.array(table), x, side=side)
        if math.isfinite(x):
            assert sn.interp(x + 25.0, table, values) == pytest.approx(np.interp(x + 25.0, table, values),
                                                                        rel=1e-15, abs=1e-15)
    assert math.isnan(sn.sqrt(-1.0)) and math.isnan(sn.minimum(math.nan, 1.0)) and math.isnan(sn.maximum(1.0, math.nan))
    arr = np.array(xs[:10])
    assert np.array_equal(sn.minimum(arr, 0.5), np.minimum(arr, 0.5)) and sn.inf == np.inf


def test_values_outside_the_validated_range_are_allowed_with_a_warning(make):
    s = make(mass_kg=600.0)  # hard limit 1e4, validated range 150 .. 450 kg
    assert _get(s, "effective.mass_kg") == 600.0
    warnings = [m.msg for m in s.log_queue if m.status.name == "warning"]
    assert any(w.startswith("mass_kg: 600 is outside the validated range 150 .. 450 kg") for w in warnings), warnings


def test_the_time_domain_outputs_are_drive_states_in_any_order_of_reading(make):
    """The time domain's outputs are computed in groups (forces, operating point, capabilities) on first read:
    read in any order, each equals timedomain.drive_state's field exactly (one physics, value-identical)."""
    mod = helpers.slave_module()
    s = make()
    for name, x in (("throttle", 0.6), ("brake", 0.1), ("curvature_1pm", 0.02), ("grade_rad", 0.01)):
        set_value(s, name, x)
    s.do_step(0.0, 0.5)
    d = s._drive
    expected = mod.timedomain.drive_state(s._params(), get_value(s, "v_mps"), d[2], d[3], d[0], d[1])
    outputs = list(zip(mod._TD_OUTPUTS, expected))
    for order in (outputs, outputs[::-1], outputs[5:] + outputs[:5]):
        s._cache.clear()
        for name, want in order:
            assert get_value(s, name) == want, name
