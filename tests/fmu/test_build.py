"""The FMU build and the native layer: reproducible builds and GUID, validation, the
requirements written into the FMU, the GUID check, the state machine, errors always logged, the
FMU-state plumbing, instantiate/free cycles, libpython search and the requirement checks, what is
left in sys.path / sys.modules, and the default FMU of an installed qsslap.

Every test here builds an FMU or runs a subprocess (``integration``)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from tests.conftest import require
from tests.helpers import ROOT

pytestmark = pytest.mark.integration

pytest.importorskip("fmpy", reason="fmpy is not installed (pip install -e .[fmu])")


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "QSSFMU_PYTHON")}
    env.update(extra)
    return env


def _py(code, *args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env or _clean_env())


# ----------------------------------------------------------------------------- the build

def test_two_builds_are_identical_and_have_the_same_guid(native_fmu, tmp_path):
    from fmpy import read_model_description

    from qsslap.fmu.build import build

    again = build(ROOT / "vehicles" / "rs8.toml", tmp_path / "again" / "QSSVehicle.fmu")
    assert read_model_description(str(again)).guid == read_model_description(str(native_fmu)).guid
    with zipfile.ZipFile(native_fmu) as a, zipfile.ZipFile(again) as b:
        assert a.namelist() == b.namelist() == sorted(a.namelist())
        for name in a.namelist():
            assert a.read(name) == b.read(name), name
    assert native_fmu.read_bytes() == again.read_bytes()  # timestamps are fixed too (1980 or SOURCE_DATE_EPOCH)


def test_guid_is_a_digest_of_the_inputs_and_compiled_in(native_fmu, model):
    from qsslap.fmu.build import build_digest, guid_of

    assert model.guid == guid_of(build_digest(ROOT / "vehicles" / "rs8.toml"))
    with zipfile.ZipFile(native_fmu) as z:
        assert model.guid.encode() in z.read("binaries/linux64/QSSVehicle.so")
        xml = z.read("modelDescription.xml").decode()
    assert "generationDateAndTime" not in xml
    assert 'canGetAndSetFMUstate="true"' in xml and 'canSerializeFMUstate="true"' in xml


def test_requirements_are_written_into_the_fmu(native_fmu, model):
    with zipfile.ZipFile(native_fmu) as z:
        names = z.namelist()
        req = z.read("resources/requirements.txt").decode()
        slave = next(n for n in names if n.endswith("_slave.py"))
        slave_text = z.read(slave).decode()
    assert re.search(r"^numpy>=", req, re.M) and "3.11" in req
    assert "CPython >= 3.11" in model.description and "numpy" in model.description
    # pythonfmu's Python side is bundled under the FMU's digest name, and the slave imports that copy
    digest = slave.split("/")[-1].split("_")[1]
    assert any(n.startswith(f"resources/qssfmu_{digest}_pythonfmu/") for n in names)
    assert not any(n.startswith("resources/pythonfmu/") for n in names)
    assert f"from qssfmu_{digest}_pythonfmu import" in slave_text
    assert not re.search(r"^\s*(from|import) pythonfmu\b", slave_text, re.M)


def test_pythonfmu_deploy_finds_the_requirements(native_fmu):
    """``pythonfmu deploy`` installs resources/requirements.txt into this Python (numpy: already there)."""
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "deploy", "-f", str(native_fmu)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "numpy" in proc.stdout


def test_fmpy_validate_and_fmutool_check_find_no_problems(native_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(native_fmu)) == []
    ok = _py("import fmu_manipulation_toolbox.cli.fmutool").returncode == 0
    require(ok, "fmutool is absent (pip install fmu-manipulation-toolbox)")
    # fmutool's own entry point, run by this Python (the venv's script may name another interpreter)
    proc = subprocess.run([sys.executable, "-c", "import sys; from fmu_manipulation_toolbox.cli.fmutool import "
                           "fmutool; sys.argv[0] = 'fmutool'; sys.exit(fmutool())", "-input", str(native_fmu),
                           "-check"], capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "seems to be compliant with FMI-2.0" in out and "No semantic error" in out, out
    assert "ERROR" not in out.upper().replace("NO SEMANTIC ERROR", ""), out


def test_missing_gcc_is_a_clear_build_error(monkeypatch, tmp_path):
    from qsslap.fmu import build as fmu_build

    monkeypatch.setattr(fmu_build.shutil, "which", lambda name: None)
    with pytest.raises(fmu_build.BuildError, match="gcc not found.*apt-get install gcc"):
        fmu_build.compile_native(tmp_path / "x.so", "0" * 64)


# ----------------------------------------------------------------------------- the native layer's protocol

PROTOCOL_SCRIPT = '''
import sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
fmu, case = sys.argv[1:3]
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
logs = []
def logger(env, name, status, category, message):
    logs.append((status, category.decode(), message.decode()))
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
d = extract(fmu)
def slave(guid=md.guid):
    return FMU2Slave(guid=guid, unzipDirectory=d, modelIdentifier="QSSVehicle", instanceName="car")
def status(call, *args):
    try:
        call(*args)
        return 0
    except FMICallException as exc:
        return exc.status
if case == "guid":
    f = slave("{00000000-1111-2222-3333-444444444444}")
    try:
        f.instantiate(callbacks=cb)
        print("INSTANTIATED")
    except Exception as exc:
        print("REFUSED", type(exc).__name__)
elif case == "state-machine":
    f = slave(); f.instantiate(callbacks=cb)
    print("DOSTEP-BEFORE-INIT", status(f.doStep, 0.0, 0.01))
    print("GET-IN-INSTANTIATED", status(f.getReal, [vr["v_mps"]]))
    print("EXIT-BEFORE-ENTER", status(f.exitInitializationMode))
    f.setupExperiment(startTime=0.0); f.enterInitializationMode()
    print("SETUP-IN-INIT", status(f.setupExperiment, None, 0.0))
    f.exitInitializationMode()
    print("STEP", status(f.doStep, 0.0, 0.01))
    print("ENTER-IN-STEP", status(f.enterInitializationMode))
    f.terminate()
    print("STEP-AFTER-TERMINATE", status(f.doStep, 0.01, 0.01))
    print("RESET", status(f.reset))
    f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
    print("STEP-AFTER-RESET", status(f.doStep, 0.0, 0.01))
    f.terminate(); f.freeInstance()
elif case == "error-is-not-fatal":
    f = slave(); f.instantiate(callbacks=cb)  # loggingOn=False: errors are logged all the same
    f.setupExperiment(startTime=0.0); f.enterInitializationMode()
    # the slave refuses the value when it is set, or when initialisation ends (either is fmi2Error)
    print("SET", status(f.setReal, [vr["mass_kg"]], [-5.0]))
    print("EXIT", status(f.exitInitializationMode))
    print("GET-AFTER", status(f.getReal, [vr["mass_kg"]]))
    print("RESET", status(f.reset))
    f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
    print("STEP-AFTER-RESET", status(f.doStep, 0.0, 0.01))
    f.terminate(); f.freeInstance()
elif case == "rollback":
    f = slave(); f.instantiate(callbacks=cb)
    f.setupExperiment(startTime=0.0); f.enterInitializationMode()
    f.setReal([vr["mass_kg"]], [300.0])
    s = f.getFMUstate()
    f.setReal([vr["mass_kg"]], [400.0])
    f.setFMUstate(s)
    print("RESTORED", f.getReal([vr["mass_kg"]])[0])
    data = f.serializeFMUstate(s)
    print("SERIALIZED", len(data), bytes(data[:8]).decode())
    f.freeFMUstate(s)
    g = slave(); g.instantiate(callbacks=cb)
    g.setupExperiment(startTime=0.0); g.enterInitializationMode()
    s2 = g.deSerializeFMUstate(data)
    g.setFMUstate(s2)
    print("SECOND", g.getReal([vr["mass_kg"]])[0])
    g.freeFMUstate(s2)
    bad = bytearray(data); bad[10] ^= 1
    try:
        g.deSerializeFMUstate(bytes(bad))
        print("FOREIGN accepted")
    except FMICallException as exc:
        print("FOREIGN", exc.status)
    g.exitInitializationMode(); g.terminate(); g.freeInstance()
    f.exitInitializationMode(); f.terminate(); f.freeInstance()
elif case == "steps":
    from ctypes import byref
    from fmpy.fmi2 import fmi2Real
    def last_time():
        x = fmi2Real(-1.0)
        st = f.fmi2GetRealStatus(f.component, 2, byref(x))  # fmi2LastSuccessfulTime
        return st, x.value
    f = slave(); f.instantiate(callbacks=cb)
    f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
    f.doStep(0.0, 0.1)
    saved = f.getFMUstate()
    v0 = f.getReal([vr["v_mps"]])[0]
    for bad in (0.0, -0.01, float("nan")):
        print(f"BAD{bad}", status(f.doStep, 0.1, bad), status(f.doStep, 0.1, 0.1))
        print(f"RESTORE{bad}", status(f.setFMUstate, saved), f.getReal([vr["v_mps"]])[0] == v0,
              status(f.doStep, 0.1, 0.1), f.getReal([vr["v_mps"]])[0] > v0)
        f.setFMUstate(saved)
    print("LONG", status(f.doStep, 0.1, 20.0), *last_time())
    t = last_time()[1]
    print("ON-FROM-THERE", status(f.doStep, t, 0.01), *last_time())
    print("BAD-AGAIN", status(f.doStep, t + 0.01, -1.0))
    print("RESET", status(f.reset))
    f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
    print("AFTER-RESET", status(f.doStep, 0.0, 0.1), f.getReal([vr["v_mps"]])[0] == v0)
    f.freeFMUstate(saved)
    f.terminate(); f.freeInstance()
for s, c, m in logs:
    print(f"LOG {s} {c} {m}")
print("END")
'''


def _protocol(native_fmu, case):
    proc = _py(PROTOCOL_SCRIPT, native_fmu, case)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert proc.stdout.rstrip().endswith("END")
    lines = proc.stdout.splitlines()
    out = dict(line.split(" ", 1) for line in lines if " " in line and not line.startswith("LOG"))
    return out, [line for line in lines if line.startswith("LOG")]


def test_wrong_guid_is_refused_with_a_logged_message(native_fmu):
    out, logs = _protocol(native_fmu, "guid")
    assert "REFUSED" in out and "INSTANTIATED" not in out
    assert any("wrong GUID {00000000-1111-2222-3333-444444444444}" in line and line.startswith("LOG 3 ")
               for line in logs), logs


def test_calls_in_the_wrong_state_return_fmi2error(native_fmu):
    out, logs = _protocol(native_fmu, "state-machine")
    for call in ("DOSTEP-BEFORE-INIT", "GET-IN-INSTANTIATED", "EXIT-BEFORE-ENTER", "SETUP-IN-INIT", "ENTER-IN-STEP",
                 "STEP-AFTER-TERMINATE"):
        assert out[call] == "3", (call, out)
    assert out["STEP"] == out["RESET"] == out["STEP-AFTER-RESET"] == "0"
    assert any("fmi2DoStep: not allowed in state instantiated" in line for line in logs), logs
    assert any("fmi2DoStep: not allowed in state terminated" in line for line in logs), logs


def test_a_python_exception_is_an_error_the_host_recovers_from(native_fmu):
    out, logs = _protocol(native_fmu, "error-is-not-fatal")
    assert "3" in (out["SET"], out["EXIT"]) and "4" not in (out["SET"], out["EXIT"])  # fmi2Error, not fmi2Fatal
    assert out["GET-AFTER"] == "0"  # the instance stays usable (step mode, or the error state)
    assert out["RESET"] == "0" and out["STEP-AFTER-RESET"] == "0"
    assert any(line.startswith("LOG 3 logStatusError invalid parameter mass_kg: must be > 0, got -5") for line in logs)
    # the exception itself, named by the FMI function it ended
    assert any(re.match(r"LOG 3 logStatusError fmi2(SetReal|ExitInitializationMode): \w+: .*mass_kg", line)
               for line in logs), logs


def test_fmu_state_plumbing_round_trips_through_the_slave_hooks(native_fmu):
    """The layer calls the slave's _get_fmu_state/_set_fmu_state/_fmu_state_to_bytes/_fmu_state_from_bytes
    (pythonfmu's default hooks restore the variable table: here the parameter set before the snapshot),
    also into a second instance through serialisation; a state of another build is refused."""
    out, logs = _protocol(native_fmu, "rollback")
    assert float(out["RESTORED"]) == 300.0
    assert out["SERIALIZED"].split()[1] == "QSSFMUS1"
    assert float(out["SECOND"]) == 300.0
    assert out["FOREIGN"] == "3"
    assert any("not a serialized state of this QSSVehicle build" in line for line in logs), logs


def test_invalid_steps_are_errors_a_saved_state_or_reset_recovers_and_a_too_long_step_is_discarded(native_fmu):
    """A step size of 0, < 0 or NaN is fmi2Error and the error state (the next doStep is refused);
    fmi2SetFMUstate with a state taken before returns the instance to step mode at that state, fmi2Reset
    too. A step of 20 s (20,000 sub-steps of 1 ms, the budget is 10,000) is fmi2Discard, not fmi2Error:
    fmi2GetRealStatus(fmi2LastSuccessfulTime) gives the 10 s it got to and the master goes on from there."""
    out, logs = _protocol(native_fmu, "steps")
    for bad in ("0.0", "-0.01", "nan"):
        assert out[f"BAD{bad}"] == "3 3" and out[f"RESTORE{bad}"] == "0 True 0 True", out
    for line in [ln for ln in logs if "invalid step" in ln]:
        assert line.startswith("LOG 3 logStatusError fmi2DoStep: invalid step"), line
    assert sum("fmi2DoStep: not allowed in state error" in line for line in logs) == 3, logs
    long_status, st, t = out["LONG"].split()
    assert (long_status, st) == ("2", "0") and abs(float(t) - 10.1) < 1e-9, out["LONG"]
    assert out["ON-FROM-THERE"].split()[:2] == ["0", "0"] and abs(float(out["ON-FROM-THERE"].split()[2]) - 10.11) < 1e-9
    assert out["BAD-AGAIN"] == "3" and out["RESET"] == "0" and out["AFTER-RESET"] == "0 True", out
    assert not any(line.startswith("LOG 4") for line in logs)


SPACES_SCRIPT = '''
import shutil, sys
from pathlib import Path
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, where = sys.argv[1:3]
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
d = extract(fmu, unzipdir=where)
f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="QSSVehicle", instanceName="car")
f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
f.doStep(0.0, 0.01)
print("V", f.getReal([vr["v_mps"]])[0])
f.terminate(); f.freeInstance()
'''


def test_resources_in_a_folder_with_spaces_and_accents(native_fmu, tmp_path):
    """fmpy passes the resources as a percent-encoded file URI: the layer decodes it."""
    where = tmp_path / "dossier à espaces" / "QSS Vehicle"
    proc = _py(SPACES_SCRIPT, native_fmu, where)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert float(proc.stdout.split()[1]) > 0.0


CYCLES_SCRIPT = '''
import gc, os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
d = extract(fmu)
page = os.sysconf("SC_PAGE_SIZE")
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * page
marks = {}
for k in range(1, 51):
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="QSSVehicle", instanceName="car")
    f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
    for i in range(5):
        f.doStep(i * 0.01, 0.01)
    f.terminate(); f.freeInstance()
    gc.collect()
    if k in (10, 50):
        marks[k] = rss()
print("GROWTH", marks[50] - marks[10])
print("MODULES", sorted(m for m in sys.modules if m.startswith("qssfmu_")))
'''


def test_fifty_instantiate_free_cycles_do_not_grow_memory(native_fmu):
    proc = _py(CYCLES_SCRIPT, native_fmu, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
    growth = int(out["GROWTH"])
    print(f"RSS growth between cycle 10 and 50: {growth / 2**20:.2f} MB")
    assert growth <= 5 * 2**20, growth
    assert out["MODULES"] == "[]"


ISOLATION_SCRIPT = '''
import sys
import pythonfmu  # the host's own pythonfmu
host_pythonfmu = sys.modules["pythonfmu"]
path_before = list(sys.path)
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
d = extract(fmu)
path_before = list(sys.path)
f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="QSSVehicle", instanceName="car")
f.instantiate()
print("RESOURCES-ON-PATH", any("resources" in p and p.startswith(d) for p in sys.path))
print("PATH-UNCHANGED", sys.path == path_before)
print("HOST-PYTHONFMU-KEPT", sys.modules["pythonfmu"] is host_pythonfmu)
print("BUNDLED-PYTHONFMU", any(m.startswith("qssfmu_") and m.endswith("_pythonfmu") for m in sys.modules))
f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode(); f.terminate()
f.freeInstance()
import os
print("AFTER-FREE", sorted(m for m in sys.modules if m.startswith("qssfmu_")))
print("PATH-AFTER-FREE", sys.path == path_before)
print("BYTECODE", sorted(r for r, _, _ in os.walk(d) if "__pycache__" in r))  # the folder is writable
'''


def test_nothing_shadows_the_hosts_packages(native_fmu):
    """The host's own pythonfmu stays, the FMU's modules leave with the last free, and no bytecode is written
    into the unpacked folder (a host that writes bytecode: PYTHONDONTWRITEBYTECODE unset)."""
    env = {k: v for k, v in _clean_env().items() if k != "PYTHONDONTWRITEBYTECODE"}
    proc = _py(ISOLATION_SCRIPT, native_fmu, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
    assert out == {"RESOURCES-ON-PATH": "False", "PATH-UNCHANGED": "True", "HOST-PYTHONFMU-KEPT": "True",
                   "BUNDLED-PYTHONFMU": "True", "AFTER-FREE": "[]", "PATH-AFTER-FREE": "True", "BYTECODE": "[]"}


NO_NUMPY_SCRIPT = '''
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
fmu = sys.argv[1]
md = read_model_description(fmu)
d = extract(fmu)
for name in [m for m in sys.modules if m == "numpy" or m.startswith("numpy.")]:
    del sys.modules[name]
sys.modules["numpy"] = None  # this host's Python "has no numpy"
def logger(env, name, status, category, message):
    print("LOG", status, message.decode())
cb = fmi2CallbackFunctions(); cb.logger = fmi2CallbackLoggerTYPE(logger)
f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="QSSVehicle", instanceName="car")
try:
    f.instantiate(callbacks=cb)
    print("INSTANTIATED")
except Exception as exc:
    print("REFUSED", type(exc).__name__)
'''


def test_a_python_without_numpy_is_named_in_one_line(native_fmu):
    proc = _py(NO_NUMPY_SCRIPT, native_fmu)
    assert proc.returncode == 0, proc.stderr[-3000:]
    logs = [line for line in proc.stdout.splitlines() if line.startswith("LOG 3 ")]
    assert "REFUSED" in proc.stdout
    assert len(logs) == 1 and "needs numpy in the Python that runs it" in logs[0], proc.stdout


# ----------------------------------------------------------------------------- libpython for C hosts

def _c_host_run(c_host, unzipped, model, vrs, env, stop=0.1):
    return subprocess.run([str(c_host), str(unzipped), "QSSVehicle", model.guid, repr(stop), "0.01",
                           str(vrs["v_mps"])], capture_output=True, text=True, timeout=300, env=env)


@pytest.fixture
def private_unzipped(unzipped, tmp_path):
    """A copy of the unzipped FMU a test may change."""
    copy = tmp_path / "fmu"
    shutil.copytree(unzipped, copy)
    return copy


def test_the_fmu_carries_no_path_of_the_build_machine(native_fmu):
    """No file of the FMU names the build machine's Python, virtual environment or checkout (there was a
    libpython hint, resources/qssfmu_python.txt)."""
    import sysconfig

    marks = {str(Path(p).resolve()) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix, ROOT,
                                              sysconfig.get_config_var("LIBDIR") or "/") if len(str(p)) > 5}
    marks = {m for m in marks if m.count("/") >= 2}
    with zipfile.ZipFile(native_fmu) as z:
        names = z.namelist()
        found = [(n, m) for n in names for m in marks if m.encode() in z.read(n)]
    assert "resources/qssfmu_python.txt" not in names
    assert marks and not found, found


def test_c_host_finds_the_first_python3_on_path_with_numpy(private_unzipped, model, vrs, c_host, tmp_path):
    """A python3 without numpy first on PATH is passed over, with its reason, and the search goes on to the
    next python3 on PATH (this test's own, with numpy); the logged line names the Python and numpy in use
    and both are this one's (its own site-packages, nothing of the first)."""
    import numpy

    bare = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True, timeout=300)
    assert subprocess.run([str(bare / "bin" / "python3"), "-c", "import numpy"], capture_output=True).returncode != 0
    env = _clean_env(PATH=f"{bare / 'bin'}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}/usr/bin:/bin")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, env)
    assert proc.returncode == 0, proc.stderr
    info = [line for line in proc.stderr.splitlines() if "runs in Python" in line]
    assert len(info) == 1, proc.stderr
    assert f"python3 on PATH {Path(sys.executable).parent / 'python3'}" in info[0], info
    assert f"with numpy {numpy.__version__} ({Path(numpy.__file__).parent}" in info[0], info


def test_a_python_with_too_old_a_numpy_is_refused_in_one_line(private_unzipped, model, vrs, c_host):
    """numpy's declared minimum is checked: a layer compiled to need numpy 99.0 (CI's numpy is older) passes
    this test's Python over, saying which numpy it has, and finds no other."""
    import numpy

    from qsslap.fmu import build as fmu_build

    digest = fmu_build.build_digest(ROOT / "vehicles" / "rs8.toml")
    fmu_build.compile_native(private_unzipped / "binaries" / "linux64" / "QSSVehicle.so", digest,
                             numpy_minimum="99.0")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(QSSFMU_PYTHON=sys.executable))
    assert proc.returncode == 4, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "logStatusError" in line]
    assert len(lines) == 1 and f"has numpy {numpy.__version__}, older than 99.0" in lines[0], proc.stderr


def test_a_chosen_python_takes_numpy_from_its_own_site_packages_only(private_unzipped, model, vrs, c_host):
    """QSSFMU_PYTHON=/usr/bin/python3 with a virtual environment's python3 first on PATH: the layer asks
    /usr/bin/python3 about its own numpy (Debian's), not the environment's (it loaded Debian's libpython and
    imported the environment's numpy); where Debian's numpy is older than the declared minimum, it says so."""
    import numpy

    from qsslap.fmu import build as fmu_build

    debian = Path("/usr/lib/python3/dist-packages/numpy/version.py")
    require(Path("/usr/bin/python3").is_file() and debian.is_file(), "Debian's python3 and python3-numpy are absent")
    have = subprocess.run(["/usr/bin/python3", "-I", "-c", "import numpy; print(numpy.__version__)"],
                          capture_output=True, text=True).stdout.strip()
    assert have and Path(numpy.__file__).parent != debian.parent
    env = _clean_env(QSSFMU_PYTHON="/usr/bin/python3",
                     PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, env)
    minimum = tuple(int(x) for x in fmu_build.NUMPY_MINIMUM.split("."))
    if tuple(int(x) for x in have.split(".")[:2]) < minimum:
        assert proc.returncode == 4, proc.stderr
        assert f"has numpy {have}, older than {fmu_build.NUMPY_MINIMUM}" in proc.stderr, proc.stderr
    else:
        assert proc.returncode == 0, proc.stderr
        assert f"with numpy {have} ({debian.parent}" in proc.stderr, proc.stderr
    assert str(Path(numpy.__file__).parent) not in proc.stderr


def test_environment_override_names_what_it_tried(private_unzipped, model, vrs, c_host):
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(QSSFMU_PYTHON="/nonexistent/python3"))
    assert proc.returncode == 4, proc.stderr  # fmi2Instantiate failed
    lines = [line for line in proc.stderr.splitlines() if "logStatusError" in line]
    assert len(lines) == 1 and "QSSFMU_PYTHON= /nonexistent/python3: not found or did not run" in lines[0], \
        proc.stderr


def test_environment_override_with_a_python_executable(private_unzipped, model, vrs, c_host):
    """QSSFMU_PYTHON=<a virtual environment's python>: its base Python's libpython, its site-packages."""
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(QSSFMU_PYTHON=sys.executable,
                                                                        PATH="/nonexistent"))
    assert proc.returncode == 0, proc.stderr


def test_an_older_python3_on_path_is_passed_over(private_unzipped, model, vrs, c_host, tmp_path):
    """python3 on PATH older than 3.11: the layer says so and goes on to the sonames."""
    old = next((exe for exe in map(_python, range(10, 5, -1)) if exe), None)
    if old is None:
        pytest.skip("no CPython older than 3.11 is installed here")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "python3").symlink_to(old)
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(PATH=str(bin_dir)))
    debian = _debian_numpy()
    if debian and _new_enough(debian):
        assert proc.returncode == 0, proc.stderr
    else:
        assert proc.returncode == 4 and "older than 3.11" in proc.stderr, proc.stderr


def test_environment_override_with_a_libpython(private_unzipped, model, vrs, c_host):
    import sysconfig

    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
    require(lib.is_file(), f"this Python has no shared libpython ({lib})")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(QSSFMU_PYTHON=str(lib), PATH="/nonexistent"))
    assert proc.returncode == 0, proc.stderr


def _debian_numpy():
    """Debian's numpy version where Debian's libpython3.11 and python3-numpy are installed, else None."""
    if not (Path("/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0").is_file()
            and Path("/usr/lib/python3/dist-packages/numpy").is_dir() and Path("/usr/bin/python3.11").is_file()):
        return None
    return subprocess.run(["/usr/bin/python3.11", "-I", "-c", "import numpy; print(numpy.__version__)"],
                          capture_output=True, text=True).stdout.strip() or None


def _new_enough(version):
    from qsslap.fmu.build import NUMPY_MINIMUM

    return tuple(int(x) for x in version.split(".")[:2]) >= tuple(int(x) for x in NUMPY_MINIMUM.split("."))


def test_debian_libpython_by_soname(private_unzipped, model, vrs, c_host):
    """No python3 on PATH: the standard soname (Debian's libpython3.11), asked through its own python3.11
    first: with python3-numpy at the declared minimum or later (Debian 12's 1.24.2) it runs and gives this
    environment's numbers bit for bit, with an older one it is passed over, saying so."""
    have = _debian_numpy()
    require(have is not None,
            "Debian's libpython3.11 and python3-numpy are absent (apt-get install libpython3.11 python3-numpy)")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(PATH="/nonexistent"))
    if _new_enough(have):
        assert proc.returncode == 0, proc.stderr
        # the same numbers as in this environment's Python and numpy (another numpy, bit for bit)
        here = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(QSSFMU_PYTHON=sys.executable,
                                                                            PATH="/nonexistent"))
        assert here.returncode == 0, here.stderr
        assert proc.stdout.strip() and proc.stdout == here.stdout
    else:
        assert proc.returncode == 4, proc.stderr
        assert "soname /usr/bin/python3.11 (Python 3.11" in proc.stderr and f"has numpy {have}, older" in proc.stderr


def test_an_older_python_says_so(private_unzipped, model, vrs, c_host, tmp_path):
    """A layer that needs a newer CPython than the one found says exactly that (here: one compiled to
    need 3.<found + 1>, as CI has only 3.11; a real older Python on PATH is tested where present)."""
    from qsslap.fmu import build as fmu_build

    digest = fmu_build.build_digest(ROOT / "vehicles" / "rs8.toml")
    newer = sys.version_info[1] + 1
    fmu_build.compile_native(private_unzipped / "binaries" / "linux64" / "QSSVehicle.so", digest, min_minor=newer)
    env = _clean_env(PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, env)
    assert proc.returncode == 4, proc.stderr
    assert f"older than 3.{newer}" in proc.stderr, proc.stderr


def _python(minor):
    """A working python3.M here: from ``QSSLAP_TEST_PYTHONS`` (python executables, ``os.pathsep``-separated,
    e.g. virtual environments with numpy), on PATH, else a pyenv version (None where there is none)."""
    listed = [p for p in os.environ.get("QSSLAP_TEST_PYTHONS", "").split(os.pathsep) if p]
    versions = {p: subprocess.run([p, "-c", "import sys; print(sys.version_info[1])"], capture_output=True,
                                  text=True).stdout.strip() for p in listed}
    candidates = [p for p, v in versions.items() if v == str(minor)]
    candidates += [shutil.which(f"python3.{minor}")]
    candidates += sorted(str(p) for p in (Path.home() / ".pyenv" / "versions").glob(f"3.{minor}.*/bin/python3.{minor}"))
    for exe in candidates:
        if exe and subprocess.run([exe, "-c", "pass"], capture_output=True).returncode == 0:
            return exe
    return None


@pytest.mark.parametrize("minor", range(6, 11))
def test_a_real_older_python_says_so(private_unzipped, model, vrs, c_host, minor):
    """An older CPython named by QSSFMU_PYTHON (where one is installed here) gives one line saying so."""
    exe = _python(minor)
    if exe is None:
        pytest.skip(f"python3.{minor} is not installed here")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(QSSFMU_PYTHON=exe))
    assert proc.returncode == 4, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "logStatusError" in line]
    assert len(lines) == 1 and re.search(rf"is Python 3\.{minor}\.\d+, older than 3\.11", lines[0]), proc.stderr


@pytest.mark.parametrize("minor", range(11, 15))
def test_receiving_pythons_on_path(private_unzipped, model, vrs, c_host, minor):
    """Every CPython >= 3.11 that is installed here as python3.M runs the FMU as the receiving interpreter
    (CI installs 3.11 only: the others skip, saying so)."""
    exe = _python(minor)
    if exe is None:
        pytest.skip(f"python3.{minor} is not installed here")
    has_numpy = subprocess.run([exe, "-c", "import numpy"], capture_output=True).returncode == 0
    if not has_numpy:
        pytest.skip(f"{exe} has no numpy")
    proc = _c_host_run(c_host, private_unzipped, model, vrs, _clean_env(QSSFMU_PYTHON=exe))
    assert proc.returncode == 0, proc.stderr


# ----------------------------------------------------------------------------- installed package

def test_backend_fmu_from_a_non_editable_install_outside_the_checkout(tmp_path):
    """pip install (not editable) into a folder, then ``qsslap run ... --backend fmu`` from elsewhere: the
    default FMU is built on first use into the user cache, from the installed package data."""
    require(shutil.which("gcc") is not None, "gcc is absent (apt-get install gcc)")
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "dist", "*.egg-info",
                                                             "__pycache__", ".pytest_cache", ".ruff_cache",
                                                             ".hypothesis", "out"))
    target = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
                           str(src)], capture_output=True, text=True, timeout=900)
    require(proc.returncode == 0, f"pip install of the checkout failed: {proc.stderr.strip()[-500:]}")
    work = tmp_path / "work"
    work.mkdir()
    shutil.copyfile(target / "qsslap" / "_vehicles" / "rs8.toml", work / "rs8.toml")
    shutil.copyfile(target / "qsslap" / "_tracks" / "skidpad.csv", work / "skidpad.csv")
    env = _clean_env(PYTHONPATH=str(target), XDG_CACHE_HOME=str(tmp_path / "cache"))
    code = ("import sys, qsslap; assert qsslap.__file__.startswith(sys.argv[1]), qsslap.__file__; "
            "from qsslap.cli import console_main; "
            "sys.argv = ['qsslap', 'run', 'rs8.toml', 'skidpad.csv', '--backend', 'fmu', '--json']; console_main()")
    run = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, cwd=work,
                         env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert '"lap_time_s"' in run.stdout
    built = list((tmp_path / "cache" / "qsslap" / "fmu").glob("QSSVehicle-*.fmu"))
    assert len(built) == 1, built
