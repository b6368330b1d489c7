"""QSSVehicle as an FMI 3.0 co-simulation slave (pythonfmu3): the FMI 2.0 slave's logic with FMI 3.0 arrays.

This file is the *template* of the FMI 3.0 slave script.  ``qsslap.fmu.build.build(..., fmi=3)``
copies it into the FMU as ``qssfmu3_<digest>_slave`` and replaces :data:`CORE_MODULE` with the
name of the FMU's bundled copy of the FMI 2.0 slave (``fmu_src/QSSVehicle.py`` rendered as
``qssfmu3_<digest>_core``, which imports the FMU's own copy of the physics).

One definition of the interface: the variables are those of
``qsslap_vehicle.interface.VARIABLES``; where the FMI 2.0 build has the scalars ``key[1]`` ...
``key[n]``, this one has ONE variable ``key`` with ``<Dimension start="n"/>`` (the capacities
``interface.GEARS``, ``interface.POINTS``, ``interface.BATCH``; the count parameters
``drivetrain.n_gears``, ``engine.n_points``, ``batch.n`` say how many entries are in use).
Every FMI call is answered by an instance of the FMI 2.0 slave class (:attr:`QSSVehicle._core`):
same physics, same checks, same messages, same results (bit for bit).

Errors: the FMI 2.0 slave raises ``RefusedCall`` with a one-line reason (logged at status error).
``do_step`` turns it into a step result with status error (``fmi3Error`` and the error state, as FMI 2.0); in
every other call the exception reaches the FMU's native layer (``fmu_src/native/qssfmu3.c``), which
returns ``fmi3Error`` and logs ``<fmi3 call>: RefusedCall: <variable>: <reason>`` (docs/fmu.md,
"FMI 3.0 build").
"""

from __future__ import annotations

import importlib
from xml.etree.ElementTree import SubElement

from pythonfmu3 import (
    Boolean,
    DefaultExperiment,
    Dimension,
    Float64,
    Fmi3Causality,
    Fmi3Slave,
    Fmi3Status,
    Fmi3StepResult,
    Fmi3Variability,
    Int32,
    String,
)

#: the bundled FMI 2.0 slave module; the builder writes its unique name here
CORE_MODULE = "QSSVehicle"

core = importlib.import_module(CORE_MODULE)
interface = core.interface

#: the FMI 2.0 calls the core's messages name -> the FMI 3.0 call that reaches them here
_CALLS = {"fmi2DoStep": "fmi3DoStep", "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
          "fmi2SetupExperiment": "fmi3EnterInitializationMode"}
_TYPES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}
#: FMI 3.0 type -> the FMI 2.0 slave's get/set method suffix
_CORE_TYPE = {"Real": "real", "Integer": "integer", "Boolean": "boolean", "String": "string"}


def _text(var, x):
    """A value as the modelDescription writes it (exact for Float64: repr)."""
    if var.type == "Real":
        return repr(float(x))
    if var.type == "Integer":
        return str(int(x))
    if var.type == "Boolean":
        return "true" if x else "false"
    return str(x)


class QSSVehicle(Fmi3Slave):
    """The quasi-steady-state point-mass vehicle (FMI 3.0): capability queries and a time-domain mode."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self._core = core.QSSVehicle(instance_name=kwargs["instance_name"], resources=kwargs.get("resources"))
        c.log = self._forward_log
        self.author = c.author
        self.description = c.description
        self.version = c.version
        inner_vr = {sv.name: vr for vr, sv in c.vars.items()}
        self._inner = {}  # FMI 3.0 value reference -> the FMI 2.0 slave's value references (one per entry)
        self._iface = {}  # FMI 3.0 value reference -> interface.Variable
        for var in interface.variables(core.PROFILE):
            kind = _TYPES[var.type]
            extra = {"dimensions": [Dimension(start=str(var.size))]} if var.size else {}
            sv = kind(var.name, causality=Fmi3Causality[var.causality], variability=Fmi3Variability[var.variability],
                      description=var.description, getter=lambda: None, setter=lambda x: None, **extra)
            self.register_variable(sv, nested=False)
            self._inner[sv.value_reference] = [inner_vr[n] for n in var.names()]
            self._iface[sv.value_reference] = var
        # FMI 3.0 wants exactly one independent variable (not in the interface table: FMI 2.0 has none)
        t = Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous,
                    description="simulation time", getter=lambda: c._state["t"], unit="s")
        self.register_variable(t, nested=False)
        self._time_vr = t.value_reference

    # ----------------------------------------------------------------------- logging

    def _forward_log(self, msg, status=Fmi3Status.ok, category=None, debug=False):
        """The core's log messages, with the FMI 3.0 names of the calls they name."""
        for old, new in _CALLS.items():
            msg = msg.replace(old, new)
        self.log(msg, Fmi3Status(int(status)), None, debug)

    # ----------------------------------------------------------------------- values

    def _refs(self, vrs, kind):
        """The FMI 2.0 slave's value references of ``vrs`` (FMI 3.0, arrays expanded), checked to be ``kind``."""
        out = []
        for vr in vrs:
            var = self._iface.get(vr)
            if var is None:
                self._core._fail(f"valueReference {vr}: no such variable")
            if var.type != kind:
                self._core._fail(f"{var.name}: is a {_TYPES[var.type].__name__}, not a {_TYPES[kind].__name__}")
            out.extend(self._inner[vr])
        return out

    def _get(self, kind, vrs):
        return getattr(self._core, f"get_{_CORE_TYPE[kind]}")(self._refs(vrs, kind))

    def _set(self, kind, vrs, values):
        refs = self._refs(vrs, kind)
        values = list(values)
        if len(values) != len(refs):
            self._core._fail(f"{len(values)} values for {len(refs)} entries of value references {list(vrs)}")
        getattr(self._core, f"set_{_CORE_TYPE[kind]}")(refs, values)

    def get_float64(self, vrs):
        if self._time_vr in vrs:
            return [float(self._core._state["t"]) if vr == self._time_vr else self._get("Real", [vr])[0]
                    for vr in vrs]
        return self._get("Real", vrs)

    def set_float64(self, vrs, values):
        self._set("Real", vrs, values)

    def get_int32(self, vrs):
        return self._get("Integer", vrs)

    def set_int32(self, vrs, values):
        self._set("Integer", vrs, values)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def get_string(self, vrs):
        return self._get("String", vrs)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    # ----------------------------------------------------------------------- life cycle

    def setup_experiment(self, start_time):
        self._core.setup_experiment(start_time)

    def enter_initialization_mode(self):
        self._core.enter_initialization_mode()

    def exit_initialization_mode(self):
        self._core.exit_initialization_mode()

    def do_step(self, current_time, step_size):
        try:
            whole = self._core.do_step(current_time, step_size)
        except core.RefusedCall:  # logged by the core at status error: fmi3Error and the error state
            return Fmi3StepResult(status=Fmi3Status.error)
        # too long for the sub-step budget: fmi3Discard, lastSuccessfulTime = last_successful_time
        return Fmi3StepResult() if whole else Fmi3StepResult(status=Fmi3Status.discard)

    @property
    def last_successful_time(self):
        """After a discarded step: the time the instance got to (the native layer's lastSuccessfulTime)."""
        return self._core.last_successful_time

    def terminate(self):
        self._core.terminate()

    def reset(self):
        self._core.reset()

    # ----------------------------------------------------------------------- FMU state (the core's)

    def _get_fmu_state(self):
        return self._core._get_fmu_state()

    def _set_fmu_state(self, state):
        self._core._set_fmu_state(state)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return core.QSSVehicle._fmu_state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        return core.QSSVehicle._fmu_state_from_bytes(data)

    # ----------------------------------------------------------------------- model description

    def to_xml(self, model_options=None):
        """pythonfmu3's description with what it does not write: units and display units, min/max, exact
        start values (arrays: one value per entry), Outputs with the interface table's dependencies,
        InitialUnknowns, a DefaultExperiment and the FMU-state capabilities (the core's state; called once,
        at build time)."""
        c = self._core
        start, stop, step = c.default_experiment_s()
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop, step_size=step)
        options = dict(model_options or {})
        options.update(canGetAndSetFMUState=True, canSerializeFMUState=True)
        root = super().to_xml(options)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, c._unit_definitions())
        for el in root.find("ModelVariables"):
            vr = int(el.get("valueReference"))
            if vr == self._time_vr:
                continue
            var = self._iface[vr]
            if var.type == "Real" and var.unit is not None:
                el.set("unit", var.unit)
                if var.unit in core.DISPLAY_UNITS:
                    el.set("displayUnit", core.DISPLAY_UNITS[var.unit][0])
            if var.type in ("Real", "Integer") and var.min is not None:
                el.set("min", _text(var, var.min))
                el.set("max", _text(var, var.max))
            if el.get("start") is not None:
                if var.causality == "input" and var.start is not None:
                    values = [var.start]
                else:
                    values = self._get(var.type, [vr])
                el.set("start", " ".join(_text(var, x) for x in values))
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        vr_of = {v.name: vr for vr, v in self._iface.items()}
        for vr, var in self._iface.items():
            if var.causality == "output":
                deps = " ".join(str(vr_of[d]) for d in sorted(var.depends, key=vr_of.get))
                SubElement(structure, "Output", valueReference=str(vr), dependencies=deps)
        for vr, var in self._iface.items():
            if var.causality in ("output", "calculatedParameter"):
                SubElement(structure, "InitialUnknown", valueReference=str(vr))
        return root
