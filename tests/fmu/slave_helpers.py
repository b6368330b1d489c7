"""Helpers of the in-process slave tests (no FMU build): the slave template loaded as a module and
instances of it with a resources folder holding the default vehicle (made at test time)."""

from __future__ import annotations

import importlib.util
import shutil
from functools import lru_cache

from tests.helpers import ROOT

TEMPLATE = ROOT / "fmu_src" / "QSSVehicle.py"
RS8 = ROOT / "vehicles" / "rs8.toml"


@lru_cache(maxsize=1)
def slave_module():
    """The slave template, imported once per test session under a name of its own."""
    spec = importlib.util.spec_from_file_location("qssvehicle_template_under_test", TEMPLATE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make_resources(folder):
    """``folder`` made a resources folder: the RS8 as the default vehicle under its resource name."""
    (folder / "vehicles").mkdir(parents=True, exist_ok=True)
    shutil.copy2(RS8, folder / "vehicles" / "default.toml")
    return folder


def new_slave(resources, initialise=True, **start):
    """An instance (setup, in initialisation mode, ``start`` values set; ``initialise``: also initialised)."""
    s = slave_module().QSSVehicle(instance_name="test", resources=str(resources))
    s.vr = {v.name: vr for vr, v in s.vars.items()}
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    for name, value in start.items():
        set_value(s, name, value)
    if initialise:
        s.exit_initialization_mode()
    return s


def set_value(s, name, value):
    vr = [s.vr[name]]
    kind = type(s.vars[vr[0]]).__name__
    getattr(s, f"set_{kind.lower()}")(vr, [value])


def get_value(s, name):
    vr = [s.vr[name]]
    kind = type(s.vars[vr[0]]).__name__
    return getattr(s, f"get_{kind.lower()}")(vr)[0]
