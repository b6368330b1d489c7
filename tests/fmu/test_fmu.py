"""The vehicle FMU, what is checked on its FMI 2.0 build: its model description, the physics bundled under
unique names, the build failing loudly, vehicles other than the default (longer tables, a vehicle file),
MiniCar (an independent FMU with the same query interface), isolation (sys.modules, host physics), two FMUs in
one process, worker processes, independent importers, bad parameters, the time-domain default experiment
and an input file, feedthrough through pythonfmu's binary, the events, exit statuses, the batch interface, a
C host.  The checks both builds share (validation, agreement with the native solver, FMU state) are
parametrised over the FMI 2.0 and FMI 3.0 builds in test_agreement.py.

The FMUs are built here (session fixtures, into a temporary directory): ``QSSVehicle`` with
``vehicles/rs8.toml`` (or a synthetic car where that file is absent), a second QSSVehicle
with another default vehicle, and MiniCar (``tests/fmu/other``), an independently written FMU
with the same query interface.  Every test here builds or loads an FMU: all are marked
``integration`` (``pytest -m "not integration"`` skips them); the slave's semantics are tested in
process, without building, in ``test_slave.py``.
"""

from __future__ import annotations

import importlib.util
import multiprocessing
import os
import shutil
import subprocess
import sys
import textwrap
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

import qsslap
from qsslap.fmu.backend import FMUVehicle, resolve_fmu_path
from qsslap.simulation.simulate import optimumlap_step_times
from qsslap.solver import passes
from tests.fmu.laps import NUMERICS, REL_TOL, SYNTHETIC_TRACKS, V_TOL_MPS, S
from tests.helpers import OPTIMUMLAP, ROOT, shared_path, synthetic_car

pytest.importorskip("fmpy", reason="fmpy is not installed (pip install -e .[fmu])")
pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")

from fmpy import read_model_description  # noqa: E402

from qsslap_vehicle import interface  # noqa: E402

pytestmark = pytest.mark.integration

OTHER = Path(__file__).parent / "other"


# ----------------------------------------------------------------------------- fixtures

def _toml(name, values):
    """A qsslap vehicle TOML from canonical values (top-level keys first, then one table per section)."""
    def fmt(x):
        return "[" + ", ".join(repr(float(y)) for y in x) + "]" if isinstance(x, (tuple, list)) else repr(float(x))

    top = [f"{k} = {fmt(v)}" for k, v in values.items() if "." not in k]
    sections = {}
    for k, v in values.items():
        if "." in k:
            sec, key = k.split(".", 1)
            sections.setdefault(sec, []).append(f"{key} = {fmt(v)}")
    body = [f"name = {name!r}".replace("'", '"'), *top]
    for sec, lines in sections.items():
        body += ["", f"[{sec}]", *lines]
    return "\n".join(body) + "\n"


def _synthetic_toml_values(**changes):
    """A multi-gear car with aero and load-sensitive tyres (for where vehicles/rs8.toml is absent)."""
    values = {
        "mass_kg": 280.0, "aero.drag_coefficient": 1.2, "aero.lift_coefficient": 2.5, "aero.frontal_area_m2": 1.1,
        "tyre.radius_m": 0.23, "tyre.rolling_resistance_coefficient": 0.015, "tyre.mu_long": 1.5, "tyre.mu_lat": 1.6,
        "tyre.load_sensitivity_long_per_kgf": 0.0006, "tyre.load_sensitivity_lat_per_kgf": 0.0008,
        "tyre.reference_mass_long_kg": 280.0, "tyre.reference_mass_lat_kg": 280.0,
        "drivetrain.driven_weight_fraction": 0.55, "drivetrain.efficiency": 0.88, "drivetrain.final_drive_ratio": 3.4,
        "drivetrain.gear_ratios": (2.73, 2.0, 1.67, 1.44, 1.29, 1.16),
        "engine.speed_rpm": (3000.0, 5000.0, 7000.0, 8500.0, 10000.0, 11500.0, 13000.0),
        "engine.torque_Nm": (38.0, 50.0, 58.0, 62.0, 60.0, 55.0, 46.0), "engine.rev_limit_rpm": 13000.0,
    }
    values.update(changes)
    return values


def _build(vehicle_path, out_dir) -> Path:
    """The master's own FMU (profile "master": the public interface, the batch block and effective.*) of
    ``vehicle_path``, built in a subprocess (validated: a problem fails the build)."""
    out = Path(out_dir) / "QSSVehicle.fmu"
    code = "import sys; from qsslap.fmu.build import build; build(sys.argv[1], sys.argv[2], profile='master')"
    proc = subprocess.run([sys.executable, "-c", code, str(vehicle_path), str(out)], capture_output=True, text=True,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


@pytest.fixture(scope="session")
def vehicle_a_path(tmp_path_factory) -> Path:
    rs8 = ROOT / "vehicles" / "rs8.toml"
    if rs8.is_file():
        return rs8
    path = tmp_path_factory.mktemp("veh") / "car_a.toml"
    path.write_text(_toml("synthetic A", _synthetic_toml_values()), encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def vehicle_a(vehicle_a_path):
    return qsslap.load_vehicle(vehicle_a_path)


@pytest.fixture(scope="session")
def vehicle_b_path(tmp_path_factory, vehicle_a) -> Path:
    """Another car (heavier, no downforce, other gearing): the second FMU's default vehicle."""
    values = {k: v for k, v in vehicle_a.values.items() if k not in ("drivetrain.shift_speeds_mps", "top_speed_mps")}
    values.update({"mass_kg": values["mass_kg"] + 90.0, "aero.lift_coefficient": 0.0,
                   "drivetrain.final_drive_ratio": values["drivetrain.final_drive_ratio"] * 0.8})
    path = tmp_path_factory.mktemp("veh_b") / "car_b.toml"
    path.write_text(_toml("car B", values), encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def fmu_a(tmp_path_factory, vehicle_a_path) -> Path:
    return _build(vehicle_a_path, tmp_path_factory.mktemp("fmu_a"))


@pytest.fixture(scope="session")
def fmu_b(tmp_path_factory, vehicle_b_path) -> Path:
    return _build(vehicle_b_path, tmp_path_factory.mktemp("fmu_b"))


@pytest.fixture(scope="session")
def minicar_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("minicar")
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(OTHER / "minicar_slave.py"),
                           "-d", str(out)], capture_output=True, text=True, cwd=out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / "MiniCar.fmu"


@pytest.fixture(scope="session")
def no_aero_olveh():
    return shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh")


def _run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, **kw)


def _assert_agree(native, fmu):
    assert abs(fmu.lap_time / native.lap_time - 1.0) <= REL_TOL, (native.lap_time, fmu.lap_time)
    dv = np.max(np.abs(native.channels["v_mps"].to_numpy() - fmu.channels["v_mps"].to_numpy()))
    assert dv <= V_TOL_MPS, dv
    assert np.array_equal(native.channels["gear"].to_numpy(), fmu.channels["gear"].to_numpy())


# ----------------------------------------------------------------------------- build and validation


def test_the_model_description_has_units_limits_and_the_tables_dependencies(fmu_a, vehicle_a):
    md = read_model_description(str(fmu_a))
    by_name = {v.name: v for v in md.modelVariables}
    assert md.coSimulation.modelIdentifier == "QSSVehicle"
    assert float(md.defaultExperiment.stopTime) > 0 and float(md.defaultExperiment.stepSize) > 0
    assert all(v.description for v in md.modelVariables)
    units = {u.name for u in md.unitDefinitions}
    assert {"m", "m/s", "rad/s", "W", "N", "N.m", "kg", "kg/s", "m/s2", "1/m", "rad"} <= units
    shown = {(u.name, d.name) for u in md.unitDefinitions for d in u.displayUnits}
    assert {("m/s", "km/h"), ("rad/s", "rpm"), ("W", "kW")} <= shown
    # every variable whose name carries a unit has it as its unit
    for suffix, unit in (("_mps", "m/s"), ("_mps2", "m/s2"), ("_radps", "rad/s"), ("_N", "N"), ("_Nm", "N.m"),
                         ("_W", "W"), ("_kg", "kg"), ("_kgps", "kg/s"), ("_m", "m"), ("_1pm", "1/m"),
                         ("_rad", "rad"), ("_rpm", "rpm")):
        for v in md.modelVariables:
            if v.type == "Real" and v.name.split("[")[0].endswith(suffix):
                assert v.unit == unit, (v.name, v.unit)
    # every canonical key is a parameter (with min and max) and has its effective.* twin; arrays
    # at the fixed capacities, whatever the default vehicle
    for key, val in vehicle_a.values.items():
        if key in ("drivetrain.shift_speeds_mps", "top_speed_mps"):
            continue
        if isinstance(val, tuple):
            cap = interface.CAPACITY[key]
            assert f"{key}[{cap}]" in by_name and f"{key}[{cap + 1}]" not in by_name
            assert by_name[f"effective.{key}[{cap}]"].causality == "calculatedParameter"
        else:
            assert by_name[key].causality == "parameter"
            assert by_name[f"effective.{key}"].causality == "calculatedParameter"
    for v in md.modelVariables:
        if v.causality == "parameter" and v.type == "Real" and not v.name.startswith("batch."):
            assert v.min is not None and v.max is not None, v.name
        if v.type == "Real":
            assert v.unit is not None, v.name
    assert by_name["engine.electric"].type == "Boolean"
    assert by_name["mass_kg"].variability == "fixed" and by_name["batch.v_mps[1]"].variability == "tunable"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    calculated = [v for v in md.modelVariables if v.causality == "calculatedParameter"]
    assert {u.variable.name for u in md.outputs} == {v.name for v in outputs}
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs + calculated}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps["corner_speed_limit_mps"] == {"query.curvature_1pm", "query.grade_rad"}
    assert deps["v_mps"] == set() and deps["s_m"] == set()
    assert deps["td.corner_speed_limit_mps"] == {"curvature_1pm", "grade_rad"}
    assert deps["td.power_W"] == {"throttle", "brake", "curvature_1pm", "grade_rad"}
    for name, var in interface.BY_VARIABLE.items():  # the table is the model description
        if var.causality == "output":
            assert deps[name] == set(var.depends), name


def test_fmu_bundles_physics_under_unique_names(fmu_a, fmu_b):
    names = []
    for fmu in (fmu_a, fmu_b):
        with zipfile.ZipFile(fmu) as z:
            files = z.namelist()
            slave = z.read("resources/slavemodule.txt").decode().strip()
        packages = {f.split("/")[1] for f in files if f.startswith("resources/qssfmu_") and f.endswith("/_bundled.py")}
        assert len(packages) == 1 and slave.startswith("qssfmu_")
        assert not any(f.startswith("resources/qsslap_vehicle/") for f in files)
        assert any(f.startswith("resources/vehicles/") for f in files)
        names.append((slave, packages.pop()))
    assert names[0][0] != names[1][0] and names[0][1] != names[1][1]


def test_a_bad_or_missing_vehicle_fails_the_build_naming_it(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(_toml("bad", _synthetic_toml_values(mass_kg=-1.0)), encoding="utf-8")
    for vehicle in (bad, tmp_path / "missing.toml"):
        proc = _run([sys.executable, str(ROOT / "build_fmu.py"), "--vehicle", str(vehicle), "-o",
                     str(tmp_path / "x.fmu")], cwd=ROOT)
        assert proc.returncode == 1
        assert "build_fmu: error:" in proc.stderr
    assert "mass_kg" in _run([sys.executable, str(ROOT / "build_fmu.py"), "--vehicle", str(bad), "-o",
                              str(tmp_path / "x.fmu")], cwd=ROOT).stderr


def test_invalid_fmu_fails_the_build(tmp_path, monkeypatch):
    """A build whose result fmpy rejects exits 1 and leaves no .fmu behind."""
    spec = importlib.util.spec_from_file_location("build_fmu_under_test", ROOT / "build_fmu.py")
    build_fmu = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build_fmu)
    monkeypatch.setattr(build_fmu, "validate_fmu", lambda path: ["ModelStructure: invented problem"])
    vehicle = tmp_path / "car.toml"
    vehicle.write_text(_toml("car", _synthetic_toml_values()), encoding="utf-8")
    assert build_fmu.main(["--vehicle", str(vehicle), "-o", str(tmp_path / "x.fmu")]) == 1
    assert not (tmp_path / "x.fmu").exists() and (tmp_path / "x.fmu.invalid").exists()


# ----------------------------------------------------------------------------- other vehicles, MiniCar, the contract


def _bigger(vehicle, n_points, n_gears):
    """``vehicle`` with a finer torque table (``n_points``, same curve) and ``n_gears`` gears."""
    rpm0, tq0 = vehicle["engine.speed_rpm"], vehicle["engine.torque_Nm"]
    rpm = tuple(np.linspace(rpm0[0], rpm0[-1], n_points).tolist())
    gears = tuple(np.geomspace(vehicle["drivetrain.gear_ratios"][0], vehicle["drivetrain.gear_ratios"][-1],
                               n_gears).tolist())
    values = {k: v for k, v in vehicle.values.items() if k not in ("drivetrain.shift_speeds_mps", "top_speed_mps")}
    values.update({"engine.speed_rpm": rpm, "engine.torque_Nm": tuple(np.interp(rpm, rpm0, tq0).tolist()),
                   "drivetrain.gear_ratios": gears})
    return qsslap.Vehicle.from_values("bigger", values)


def test_vehicle_tables_longer_than_the_default_vehicle(fmu_a, vehicle_a, tmp_path):
    """Tables longer than the default vehicle's fit the fixed capacities (10 gears, 64 points) and are
    passed parameter by parameter; past the capacity they are refused with an error naming it."""
    bigger = _bigger(vehicle_a, 60, 8)
    caps = FMUVehicle(fmu_a, bigger)
    assert caps.get_integer("engine.n_points") == 60 and caps.n_gears == 8
    track = SYNTHETIC_TRACKS["mixed closed"]
    _assert_agree(qsslap.simulate(bigger, track), qsslap.simulate(bigger, track, caps=caps))
    caps.close()
    too_big = _bigger(vehicle_a, 70, 6)
    with pytest.raises(qsslap.InputError, match="capacity of 64"):
        FMUVehicle(fmu_a, too_big)
    path = tmp_path / "big.toml"
    path.write_text(_toml("big", dict(too_big.values)), encoding="utf-8")
    with pytest.raises(qsslap.InputError, match="capacity of 64") as err:
        FMUVehicle(fmu_a, path)
    assert err.value.field == "vehicle_file"


def test_fmu_default_vehicle_and_vehicle_file(fmu_a, vehicle_a, vehicle_a_path):
    for source in (None, vehicle_a_path):
        caps = FMUVehicle(fmu_a, source)
        native = qsslap.simulate(vehicle_a, SYNTHETIC_TRACKS["closed circle R 30 m"])
        _assert_agree(native, qsslap.simulate(vehicle_a, SYNTHETIC_TRACKS["closed circle R 30 m"], caps=caps))
        caps.close()


def test_minicar_independent_fmu_agrees(minicar_fmu):
    cars = [synthetic_car(),
            synthetic_car(**{"aero.drag_coefficient": 0.9, "aero.lift_coefficient": 2.5,
                             "tyre.rolling_resistance_coefficient": 0.02, "engine.torque_Nm": [40.0, 60.0],
                             "engine.power_limit_W": 30000.0, "scaling.grip_factor": 1.1})]
    for car in cars:
        for track in SYNTHETIC_TRACKS.values():
            for compat in NUMERICS:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    fmu = qsslap.simulate(car, track, compat=compat, backend="fmu", fmu=minicar_fmu)
                assert any("no parameter for" in str(w.message) and "load_sensitivity" in str(w.message)
                           for w in caught)
                _assert_agree(qsslap.simulate(car, track, compat=compat), fmu)


def test_minicar_refuses_what_it_does_not_model(minicar_fmu, vehicle_a):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(qsslap.InputError, match="gear_ratios"):
            FMUVehicle(minicar_fmu, vehicle_a)  # more gears than MiniCar's one


@pytest.mark.integration
def test_fmu_backend_implements_the_contract(fmu_a, minicar_fmu, vehicle_a):
    from qsslap.solver.contract import Backend, missing_members

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MiniCar has no load-sensitivity parameters
        backends = [FMUVehicle(fmu_a, vehicle_a), FMUVehicle(minicar_fmu, synthetic_car())]
    for caps in backends:
        assert missing_members(caps) == []
        assert isinstance(caps, Backend)
        caps.close()


# ----------------------------------------------------------------------------- isolation

@pytest.mark.parametrize("case", ["nebraska-default", "nebraska-optimumlap", "vehicle_a-mixed",
                                  "vehicle_a-open"])
def test_walk_in_a_process_without_host_physics(fmu_a, vehicle_a, vehicle_a_path, tmp_path, case):
    if case.startswith("nebraska"):
        vehicle_file = shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh")
        track = qsslap.load_track(OPTIMUMLAP / "raw" / "FSAE Endurance Nebraska 2012.OLTra")
    elif case.endswith("open"):
        autocross = ROOT / "tracks" / "autocross.csv"
        vehicle_file = vehicle_a_path
        track = qsslap.load_track(autocross) if autocross.is_file() else SYNTHETIC_TRACKS["open straight 75 m"]
    else:
        vehicle_file, track = vehicle_a_path, SYNTHETIC_TRACKS["mixed closed"]
    compat = "optimumlap" if case.endswith("optimumlap") else None
    vehicle = qsslap.load_vehicle(vehicle_file)
    native = qsslap.simulate(vehicle, track, compat=compat)
    mesh = native.info["mesh"]
    np.savez(tmp_path / "mesh.npz", s_m=mesh.s_m, curvature_1pm=mesh.curvature_1pm,
             cell_curvature_1pm=mesh.cell_curvature_1pm, grade_rad=mesh.grade_rad, straight=mesh.straight,
             closed=mesh.closed)
    proc = _run([sys.executable, str(OTHER / "isolated_walk.py"), str(fmu_a), str(vehicle_file),
                 compat or "default", str(tmp_path / "mesh.npz"), str(tmp_path / "out.npz")])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "host physics modules: []" in proc.stdout
    out = np.load(tmp_path / "out.npz")
    v = out["v_mps"]
    dt = (optimumlap_step_times(mesh.s_m, v, out["lowered"]) if compat else passes.step_times(mesh.s_m, v))
    assert np.max(np.abs(v - native.channels["v_mps"].to_numpy())) <= V_TOL_MPS
    assert abs(float(np.sum(dt)) / native.lap_time - 1.0) <= REL_TOL


def test_two_fmus_with_different_default_vehicles_in_one_process(fmu_a, fmu_b, vehicle_a, vehicle_b_path):
    """Loaded side by side (and beside the host's own qsslap_vehicle), each FMU runs its own vehicle."""
    vehicle_b = qsslap.load_vehicle(vehicle_b_path)
    track = SYNTHETIC_TRACKS["mixed closed"]
    caps_a, caps_b = FMUVehicle(fmu_a, None), FMUVehicle(fmu_b, None)
    assert caps_a.mass_kg == vehicle_a["mass_kg"] and caps_b.mass_kg == vehicle_b["mass_kg"]
    ra, rb = qsslap.simulate(vehicle_a, track, caps=caps_a), qsslap.simulate(vehicle_b, track, caps=caps_b)
    _assert_agree(qsslap.simulate(vehicle_a, track), ra)
    _assert_agree(qsslap.simulate(vehicle_b, track), rb)
    assert ra.lap_time != rb.lap_time
    caps_a.close()
    caps_b.close()


def _worker_lap(args):
    fmu, vehicle_path, track_name = args
    vehicle = qsslap.load_vehicle(vehicle_path)
    return qsslap.simulate(vehicle, SYNTHETIC_TRACKS[track_name], backend="fmu", fmu=fmu).lap_time


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_fmu_backend_in_worker_processes(fmu_a, vehicle_a, vehicle_a_path, method):
    if method not in multiprocessing.get_all_start_methods():
        pytest.skip(f"start method {method} is not available here")
    names = list(SYNTHETIC_TRACKS)
    ctx = multiprocessing.get_context(method)
    with ctx.Pool(2) as pool:
        laps = pool.map(_worker_lap, [(str(fmu_a), str(vehicle_a_path), n) for n in names])
    for name, lap in zip(names, laps):
        native = qsslap.simulate(vehicle_a, SYNTHETIC_TRACKS[name]).lap_time
        assert abs(lap / native - 1.0) <= REL_TOL, name


# ----------------------------------------------------------------------------- independent importers

H_S, N_STEPS = 0.01, 150
SCRIPT_OUT = ("v_mps", "s_m", "ax_mps2", "engine_speed_radps", "accel_available_mps2", "decel_available_mps2",
              "corner_speed_limit_mps", "op.power_W", "op.grip_used")
IMPORTER_SCRIPT = textwrap.dedent('''
    import os, sys
    import numpy as np
    from fmpy import read_model_description
    fmu, which, out = sys.argv[1:4]
    H, N = {h!r}, {n!r}
    OUT = {outs!r}
    def inputs(k):
        t = k * H
        return {{"throttle": 1.0 if t < 0.8 else 0.0, "brake": 0.0 if t < 0.8 else 0.5,
                 "curvature_1pm": 0.01 if t > 1.0 else 0.0,
                 "query.v_mps": 1.0 + 0.2 * k, "query.curvature_1pm": 0.02 * (k % 3), "query.ax_mps2": 1.0}}
    md = read_model_description(fmu)
    vr = {{v.name: v.valueReference for v in md.modelVariables}}
    rows = []
    if which == "fmpy":
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier="QSSVehicle", instanceName="car")
        f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
        for k in range(N):
            s = inputs(k)
            f.setReal([vr[n] for n in s], list(s.values())); f.doStep(k * H, H)
            rows.append(f.getReal([vr[n] for n in OUT]) + f.getInteger([vr["gear"]]))
        f.terminate(); f.freeInstance()
    elif which == "libcosimpy":
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
        ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
        idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="car"))
        man = CosimManipulator.create_override(); ex.add_manipulator(man)
        obs = CosimObserver.create_last_value(); ex.add_observer(obs)
        for k in range(N):
            s = inputs(k)
            man.slave_real_values(idx, [vr[n] for n in s], list(s.values())); ex.step()
            rows.append(list(obs.last_real_values(idx, [vr[n] for n in OUT]))
                        + list(obs.last_integer_values(idx, [vr["gear"]])))
    elif which == "ecospy":
        from ecospy.EcosSimulation import EcosSimulation
        from ecospy.EcosSimulationStructure import EcosSimulationStructure
        st = EcosSimulationStructure(); st.add_model("car", fmu)
        sim = EcosSimulation(structure=st, step_size=H); sim.init()
        for k in range(N):
            for n, x in inputs(k).items():
                sim.set_real("car::" + n, x)
            sim.step()
            rows.append([sim.get_real("car::" + n) for n in OUT] + [sim.get_integer("car::gear")])
        sim.terminate()
    np.save(out, np.array(rows, dtype=float))
    sys.stdout.flush(); os._exit(0)
''').format(h=H_S, n=N_STEPS, outs=SCRIPT_OUT)


@pytest.fixture(scope="module")
def scripted_fmpy(fmu_a, tmp_path_factory):
    return _scripted(fmu_a, "fmpy", tmp_path_factory.mktemp("scripted"))


def _scripted(fmu, which, tmp):
    script = tmp / "importer.py"
    script.write_text(IMPORTER_SCRIPT, encoding="utf-8")
    out = tmp / f"{which}.npy"
    proc = _run([sys.executable, str(script), str(fmu), which, str(out)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return np.load(out)


@pytest.mark.parametrize("importer", ["libcosimpy", "ecospy"])
def test_importers_give_the_same_outputs_as_fmpy(fmu_a, scripted_fmpy, tmp_path, importer):
    probe = _run([sys.executable, "-c", f"import {importer}"])
    if probe.returncode != 0:
        why = probe.stderr.strip().splitlines()[-1] if probe.stderr.strip() else "import failed"
        pytest.skip(f"{importer} is not usable here ({why}); pip install {importer}"
                    + (" and apt-get install libtbb12" if importer == "ecospy" else ""))
    rows = _scripted(fmu_a, importer, tmp_path)
    assert rows.shape == scripted_fmpy.shape == (N_STEPS, len(SCRIPT_OUT) + 1)
    # libcosim counts time in integer nanoseconds: its step size is 0.01 to within one ulp
    assert np.allclose(rows, scripted_fmpy, rtol=1e-9, atol=1e-12)
    assert scripted_fmpy[79, 0] > 3.0 and scripted_fmpy[-1, 0] < scripted_fmpy[79, 0]  # accelerated, then braked


# ----------------------------------------------------------------------------- bad parameters

BAD_PARAMETER_SCRIPT = textwrap.dedent('''
    import os, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
    from fmpy import calloc, free
    from fmpy.logging import addLoggerProxy
    from ctypes import byref
    fmu, case = sys.argv[1:3]
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages = []
    def logger(env, name, status, category, message):
        messages.append((status, message.decode()))
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier="QSSVehicle", instanceName="car")
    f.instantiate(callbacks=cb, loggingOn=True)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    try:  # a value invalid by itself: refused by fmi2SetReal; a combination: by fmi2ExitInitializationMode
        if case == "mass":
            f.setReal([vr["mass_kg"]], [-250.0])
        elif case == "file":
            f.setString([vr["vehicle_file"]], ["/nonexistent/car.toml"])
        elif case == "rpm":
            second = f.getReal([vr["engine.speed_rpm[2]"]])[0]
            f.setReal([vr["engine.speed_rpm[3]"]], [second])
        f.exitInitializationMode()
        status = 0
    except FMICallException as exc:
        status = exc.status
    for s, m in messages:
        print(f"LOG {s} {m}")
    print(f"STATUS {status}")
    if status < 4:  # FMI 2.0 allows no further call after fmi2Fatal (not even fmi2FreeInstance)
        f.freeInstance()
    print("HOST ALIVE")
    sys.stdout.flush(); os._exit(0)
''')


@pytest.mark.parametrize("case, parameter", [("mass", "mass_kg"), ("file", "vehicle_file"),
                                             ("rpm", "engine.speed_rpm[3]")])
def test_bad_parameters_end_initialisation_with_an_error(fmu_a, tmp_path, case, parameter):
    script = tmp_path / "bad.py"
    script.write_text(BAD_PARAMETER_SCRIPT, encoding="utf-8")
    proc = _run([sys.executable, str(script), str(fmu_a), case])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    assert "HOST ALIVE" in lines
    status = int(next(x for x in lines if x.startswith("STATUS")).split()[1])
    assert status >= 3  # fmi2Error or (pythonfmu) fmi2Fatal
    errors = [x for x in lines if x.startswith("LOG 3 ")]
    assert any(f"invalid parameter {parameter}:" in x for x in errors), proc.stdout


def test_bad_vehicle_file_through_the_backend(fmu_a, tmp_path):
    with pytest.raises(qsslap.InputError) as err:
        FMUVehicle(fmu_a, tmp_path / "missing.toml")
    assert err.value.field == "vehicle_file"
    assert "cannot read file" in str(err.value)


def test_a_missing_fmu_or_a_failed_default_build_is_an_input_error(tmp_path, monkeypatch):
    with pytest.raises(qsslap.InputError, match="not found"):
        FMUVehicle(tmp_path / "none.fmu", None)
    from qsslap.fmu import build as fmu_build

    def no_compiler(*args, **kwargs):
        raise fmu_build.BuildError("gcc not found")

    monkeypatch.setattr(fmu_build, "default_fmu_path", lambda: tmp_path / "cache" / "QSSVehicle-x.fmu")
    monkeypatch.setattr(fmu_build, "build", no_compiler)
    with pytest.raises(qsslap.InputError, match="cannot build the default FMU.*gcc not found"):
        resolve_fmu_path(None)


# ----------------------------------------------------------------------------- time domain

def _fmpy_cli():
    exe = shutil.which("fmpy")
    return [exe] if exe else [sys.executable, "-m", "fmpy"]


def test_default_experiment_is_the_acceleration_run(fmu_a, vehicle_a, tmp_path):
    import pandas as pd

    out = tmp_path / "default.csv"
    proc = _run([*_fmpy_cli(), "simulate", str(fmu_a), "--output-file", str(out)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run = pd.read_csv(out)
    assert run["s_m"].iloc[-1] > 75.0
    assert np.all(np.diff(run["s_m"]) >= 0.0) and run["gear"].max() > 1
    t75 = float(np.interp(75.0, run["s_m"], run["time"]))
    master = qsslap.simulate(vehicle_a, qsslap.Track("accel", False, (S(75.0),)))
    assert abs(t75 / master.lap_time - 1.0) < 0.01, (t75, master.lap_time)


def test_an_input_file_drives_the_time_domain(fmu_a, tmp_path):
    """examples/drive.csv through ``fmpy simulate --input-file`` (full throttle, then braking from 2.5 s, then a
    corner): the car brakes, never reverses, and every time-domain output follows the inputs."""
    import pandas as pd

    out = tmp_path / "drive.csv"
    proc = _run([*_fmpy_cli(), "simulate", str(fmu_a), "--input-file", str(ROOT / "examples" / "drive.csv"),
                 "--output-file", str(out)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run = pd.read_csv(out)
    braking = (run["time"] > 2.6) & (run["time"] < 3.4)
    assert np.all(run.loc[braking, "ax_mps2"] < 0.0)
    assert np.all(run["v_mps"] >= 0.0) and np.all(np.diff(run["s_m"]) >= 0.0)
    assert run["v_mps"].iloc[-1] > run.loc[braking, "v_mps"].min()
    # the time domain's outputs follow the car's speed and curvature: no constant columns
    for name in [c for c in run.columns if c.startswith("td.")] + ["ax_mps2", "engine_speed_radps"]:
        assert run[name].nunique() > 2, name
    assert run["td.corner_speed_limit_mps"].iloc[-1] < run["td.corner_speed_limit_mps"].iloc[0]
    assert run.loc[braking, "td.power_W"].max() == 0.0 and run.loc[braking, "td.brake_force_N"].min() > 0.0


def test_feedthrough_and_parameters_as_set_through_the_fmi_calls(fmu_a, vehicle_a):
    """Through pythonfmu's binary: query outputs answer the inputs just set (no doStep), the same as
    after a doStep; parameters read back as set, derived values in effective.*."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    from qsslap_vehicle import envelope

    md = read_model_description(str(fmu_a))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_a)), modelIdentifier="QSSVehicle", instanceName="q")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["mass_kg"]], [vehicle_a["mass_kg"] + 10.0])
    f.setBoolean([vr["time_domain"]], [False])
    f.exitInitializationMode()
    p = vehicle_a.replace(mass_kg=vehicle_a["mass_kg"] + 10.0).without_overrides().params()
    out = [vr[n] for n in ("accel_available_mps2", "corner_speed_limit_mps", "op.power_W")]
    for k, v in ((0.05, 20.0), (0.01, 12.0), (0.0, 30.0)):
        f.setReal([vr["query.v_mps"], vr["query.curvature_1pm"], vr["query.ax_mps2"]], [v, k, 1.0])
        got = f.getReal(out)
        assert got[0] == float(envelope.accel_available_mps2(p, v, k, 0.0))
        assert got[1] == float(envelope.corner_speed_limit_mps(p, k, 0.0))
        f.doStep(0.0, 0.01)
        assert f.getReal(out) == got
    assert f.getReal([vr["mass_kg"], vr["top_speed_mps"]]) == [vehicle_a["mass_kg"] + 10.0, 0.0]
    assert f.getReal([vr["effective.top_speed_mps"], vr["effective.drivetrain.shift_speeds_mps[1]"]]) == [
        p.top_speed_mps, p.shift_speeds_mps[0]]
    f.terminate()
    f.freeInstance()


# ----------------------------------------------------------------------------- events, command line, exit status

@pytest.mark.parametrize("event", ["acceleration", "skidpad", "autocross", "endurance"])
def test_bundled_events_agree(fmu_a, vehicle_a, event):
    events = pytest.importorskip("qsslap.simulation.events", reason="qsslap.simulation.events is absent")
    try:
        native = events.run_event(event, vehicle_a)
    except qsslap.InputError as exc:
        pytest.skip(f"event {event}: {exc}")
    fmu = events.run_event(event, vehicle_a, backend="fmu", fmu=fmu_a)
    assert abs(fmu.kpis["time_s"] / native.kpis["time_s"] - 1.0) <= REL_TOL
    for name, run in native.runs.items():
        _assert_agree(run, fmu.runs[name])


def _cli(*args):
    if importlib.util.find_spec("qsslap.cli") is None:
        pytest.skip("qsslap.cli is absent")
    return _run([sys.executable, "-m", "qsslap.cli", *map(str, args)], cwd=ROOT)


def test_command_line_fmu_backend_exits_zero_twenty_times_in_a_row(fmu_a, vehicle_a_path):
    track = ROOT / "tracks" / "skidpad.csv"
    if not track.is_file():
        pytest.skip(f"{track} is absent")
    codes = []
    for _ in range(20):
        proc = _cli("run", vehicle_a_path, track, "--backend", "fmu", "--fmu", fmu_a)
        codes.append(proc.returncode)
        assert proc.stdout.strip(), proc.stderr
    assert codes == [0] * 20, codes


def test_command_line_reports_a_bad_fmu_vehicle_on_one_line(minicar_fmu, vehicle_a_path):
    track = ROOT / "tracks" / "skidpad.csv"
    if not track.is_file():
        pytest.skip(f"{track} is absent")
    proc = _cli("run", vehicle_a_path, track, "--backend", "fmu", "--fmu", minicar_fmu)  # MiniCar has one gear
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "gear_ratios" in lines[0], proc.stderr


SAFE_EXIT_SCRIPT = textwrap.dedent('''
    import sys
    import qsslap
    from qsslap.fmu.host import safe_exit
    vehicle = qsslap.load_vehicle(sys.argv[2])
    track = qsslap.Track("circle", True, (qsslap.Segment(60.0, 15.0, 1),))
    print(qsslap.simulate(vehicle, track, backend="fmu", fmu=sys.argv[1]).lap_time, end="")
    safe_exit(int(sys.argv[3]))
''')


def test_safe_exit_flushes_and_keeps_the_status(fmu_a, vehicle_a_path, tmp_path):
    script = tmp_path / "run.py"
    script.write_text(SAFE_EXIT_SCRIPT, encoding="utf-8")
    for code in (0, 3):
        proc = _run([sys.executable, str(script), str(fmu_a), str(vehicle_a_path), str(code)])
        assert proc.returncode == code, proc.stderr
        assert float(proc.stdout) > 0.0  # written without a newline: flushed by safe_exit


# ----------------------------------------------------------------------------- batch interface, C host

def test_batch_and_scalar_queries_agree(fmu_a, vehicle_a):
    """The batch.* block (used for the channels) answers exactly what the scalar queries answer."""
    track = SYNTHETIC_TRACKS["mixed closed"]
    batched = FMUVehicle(fmu_a, vehicle_a)
    scalar = FMUVehicle(fmu_a, vehicle_a)
    assert batched._batch_size == 32
    scalar._batch_size = 0
    a, b = qsslap.simulate(vehicle_a, track, caps=batched), qsslap.simulate(vehicle_a, track, caps=scalar)
    for col in a.channels.columns:
        assert np.array_equal(a.channels[col].to_numpy(), b.channels[col].to_numpy()), col
    mesh = a.info["mesh"]
    v = a.channels["v_mps"].to_numpy()
    for many in ("corner_many", "accel_many", "decel_many"):
        args = (mesh.curvature_1pm, mesh.grade_rad) if many == "corner_many" else (v, mesh.curvature_1pm,
                                                                                      mesh.grade_rad)
        fresh = FMUVehicle(fmu_a, vehicle_a)
        x = getattr(fresh, many)(*args)
        fresh.close()
        scalar_fn = {"corner_many": scalar.corner, "accel_many": scalar.accel, "decel_many": scalar.decel}[many]
        assert np.array_equal(x, [scalar_fn(scalar.p, *row) for row in zip(*args)]), many
    batched.close()
    scalar.close()


def test_c_host_needs_libpython_preloaded(fmu_a, tmp_path):
    """docs/fmu.md: a C host loads the FMU only with LD_PRELOAD of libpython; then it runs the default
    experiment exactly as fmpy does."""
    import sysconfig

    import pandas as pd

    gcc = shutil.which("gcc") or shutil.which("cc")
    libpython = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("LDLIBRARY") or "")
    if not sys.platform.startswith("linux") or gcc is None:
        pytest.skip("needs Linux and a C compiler")
    if not libpython.name.endswith(".so") or not libpython.is_file():
        pytest.skip(f"this Python has no shared libpython ({libpython})")
    host = tmp_path / "c_host"
    proc = _run([gcc, "-o", str(host), str(OTHER / "c_host.c"), "-ldl"])
    assert proc.returncode == 0, proc.stderr
    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(fmu_a) as z:
        z.extractall(unzipped)
    md = read_model_description(str(fmu_a))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    stop = float(md.defaultExperiment.stopTime)
    cmd = [str(host), str(unzipped), "QSSVehicle", md.guid, repr(stop), "0.01", str(vr["v_mps"]), str(vr["s_m"])]
    bare = _run(cmd)  # the native layer loads libpython itself (docs/fmu.md, "The native layer")
    assert bare.returncode == 0, bare.stderr
    import site

    env = {**os.environ, "LD_PRELOAD": str(libpython), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": os.pathsep.join(site.getsitepackages())}
    run = _run(cmd, env=env)
    assert run.returncode == 0, run.stderr
    rows = np.array([[float(x) for x in line.split(",")] for line in run.stdout.splitlines()])
    out = tmp_path / "fmpy.csv"
    assert _run([*_fmpy_cli(), "simulate", str(fmu_a), "--output-interval", "0.01", "--output-file",
                 str(out)]).returncode == 0
    ref = pd.read_csv(out).set_index("time")
    assert np.allclose(rows[:, 1], np.interp(rows[:, 0], ref.index, ref["v_mps"]), rtol=1e-12, atol=1e-12)
    assert np.allclose(rows[:, 2], np.interp(rows[:, 0], ref.index, ref["s_m"]), rtol=1e-12, atol=1e-12)
