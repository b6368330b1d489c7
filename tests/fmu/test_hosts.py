"""The host matrix: QSSVehicle.fmu with the native layer in seven hosts, each driven by its own
public API (not qsslap's): fmpy ``simulate_fmu``, fmpy ``FMU2Slave``, libcosimpy, ecospy, the ``ecos``
command line (through a one-FMU ``.ssp`` with an ``.ssv`` for the bad value), ``c_host.c`` (a
``name=value`` argument) and a ctypes host that never unloads the library.

Each host (a) runs the default experiment to fmpy's numbers (1e-12 relative; the ``ecos`` CSV to its
6 decimals), (b) meets ``mass_kg = -5`` with a logged error naming ``mass_kg`` (Python hosts go on
and exit 0, command-line hosts exit with their own status < 128), (c) exits cleanly 20 of 20
times.  The C hosts run without LD_PRELOAD or PYTHONPATH.  Hosts are subprocesses; a host that is
not installed skips (fails under CI, ``QSSLAP_REQUIRE_ALL=1``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import require

pytestmark = pytest.mark.integration

OTHER = Path(__file__).parent / "other"
HOSTS_PY = OTHER / "hosts.py"
PYTHON_HOSTS = ("fmpy-simulate", "fmpy-slave", "libcosimpy", "ecospy", "ctypes")
RUNS = 20
SHORT_S = 0.2  #: stop time of the repeated runs
#: libcosim (libcosimpy 0.0.6, fixed_step_algorithm::initialize) runs the initialisation calls (start
#: values, fmi2ExitInitializationMode) in thread-pool tasks without a try/catch: an fmi2Error there
#: ends the process in std::terminate
LIBCOSIM_INIT_ABORT = ("libcosim runs the FMU's initialisation calls (start values, fmi2ExitInitializationMode) in "
                       "thread-pool tasks without a try/catch (fixed_step_algorithm::initialize): an fmi2Error from "
                       "any FMU there ends the process in std::terminate (rc 134), after the FMU's message naming "
                       "mass_kg is logged")


def _clean_env(**extra):
    """The environment of a host: no LD_PRELOAD, no PYTHONPATH, no PYTHONHOME."""
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")}
    env.update(extra)
    return env


def _probe(module):
    proc = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True, timeout=120,
                          env=_clean_env())
    why = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
    return proc.returncode == 0, why


def _require_host(host):
    module = {"fmpy-simulate": "fmpy", "fmpy-slave": "fmpy", "ctypes": "fmpy", "ctypes-nofree": "fmpy"}.get(host, host)
    ok, why = _probe(module)
    hint = " and apt-get install libtbb12" if module == "ecospy" else ""
    require(ok, f"{module} is not usable here ({why}); pip install {module}{hint}")


def _run_python_host(host, fmu, case, stop):
    return subprocess.run([sys.executable, str(HOSTS_PY), host, str(fmu), case, repr(stop)], capture_output=True,
                          text=True, timeout=300, env=_clean_env())


def _rows(stdout):
    rows = [[float(x) for x in line.split()[1:4]] for line in stdout.splitlines()
            if line.startswith("ROW ")]
    return np.array(rows)


def _assert_same_numbers(rows, reference, rtol=1e-12):
    assert rows.shape == reference.shape, (rows.shape, reference.shape)
    assert np.allclose(rows[:, 0], reference[:, 0], rtol=1e-12, atol=1e-12)
    assert np.allclose(rows[:, 1:], reference[:, 1:], rtol=rtol, atol=1e-300), \
        np.max(np.abs(rows[:, 1:] - reference[:, 1:]) / np.maximum(np.abs(reference[:, 1:]), 1e-300))


def _c_host_cmd(c_host, unzipped, model, vrs, stop, *params):
    return [str(c_host), str(unzipped), "QSSVehicle", model.guid, repr(stop), "0.01", *params,
            str(vrs["v_mps"]), str(vrs["s_m"])]


def _ssp(fmu, tmp_path, mass=None) -> Path:
    """A one-FMU SSP; with ``mass`` a parameter set ``bad`` (an .ssv) that sets mass_kg."""
    ssd = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" name="car" version="1.0">
  <ssd:System name="car_system">
    <ssd:Elements>
      <ssd:Component name="car" source="resources/QSSVehicle.fmu">
        <ssd:Connectors>
          <ssd:Connector name="v_mps" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="s_m" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        {'<ssd:ParameterBindings><ssd:ParameterBinding source="ssv/bad.ssv"/></ssd:ParameterBindings>'
         if mass is not None else ''}
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
</ssd:SystemStructureDescription>
"""
    ssv = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="bad">
  <ssv:Parameters>
    <ssv:Parameter name="mass_kg"><ssv:Real value="{mass}"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""
    path = tmp_path / ("bad.ssp" if mass is not None else "car.ssp")
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(fmu, "resources/QSSVehicle.fmu")
        if mass is not None:
            z.writestr("ssv/bad.ssv", ssv)
    return path


# ----------------------------------------------------------------------------- (a) the default experiment

@pytest.mark.parametrize("host", PYTHON_HOSTS + ("ctypes-nofree",))
def test_python_host_runs_the_default_experiment_to_fmpys_numbers(native_fmu, reference, host):
    _require_host(host)
    stop = float(reference[-1, 0])
    proc = _run_python_host(host, native_fmu, "default", stop)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert proc.stdout.rstrip().endswith("END")
    _assert_same_numbers(_rows(proc.stdout), reference)


def test_c_host_runs_the_default_experiment_without_ld_preload(native_fmu, unzipped, model, vrs, reference, c_host):
    proc = subprocess.run(_c_host_cmd(c_host, unzipped, model, vrs, float(reference[-1, 0])), capture_output=True,
                          text=True, timeout=300, env=_clean_env())
    assert proc.returncode == 0, proc.stderr
    rows = np.array([[float(x) for x in line.split(",")] for line in proc.stdout.splitlines()])
    _assert_same_numbers(rows, reference)


def test_ecos_cli_runs_the_default_experiment_to_its_csv_decimals(native_fmu, reference, ecos_cli, tmp_path):
    import pandas as pd

    stop = float(reference[-1, 0])
    proc = subprocess.run([str(ecos_cli), "simulate", "--path", str(native_fmu), "--stepSize", "0.01", "--stopTime",
                           repr(stop)], capture_output=True, text=True, timeout=600, cwd=tmp_path, env=_clean_env())
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    csv = next(tmp_path.glob("*.csv"))
    df = pd.read_csv(csv, skipinitialspace=True)
    df.columns = [c.strip() for c in df.columns]
    v = next(c for c in df.columns if c.endswith("::v_mps[REAL]"))
    s = next(c for c in df.columns if c.endswith("::s_m[REAL]"))
    logged = df[df["time"] > 0]
    ref = {round(t, 9): (vv, ss) for t, vv, ss in reference}
    assert len(logged) == len(reference)
    for t, vv, ss in zip(logged["time"], logged[v], logged[s]):
        rv, rs = ref[round(float(t), 9)]
        assert abs(vv - rv) <= 5.1e-7 and abs(ss - rs) <= 5.1e-7, (t, vv, rv, ss, rs)


# ----------------------------------------------------------------------------- (b) mass_kg = -5

@pytest.mark.parametrize("host", PYTHON_HOSTS)
def test_python_host_meets_a_bad_mass_with_an_error_naming_it(native_fmu, host):
    _require_host(host)
    proc = _run_python_host(host, native_fmu, "mass", 1.0)
    text = proc.stdout + proc.stderr
    assert "mass_kg" in text and "must be > 0" in text, text[-3000:]
    if host == "libcosimpy" and proc.returncode in (-6, 134):
        pytest.xfail(LIBCOSIM_INIT_ABORT)
    assert proc.returncode == 0, text[-3000:]
    assert proc.stdout.rstrip().endswith("END")  # the host went on after the error
    if host in ("fmpy-simulate", "fmpy-slave", "ctypes"):
        assert "ERROR" in proc.stdout  # the host's API reported the failure (exception / status)
        assert "LOG 3 logStatusError invalid parameter mass_kg" in proc.stdout  # logged without debug logging


def test_c_host_meets_a_bad_mass_with_its_own_exit_status(native_fmu, unzipped, model, vrs, c_host):
    proc = subprocess.run(_c_host_cmd(c_host, unzipped, model, vrs, 1.0, "mass_kg=-5"), capture_output=True,
                          text=True, timeout=300, env=_clean_env())
    assert proc.returncode == 5, proc.stderr  # its "initialisation failed" status
    assert "logStatusError] invalid parameter mass_kg: must be > 0, got -5" in proc.stderr
    assert "c_host: initialisation failed" in proc.stderr


def test_ecos_cli_meets_a_bad_mass_from_an_ssv(native_fmu, ecos_cli, tmp_path):
    """The ecos command line applies the .ssv, logs the FMU's error (its FMU messages are at its debug
    level) and, as Ecos ignores the status of fmi2ExitInitializationMode, goes on to exit 0."""
    ssp = _ssp(native_fmu, tmp_path, mass=-5)
    proc = subprocess.run([str(ecos_cli), "simulate", "--path", str(ssp), "--stepSize", "0.01", "--stopTime", "0.1",
                           "--parameterSet", "bad", "--noCsv", "-l", "debug"], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path, env=_clean_env())
    text = proc.stdout + proc.stderr
    assert 0 <= proc.returncode < 128, text[-3000:]
    assert "fmi2Error invalid parameter mass_kg: must be > 0, got -5" in text, text[-3000:]


# ----------------------------------------------------------------------------- (c) 20 clean exits

@pytest.mark.parametrize("host", PYTHON_HOSTS + ("ctypes-nofree",))
def test_python_host_exits_cleanly_every_time(native_fmu, host):
    _require_host(host)
    statuses = []
    for k in range(RUNS):
        case = "mass" if (k % 4 == 3 and host != "libcosimpy") else "default"
        proc = _run_python_host(host, native_fmu, case, SHORT_S)
        statuses.append(proc.returncode)
        assert proc.returncode == 0 and proc.stdout.rstrip().endswith("END"), \
            f"run {k + 1} ({case}): rc {proc.returncode}\n{proc.stderr[-2000:]}"
    assert statuses == [0] * RUNS


def test_c_host_exits_cleanly_every_time(native_fmu, unzipped, model, vrs, c_host):
    for k in range(RUNS):
        proc = subprocess.run(_c_host_cmd(c_host, unzipped, model, vrs, SHORT_S), capture_output=True, text=True,
                              timeout=300, env=_clean_env())
        assert proc.returncode == 0, f"run {k + 1}: rc {proc.returncode}\n{proc.stderr[-2000:]}"


def test_ecos_cli_exits_cleanly_every_time(native_fmu, ecos_cli, tmp_path):
    for k in range(RUNS):
        proc = subprocess.run([str(ecos_cli), "simulate", "--path", str(native_fmu), "--stepSize", "0.01",
                               "--stopTime", repr(SHORT_S), "--noCsv"], capture_output=True, text=True, timeout=300,
                              cwd=tmp_path, env=_clean_env())
        assert proc.returncode == 0, f"run {k + 1}: rc {proc.returncode}\n{proc.stderr[-2000:]}"
