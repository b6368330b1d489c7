"""The Python-API hosts of the host matrix (tests/fmu/test_hosts.py), each driven by its own public API.

    python hosts.py HOST FMU CASE STOP_TIME

HOST: fmpy-simulate (``simulate_fmu``), fmpy-slave (``FMU2Slave``), libcosimpy, ecospy, ctypes
(a host that loads the binary with ctypes and never unloads it; ``ctypes-nofree`` also never
frees its instance).  CASE: ``default`` (the default experiment: prints ``ROW t v_mps s_m`` after
every 0.01 s step) or ``mass`` (``mass_kg = -5``: prints what the host reports, ``LOG ...`` and
``ERROR ...``).  Ends with ``END`` and an ordinary interpreter exit (no ``os._exit``).
"""

from __future__ import annotations

import ctypes
import sys

H = 0.01


def fmpy_simulate(fmu, case, stop, vr):
    from fmpy import simulate_fmu

    def logger(env, name, status, category, message):
        print(f"LOG {status} {category.decode()} {message.decode()}")

    start = {"mass_kg": -5.0} if case == "mass" else {}
    try:
        r = simulate_fmu(fmu, stop_time=stop, output_interval=H, output=["v_mps", "s_m"], start_values=start,
                         logger=logger)
    except Exception as exc:  # noqa: BLE001 - what the host raises is the point
        print(f"ERROR {type(exc).__name__}: {exc}")
        return
    for t, v, s in zip(r["time"][1:], r["v_mps"][1:], r["s_m"][1:]):
        print(f"ROW {float(t)!r} {float(v)!r} {float(s)!r}")


def fmpy_slave(fmu, case, stop, vr):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md = read_model_description(fmu)

    def logger(env, name, status, category, message):
        print(f"LOG {status} {category.decode()} {message.decode()}")

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier="QSSVehicle", instanceName="car")
    f.instantiate(callbacks=cb)
    try:
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        if case == "mass":
            f.setReal([vr["mass_kg"]], [-5.0])
        f.exitInitializationMode()
        for k in range(round(stop / H)):
            f.doStep(k * H, H)
            v, s = f.getReal([vr["v_mps"], vr["s_m"]])
            print(f"ROW {(k + 1) * H!r} {v!r} {s!r}")
        f.terminate()
    except Exception as exc:  # noqa: BLE001
        print(f"ERROR {type(exc).__name__}: {exc}")
    f.freeInstance()


def libcosimpy(fmu, case, stop, vr):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="car"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    if case == "mass":
        ex.real_initial_value(idx, vr["mass_kg"], -5.0)
    for k in range(round(stop / H)):
        if not ex.step():
            print("ERROR libcosimpy: CosimExecution.step() returned False")
            break
        v, s = obs.last_real_values(idx, [vr["v_mps"], vr["s_m"]])
        print(f"ROW {(k + 1) * H!r} {v!r} {s!r}")


def ecospy(fmu, case, stop, vr):
    from ecospy.EcosSimulation import EcosSimulation
    from ecospy.EcosSimulationStructure import EcosSimulationStructure
    from ecospy.lib import EcosLib

    EcosLib.set_log_level("debug" if case == "mass" else "warn")
    st = EcosSimulationStructure()
    st.add_model("car", fmu)
    if case == "mass":
        st.add_parameter_set("bad", {"car::mass_kg": -5.0})
    sim = EcosSimulation(structure=st, step_size=H)
    ok = sim.init(parameter_set="bad" if case == "mass" else None)
    if ok is False:
        print("ERROR ecospy: init returned False")
    for k in range(round(stop / H)):
        sim.step()
        print(f"ROW {(k + 1) * H!r} {sim.get_real('car::v_mps')!r} {sim.get_real('car::s_m')!r}")
    sim.terminate()
    sim.free()
    st.free()


def ctypes_host(fmu, case, stop, vr, free_instance=True):
    """A host in the manner of fmuloader: ctypes.CDLL, never unloaded."""
    import tempfile
    import zipfile
    from pathlib import Path

    from fmpy import read_model_description

    md = read_model_description(fmu)
    tmp = Path(tempfile.mkdtemp(prefix="ctypes_host_"))
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp)
    lib = ctypes.CDLL(str(tmp / "binaries" / "linux64" / "QSSVehicle.so"))  # never dlclose-d
    logger_t = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                ctypes.c_char_p)

    class Callbacks(ctypes.Structure):
        _fields_ = [("logger", logger_t), ("allocateMemory", ctypes.c_void_p), ("freeMemory", ctypes.c_void_p),
                    ("stepFinished", ctypes.c_void_p), ("componentEnvironment", ctypes.c_void_p)]

    @logger_t
    def logger(env, name, status, category, message):
        print(f"LOG {status} {category.decode()} {message.decode()}")

    cb = Callbacks(logger, None, None, None, None)
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                    ctypes.POINTER(Callbacks), ctypes.c_int, ctypes.c_int]
    for name in ("fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                 "fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2Terminate", "fmi2FreeInstance"):
        getattr(lib, name).argtypes = None
    c = ctypes.c_void_p(lib.fmi2Instantiate(b"car", 1, md.guid.encode(), (tmp / "resources").as_uri().encode(),
                                            ctypes.byref(cb), 0, 0))
    if not c.value:
        print("ERROR ctypes: fmi2Instantiate failed")
        return
    vrs2 = (ctypes.c_uint * 2)(vr["v_mps"], vr["s_m"])
    out = (ctypes.c_double * 2)()
    status = lib.fmi2SetupExperiment(c, 0, ctypes.c_double(0.0), ctypes.c_double(0.0), 0, ctypes.c_double(0.0))
    status = max(status, lib.fmi2EnterInitializationMode(c))
    if case == "mass":
        status = max(status, lib.fmi2SetReal(c, (ctypes.c_uint * 1)(vr["mass_kg"]), ctypes.c_size_t(1),
                                             (ctypes.c_double * 1)(-5.0)))
    status = max(status, lib.fmi2ExitInitializationMode(c))
    if status > 1:
        print(f"ERROR ctypes: initialisation returned status {status}")
    else:
        for k in range(round(stop / H)):
            if lib.fmi2DoStep(c, ctypes.c_double(k * H), ctypes.c_double(H), 1) > 1:
                print("ERROR ctypes: fmi2DoStep failed")
                break
            lib.fmi2GetReal(c, vrs2, ctypes.c_size_t(2), out)
            print(f"ROW {(k + 1) * H!r} {out[0]!r} {out[1]!r}")
        lib.fmi2Terminate(c)
    if free_instance:
        lib.fmi2FreeInstance(c)


HOSTS = {"fmpy-simulate": fmpy_simulate, "fmpy-slave": fmpy_slave, "libcosimpy": libcosimpy, "ecospy": ecospy,
         "ctypes": ctypes_host, "ctypes-nofree": lambda *a: ctypes_host(*a, free_instance=False)}


def main():
    from fmpy import read_model_description

    host, fmu, case, stop = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    vr = {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}
    HOSTS[host](fmu, case, stop, vr)
    print("END")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
