"""The FMU's interface, once: every variable of the QSSVehicle FMU as one declarative table.

:data:`VARIABLES` lists the variables in value-reference order (name, type, causality,
variability, unit, description, group, the inputs an output depends on, array capacity and
min/max from :mod:`.schema`).  From it

* the slave (``fmu_src/QSSVehicle.py``) registers its variables and writes the
  ModelStructure (``to_xml``: Outputs with these dependencies, InitialUnknowns);
* the master's FMU backend (``master/fmu/backend.py``) takes the names it sets and reads
  (:data:`QUERY_INPUTS`, :data:`OP_OUTPUTS`, ...; it imports this module only, no physics).

Arrays are ``name[1]`` ... ``name[size]`` with fixed capacities (:data:`GEARS`,
:data:`POINTS`) independent of any vehicle; the counts ``drivetrain.n_gears`` and
``engine.n_points`` say how many entries are in use.  A vehicle with more entries is refused
with an error naming the capacity.

Groups (``Variable.group``):

* ``vehicle``: one fixed parameter per canonical key of :data:`.schema.KEYS` (min/max: the
  schema's hard limits; ``engine.electric`` is Boolean); ``count``: the two counts;
  ``override``: OptimumLap's stored shift speeds and top speed (0 = computed), used with
  ``use_stored_shift_speeds``; ``setting``: ``vehicle_file``, ``use_stored_shift_speeds``,
  ``time_domain``, ``v_start_mps``, ``max_substep_s``.  Parameters read back exactly what was set.
* ``effective``: calculated parameters ``effective.<key>`` (and ``effective.<count>``,
  ``effective.drivetrain.shift_speeds_mps[k]``, ``effective.top_speed_mps``): the vehicle in
  effect after initialisation (from the parameters or from ``vehicle_file``), with the
  shift speeds and top speed the FMU derived.
* ``query``: the capability queries' inputs; ``corner``, ``accel``, ``decel``, ``op``,
  ``forces``: their outputs, direct feedthrough (they answer the inputs as set, no doStep).
* ``drive`` (time-domain inputs), ``state`` (integrated by doStep, no feedthrough), ``td``
  (the time domain's outputs at the current speed with the inputs as set: feedthrough).
* ``batch``: up to :data:`BATCH` operating-point queries at once (tunable parameters in,
  locals out, answered from the inputs as set).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import units as _units
from .schema import BY_NAME, KEYS, OVERRIDE_KEYS

#: unit -> (SI base-unit exponents, factor) of every unit in the table: the FMU's UnitDefinitions and the SSP
#: archive's ssd:Units
UNIT_BASES = {
    "1": ({}, 1.0),
    "m": ({"m": 1}, 1.0),
    "m2": ({"m": 2}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0),
    "1/m": ({"m": -1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rpm": ({"rad": 1, "s": -1}, _units.RPM_TO_RADPS),
    "s": ({"s": 1}, 1.0),
    "kg": ({"kg": 1}, 1.0),
    "kg/s": ({"kg": 1, "s": -1}, 1.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "J/kg": ({"m": 2, "s": -2}, 1.0),
    "kWh": ({"kg": 1, "m": 2, "s": -2}, _units.J_PER_KWH),
    "kg/l": ({"kg": 1, "m": -3}, _units.L_PER_M3),
    # load sensitivity: per kgf of load per wheel, the kgf of OptimumLap's gravity (_units.KGF_N)
    "1/kgf": ({"kg": -1, "m": -1, "s": 2}, 1.0 / _units.KGF_N),
}

GEARS = 10  #: capacity of drivetrain.gear_ratios (and GEARS - 1 up-shift speeds)
POINTS = 64  #: capacity of the torque table (engine.speed_rpm, engine.torque_Nm)
BATCH = 32  #: entries of the batch block

#: array key -> capacity
CAPACITY = {"drivetrain.gear_ratios": GEARS, "engine.speed_rpm": POINTS, "engine.torque_Nm": POINTS,
            "drivetrain.shift_speeds_mps": GEARS - 1}
#: array key -> the Integer parameter with the number of entries in use
COUNT_PARAMETERS = {"drivetrain.gear_ratios": "drivetrain.n_gears", "engine.speed_rpm": "engine.n_points",
                    "engine.torque_Nm": "engine.n_points"}
#: vehicle keys that are Boolean FMU variables (canonical value 0/1)
BOOLEAN_KEYS = ("engine.electric",)
#: OptimumLap's stored overrides (0 = not given: computed), used with use_stored_shift_speeds
OVERRIDE_NAMES = tuple(k.key for k in OVERRIDE_KEYS)
EFFECTIVE = "effective."  #: prefix of the calculated parameters

QUERY_INPUTS = ("query.curvature_1pm", "query.v_mps", "query.grade_rad", "query.ax_mps2")
CORNER = "corner_speed_limit_mps"
ACCEL = "accel_available_mps2"
DECEL = "decel_available_mps2"
OP_GEAR = "op.gear"
#: the Real operating-point outputs, in the order of envelope.OperatingPoint after the gear
OP_FIELDS = ("engine_speed_radps", "torque_Nm", "power_W", "fuel_rate_kgps", "throttle", "brake",
             "traction_limited", "grip_used")
OP_OUTPUTS = tuple(f"op.{f}" for f in OP_FIELDS)
FORCE_FIELDS = ("drag_N", "downforce_N", "normal_load_N", "resistance_N")
FORCE_OUTPUTS = tuple(f"op.{f}" for f in FORCE_FIELDS)
DRIVE_INPUTS = ("throttle", "brake", "curvature_1pm", "grade_rad")
#: hard limits of the inputs (query.*, the time domain's inputs, batch.*), by the input's base name: declared as
#: their min/max and refused outside them (or not finite) by their setter, nothing changed:
#: |curvature| <= 10 1/m (a 0.1 m radius: no car turns tighter; the corner limit is sqrt(mu g / kappa)),
#: |grade| <= 1 rad (57 deg, beyond any road: the normal load is m g cos(grade), 0 at pi/2),
#: 0 <= speed <= 1000 m/s (the car does not reverse; the drag is v^2), |ax| <= 1000 m/s2 (about 100 g)
INPUT_LIMITS = {"curvature_1pm": (-10.0, 10.0), "grade_rad": (-1.0, 1.0), "v_mps": (0.0, 1000.0),
                "ax_mps2": (-1000.0, 1000.0)}
#: the time domain's names a co-simulation sets and reads (``qsslap.cosim.names``): its switch and start speed,
#: the state outputs speed, distance and gear, and the grip use at the car's speed
TIME_DOMAIN, V_START = "time_domain", "v_start_mps"
STATE_V, STATE_S, STATE_GEAR = "v_mps", "s_m", "gear"
TD_GRIP_USED = "td.grip_used"
#: the constants the master reads after initialisation (effective.<key> where the FMU has it)
CONSTANTS = ("mass_kg", "drivetrain.efficiency", "engine.fuel_energy_density_Jpkg", "engine.thermal_efficiency")
#: what any FMU the master walks must have (docs/fmu.md, "another FMU")
REQUIRED = {
    "Real": QUERY_INPUTS + (CORNER, ACCEL, DECEL) + OP_OUTPUTS + FORCE_OUTPUTS + CONSTANTS,
    "Integer": (OP_GEAR, "drivetrain.n_gears"),
}
#: batch block: inputs and answers (names after "batch."), in the order of their rows
BATCH_INPUTS = ("curvature_1pm", "v_mps", "grade_rad", "ax_mps2")
BATCH_OUTPUTS = OP_FIELDS + FORCE_FIELDS + (ACCEL, DECEL, CORNER)
#: groups of batch answers computed together: (first row, last row + 1)
BATCH_GROUPS = {"op": (0, 8), "forces": (8, 12), "accel": (12, 13), "decel": (13, 14), "corner": (14, 15)}


class Variable(NamedTuple):
    name: str  #: FMU name (an array: without the index)
    type: str  #: "Real", "Integer", "Boolean", "String"
    causality: str  #: "parameter", "calculatedParameter", "input", "output", "local"
    variability: str  #: "fixed", "tunable", "discrete", "continuous"
    unit: str | None  #: unit ("1": dimensionless), None for non-Real
    description: str
    group: str
    depends: tuple[str, ...] = ()  #: outputs: the inputs it depends on (declared in ModelStructure)
    size: int = 0  #: 0: scalar; n: an array name[1] .. name[n]
    min: float | None = None
    max: float | None = None
    start: object = None  #: inputs: start value
    key: str | None = None  #: canonical vehicle key (vehicle, override and effective groups)

    def names(self) -> tuple[str, ...]:
        if not self.size:
            return (self.name,)
        return tuple(f"{self.name}[{i}]" for i in range(1, self.size + 1))


def _vehicle_variables():
    out = []
    for k in KEYS:
        if k.key in BOOLEAN_KEYS:
            out.append(Variable(k.key, "Boolean", "parameter", "fixed", None, k.description.replace(
                "0 = combustion engine, 1 = electric motor", "false = combustion engine, true = electric motor"),
                "vehicle", key=k.key))
            continue
        # min: the smallest value accepted: for a scalar the floor of the numerics where there is one (mass_kg
        # >= 1 kg), the next double above a strict lower limit (> 0: 5e-324), else the limit itself; an array's
        # entries past its count stay 0, so an array declares the limit itself
        low = k.low
        if not CAPACITY.get(k.key):
            low = k.floor if k.floor is not None else (
                math.nextafter(k.low, math.inf) if k.strict and k.low is not None else k.low)
        out.append(Variable(k.key, "Real", "parameter", "fixed", k.unit, k.description, "vehicle",
                            size=CAPACITY.get(k.key, 0), min=low, max=k.high, key=k.key))
    out.append(Variable("drivetrain.n_gears", "Integer", "parameter", "fixed", None,
                        f"number of gears in use: drivetrain.gear_ratios[1..n_gears] (capacity {GEARS})", "count",
                        min=1, max=GEARS))
    out.append(Variable("engine.n_points", "Integer", "parameter", "fixed", None,
                        "number of torque-table points in use: engine.speed_rpm[1..n_points], "
                        f"engine.torque_Nm[1..n_points] (capacity {POINTS})", "count", min=1, max=POINTS))
    for k in OVERRIDE_KEYS:
        out.append(Variable(k.key, "Real", "parameter", "fixed", k.unit,
                            f"{k.description}; used with use_stored_shift_speeds = true, 0 = computed", "override",
                            size=CAPACITY.get(k.key, 0), min=0.0, max=k.high, key=k.key))
    return out


def _settings():
    fixed = dict(causality="parameter", variability="fixed", group="setting")
    return [
        Variable("vehicle_file", "String", unit=None, description=(
            "a whole vehicle file (.toml or .OLVeh) read during initialisation; overrides the vehicle "
            "parameters (their values in effect: effective.*); relative paths: working directory, then the "
            "FMU's resources; empty = use the parameters"), **fixed),
        Variable("use_stored_shift_speeds", "Boolean", unit=None, description=(
            "true: use the stored up-shift speeds and top speed (drivetrain.shift_speeds_mps, top_speed_mps, or "
            "those an .OLVeh stores) where given (OptimumLap numerics); false: compute them (tractive-force "
            "crossover, rev-limited top speed)"), **fixed),
        Variable(TIME_DOMAIN, "Boolean", unit=None, description=(
            "true: doStep integrates speed and distance from throttle, brake, curvature_1pm and grade_rad; "
            "false: doStep does nothing (the capability queries need no doStep)"), **fixed),
        Variable(V_START, "Real", unit="m/s", description="time domain: speed at the start time",
                 min=0.0, max=200.0, **fixed),
        Variable("max_substep_s", "Real", unit="s", description=(
            "time domain: longest Runge-Kutta sub-step inside one doStep"), min=1e-9, max=1.0, **fixed),
    ]


def _effective():
    out = []
    for v in _vehicle_variables():
        if v.group == "vehicle" or v.group == "count" or v.group == "override":
            what = v.description
            if v.group == "override":
                what = BY_NAME[v.key].description.replace(" (default: ", " in effect (").replace(
                    ", computed)", ")")
            out.append(v._replace(name=EFFECTIVE + v.name, causality="calculatedParameter", group="effective",
                                  description=f"in effect: {what}", min=None, max=None))
    return out


def _limits(name):
    """min/max of an input from :data:`INPUT_LIMITS` (by its base name)."""
    lo, hi = INPUT_LIMITS[name.rsplit(".", 1)[-1]]
    return {"min": lo, "max": hi}


def _queries():
    k, v, g, a = QUERY_INPUTS
    out = [
        Variable(k, "Real", "input", "continuous", "1/m", "query: signed path curvature (left positive)", "query",
                 start=0.0, **_limits(k)),
        Variable(v, "Real", "input", "continuous", "m/s", "query: speed", "query", start=0.0, **_limits(v)),
        Variable(g, "Real", "input", "continuous", "rad", "query: road grade (uphill positive)", "query", start=0.0,
                 **_limits(g)),
        Variable(a, "Real", "input", "continuous", "m/s2",
                 "query: demanded longitudinal acceleration (for the operating point)", "query", start=0.0,
                 **_limits(a)),
        Variable(CORNER, "Real", "output", "continuous", "m/s",
                 "highest steady speed on query.curvature_1pm and query.grade_rad (capped at the top speed)",
                 "corner", depends=(k, g)),
        Variable(ACCEL, "Real", "output", "continuous", "m/s2",
                 "full-throttle acceleration at query.v_mps on query.curvature_1pm (friction ellipse)", "accel",
                 depends=(k, v, g)),
        Variable(DECEL, "Real", "output", "continuous", "m/s2",
                 "full-braking deceleration (positive) at query.v_mps on query.curvature_1pm", "decel",
                 depends=(k, v, g)),
    ]
    what = {
        "engine_speed_radps": ("rad/s", "engine speed"),
        "torque_Nm": ("N.m", "engine torque delivered for query.ax_mps2 (0 when braking)"),
        "power_W": ("W", "engine power delivered for query.ax_mps2"),
        "fuel_rate_kgps": ("kg/s", "fuel mass flow for that power"),
        "throttle": ("1", "delivered over full-throttle torque [0..1]"),
        "brake": ("1", "braking force over the braking limit [0..1]"),
        "traction_limited": ("1", "1 where the tyres, not the engine, cap full throttle and the demand reaches "
                                  "that cap, else 0"),
        "grip_used": ("1", "combined friction use sqrt((Fx/Fx_max)^2 + (ay/ay_max)^2)"),
    }
    for name in OP_FIELDS:
        unit, d = what[name]
        out.append(Variable(f"op.{name}", "Real", "output", "continuous", unit, f"operating point: {d}", "op",
                            depends=QUERY_INPUTS))
    out.append(Variable(OP_GEAR, "Integer", "output", "discrete", None,
                        "operating point: engaged gear at query.v_mps (1 = first)", "op", depends=(v,)))
    forces = (("drag_N", "aerodynamic drag at query.v_mps", (v,)),
              ("downforce_N", "aerodynamic downforce at query.v_mps", (v,)),
              ("normal_load_N", "total normal load on the tyres at query.v_mps on query.grade_rad", (v, g)),
              ("resistance_N", "drag + rolling resistance + grade force at query.v_mps on query.grade_rad", (v, g)))
    for name, d, deps in forces:
        out.append(Variable(f"op.{name}", "Real", "output", "continuous", "N", d, "forces", depends=deps))
    # a capability query answers its query.* inputs only: constant in a run that does not change them
    return [v._replace(description=f"{v.description} (a capability query: constant while "
                                   f"{', '.join(v.depends)} are)") if v.causality == "output" else v for v in out]


def _time_domain():
    t, b, k, g = DRIVE_INPUTS
    out = [
        Variable(t, "Real", "input", "continuous", "1", "time domain: throttle, delivered over full-throttle "
                 "torque (clipped to [0, 1])", "drive", start=1.0, min=0.0, max=1.0),
        Variable(b, "Real", "input", "continuous", "1", "time domain: braking force over the braking limit "
                 "(clipped to [0, 1])", "drive", start=0.0, min=0.0, max=1.0),
        Variable(k, "Real", "input", "continuous", "1/m", "time domain: signed path curvature (left positive)",
                 "drive", start=0.0, **_limits(k)),
        Variable(g, "Real", "input", "continuous", "rad", "time domain: road grade (uphill positive)", "drive",
                 start=0.0, **_limits(g)),
        Variable(STATE_V, "Real", "output", "continuous", "m/s", "time domain: speed (integrated)", "state"),
        Variable(STATE_S, "Real", "output", "continuous", "m", "time domain: distance travelled since the start "
                 "time (integrated)", "state"),
        Variable(STATE_GEAR, "Integer", "output", "discrete", None, "time domain: engaged gear at v_mps (1 = first)",
                 "state"),
        Variable("engine_speed_radps", "Real", "output", "continuous", "rad/s", "time domain: engine speed at v_mps",
                 "state"),
        Variable("ax_mps2", "Real", "output", "continuous", "m/s2", "time domain: longitudinal acceleration at "
                 "v_mps with the inputs as set", "td", depends=DRIVE_INPUTS),
    ]
    td = (
        ("td.drive_force_N", "N", "driving force at the wheels (throttle x engine force, capped by traction; the "
                                  "rev limiter holds the top speed)", (t, b, k, g)),
        ("td.brake_force_N", "N", "braking force of the tyres (brake x braking limit; 0 while brake = 0)", (b, k, g)),
        ("td.resistance_N", "N", "drag + rolling resistance + grade force", (g,)),
        ("td.torque_Nm", "N.m", "engine torque delivered", DRIVE_INPUTS),
        ("td.power_W", "W", "engine power delivered", DRIVE_INPUTS),
        ("td.fuel_rate_kgps", "kg/s", "fuel mass flow for that power", DRIVE_INPUTS),
        (TD_GRIP_USED, "1", "combined friction use", DRIVE_INPUTS),
        ("td.corner_speed_limit_mps", "m/s", "corner speed limit on curvature_1pm and grade_rad (constant while "
                                             "they are)", (k, g)),
        ("td.accel_available_mps2", "m/s2", "full-throttle acceleration available at v_mps on curvature_1pm",
         (k, g)),
        ("td.decel_available_mps2", "m/s2", "full-braking deceleration available (positive) at v_mps on "
                                            "curvature_1pm", (k, g)),
    )
    for name, unit, d, deps in td:
        out.append(Variable(name, "Real", "output", "continuous", unit, f"time domain: {d}", "td",
                            depends=deps))
    return out


def _batch():
    tunable = dict(causality="parameter", variability="tunable", group="batch")
    out = [Variable("batch.n", "Integer", unit=None, description=f"batch: number of entries in use (0..{BATCH})",
                    min=0, max=BATCH, **tunable)]
    ins = {"curvature_1pm": ("1/m", "signed path curvature"), "v_mps": ("m/s", "speed"),
           "grade_rad": ("rad", "road grade"), "ax_mps2": ("m/s2", "demanded longitudinal acceleration")}
    for name in BATCH_INPUTS:
        unit, d = ins[name]
        out.append(Variable(f"batch.{name}", "Real", unit=unit, description=f"batch query: {d}", size=BATCH,
                            **_limits(name), **tunable))
    out.append(Variable("batch.gear", "Integer", "local", "discrete", None, "batch answer: engaged gear", "batch",
                        size=BATCH))
    answers = {v.name.split(".", 1)[-1]: v for v in _queries() if v.causality == "output"}
    for name in BATCH_OUTPUTS:
        what = answers[name].description.replace("operating point: ", "").replace("query.", "batch.")
        out.append(Variable(f"batch.{name}", "Real", "local", "continuous", answers[name].unit,
                            f"batch answer: {what}", "batch", size=BATCH))
    return out


#: every variable, in value-reference order (arrays expand to consecutive value references)
VARIABLES: tuple[Variable, ...] = tuple(
    _vehicle_variables() + _settings() + _effective() + _queries() + _time_domain() + _batch())
BY_VARIABLE: dict[str, Variable] = {v.name: v for v in VARIABLES}
UNITS = sorted({v.unit for v in VARIABLES if v.unit is not None})

#: the FMU profiles, both made from this one table: ``public`` is the FMU ``qsslap build-fmu`` ships and
#: ``qsslap cosim export`` archives (the plant's inputs and outputs, the physical parameters, the derived
#: values a user needs, the scalar capability queries any master can use); ``master`` is the master's own FMU
#: (the default FMU of ``backend="fmu"``, in the cache, never shipped): the same and the master's private
#: channel, the ``batch.*`` block and the values in effect ``effective.*``
PROFILES = ("public", "master")
#: the calculated parameters of the public profile: the derived values (the top speed and the up-shift speeds
#: in effect, computed or stored)
DERIVED = (EFFECTIVE + "top_speed_mps", EFFECTIVE + "drivetrain.shift_speeds_mps")
#: the master's private groups: not in the public profile (but for DERIVED)
PRIVATE_GROUPS = ("batch", "effective")


def in_profile(var: Variable, profile: str) -> bool:
    """Whether ``var`` is a variable of the FMU profile ``profile`` (:data:`PROFILES`)."""
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    return profile == "master" or var.group not in PRIVATE_GROUPS or var.name in DERIVED


def variables(profile: str = "master") -> tuple[Variable, ...]:
    """The variables of the FMU profile ``profile``, in value-reference order."""
    return tuple(v for v in VARIABLES if in_profile(v, profile))


def scalar_names(profile: str = "master") -> list[tuple[str, Variable, int]]:
    """(FMU name, variable, 0-based index or -1) of every scalar FMU variable of ``profile``, in value-reference
    order."""
    out = []
    for v in variables(profile):
        if v.size:
            out.extend((n, v, i) for i, n in enumerate(v.names()))
        else:
            out.append((v.name, v, -1))
    return out


def capacity_problem(key: str, n: int) -> str | None:
    """The error for a vehicle whose array ``key`` has ``n`` entries, where that exceeds the capacity."""
    cap = CAPACITY.get(key)
    if cap is not None and n > cap:
        return f"has {n} entries, more than this FMU's capacity of {cap}"
    return None
