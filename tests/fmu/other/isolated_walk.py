"""Walk a mesh through the FMU in a process that cannot load qsslap's physics.

    python isolated_walk.py FMU VEHICLE_FILE {default,optimumlap} MESH.npz OUT.npz

Imports fmpy, numpy and, by file path, the master's pass loops (``master/solver/passes.py``)
and FMU backend (``master/fmu/backend.py`` and the modules of ``master/fmu/`` it imports); the physics of
``qsslap_vehicle`` (and ``qsslap``, which imports it) is blocked: any attempt to import it fails.  The passes'
one import from it, the decorator from ``_jit`` that marks functions for numba, is stood in for by an identity; the
backend's imports, the interface table (names only: ``interface`` and the ``schema`` it
reads, with the ``constants`` of its defaults) and the error type, are loaded by file path under an empty
stand-in of the package; so are the
master's unpacker and cache root (``master/io/archive.py``, ``master/io/cache.py``: no physics), under stand-ins
of ``qsslap`` and its packages ``qsslap.io`` and ``qsslap.fmu``.  So every answer comes
from the FMU's own bundled copy of the physics.  Runs the passes as ``qsslap.simulate`` does
for that numerics, writes the speed profile (and OptimumLap's lowered flags) to OUT.npz and
checks that no physics module of ``qsslap_vehicle`` entered ``sys.modules`` while the FMU's
bundled package did.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import os
import sys
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
#: modules of qsslap_vehicle the backend may load: no physics (the constants: the schema's defaults; the unit
#: factors: the interface table's units)
NAMES_ONLY = ("constants", "units", "errors", "schema", "interface")
#: modules of the master the backend may load (the unpacker and the cache root: no physics)
MASTER_ONLY = ("io.archive", "io.cache")
#: the FMU backend and the modules of qsslap.fmu it imports, in import order
FMU_MODULES = ("errors", "description", "cache", "fmi2", "fmi3", "host", "backend")
STAND_INS = ("qsslap", "qsslap.io", "qsslap.fmu")  #: the packages stood in for (empty)


class _Block(importlib.abc.MetaPathFinder):
    """Refuse qsslap and qsslap_vehicle (the host's physics)."""

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("qsslap", "qsslap_vehicle"):
            raise ImportError(f"{name} is blocked in this process")
        return None


def _load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def main(fmu_path, vehicle_file, numerics, mesh_file, out_file):
    import numpy as np

    sys.meta_path.insert(0, _Block())
    stand_in = types.ModuleType("qsslap_vehicle._jit")
    stand_in.__getattr__ = lambda name: (lambda f: f)  # kernel, loop_kernel, ...: identity decorators
    sys.modules["qsslap_vehicle._jit"] = stand_in
    package = types.ModuleType("qsslap_vehicle")  # an empty package: only the names below are in it
    package.__path__ = []
    sys.modules["qsslap_vehicle"] = package
    for name in NAMES_ONLY:
        setattr(package, name, _load(f"qsslap_vehicle.{name}", ROOT / "fmu_src" / "qsslap_vehicle" / f"{name}.py"))
    master = types.ModuleType("qsslap")  # empty stand-ins of the master and its packages io and fmu
    master.__path__ = []
    sys.modules["qsslap"] = master
    for sub in STAND_INS[1:]:
        module = types.ModuleType(sub)
        module.__path__ = []
        sys.modules[sub] = module
        setattr(master, sub.split(".")[1], module)
    for name in MASTER_ONLY:
        folder, leaf = name.split(".")
        setattr(sys.modules[f"qsslap.{folder}"], leaf, _load(f"qsslap.{name}", ROOT / "master" / folder / f"{leaf}.py"))
    passes = _load("walk_passes", ROOT / "master" / "solver" / "passes.py")
    for name in FMU_MODULES:
        setattr(sys.modules["qsslap.fmu"], name, _load(f"qsslap.fmu.{name}", ROOT / "master" / "fmu" / f"{name}.py"))
    fmu = sys.modules["qsslap.fmu.backend"]

    mesh = np.load(mesh_file)
    s, kappa, cell, grade = mesh["s_m"], mesh["curvature_1pm"], mesh["cell_curvature_1pm"], mesh["grade_rad"]
    closed = bool(mesh["closed"])
    compat = "optimumlap" if numerics == "optimumlap" else None
    caps = fmu.FMUVehicle(fmu_path, vehicle_file, compat=compat)
    vlim = passes.corner_limits(caps.p, caps.corner, kappa, grade)
    lowered = np.zeros(len(s), dtype=np.int8)
    if compat == "optimumlap":
        v, lowered, _ = passes.profile_optimumlap(caps.p, caps.accel, caps.decel, s, kappa, mesh["straight"], grade,
                                                  vlim, closed, passes.OPTIMUMLAP_START_MPS, passes.TOL,
                                                  passes.MAX_SWEEPS)
    elif closed:
        start = int(np.argmin(vlim[:-1]))
        v, _ = passes.profile_closed(caps.p, caps.accel, caps.decel, s, cell, grade, vlim, start, passes.TOL,
                                     passes.MAX_SWEEPS)
    else:
        v = passes.profile_open(caps.p, caps.accel, caps.decel, s, cell, grade, vlim, 0.0, np.inf)
    # the bundled package is in sys.modules while the FMU is instantiated (the native layer drops
    # the FMU's modules when its last instance is freed)
    bundled = sorted(m for m in sys.modules if m.startswith("qssfmu_") and m.endswith("_vehicle"))
    caps.close()
    allowed = ({"qsslap_vehicle", "qsslap_vehicle._jit", *STAND_INS} | {f"qsslap_vehicle.{n}" for n in NAMES_ONLY}
               | {f"qsslap.{n}" for n in MASTER_ONLY} | {f"qsslap.fmu.{n}" for n in FMU_MODULES})
    host = sorted(m for m in sys.modules if m.split(".")[0] in ("qsslap", "qsslap_vehicle") and m not in allowed)
    np.savez(out_file, v_mps=v, lowered=lowered, vlim_mps=vlim)
    print(f"host physics modules: {host}; bundled: {bundled}")
    ok = not host and bool(bundled)
    sys.stdout.flush()
    os._exit(0 if ok else 3)


if __name__ == "__main__":
    main(*sys.argv[1:6])
