"""The FMI 3.0 build of the vehicle FMU, what only it has: ``build_fmu.py --fmi 3`` / ``qsslap build-fmu --fmi 3``
with pythonfmu3.

Built once per session (``fmi3_build`` in conftest.py, through ``build_fmu.py --fmi 3``).  Checked: the
build's validation sees FMI 3.0 problems; the modelDescription is the interface table's (one FMI 3.0 variable
per table row, arrays with ``<Dimension start>``, units and display units, Output dependencies); fmpy
simulates it to the FMI 2.0 FMU's default experiment; the backend talks FMI 3.0 to it; bad parameters, a
refused initialisation and a bad step give fmi3Error (not fatal) and the reason in the log; the command
lines build and walk it.  Validation, the walk against the native solver and the FMI 2.0 FMU (1e-12
relative) and the FMU state are checked for both builds in test_agreement.py.

The FMU's Linux binary is the FMI 3.0 native layer (fmu_src/native/qssfmu3.c): C hosts run it with no
LD_PRELOAD, PYTHONHOME or PYTHONPATH -- the ``ecos`` command line (its CSV against fmpy's FMI 2.0 numbers)
and ``other/c_host3.c`` (the FMI 2.0 numbers to 1e-12; a bad then a good parameter; the functions it does not
provide; no Python found).
"""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from ctypes import byref

import numpy as np
import pytest

import qsslap
from qsslap.fmu.backend import FMUVehicle
from tests.helpers import ROOT

pytest.importorskip("fmpy", reason="fmpy is not installed (pip install -e .[fmu])")
pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")

from fmpy import read_model_description  # noqa: E402

from qsslap_vehicle import interface  # noqa: E402

PUBLIC = interface.variables("public")  #: the shipped FMU's variables

pytestmark = pytest.mark.integration

RS8 = ROOT / "vehicles" / "rs8.toml"
REL_FMI = 1e-12  #: FMI 3.0 walk against the FMI 2.0 walk, relative (lap time, every speed)


@pytest.fixture(scope="module")
def md3(fmi3_fmu):
    return read_model_description(str(fmi3_fmu))


@pytest.fixture(scope="module")
def xml3(fmi3_fmu):
    with zipfile.ZipFile(fmi3_fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.fixture(scope="module")
def rs8():
    return qsslap.load_vehicle(RS8)


# ----------------------------------------------------------------------------- build, validation, XML

def test_build_script_reports_fmi3_and_no_problems(fmi3_build):
    _, seconds, stdout = fmi3_build
    assert "FMI 3.0" in stdout and "no problems" in stdout, stdout
    assert seconds < 300


def test_a_broken_description_is_caught_by_the_validation(fmi3_fmu, tmp_path):
    """The build's validation sees FMI 3.0 problems (an undefined unit: fmpy; an array whose start has 10
    values under a Dimension of 3: fmu_build.array_problems, which fmpy 0.3 does not check), so a clean
    report means something."""
    import re

    from qsslap.fmu.build import validate_fmu

    def broken(edit):
        out_path = tmp_path / "broken.fmu"
        with zipfile.ZipFile(fmi3_fmu) as z, zipfile.ZipFile(out_path, "w") as out:
            for info in z.infolist():
                data = z.read(info)
                out.writestr(info, edit(data) if info.filename == "modelDescription.xml" else data)
        return validate_fmu(out_path)

    assert any('unit "rpm"' in p for p in broken(lambda d: re.sub(rb'<Unit name="rpm">.*?</Unit>', b"", d, flags=re.S)))
    assert broken(lambda d: d.replace(b'<Dimension start="10"/>', b'<Dimension start="3"/>', 1)) == [
        "drivetrain.gear_ratios: start has 10 values for 3 entries"]


def test_one_variable_per_table_row_in_value_reference_order(md3):
    assert md3.fmiVersion == "3.0" and md3.coSimulation is not None
    names = [v.name for v in md3.modelVariables]
    assert names == [v.name for v in PUBLIC] + ["time"]
    assert [v.valueReference for v in md3.modelVariables] == list(range(len(names)))
    kinds = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    for var, v in zip(PUBLIC, md3.modelVariables):
        assert v.type == kinds[var.type], var.name
        assert v.causality == var.causality and v.variability == var.variability, var.name
    time = md3.modelVariables[-1]
    assert time.causality == "independent" and time.type == "Float64"


def test_arrays_have_dimensions_and_counts(xml3):
    by_name = {el.get("name"): el for el in xml3.find("ModelVariables")}
    expected = {"drivetrain.gear_ratios": interface.GEARS, "engine.speed_rpm": interface.POINTS,
                "engine.torque_Nm": interface.POINTS, "drivetrain.shift_speeds_mps": interface.GEARS - 1}
    expected[interface.EFFECTIVE + "drivetrain.shift_speeds_mps"] = interface.GEARS - 1  # the derived values
    arrays = {name: el for name, el in by_name.items() if el.find("Dimension") is not None}
    assert set(arrays) == set(expected)
    for name, n in expected.items():
        dims = arrays[name].findall("Dimension")
        assert [d.attrib for d in dims] == [{"start": str(n)}], name
    gears = by_name["drivetrain.gear_ratios"]
    rs8 = qsslap.load_vehicle(RS8)
    start = [float(x) for x in gears.get("start").split()]
    n = len(rs8["drivetrain.gear_ratios"])
    assert start == list(rs8["drivetrain.gear_ratios"]) + [0.0] * (interface.GEARS - n)
    assert by_name["drivetrain.n_gears"].tag == "Int32" and by_name["drivetrain.n_gears"].get("start") == str(n)
    assert by_name["engine.n_points"].get("start") == str(len(rs8["engine.speed_rpm"]))
    assert not [n for n in by_name if n.startswith("batch.")]  # the master's private block: not shipped


def test_units_and_display_units(xml3):
    units = {u.get("name"): u for u in xml3.find("UnitDefinitions")}
    assert set(units) == set(interface.UNITS)
    assert units["m/s"].find("DisplayUnit").attrib == {"name": "km/h", "factor": "3.6"}
    by_name = {el.get("name"): el for el in xml3.find("ModelVariables")}
    for var in PUBLIC:
        el = by_name[var.name]
        assert el.get("unit") == var.unit, var.name
    assert by_name["engine.speed_rpm"].get("unit") == "rpm"
    assert by_name["corner_speed_limit_mps"].get("displayUnit") == "km/h"
    assert by_name["op.power_W"].get("displayUnit") == "kW"
    assert by_name["mass_kg"].get("min") is not None


def test_output_dependencies_are_the_tables(xml3):
    vr = {v.name: i for i, v in enumerate(PUBLIC)}
    outputs = {int(o.get("valueReference")): o.get("dependencies") for o in xml3.find("ModelStructure")
               if o.tag == "Output"}
    declared = {v.name for v in PUBLIC if v.causality == "output"}
    assert {PUBLIC[i].name for i in outputs} == declared
    for i, deps in outputs.items():
        assert sorted(map(int, deps.split())) == sorted(vr[d] for d in PUBLIC[i].depends)


def test_same_physics_sources_in_the_resources(fmi3_fmu):
    with zipfile.ZipFile(fmi3_fmu) as z:
        names = z.namelist()
        bundled = sorted(n for n in names if "_vehicle/" in n and n.endswith(".py") and "_bundled" not in n)
        assert bundled, names
        for n in bundled:
            src = ROOT / "fmu_src" / "qsslap_vehicle" / n.rsplit("/", 1)[1]
            assert z.read(n) == src.read_bytes(), n


def test_the_cli_builds_the_same_bytes(fmi3_fmu, tmp_path):
    """``qsslap build-fmu --fmi 3 -o X``: a valid FMI 3.0 FMU, byte-identical to build_fmu.py's (reproducible)."""
    out = tmp_path / "X3.fmu"
    proc = subprocess.run([sys.executable, "-m", "qsslap.cli", "build-fmu", "--fmi", "3", "-o", str(out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "FMI 3.0" in proc.stdout and "no problems" in proc.stdout
    assert out.read_bytes() == fmi3_fmu.read_bytes()


# ----------------------------------------------------------------------------- fmpy simulates it

def test_fmpy_simulates_the_default_experiment_as_the_fmi2_fmu(fmi3_fmu, reference, tmp_path):
    out = tmp_path / "ref3.npy"
    code = ("import sys, numpy as np; from fmpy import simulate_fmu; "
            "r = simulate_fmu(sys.argv[1], output_interval=0.01, output=['v_mps', 's_m']); "
            "np.save(sys.argv[2], np.array([r['time'], r['v_mps'], r['s_m']]).T)")
    proc = subprocess.run([sys.executable, "-c", code, str(fmi3_fmu), str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = np.load(out)[1:]
    assert rows.shape == reference.shape and rows[-1, 2] > 70.0
    assert np.allclose(rows, reference, rtol=REL_FMI, atol=0.0)


# ----------------------------------------------------------------------------- the backend


def test_the_backend_talks_fmi3_two_calls_a_query(fmi3_fmu, rs8):
    caps = FMUVehicle(fmi3_fmu, rs8)
    try:
        # the shipped (public) FMU: the scalar capability queries, no batch block
        assert caps.fmi_version == 3 and caps.fmi_calls_per_query == 2 and caps._batch_size == 0
        assert caps.n_gears == len(rs8["drivetrain.gear_ratios"]) and caps.mass_kg == rs8["mass_kg"]
        assert caps.get_real("engine.torque_Nm[2]") == rs8["engine.torque_Nm"][1]
    finally:
        caps.close()


# ----------------------------------------------------------------------------- errors

def _instance(fmi3_fmu, unzip_dir, name="t"):
    """(an instantiated FMU3Slave of ``fmi3_fmu``, value references by name, its log as (status, text))."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmi3_fmu))
    logs = []
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmi3_fmu), unzipdir=str(unzip_dir)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, msg: logs.append((status, msg.decode())))
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, logs


def test_a_bad_parameter_is_fmi3_error_with_its_reason_logged_and_a_good_one_follows(fmi3_fmu, tmp_path):
    """The native layer (qssfmu3.c): a Python exception is fmi3Error, not fmi3Fatal (as the FMI 2.0 FMU's
    fmi2Error); the reason reaches the logger; the instance takes a good value and runs."""
    from fmpy.fmi1 import FMICallException

    fmu, vr, logs = _instance(fmi3_fmu, tmp_path)
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as exc:
        fmu.setFloat64([vr["mass_kg"]], [-5.0])
    assert exc.value.status == 3
    assert (3, "invalid parameter mass_kg: must be > 0, got -5") in logs, logs
    assert (3, "fmi3SetFloat64: RefusedCall: mass_kg: must be > 0, got -5") in logs, logs
    assert not any(status == 4 for status, _ in logs)
    fmu.setFloat64([vr["mass_kg"]], [300.0])
    assert fmu.getFloat64([vr["mass_kg"]]) == [300.0]
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    assert fmu.getFloat64([vr["v_mps"]])[0] > 0.0
    fmu.terminate()
    fmu.freeInstance()


def test_a_refused_initialisation_is_fmi3_error_and_reset_makes_the_instance_usable(fmi3_fmu, tmp_path):
    """As FMI 2.0: an exception at fmi3ExitInitializationMode is fmi3Error with the reason logged and the
    error state (fmi3DoStep refused with a message, not a crash); fmi3Reset brings the instance back."""
    from fmpy.fmi1 import FMICallException

    fmu, vr, logs = _instance(fmi3_fmu, tmp_path)
    fmu.enterInitializationMode()
    fmu.setString([vr["vehicle_file"]], ["/nonexistent.toml"])
    with pytest.raises(FMICallException) as exc:
        fmu.exitInitializationMode()
    assert exc.value.status == 3
    assert any(s == 3 and m.startswith("fmi3ExitInitializationMode: RefusedCall: vehicle_file: /nonexistent.toml")
               for s, m in logs), logs
    with pytest.raises(FMICallException) as exc:
        fmu.doStep(0.0, 0.1)
    assert exc.value.status == 3 and (3, "fmi3DoStep: not allowed in state error") in logs
    fmu.reset()
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    assert fmu.getFloat64([vr["v_mps"]])[0] > 0.0
    assert not any(s == 4 for s, _ in logs)
    fmu.terminate()
    fmu.freeInstance()


def test_an_invalid_step_is_fmi3_error_with_the_error_state_and_a_saved_state_or_reset_recovers(fmi3_fmu, tmp_path):
    """As FMI 2.0: a step size <= 0 or NaN is fmi3Error with the reason logged and the standard's error state
    (the next fmi3DoStep is refused); fmi3SetFMUState with a state taken before brings the instance back to
    step mode at that state, and so does fmi3Reset (then initialised again)."""
    from fmpy.fmi1 import FMICallException

    fmu, vr, logs = _instance(fmi3_fmu, tmp_path)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    saved = fmu.getFMUState()
    v_saved = fmu.getFloat64([vr["v_mps"]])[0]
    for bad in (-1.0, 0.0, float("nan")):
        with pytest.raises(FMICallException) as exc:
            fmu.doStep(0.1, bad)
        assert exc.value.status == 3
        assert any(status == 3 and msg.startswith("fmi3DoStep: invalid step") for status, msg in logs), logs
        with pytest.raises(FMICallException):
            fmu.doStep(0.1, 0.1)
        assert (3, "fmi3DoStep: not allowed in state error") in logs
        fmu.setFMUState(saved)
        assert fmu.getFloat64([vr["v_mps"]])[0] == v_saved
        fmu.doStep(0.1, 0.1)
        assert fmu.getFloat64([vr["v_mps"]])[0] > v_saved
        fmu.setFMUState(saved)
    with pytest.raises(FMICallException):
        fmu.doStep(0.1, -1.0)
    fmu.reset()
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    assert fmu.getFloat64([vr["v_mps"]])[0] == v_saved
    assert not any(s == 4 for s, _ in logs)
    fmu.freeFMUState(saved)
    fmu.terminate()
    fmu.freeInstance()


def test_a_step_too_long_for_the_sub_step_budget_is_fmi3_discard_with_the_last_successful_time(fmi3_fmu, tmp_path):
    """h = 20 s at max_substep_s = 1 ms needs 20,000 sub-steps, more than the budget of 10,000: fmi3Discard
    (not an error), lastSuccessfulTime = 10 s, the instance in step mode going on from there."""
    from fmpy.fmi3 import fmi3Boolean, fmi3Float64

    fmu, vr, logs = _instance(fmi3_fmu, tmp_path)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    event, terminate, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
    from fmpy.fmi1 import FMICallException

    try:
        status = fmu.fmi3DoStep(fmu.component, 0.0, 20.0, fmi3Boolean(False), byref(event), byref(terminate),
                                byref(early), byref(last))
    except FMICallException as exc:
        status = exc.status
    assert status == 2 and last.value == pytest.approx(10.0, abs=1e-9), (status, last.value, logs)
    assert fmu.getFloat64([vr["time"]])[0] == last.value
    fmu.doStep(last.value, 0.01)
    assert fmu.getFloat64([vr["time"]])[0] == pytest.approx(10.01)
    assert not any(s >= 3 for s, _ in logs), logs
    fmu.terminate()
    fmu.freeInstance()


def test_the_master_reports_the_fmus_reason(fmi3_fmu, tmp_path):
    """A vehicle file with a torque table that is not increasing: refused at fmi3ExitInitializationMode, the
    master raises InputError with the FMU's logged reason."""
    values = qsslap.load_vehicle(RS8)["engine.speed_rpm"]
    bad = tmp_path / "bad.toml"
    rpm = [values[0], values[1], values[1]] + list(values[3:])
    bad.write_text(_with_rpm(RS8.read_text(encoding="utf-8"), rpm), encoding="utf-8")
    with pytest.raises(qsslap.InputError, match="vehicle_file.*strictly increasing") as exc:
        FMUVehicle(fmi3_fmu, bad)
    assert str(fmi3_fmu) in str(exc.value)


def _with_rpm(text, rpm):
    """``text`` (a vehicle TOML) with its ``speed_rpm`` table replaced by ``rpm``."""
    lines = text.splitlines()
    out, skipping = [], False
    for line in lines:
        if line.strip().startswith("speed_rpm"):
            out.append("speed_rpm = [" + ", ".join(repr(float(x)) for x in rpm) + "]")
            skipping = "]" not in line
            continue
        if skipping:
            skipping = "]" not in line
            continue
        out.append(line)
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------- the command line walks it

def test_qsslap_run_on_the_fmi3_fmu_prints_the_fmi2_lap(native_fmu, fmi3_fmu, tmp_path):
    def run(fmu):
        track = ROOT / "tracks" / "autocross.csv"
        proc = subprocess.run([sys.executable, "-m", "qsslap.cli", "run", str(RS8), str(track), "--backend", "fmu",
                               "--fmu", str(fmu)], capture_output=True, text=True, cwd=tmp_path, timeout=600)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        return proc.stdout.replace(str(fmu), "<FMU>")

    out3 = run(fmi3_fmu)
    assert "lap" in out3.lower()
    assert out3 == run(native_fmu)


# ----------------------------------------------------------------------------- C hosts (the native layer)

def _clean_env(**extra):
    """A C host's environment: no LD_PRELOAD, PYTHONHOME, PYTHONPATH (nor QSSFMU_PYTHON unless given)."""
    import os

    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH", "QSSFMU_PYTHON")}
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def unzipped3(fmi3_fmu, tmp_path_factory):
    out = tmp_path_factory.mktemp("unzipped3")
    with zipfile.ZipFile(fmi3_fmu) as z:
        z.extractall(out)
    return out


@pytest.fixture(scope="module")
def c_host3(tmp_path_factory):
    import shutil

    from tests.conftest import require

    gcc = shutil.which("gcc")
    require(gcc is not None, "gcc is absent (apt-get install gcc): c_host3.c is compiled")
    exe = tmp_path_factory.mktemp("c_host3") / "c_host3"
    proc = subprocess.run([gcc, "-O1", "-o", str(exe), str(ROOT / "tests" / "fmu" / "other" / "c_host3.c"), "-ldl"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def _c_host3(c_host3, unzipped3, md3, stop, *params, env=None):
    vr = {v.name: v.valueReference for v in md3.modelVariables}
    cmd = [str(c_host3), str(unzipped3), md3.coSimulation.modelIdentifier, md3.instantiationToken, repr(stop),
           "0.01", *params, str(vr["v_mps"]), str(vr["s_m"])]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env or _clean_env())


def _c_rows(stdout):
    return np.array([[float(x) for x in line.split(",")] for line in stdout.splitlines() if line[:1].isdigit()])


ISOLATION3_SCRIPT = '''
import os, sys
import pythonfmu3  # the host's own pythonfmu3, imported first
from pythonfmu3 import Boolean  # noqa: F401
host = sys.modules["pythonfmu3"]
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
d = str(extract(fmu))
names = [n for n in os.listdir(os.path.join(d, "resources")) if os.path.isdir(os.path.join(d, "resources", n))]
print("PLAIN-PYTHONFMU3-SHIPPED", "pythonfmu3" in names)
path_before = list(sys.path)
f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="QSSVehicle", instanceName="car")
f.instantiate()
print("HOST-PYTHONFMU3-KEPT", sys.modules["pythonfmu3"] is host)
print("IN-RESOURCES", sorted(m for m, mod in sys.modules.items()
                             if (getattr(mod, "__file__", None) or "").startswith(d)
                             and not m.startswith("qssfmu3_")))
f.enterInitializationMode(); f.exitInitializationMode(); f.doStep(0.0, 0.01); f.terminate()
f.freeInstance()
print("AFTER-FREE", sorted(m for m, mod in sys.modules.items() if m.startswith("qssfmu3_")
                           or (getattr(mod, "__file__", None) or "").startswith(d)))
print("PATH-AFTER-FREE", sys.path == path_before)
print("BYTECODE", sorted(r for r, _, _ in os.walk(d) if "__pycache__" in r))  # the folder is writable
'''


def test_a_host_with_its_own_pythonfmu3_keeps_it_and_nothing_of_the_fmu_stays(fmi3_fmu):
    """The FMU's copy of pythonfmu3 has a name of its own: a host that imported pythonfmu3 first instantiates
    the FMU (it failed: ``cannot import name 'Boolean' from 'pythonfmu3'``) and keeps its own; every module
    the FMU brought is gone after the last free; no bytecode is written into the (writable) unpacked folder."""
    env = {k: v for k, v in _clean_env().items() if k != "PYTHONDONTWRITEBYTECODE"}  # a host that writes bytecode
    proc = subprocess.run([sys.executable, "-c", ISOLATION3_SCRIPT, str(fmi3_fmu)], capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
    assert out == {"PLAIN-PYTHONFMU3-SHIPPED": "False", "HOST-PYTHONFMU3-KEPT": "True", "IN-RESOURCES": "[]",
                   "AFTER-FREE": "[]", "PATH-AFTER-FREE": "True", "BYTECODE": "[]"}, proc.stdout


def test_the_linux_binary_is_the_native_layer(unzipped3):
    """qssfmu3.c, not pythonfmu3's library: exports every FMI 3.0 function, no C++ runtime, no libpython."""
    so = unzipped3 / "binaries" / "x86_64-linux" / "QSSVehicle.so"
    header = (ROOT / "fmu_src" / "native" / "fmi3" / "fmi3FunctionTypes.h").read_text(encoding="utf-8")
    import re

    wanted = sorted(set(re.findall(r"\b(fmi3\w+)TYPE\b", header)))
    proc = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True)
    if proc.returncode == 0:
        exported = sorted({line.split()[-1] for line in proc.stdout.splitlines() if " fmi3" in line})
        assert exported == wanted
    ldd = subprocess.run(["ldd", str(so)], capture_output=True, text=True)
    assert "libpython" not in ldd.stdout and "libstdc++" not in ldd.stdout, ldd.stdout
    assert not (unzipped3 / "resources" / "qssfmu_python.txt").exists()  # no path of the build machine
    assert not (unzipped3 / "sources").exists()  # pythonfmu3's C++ sources describe its binary, not this one


def test_ecos_simulates_the_fmi3_fmu_without_ld_preload(fmi3_fmu, ecos_cli, reference, tmp_path):
    """pythonfmu3's binary crashed ecos (no libpython in the process: rc 139); the native layer finds one."""
    import time

    import pandas as pd

    t0 = time.perf_counter()
    proc = subprocess.run([str(ecos_cli), "simulate", "--path", str(fmi3_fmu), "--stepSize", "0.01", "--stopTime",
                           "1", "--noParallel"], capture_output=True, text=True, timeout=300, cwd=tmp_path,
                          env=_clean_env())
    seconds = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert seconds < 60
    df = pd.read_csv(next(tmp_path.glob("*.csv")), skipinitialspace=True)
    df.columns = [c.strip() for c in df.columns]
    logged = df[df["time"] > 0]
    assert len(logged) == 99  # ecos writes a row before each of its 100 steps: t = 0, 0.01, ..., 0.99
    ref = {round(t, 9): (v, s) for t, v, s in reference}  # fmpy on the FMI 2.0 FMU
    for t, v, s in zip(logged["time"], logged["instance::v_mps[REAL]"], logged["instance::s_m[REAL]"]):
        rv, rs = ref[round(float(t), 9)]
        assert abs(v - rv) <= 5.1e-7 and abs(s - rs) <= 5.1e-7, (t, v, rv, s, rs)
    assert float(logged["instance::v_mps[REAL]"].iloc[-1]) > 5.0


def test_c_host3_runs_the_default_experiment_to_the_fmi2_numbers(c_host3, unzipped3, md3, reference):
    proc = _c_host3(c_host3, unzipped3, md3, float(reference[-1, 0]))
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = _c_rows(proc.stdout)
    assert rows.shape == reference.shape
    assert np.allclose(rows[:, 0], reference[:, 0], rtol=1e-12, atol=1e-12)
    assert np.allclose(rows[:, 1:], reference[:, 1:], rtol=1e-12, atol=1e-300)


def test_c_host3_meets_a_bad_parameter_with_fmi3_error_then_a_good_one_runs(c_host3, unzipped3, md3):
    proc = _c_host3(c_host3, unzipped3, md3, 0.5, "mass_kg=-5", "mass_kg=300")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "SET mass_kg -5 3\n" in proc.stdout  # fmi3Error, not fmi3Fatal (4)
    assert "SET mass_kg 300 0\n" in proc.stdout
    assert "[3 logStatusError] invalid parameter mass_kg: must be > 0, got -5" in proc.stderr
    assert "[3 logStatusError] fmi3SetFloat64: RefusedCall: mass_kg: must be > 0, got -5" in proc.stderr
    rows = _c_rows(proc.stdout)
    assert len(rows) == 50 and rows[-1, 1] > 0.0


def test_c_host3_functions_the_fmu_does_not_provide_are_fmi3_error(c_host3, unzipped3, md3):
    proc = _c_host3(c_host3, unzipped3, md3, 0.02)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "PROBE fmi3GetFloat32 3\n" in proc.stdout and "PROBE fmi3EnterEventMode 3\n" in proc.stdout
    assert "[3 logStatusError] fmi3GetFloat32: not supported by QSSVehicle (no variables of type Float32)" \
        in proc.stderr
    assert "[3 logStatusError] fmi3EnterEventMode: not supported by QSSVehicle (no event mode)" in proc.stderr


def test_c_host3_without_a_python_gets_no_instance_and_the_reason(c_host3, unzipped3, md3):
    proc = _c_host3(c_host3, unzipped3, md3, 0.02, env=_clean_env(QSSFMU_PYTHON="/nonexistent/python3"))
    assert proc.returncode == 4, proc.stdout + proc.stderr  # fmi3InstantiateCoSimulation returned NULL
    assert "[3 logStatusError] QSSVehicle QSSFMU_PYTHON= /nonexistent/python3: not found or did not run" \
        in proc.stderr, proc.stderr
    assert "c_host3: fmi3InstantiateCoSimulation failed" in proc.stderr


def test_c_hosts_exit_cleanly_every_time(fmi3_fmu, ecos_cli, c_host3, unzipped3, md3, tmp_path):
    """10 runs each of ecos and c_host3 (one with a bad parameter first): exit status 0 every time (the layer
    leaves nothing for exit-time destructors; the interpreter it started is never finalized)."""
    for k in range(10):
        proc = subprocess.run([str(ecos_cli), "simulate", "--path", str(fmi3_fmu), "--stepSize", "0.01",
                               "--stopTime", "0.2", "--noCsv", "--noParallel"], capture_output=True, text=True,
                              timeout=300, cwd=tmp_path, env=_clean_env())
        assert proc.returncode == 0, f"ecos run {k + 1}: rc {proc.returncode}\n{proc.stderr[-2000:]}"
        params = ("mass_kg=-5", "mass_kg=300") if k % 2 else ()
        proc = _c_host3(c_host3, unzipped3, md3, 0.2, *params)
        assert proc.returncode == 0, f"c_host3 run {k + 1}: rc {proc.returncode}\n{proc.stderr[-2000:]}"
