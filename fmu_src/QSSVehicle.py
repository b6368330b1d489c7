"""QSSVehicle: qsslap's point-mass vehicle as an FMI 2.0 co-simulation slave (pythonfmu).

This file is the *template* of the slave script.  ``build_fmu.py`` copies it into the FMU
under a module name unique to the build (``qssfmu_<digest>_slave``) and replaces the two
constants below, so that the FMU imports its own bundled copy of the physics
(``qssfmu_<digest>_vehicle``, with a ``_bundled`` marker: plain Python, no numba) and never a
``qsslap_vehicle`` the host may have imported, nor the copy inside another QSSVehicle FMU.
Run unbuilt (tests, development), it uses the installed ``qsslap_vehicle``.

The interface (docs/fmu.md has the full table):

* parameters: every canonical vehicle key of ``schema.KEYS`` (arrays as ``key[1]`` ...,
  sized by the default vehicle, with the counts ``drivetrain.n_gears`` and
  ``engine.n_points``), the overrides ``drivetrain.shift_speeds_mps[i]`` and
  ``top_speed_mps`` (0 = computed) with ``use_stored_shift_speeds``, the String
  ``vehicle_file`` (a whole ``.toml`` or ``.OLVeh``, read during initialisation, wins over
  the others) and the time-domain settings ``time_domain``, ``v_start_mps`` and
  ``max_substep_s``.  After initialisation every vehicle parameter reads back the value in
  effect.
* capability queries (set -> doStep -> get): inputs ``query.*``; outputs
  ``corner_speed_limit_mps``, ``accel_available_mps2``, ``decel_available_mps2`` and the
  operating point ``op.*``.  doStep latches the query inputs; each group of outputs is
  computed on its first read after the step, so a query costs only what it reads.
* time domain (``time_domain = true``, the default): doStep integrates speed and distance
  from the inputs ``throttle``, ``brake`` and ``curvature_1pm`` (classical Runge-Kutta,
  sub-steps of at most ``max_substep_s``); outputs ``v_mps``, ``s_m``, ``ax_mps2``, ``gear``,
  ``engine_speed_radps``.

Invalid parameters end initialisation with an exception (pythonfmu: fmi2Fatal) after logging
``invalid parameter <name>: <problem>`` at status error.
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

#: the physics package; build_fmu.py writes the bundled copy's unique name here
VEHICLE_PACKAGE = "qsslap_vehicle"
#: the default vehicle, relative to the FMU's resources; build_fmu.py writes it here
DEFAULT_VEHICLE_FILE = "vehicles/default.toml"
#: identifies the build (digest of sources and default vehicle); build_fmu.py writes it here
BUILD_ID = "unbuilt"

aero = importlib.import_module(VEHICLE_PACKAGE + ".aero")
envelope = importlib.import_module(VEHICLE_PACKAGE + ".envelope")
errors = importlib.import_module(VEHICLE_PACKAGE + ".errors")
powertrain = importlib.import_module(VEHICLE_PACKAGE + ".powertrain")
schema = importlib.import_module(VEHICLE_PACKAGE + ".schema")
tyre = importlib.import_module(VEHICLE_PACKAGE + ".tyre")
vehicle_mod = importlib.import_module(VEHICLE_PACKAGE + ".vehicle")
_version = importlib.import_module(VEHICLE_PACKAGE + "._version")

PARAMETER_SOURCE = "FMU parameters"
DISTANCE_75M = 75.0  #: the acceleration event's length [m] (sizes the default experiment)
BATCH = 32  #: operating points one doStep answers through the batch.* variables
#: batch outputs (locals): name, unit, description; the operating point, then the forces
BATCH_OUTPUTS = (
    ("engine_speed_radps", "rad/s", "engine speed"),
    ("torque_Nm", "N.m", "engine torque delivered"),
    ("power_W", "W", "engine power delivered"),
    ("fuel_rate_kgps", "kg/s", "fuel mass flow"),
    ("throttle", None, "throttle [0..1]"),
    ("brake", None, "brake [0..1]"),
    ("traction_limited", None, "1 where the tyres cap full throttle, else 0"),
    ("grip_used", None, "combined friction use"),
    ("drag_N", "N", "aerodynamic drag"),
    ("downforce_N", "N", "aerodynamic downforce"),
    ("normal_load_N", "N", "total normal load"),
    ("resistance_N", "N", "drag + rolling resistance + grade force"),
    ("accel_available_mps2", "m/s2", "full-throttle acceleration"),
    ("decel_available_mps2", "m/s2", "full-braking deceleration (positive)"),
    ("corner_speed_limit_mps", "m/s", "corner speed limit"),
)
#: groups of BATCH_OUTPUTS rows computed together (each on its first read after a doStep)
BATCH_GROUPS = ((0, 8), (8, 12), (12, 13), (13, 14), (14, 15))
BATCH_INPUTS = (
    ("curvature_1pm", "1/m", "signed path curvature"),
    ("v_mps", "m/s", "speed"),
    ("grade_rad", "rad", "road grade"),
    ("ax_mps2", "m/s2", "demanded longitudinal acceleration"),
)

# --------------------------------------------------------------------------- units

#: unit name -> (base-unit exponents, factor): value in base units = factor * value
UNITS = {
    "m": ({"m": 1}, 1.0),
    "m2": ({"m": 2}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0),
    "1/m": ({"m": -1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rpm": ({"rad": 1, "s": -1}, math.pi / 30.0),
    "s": ({"s": 1}, 1.0),
    "kg": ({"kg": 1}, 1.0),
    "kg/s": ({"kg": 1, "s": -1}, 1.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "J/kg": ({"m": 2, "s": -2}, 1.0),
    "kWh": ({"kg": 1, "m": 2, "s": -2}, 3.6e6),
    "kg/l": ({"kg": 1, "m": -3}, 1000.0),
    # load sensitivity: per kgf of load per wheel, kgf = 9.81 N as OptimumLap uses it
    "1/kgf": ({"kg": -1, "m": -1, "s": 2}, 1.0 / 9.81),
}
#: unit -> (display unit, factor): display value = factor * value
DISPLAY_UNITS = {
    "m/s": ("km/h", 3.6),
    "rad/s": ("rpm", 30.0 / math.pi),
    "W": ("kW", 1e-3),
}


#: output group -> the query inputs (curvature, speed, grade, acceleration) its values depend on
GROUP_KEYS = {
    "corner": lambda k, v, g, a: (k, g),
    "accel": lambda k, v, g, a: (k, v, g),
    "decel": lambda k, v, g, a: (k, v, g),
    "op": lambda k, v, g, a: (k, v, g, a),
    "forces": lambda k, v, g, a: (v, g),
}


def _unit_of_schema(unit):
    """The FMU unit of a schema unit ("1" = dimensionless: none)."""
    return None if unit == "1" else unit


class QSSVehicle(Fmi2Slave):
    """The quasi-steady-state point-mass vehicle: capability queries and a time-domain mode."""

    author = "qsslap"
    description = ("qsslap point-mass vehicle (engine map, gearbox, aero, load-sensitive tyres): capability "
                   "queries for a lap-time master and a time-domain mode driven by throttle, brake and curvature")
    version = _version.__version__

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._real_get = {}  # vr -> getter
        self._real_set = {}  # vr -> setter
        self._units = {}  # variable name -> unit
        self._ranges = {}  # variable name -> (min, max)
        self._output_deps = {}  # output vr -> the query inputs it depends on ("curvature", "speed", ...)
        self._initialising = False
        self.p = None  # VehicleParams once initialised

        default = self._default_vehicle()
        self._sizes = {
            "drivetrain.gear_ratios": len(default["drivetrain.gear_ratios"]),
            "engine.speed_rpm": len(default["engine.speed_rpm"]),
            "engine.torque_Nm": len(default["engine.speed_rpm"]),
            "drivetrain.shift_speeds_mps": max(len(default["drivetrain.gear_ratios"]) - 1, 0),
        }
        self._vehicle_name = default.name
        self._register_vehicle_parameters(default)
        self._register_settings()
        self._register_queries()
        self._register_time_domain()
        self._register_batch()

    # ----------------------------------------------------------------------- registration

    def _default_vehicle(self):
        """The vehicle shipped in the resources (its values are the parameters' start values)."""
        if self.resources is None:
            raise RuntimeError("QSSVehicle needs its resources folder (the default vehicle)")
        return vehicle_mod.load_vehicle(Path(self.resources) / DEFAULT_VEHICLE_FILE)

    def _real(self, name, causality, variability, description, unit=None, getter=None, setter=None,
              initial=None):
        var = Real(name, causality=causality, variability=variability, description=description,
                   getter=getter, setter=setter, initial=initial)
        self.register_variable(var, nested=False)
        self._real_get[var.value_reference] = getter
        if setter is not None:
            self._real_set[var.value_reference] = setter
        if unit is not None:
            self._units[name] = unit
        return var.value_reference

    def _parameter(self, name, description, unit, store, key, index=None):
        """A Real parameter kept in ``store[key]`` (or ``store[key][index]``)."""
        if index is None:
            def get():
                return store[key]

            def put(x):
                store[key] = float(x)
        else:
            def get():
                return store[key][index]

            def put(x):
                store[key][index] = float(x)
        return self._real(name, Fmi2Causality.parameter, Fmi2Variability.fixed, description, unit, get, put)

    def _register_vehicle_parameters(self, default):
        """One parameter per canonical key; arrays as key[1] ... key[n], n from the default vehicle."""
        self._values = {}
        for k in schema.KEYS:
            unit = _unit_of_schema(k.unit)
            if k.kind == "scalar":
                self._values[k.key] = float(default[k.key])
                self._parameter(k.key, k.description, unit, self._values, k.key)
            else:
                self._values[k.key] = [float(x) for x in default[k.key]]
                for i in range(self._sizes[k.key]):
                    self._parameter(f"{k.key}[{i + 1}]", f"{k.description} (entry {i + 1})", unit,
                                    self._values, k.key, i)
        self._counts = {"drivetrain.n_gears": self._sizes["drivetrain.gear_ratios"],
                        "engine.n_points": self._sizes["engine.speed_rpm"]}
        self._integer_parameter("drivetrain.n_gears", "number of gears in use: drivetrain.gear_ratios[1..n_gears]")
        self._integer_parameter("engine.n_points",
                                "number of torque-table points in use: engine.speed_rpm[1..n_points], "
                                "engine.torque_Nm[1..n_points]")
        # OptimumLap's stored overrides (0 = not given: computed)
        stored = {k.key: default.values.get(k.key) for k in schema.OVERRIDE_KEYS}
        shifts = stored["drivetrain.shift_speeds_mps"] or [0.0] * self._sizes["drivetrain.shift_speeds_mps"]
        self._values["drivetrain.shift_speeds_mps"] = [float(x) for x in shifts]
        self._values["top_speed_mps"] = float(stored["top_speed_mps"] or 0.0)
        for k in schema.OVERRIDE_KEYS:
            what = f"{k.description}; used with use_stored_shift_speeds = true, 0 = computed"
            if k.kind == "scalar":
                self._parameter(k.key, what, "m/s", self._values, k.key)
            else:
                for i in range(self._sizes[k.key]):
                    self._parameter(f"{k.key}[{i + 1}]", f"{what} (up-shift {i + 1} to {i + 2})", "m/s",
                                    self._values, k.key, i)

    def _integer_parameter(self, name, description):
        store = self._counts

        def put(x):
            store[name] = int(x)

        self.register_variable(Integer(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                       description=description, getter=lambda: store[name], setter=put),
                               nested=False)

    def _register_settings(self):
        self.vehicle_file = ""
        self.use_stored_shift_speeds = False
        self.time_domain = True
        self.v_start_mps = 0.0
        self.max_substep_s = 1e-3
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(String(
            "vehicle_file", description="a whole vehicle file (.toml or .OLVeh) read during initialisation; "
            "overrides the vehicle parameters; relative paths: working directory, then the FMU's resources; "
            "empty = use the parameters", **fixed), nested=False)
        self.register_variable(Boolean(
            "use_stored_shift_speeds", description="true: use the stored up-shift speeds and top speed "
            "(drivetrain.shift_speeds_mps, top_speed_mps, or those an .OLVeh stores) where given "
            "(OptimumLap numerics); false: compute them (tractive-force crossover, rev-limited top speed)",
            **fixed), nested=False)
        self.register_variable(Boolean(
            "time_domain", description="true: doStep integrates speed and distance from throttle, brake and "
            "curvature_1pm; false: doStep only answers the capability queries", **fixed), nested=False)

        def put_v(x):
            self.v_start_mps = float(x)

        def put_h(x):
            self.max_substep_s = float(x)

        self._real("v_start_mps", Fmi2Causality.parameter, Fmi2Variability.fixed,
                   "time domain: speed at the start time", "m/s", lambda: self.v_start_mps, put_v)
        self._real("max_substep_s", Fmi2Causality.parameter, Fmi2Variability.fixed,
                   "time domain: longest Runge-Kutta sub-step inside one doStep", "s",
                   lambda: self.max_substep_s, put_h)

    def _input(self, group, name, unit, description, store, index, start=0.0, lo=None, hi=None):
        """A continuous Real input kept in ``store[index]``; latched at every doStep."""
        store[index] = start
        latched = self._latched

        def get():
            return store[index]

        def put(x):
            store[index] = float(x)
            if self._initialising:
                latched[group][index] = float(x)

        vr = self._real(name, Fmi2Causality.input, Fmi2Variability.continuous, description, unit, get, put)
        if lo is not None:
            self._ranges[name] = (lo, hi)
        return vr

    def _output(self, group, name, unit, description, getter, deps):
        vr = self._real(name, Fmi2Causality.output, Fmi2Variability.continuous, description, unit, getter)
        self._output_deps[vr] = deps
        return vr

    def _register_queries(self):
        """Inputs query.*; outputs computed lazily per group from the inputs latched at doStep."""
        self._query_in = [0.0, 0.0, 0.0, 0.0]  # curvature, speed, grade, acceleration
        self._latched = {"query": [0.0, 0.0, 0.0, 0.0], "drive": [1.0, 0.0, 0.0]}
        self._cache = {}
        q = self._query_in
        self._input("query", "query.curvature_1pm", "1/m", "query: signed path curvature (left positive)", q, 0)
        self._input("query", "query.v_mps", "m/s", "query: speed", q, 1)
        self._input("query", "query.grade_rad", "rad", "query: road grade (uphill positive)", q, 2)
        self._input("query", "query.ax_mps2", "m/s2", "query: demanded longitudinal acceleration "
                    "(for the operating point)", q, 3)
        group = self._group
        k_g, k_v_g, all_q, v_g = ("curvature", "grade"), ("curvature", "speed", "grade"), \
            ("curvature", "speed", "grade", "ax"), ("speed", "grade")
        self._output("corner", "corner_speed_limit_mps", "m/s",
                      "highest steady speed on query.curvature_1pm (capped at the top speed)",
                      lambda: group("corner")[0], k_g)
        self._output("accel", "accel_available_mps2", "m/s2",
                     "full-throttle acceleration at query.v_mps on query.curvature_1pm (friction ellipse)",
                     lambda: group("accel")[0], k_v_g)
        self._output("decel", "decel_available_mps2", "m/s2",
                     "full-braking deceleration (positive) at query.v_mps on query.curvature_1pm",
                     lambda: group("decel")[0], k_v_g)
        op = (
            ("op.engine_speed_radps", "rad/s", "engine speed", 1),
            ("op.torque_Nm", "N.m", "engine torque delivered for query.ax_mps2 (0 when braking)", 2),
            ("op.power_W", "W", "engine power delivered for query.ax_mps2", 3),
            ("op.fuel_rate_kgps", "kg/s", "fuel mass flow for that power", 4),
            ("op.throttle", None, "delivered over full-throttle torque [0..1]", 5),
            ("op.brake", None, "braking force over the braking limit [0..1]", 6),
            ("op.traction_limited", None, "1 where the tyres, not the engine, cap full throttle and the demand "
             "reaches that cap, else 0", 7),
            ("op.grip_used", None, "combined friction use sqrt((Fx/Fx_max)^2 + (ay/ay_max)^2)", 8),
        )
        for name, unit, what, i in op:
            self._output("op", name, unit, f"operating point: {what}", lambda i=i: group("op")[i], all_q)
        self.register_variable(Integer("op.gear", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="operating point: engaged gear at query.v_mps (1 = first)",
                                       getter=lambda: group("op")[0]), nested=False)
        self._output_deps[len(self.vars) - 1] = ("speed",)
        forces = (
            ("op.drag_N", "N", "aerodynamic drag at query.v_mps", 0),
            ("op.downforce_N", "N", "aerodynamic downforce at query.v_mps", 1),
            ("op.normal_load_N", "N", "total normal load on the tyres at query.v_mps on query.grade_rad", 2),
            ("op.resistance_N", "N", "drag + rolling resistance + grade force at query.v_mps on query.grade_rad", 3),
        )
        for name, unit, what, i in forces:
            self._output("forces", name, unit, what, lambda i=i: group("forces")[i], v_g)

    def _register_time_domain(self):
        self._drive_in = [0.0, 0.0, 0.0]  # throttle, brake, curvature
        d = self._drive_in
        self._input("drive", "throttle", None, "time domain: throttle, delivered over full-throttle torque "
                    "(clipped to [0, 1])", d, 0, start=1.0, lo=0.0, hi=1.0)
        self._input("drive", "brake", None, "time domain: braking force over the braking limit "
                    "(clipped to [0, 1])", d, 1, start=0.0, lo=0.0, hi=1.0)
        self._input("drive", "curvature_1pm", "1/m", "time domain: signed path curvature (left positive)", d, 2)
        self._state = {"v": 0.0, "s": 0.0, "a": 0.0, "gear": 1, "omega": 0.0}
        st = self._state
        self._output("drive", "v_mps", "m/s", "time domain: speed", lambda: st["v"], ())
        self._output("drive", "s_m", "m", "time domain: distance travelled since the start time", lambda: st["s"], ())
        self._output("drive", "ax_mps2", "m/s2", "time domain: longitudinal acceleration at the end of the step",
                     lambda: st["a"], ())
        self._output("drive", "engine_speed_radps", "rad/s", "time domain: engine speed", lambda: st["omega"], ())
        self.register_variable(Integer("gear", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       description="time domain: engaged gear (1 = first)",
                                       getter=lambda: st["gear"]), nested=False)
        self._output_deps[len(self.vars) - 1] = ()

    def _register_batch(self):
        """batch.*: up to BATCH operating-point queries answered by one doStep, vectorised.

        For a master that needs the operating point and the forces at every node of a lap: the
        inputs are tunable parameters (set between doSteps, as a co-simulation master may) and
        the outputs locals, so neither clutters an ordinary simulation (no input warnings, no
        output columns).  ``batch.n`` says how many entries are in use."""
        self._batch_in = np.zeros((len(BATCH_INPUTS), BATCH))
        self._batch_n = 0
        self._batch_out = None  # (gear array, Real outputs array) for the latched batch
        self._batch_latched = (0, self._batch_in.copy())
        self._batch_dirty = False
        tunable = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)

        def put_n(x):
            self._batch_n = int(x)
            self._batch_dirty = True

        self.register_variable(Integer("batch.n", description=f"batch: number of entries in use (0..{BATCH})",
                                       getter=lambda: self._batch_n, setter=put_n, **tunable), nested=False)
        first = len(self.vars)
        for row, (name, unit, what) in enumerate(BATCH_INPUTS):
            for i in range(BATCH):
                def get(row=row, i=i):
                    return float(self._batch_in[row, i])

                def put(x, row=row, i=i):
                    self._batch_in[row, i] = x
                    self._batch_dirty = True

                self._real(f"batch.{name}[{i + 1}]", Fmi2Causality.parameter, Fmi2Variability.tunable,
                           f"batch query: {what} (entry {i + 1})", unit, get, put)
        self._batch_in_vrs = (first, len(self.vars))  # row-major: vr - first = row * BATCH + i
        first = len(self.vars)
        for i in range(BATCH):
            self.register_variable(Integer(f"batch.gear[{i + 1}]", causality=Fmi2Causality.local,
                                           variability=Fmi2Variability.discrete,
                                           description=f"batch answer: engaged gear (entry {i + 1})",
                                           getter=lambda i=i: self._batch_answer(0, 1)[0][i]), nested=False)
        self._batch_gear_vrs = (first, len(self.vars))
        first = len(self.vars)
        for row, (name, unit, what) in enumerate(BATCH_OUTPUTS):
            for i in range(BATCH):
                self._real(f"batch.{name}[{i + 1}]", Fmi2Causality.local, Fmi2Variability.continuous,
                           f"batch answer: {what} (entry {i + 1})", unit,
                           lambda j=row * BATCH + i, row=row: self._batch_answer(row, row + 1)[1][j])
        self._batch_out_vrs = (first, len(self.vars))

    def _batch_answer(self, row_lo=0, row_hi=None):
        """(gears, Real outputs row-major) of the batch latched at the last doStep, as Python lists;
        the groups of rows ``row_lo .. row_hi - 1`` (default: all) are computed if they are not yet."""
        row_hi = len(BATCH_OUTPUTS) if row_hi is None else row_hi
        if self._batch_out is None:
            self._batch_out = ([1] * BATCH, [0.0] * (len(BATCH_OUTPUTS) * BATCH), set())
        gears, flat, done = self._batch_out
        n, x = self._batch_latched
        p = self.p
        for group, (lo, hi) in enumerate(BATCH_GROUPS):
            if hi <= row_lo or lo >= row_hi or group in done:
                continue
            done.add(group)
            if p is None or n == 0:
                continue
            k, v, g, a = (x[row, :n] for row in range(len(BATCH_INPUTS)))
            if group == 0:
                gear_n, *rows = envelope.operating_point(p, v, k, g, a)
                gears[:n] = np.asarray(gear_n).tolist()
            elif group == 1:
                rows = (aero.drag_force_N(p, v), aero.downforce_N(p, v), tyre.normal_load_N(p, v, g),
                        envelope.resistance_N(p, v, g))
            elif group == 2:
                rows = (envelope.accel_available_mps2(p, v, k, g),)
            elif group == 3:
                rows = (envelope.decel_available_mps2(p, v, k, g),)
            else:
                rows = (envelope.corner_speed_limit_mps(p, k, g),)
            for r, values in enumerate(rows, start=lo):
                flat[r * BATCH:r * BATCH + n] = np.broadcast_to(values, (n,)).tolist()
        return self._batch_out

    # ----------------------------------------------------------------------- FMI calls

    # get/set: one getter or setter per variable, with fast paths for blocks of batch.* variables

    def get_real(self, vrs):
        if len(vrs) == 1:  # the common query: one output
            getter = self._real_get.get(vrs[0])
            if getter is not None:
                return [getter()]
        lo, hi = self._batch_out_vrs
        first, last = min(vrs, default=0), max(vrs, default=0)
        if first >= lo and last < hi:
            flat = self._batch_answer((first - lo) // BATCH, (last - lo) // BATCH + 1)[1]
            return [flat[vr - lo] for vr in vrs]
        get = self._real_get
        try:
            return [get[vr]() for vr in vrs]
        except KeyError as exc:
            raise TypeError(f"variable with valueReference={exc.args[0]} is not of type Real") from None

    def set_real(self, vrs, values):
        if len(vrs) == 1:  # the common query: one input changed
            setter = self._real_set.get(vrs[0])
            if setter is not None:
                setter(values[0])
                return
        lo, hi = self._batch_in_vrs
        if vrs and min(vrs) >= lo and max(vrs) < hi:
            self._batch_in.flat[np.asarray(vrs) - lo] = values
            self._batch_dirty = True
            return
        put = self._real_set
        try:
            for vr, x in zip(vrs, values):
                put[vr](x)
        except KeyError as exc:
            raise TypeError(f"variable with valueReference={exc.args[0]} is not a settable Real") from None

    def get_integer(self, vrs):
        lo, hi = self._batch_gear_vrs
        if vrs and min(vrs) >= lo and max(vrs) < hi:
            gears = self._batch_answer(0, 1)[0]
            return [gears[vr - lo] for vr in vrs]
        return super().get_integer(vrs)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = start_time

    def enter_initialization_mode(self):
        self._initialising = True
        self._latch()

    def exit_initialization_mode(self):
        try:
            self._configure()
        except errors.InputError as exc:
            field = exc.field if exc.source == PARAMETER_SOURCE else "vehicle_file"
            problem = exc.problem if exc.source == PARAMETER_SOURCE else str(exc)
            self.log(f"invalid parameter {field}: {problem}", Fmi2Status.error)
            raise
        except Exception as exc:
            self.log(f"initialisation failed: {exc!r}", Fmi2Status.error)
            raise
        self._initialising = False
        self._latch()
        st = self._state
        st["v"], st["s"] = self.v_start_mps, 0.0
        self._update_drive_outputs()

    def do_step(self, current_time, step_size):
        self._latch()
        if self.time_domain and step_size > 0.0:
            self._integrate(step_size)
        return True

    # ----------------------------------------------------------------------- initialisation

    def _configure(self):
        """Validate the parameters (or read vehicle_file) and set the physics record ``self.p``."""
        if self.vehicle_file:
            vehicle = vehicle_mod.load_vehicle(self._find_file(self.vehicle_file))
        else:
            vehicle = vehicle_mod.Vehicle.from_values(self._vehicle_name, self._parameter_values(),
                                                      PARAMETER_SOURCE)
        if not self.use_stored_shift_speeds:
            vehicle = vehicle.without_overrides()
        if not (math.isfinite(self.v_start_mps) and self.v_start_mps >= 0.0):
            raise errors.InputError(PARAMETER_SOURCE, "v_start_mps", f"must be >= 0 m/s, got {self.v_start_mps!r}")
        if not (math.isfinite(self.max_substep_s) and self.max_substep_s > 0.0):
            raise errors.InputError(PARAMETER_SOURCE, "max_substep_s", f"must be > 0 s, got {self.max_substep_s!r}")
        self.p = vehicle.params()
        self._cache.clear()
        self._batch_out = None
        self._report(vehicle)

    def _find_file(self, name):
        path = Path(name)
        if not path.is_absolute() and not path.exists() and self.resources is not None:
            in_resources = Path(self.resources) / path
            if in_resources.exists():
                return in_resources
        return path

    def _parameter_values(self):
        """The canonical values of the parameters (counts applied, overrides if given)."""
        v = self._values
        values = {k.key: v[k.key] for k in schema.KEYS if k.kind == "scalar"}
        n_gears, n_points = self._counts["drivetrain.n_gears"], self._counts["engine.n_points"]
        for name, n, size in (("drivetrain.n_gears", n_gears, self._sizes["drivetrain.gear_ratios"]),
                              ("engine.n_points", n_points, self._sizes["engine.speed_rpm"])):
            if not 1 <= n <= size:
                raise errors.InputError(PARAMETER_SOURCE, name, f"must be in 1..{size} (the size of this FMU's "
                                        f"arrays; use vehicle_file for larger tables), got {n}")
        values["drivetrain.gear_ratios"] = tuple(v["drivetrain.gear_ratios"][:n_gears])
        values["engine.speed_rpm"] = tuple(v["engine.speed_rpm"][:n_points])
        values["engine.torque_Nm"] = tuple(v["engine.torque_Nm"][:n_points])
        if self.use_stored_shift_speeds:
            shifts = v["drivetrain.shift_speeds_mps"][:n_gears - 1]
            given = [x != 0.0 for x in shifts]
            if any(given) and not all(given):
                i = given.index(False)
                raise errors.InputError(PARAMETER_SOURCE, f"drivetrain.shift_speeds_mps[{i + 1}]",
                                        "is 0 (computed) while other up-shift speeds are given: give all or none")
            if shifts and all(given):
                values["drivetrain.shift_speeds_mps"] = tuple(shifts)
            if v["top_speed_mps"] != 0.0:
                values["top_speed_mps"] = v["top_speed_mps"]
        return values

    def _report(self, vehicle):
        """Make the parameters read back the values in effect (arrays: as many entries as fit)."""
        v = self._values
        for k in schema.KEYS:
            val = vehicle[k.key]
            if k.kind == "scalar":
                v[k.key] = float(val)
            else:
                n = min(len(val), self._sizes[k.key])
                v[k.key][:n] = [float(x) for x in val[:n]]
        self._counts["drivetrain.n_gears"] = len(vehicle["drivetrain.gear_ratios"])
        self._counts["engine.n_points"] = len(vehicle["engine.speed_rpm"])
        n = min(len(self.p.shift_speeds_mps), self._sizes["drivetrain.shift_speeds_mps"])
        v["drivetrain.shift_speeds_mps"][:n] = [float(x) for x in self.p.shift_speeds_mps[:n]]
        v["top_speed_mps"] = float(self.p.top_speed_mps)

    # ----------------------------------------------------------------------- queries

    def _latch(self):
        """Take the inputs as they are now: the outputs until the next doStep answer these."""
        self._latched["query"][:] = self._query_in
        self._latched["drive"][:] = self._drive_in
        if self._batch_dirty:
            self._batch_dirty = False
            if not 0 <= self._batch_n <= BATCH:
                raise ValueError(f"batch.n must be in 0..{BATCH}, got {self._batch_n}")
            self._batch_latched = (self._batch_n, self._batch_in.copy())
            self._batch_out = None

    def _group(self, name):
        """Output group ``name`` for the latched query inputs: computed on first use, then kept
        while the inputs it depends on stay the same (the corner limit does not depend on speed)."""
        k, v, g, a = self._latched["query"]
        key = GROUP_KEYS[name](k, v, g, a)
        hit = self._cache.get(name)
        if hit is not None and hit[0] == key:
            return hit[1]
        out = self._compute(name)
        self._cache[name] = (key, out)
        return out

    def _compute(self, name):
        p = self.p
        if p is None:  # before initialisation (start values at build time)
            return (1,) + (0.0,) * 8 if name == "op" else (0.0,) * 4
        k, v, g, a = self._latched["query"]
        if name == "corner":
            return (float(envelope.corner_speed_limit_mps(p, k, g)),)
        if name == "accel":
            return (float(envelope.accel_available_mps2(p, v, k, g)),)
        if name == "decel":
            return (float(envelope.decel_available_mps2(p, v, k, g)),)
        if name == "op":
            gear, *rest = envelope.operating_point(p, v, k, g, a)
            return (int(gear),) + tuple(float(x) for x in rest)
        return (float(aero.drag_force_N(p, v)), float(aero.downforce_N(p, v)),
                float(tyre.normal_load_N(p, v, g)), float(envelope.resistance_N(p, v, g)))

    # ----------------------------------------------------------------------- time domain

    def _drive_accel(self, v):
        """Acceleration [m/s^2] at speed ``v`` for the latched throttle, brake and curvature (flat road)."""
        p = self.p
        throttle, brake, k = self._latched["drive"]
        throttle = min(max(throttle, 0.0), 1.0)
        brake = min(max(brake, 0.0), 1.0)
        force = min(throttle * float(powertrain.engine_force_N(p, v)),
                    float(tyre.traction_limit_N(p, v, k, 0.0)))
        if brake > 0.0:
            force -= brake * float(tyre.braking_limit_N(p, v, k, 0.0))
        a = (force - float(envelope.resistance_N(p, v, 0.0))) / p.mass_kg
        return max(a, 0.0) if v <= 0.0 else a

    def _integrate(self, step_size):
        """Classical Runge-Kutta on (distance, speed) in sub-steps of at most max_substep_s."""
        n = max(1, math.ceil(step_size / self.max_substep_s - 1e-9))
        h = step_size / n
        st = self._state
        v, s = st["v"], st["s"]
        f = self._drive_accel
        for _ in range(n):
            a1 = f(v)
            v2 = max(v + 0.5 * h * a1, 0.0)
            a2 = f(v2)
            v3 = max(v + 0.5 * h * a2, 0.0)
            a3 = f(v3)
            v4 = max(v + h * a3, 0.0)
            a4 = f(v4)
            s += h * (v + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
            v = max(v + h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0, 0.0)
        st["v"], st["s"] = v, s
        self._update_drive_outputs()

    def _update_drive_outputs(self):
        st, p = self._state, self.p
        v = st["v"]
        g = int(powertrain.gear_index(p, v))
        st["gear"] = g + 1
        st["omega"] = float(powertrain.engine_speed_radps(p, v, g))
        st["a"] = self._drive_accel(v)

    def time_to_distance_s(self, distance_m=DISTANCE_75M, dt_s=1e-3, t_max_s=60.0):
        """Time of a standing-start full-throttle run to ``distance_m`` (None if not reached by ``t_max_s``)."""
        saved = dict(self._state), list(self._latched["drive"])
        self._state.update(v=self.v_start_mps, s=0.0)
        self._latched["drive"][:] = [1.0, 0.0, 0.0]
        t, s_prev, t_hit = 0.0, 0.0, None
        while t < t_max_s:
            self._integrate(dt_s)
            t += dt_s
            s = self._state["s"]
            if s >= distance_m:
                t_hit = t - dt_s * (s - distance_m) / (s - s_prev)
                break
            s_prev = s
        self._state.update(saved[0])
        self._latched["drive"][:] = saved[1]
        return t_hit

    # ----------------------------------------------------------------------- model description

    def to_xml(self, model_options=None):
        """pythonfmu's description plus units, ranges, exact start values, ModelStructure with
        Outputs and InitialUnknowns (with dependencies) and a DefaultExperiment sized to the
        default vehicle's 75 m run (called once, at build time)."""
        self.p = vehicle_mod.load_vehicle(Path(self.resources) / DEFAULT_VEHICLE_FILE).without_overrides().params()
        t75 = self.time_to_distance_s()
        stop = 60.0 if t75 is None else float(max(1, math.ceil(1.25 * t75)))
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=stop, step_size=0.01)
        self.p = None
        self._cache.clear()
        root = super().to_xml(model_options or {})
        root.insert(list(root).index(root.find("CoSimulation")) + 1, self._unit_definitions())
        by_name = {v.name: v for v in self.vars.values()}
        for sv in root.find("ModelVariables"):
            var = by_name[sv.get("name")]
            real = sv.find("Real")
            if real is None:
                continue
            unit = self._units.get(var.name)
            if unit is not None:
                real.set("unit", unit)
                if unit in DISPLAY_UNITS:
                    real.set("displayUnit", DISPLAY_UNITS[unit][0])
            if var.name in self._ranges:
                lo, hi = self._ranges[var.name]
                real.set("min", repr(lo))
                real.set("max", repr(hi))
            if real.get("start") is not None:
                real.set("start", repr(float(var.getter())))
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        self._model_structure(structure)
        return root

    def _unit_definitions(self):
        defs = Element("UnitDefinitions")
        for name in sorted(set(self._units.values())):
            unit = SubElement(defs, "Unit", name=name)
            if name not in UNITS:  # a unit this template does not know yet: named, without base units
                continue
            exps, factor = UNITS[name]
            base = {k: str(e) for k, e in exps.items()}
            if factor != 1.0:
                base["factor"] = repr(factor)
            SubElement(unit, "BaseUnit", base)
            if name in DISPLAY_UNITS:
                shown, f = DISPLAY_UNITS[name]
                SubElement(unit, "DisplayUnit", name=shown, factor=repr(f))
        return defs

    def _model_structure(self, structure):
        """Outputs depend on the query inputs they are computed from (time-domain outputs on none:
        they are states of the integration); at initialisation also on every parameter."""
        index = {vr: vr + 1 for vr in self.vars}  # pythonfmu numbers variables in registration order
        names = {"curvature": "query.curvature_1pm", "speed": "query.v_mps", "grade": "query.grade_rad",
                 "ax": "query.ax_mps2"}
        vr_of = {v.name: vr for vr, v in self.vars.items()}
        params = [index[vr] for vr, v in self.vars.items() if v.causality == Fmi2Causality.parameter]
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for vr, v in self.vars.items():
            if v.causality != Fmi2Causality.output:
                continue
            deps = sorted(index[vr_of[names[d]]] for d in self._output_deps[vr])
            SubElement(outputs, "Unknown", index=str(index[vr]), dependencies=" ".join(map(str, deps)))
            SubElement(initial, "Unknown", index=str(index[vr]),
                       dependencies=" ".join(map(str, sorted(deps + params))))
