"""QSSVehicle: qsslap's point-mass vehicle as an FMI 2.0 co-simulation slave (pythonfmu).

This file is the *template* of the slave script.  ``build_fmu.py`` copies it into the FMU
under a module name unique to the build (``qssfmu_<digest>_slave``) and replaces the three
constants below, so that the FMU imports its own bundled copy of the physics
(``qssfmu_<digest>_vehicle``, with a ``_bundled`` marker: plain Python, no numba) and never a
``qsslap_vehicle`` the host may have imported, nor the copy inside another QSSVehicle FMU.
Run unbuilt (tests, development), it uses the installed ``qsslap_vehicle``.

The variables are those of ``qsslap_vehicle.interface.VARIABLES`` (one table; docs/fmu.md
shows it).  Semantics (FMI 2.0 as declared):

* parameters read back exactly what was set; what the FMU derives (shift speeds, top speed,
  the values a ``vehicle_file`` sets) is reported by the calculated parameters ``effective.*``;
* a value that is invalid by itself is refused by its setter, a fixed parameter set after
  initialisation is refused (nothing changes), an invalid combination is refused by
  ``exit_initialization_mode``: each raises :class:`RefusedCall` with a one-line message that
  names the variable (``mass_kg: must be > 0, got -5``), after logging it at status error;
* outputs declared to depend on inputs (``query.*`` -> corner/accel/decel/``op.*``; the time
  domain's ``ax_mps2`` and ``td.*`` on ``throttle``, ``brake``, ``curvature_1pm``,
  ``grade_rad``) answer the inputs as set, no doStep needed: each group is computed on its
  first read and kept while the inputs it depends on stay the same;
* doStep integrates the time domain (``time_domain = true``) with the inputs held over the
  step (``qsslap_vehicle.timedomain``); ``v_mps``, ``s_m``, ``gear``, ``engine_speed_radps`` are
  its state and change only there;
* FMU state: ``_get_fmu_state``/``_set_fmu_state`` copy the whole internal state,
  ``_fmu_state_to_bytes``/``_fmu_state_from_bytes`` serialise it (pickle): a restored state
  steps to bit-identical results, also in a second instance.
"""

from __future__ import annotations

import bisect
import importlib
import importlib.util
import math
import pickle
import types
from operator import itemgetter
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
#: the FMU profile (interface.PROFILES): "public" (shipped) or "master" (the master's own, with the batch block
#: and effective.*); build_fmu.py writes it here
PROFILE = "master"

aero = importlib.import_module(VEHICLE_PACKAGE + ".aero")
envelope = importlib.import_module(VEHICLE_PACKAGE + ".envelope")
errors = importlib.import_module(VEHICLE_PACKAGE + ".errors")
interface = importlib.import_module(VEHICLE_PACKAGE + ".interface")
params_mod = importlib.import_module(VEHICLE_PACKAGE + ".params")
schema = importlib.import_module(VEHICLE_PACKAGE + ".schema")
timedomain = importlib.import_module(VEHICLE_PACKAGE + ".timedomain")
units = importlib.import_module(VEHICLE_PACKAGE + ".units")
tyre = importlib.import_module(VEHICLE_PACKAGE + ".tyre")
vehicle_mod = importlib.import_module(VEHICLE_PACKAGE + ".vehicle")
_version = importlib.import_module(VEHICLE_PACKAGE + "._version")

# --------------------------------------------------------------------------- scalar numpy
# The bundled physics runs as plain Python, where numpy's functions on Python floats cost ~1 us
# each (most of a query).  In the FMU's own private copy of the physics, ``np`` is this module:
# the same functions, exact (IEEE) and bit-identical for float arguments, numpy's for arrays.
# The scalar queries pass a parameter record whose tables are tuples (bisect, no array access).

_FLOATS = (float, int)


def _minimum(a, b):
    if type(a) in _FLOATS and type(b) in _FLOATS:
        return a if a < b or a != a else b
    return np.minimum(a, b)


def _maximum(a, b):
    if type(a) in _FLOATS and type(b) in _FLOATS:
        return a if a > b or a != a else b
    return np.maximum(a, b)


def _sqrt(x):
    if type(x) in _FLOATS:
        return math.sqrt(x) if x >= 0.0 else math.nan
    return np.sqrt(x)


def _abs(x):
    if type(x) in _FLOATS:
        return abs(x)
    return np.abs(x)


def _cos(x):
    return math.cos(x) if type(x) in _FLOATS else np.cos(x)


def _sin(x):
    return math.sin(x) if type(x) in _FLOATS else np.sin(x)


def _where(condition, a, b):
    if type(condition) is bool and type(a) in _FLOATS and type(b) in _FLOATS:
        return a if condition else b
    return np.where(condition, a, b)


def _searchsorted(a, v, side="left"):
    if type(a) is tuple and type(v) in _FLOATS:
        return bisect.bisect_right(a, v) if side == "right" else bisect.bisect_left(a, v)
    return np.searchsorted(a, v, side=side)


def _interp(x, xp, fp):
    if type(xp) is tuple and type(x) in _FLOATS:
        n = len(xp)
        if x <= xp[0]:
            return fp[0]
        if x >= xp[n - 1]:
            return fp[n - 1]
        j = bisect.bisect_right(xp, x) - 1
        return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j]
    return np.interp(x, xp, fp)


SCALAR_NUMPY = types.ModuleType("scalar_numpy", "numpy with exact scalar fast paths (QSSVehicle)")
SCALAR_NUMPY.__dict__.update(minimum=_minimum, maximum=_maximum, sqrt=_sqrt, abs=_abs, cos=_cos, sin=_sin,
                             where=_where, searchsorted=_searchsorted, interp=_interp)
SCALAR_NUMPY.__getattr__ = lambda name: getattr(np, name)  # everything else: numpy itself
#: the array fields of the parameter record (tuples in the scalar record)
TABLE_FIELDS = ("gear_ratios", "shift_speeds_mps", "engine_speed_radps", "engine_torque_Nm")
#: True in a built FMU: the physics is this FMU's private copy, which may run on SCALAR_NUMPY
BUNDLED = importlib.util.find_spec(VEHICLE_PACKAGE + "._bundled") is not None
if BUNDLED:
    for _m in ("aero", "tyre", "powertrain", "envelope", "timedomain", "_jit"):
        importlib.import_module(f"{VEHICLE_PACKAGE}.{_m}").np = SCALAR_NUMPY


def scalar_record(p):
    """The parameter record for scalar queries: its tables as tuples of floats where the physics runs on
    SCALAR_NUMPY (a built FMU), else ``p`` itself."""
    if not BUNDLED:
        return p
    return p._replace(**{f: tuple(float(x) for x in getattr(p, f)) for f in TABLE_FIELDS})


PARAMETER_SOURCE = "FMU parameters"
DISTANCE_75M = 75.0  #: the acceleration event's length [m] (sizes the default experiment)
STATE_FORMAT = 1  #: version of the serialised FMU state
INSTANTIATED, INITIALISATION, STEP, TERMINATED = "instantiated", "initialisation", "step", "terminated"
BATCH = interface.BATCH

# --------------------------------------------------------------------------- units

#: unit name -> (base-unit exponents, factor): value in base units = factor * value
UNITS = interface.UNIT_BASES  #: unit -> (SI base-unit exponents, factor): the interface table's
#: unit -> (display unit, factor): display value = factor * value
DISPLAY_UNITS = {
    "m/s": ("km/h", units.MPS_TO_KMH),
    "rad/s": ("rpm", units.RADPS_TO_RPM),
    "W": ("kW", units.W_TO_KW),
}

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CONVERT = {"Real": float, "Integer": int, "Boolean": bool, "String": str}

#: output group -> indices of the query inputs (curvature, speed, grade, acceleration) it depends on
#: hard limits of the inputs, by base name (one definition: the interface table declares them as min/max)
INPUT_LIMITS = interface.INPUT_LIMITS
#: most Runge-Kutta sub-steps one doStep takes (about 2 s of CPU in plain Python; a 10 s step at the default
#: max_substep_s = 1 ms): a longer step is taken as far as that budget reaches and discarded (fmi2Discard,
#: the time reached in fmi2GetRealStatus(fmi2LastSuccessfulTime)) instead of hanging the host
#: (max_substep_s = 1e-9 did); the master goes on from there
MAX_SUBSTEPS_PER_STEP = 10_000

QUERY_KEYS = {"corner": (0, 2), "accel": (0, 1, 2), "decel": (0, 1, 2), "op": (0, 1, 2, 3), "forces": (1, 2)}
_KEY_OF = {name: itemgetter(*idx) for name, idx in QUERY_KEYS.items()}


def _real_or_none(x):
    """``x`` as a float, or None where it is not a real number (FMI passes doubles; a Python host anything)."""
    if isinstance(x, (bool, str, bytes)):
        return None
    try:
        return float(x)
    except (TypeError, ValueError, OverflowError):
        return None


_BATCH_LOW = np.array([INPUT_LIMITS.get(row, (-math.inf, math.inf))[0] for row in interface.BATCH_INPUTS])
_BATCH_HIGH = np.array([INPUT_LIMITS.get(row, (-math.inf, math.inf))[1] for row in interface.BATCH_INPUTS])


#: the outputs of each query group, in the order _compute returns them; of the time domain, DriveState's
_GROUP_OUTPUTS = {"corner": (interface.CORNER,), "accel": (interface.ACCEL,), "decel": (interface.DECEL,),
                  "op": (interface.OP_GEAR,) + interface.OP_OUTPUTS, "forces": interface.FORCE_OUTPUTS}
_TD_OUTPUTS = tuple("ax_mps2" if f == "accel_mps2" else f if f in ("gear", "engine_speed_radps") else f"td.{f}"
                    for f in timedomain.DriveState._fields)


class RefusedCall(ValueError):
    """An FMI call the FMU refuses (fmi2Error): the message names the variable and the reason."""


class QSSVehicle(Fmi2Slave):
    """The quasi-steady-state point-mass vehicle: capability queries and a time-domain mode."""

    author = "qsslap"
    description = ("qsslap point-mass vehicle (engine map, gearbox, aero, load-sensitive tyres): capability "
                   "queries for a lap-time master and a time-domain mode driven by throttle, brake, curvature "
                   "and grade")
    version = _version.__version__

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._get = {}  # vr -> getter (every type)
        self._set = {}  # vr -> setter
        self._var = {}  # vr -> (interface Variable, index or -1)
        default = self._default_vehicle()
        self._vehicle_name = default.name
        # the internal state: everything _get_fmu_state copies
        self._par = {}  # parameter name -> value as set
        self._query = [0.0, 0.0, 0.0, 0.0]  # curvature, speed, grade, acceleration
        self._drive = [1.0, 0.0, 0.0, 0.0]  # throttle, brake, curvature, grade
        self._batch_in = np.zeros((len(interface.BATCH_INPUTS), BATCH))
        self._state = {"t": 0.0, "v": 0.0, "s": 0.0}
        self.last_successful_time = 0.0  # after a discarded doStep: the time reached (fmi2LastSuccessfulTime)
        self._mode = INSTANTIATED
        self._config = None  # (Vehicle or None, VehicleParams, effective values, scalar record) once computed
        self._cache = {}  # output group -> (key, values)
        self._batch_version = 0  # counts changes of the batch inputs
        self._start_values(default)
        for name, var, index in interface.scalar_names(PROFILE):
            self._register(name, var, index)
        vr_of = {v.name: vr for vr, v in self.vars.items()}
        self._input_vrs = frozenset(vr for vr, (var, _) in self._var.items() if var.causality == "input")
        first = interface.BATCH_INPUTS[0]
        last = interface.BATCH_INPUTS[-1]
        # contiguous blocks of value references: vectorised set/get of the batch block (empty: no batch block)
        self._batch_in_vrs = self._batch_out_vrs = (0, 0)
        if "batch.n" in vr_of:
            self._batch_in_vrs = (vr_of[f"batch.{first}[1]"], vr_of[f"batch.{last}[{BATCH}]"] + 1)
            self._batch_out_vrs = (vr_of[f"batch.{interface.BATCH_OUTPUTS[0]}[1]"],
                                   vr_of[f"batch.{interface.BATCH_OUTPUTS[-1]}[{BATCH}]"] + 1)
        self._initial_state = self._get_fmu_state()

    # ----------------------------------------------------------------------- registration

    def _default_vehicle(self):
        """The vehicle shipped in the resources (its values are the parameters' start values)."""
        if self.resources is None:
            raise RuntimeError("QSSVehicle needs its resources folder (the default vehicle)")
        return vehicle_mod.load_vehicle(Path(self.resources) / DEFAULT_VEHICLE_FILE)

    def _start_values(self, default):
        """The parameters' start values: the default vehicle (arrays padded with 0), the settings."""
        for name, var, index in interface.scalar_names():
            if var.causality != "parameter" or var.group == "batch":
                continue
            if var.group == "vehicle":
                val = default[var.key]
                if var.size:
                    problem = interface.capacity_problem(var.key, len(val))
                    if problem:
                        raise errors.InputError(default.source, var.key, problem)
                    val = val[index] if index < len(val) else 0.0
                self._par[name] = bool(val) if var.type == "Boolean" else float(val)
            elif var.group == "count":
                key = "drivetrain.gear_ratios" if name == "drivetrain.n_gears" else "engine.speed_rpm"
                self._par[name] = len(default[key])
            elif var.group == "override":
                val = default.values.get(var.key)
                if var.size:
                    val = val[index] if val is not None and index < len(val) else 0.0
                self._par[name] = float(val or 0.0)
        self._par.update({"vehicle_file": "", "use_stored_shift_speeds": False, "time_domain": True,
                          "v_start_mps": 0.0, "max_substep_s": 1e-3, "batch.n": 0})

    def _register(self, name, var, index):
        causality = Fmi2Causality[var.causality]
        variability = Fmi2Variability[var.variability]
        getter, setter = self._accessors(name, var, index)
        kind = _TYPES[var.type]
        sv = kind(name, causality=causality, variability=variability,
                  description=var.description if index < 0 else f"{var.description} (entry {index + 1})",
                  getter=getter, setter=setter)
        self.register_variable(sv, nested=False)
        vr = sv.value_reference
        self._get[vr] = getter
        if setter is not None:
            self._set[vr] = setter
        self._var[vr] = (var, index)

    def _accessors(self, name, var, index):
        """(getter, setter) of one FMU variable."""
        group = var.group
        if var.causality == "parameter" and (group != "batch" or name == "batch.n"):
            return (lambda: self._par[name]), self._parameter_setter(name, var, index)
        if group == "effective":
            return (lambda: self._effective()[name]), None
        if group == "query":
            i = interface.QUERY_INPUTS.index(name)
            q = self._query
            check = self._input_check(name)

            def put(x):
                q[i] = check(x)

            return (lambda: q[i]), put
        if group == "drive":
            i = interface.DRIVE_INPUTS.index(name)
            d = self._drive
            check = self._input_check(name)

            def put_drive(x):
                d[i] = check(x)

            return (lambda: d[i]), put_drive
        if group in QUERY_KEYS:
            if name == interface.OP_GEAR:
                return (lambda: self._group("op")[0]), None
            fields = {"corner": (interface.CORNER,), "accel": (interface.ACCEL,), "decel": (interface.DECEL,),
                      "op": (None,) + interface.OP_OUTPUTS, "forces": interface.FORCE_OUTPUTS}[group]
            j = fields.index(name)
            return (lambda: self._group(group)[j]), None
        if group == "state":
            st = self._state
            if name == "v_mps":
                return (lambda: st["v"]), None
            if name == "s_m":
                return (lambda: st["s"]), None
            field = name  # gear, engine_speed_radps: the operating point's
        elif group == "td":
            field = "accel_mps2" if name == "ax_mps2" else name.split(".", 1)[1]
        if group in ("state", "td"):
            part = next(g for g, fields in timedomain.DRIVE_GROUPS.items() if field in fields)
            j = timedomain.DRIVE_GROUPS[part].index(field)
            return (lambda: self._td(part)[j]), None
        if group == "batch":
            row, what = name.split("[")[0].split(".", 1)[1], None
            if row in interface.BATCH_INPUTS:
                r = interface.BATCH_INPUTS.index(row)
                x = self._batch_in
                check = self._input_check(name, row)

                def put_batch(value):
                    x[r, index] = check(value)
                    self._batch_version += 1

                return (lambda: float(x[r, index])), put_batch
            if row == "gear":
                return (lambda: self._batch("op")[0][index]), None
            r = interface.BATCH_OUTPUTS.index(row)
            what = next(g for g, (lo, hi) in interface.BATCH_GROUPS.items() if lo <= r < hi)
            return (lambda: self._batch(what)[1][r * BATCH + index]), None
        raise AssertionError(f"no accessors for {name} (group {group})")

    def _parameter_setter(self, name, var, index):
        """The setter of a parameter: per-value checks, fixed parameters only before initialisation."""
        convert = _CONVERT[var.type]
        fixed = var.variability == "fixed"
        key = var.key
        par = self._par

        def put(x):
            if fixed and self._mode in (STEP, TERMINATED):
                self._refuse(name, "is a fixed parameter: it can only be set before the end of initialisation "
                                   "(fmi2ExitInitializationMode); nothing changed")
            try:
                x = convert(x)
            except (TypeError, ValueError, OverflowError):
                self._refuse(name, f"must be a {var.type}, got {x!r}")
            if var.type in ("Real", "Integer"):
                self._check_finite(name, x)
                if var.group == "vehicle" and not (index >= 0 and x == 0.0):  # 0: an entry not in use
                    problem = schema.check_value(key, x)
                    if problem:
                        self._refuse(name, problem)
                elif var.group == "override":
                    if x != 0.0:
                        problem = schema.check_value(key, x)
                        if problem:
                            self._refuse(name, f"{problem} (0 = computed)")
                elif var.min is not None and not var.min <= x <= var.max:
                    self._refuse(name, f"must be in {var.min:g} .. {var.max:g}, got {x:g}")
            par[name] = x
            if fixed:
                self._config = None
                self._cache.clear()
            elif name == "batch.n":
                self._cache.pop("batch", None)

        return put

    def _check_finite(self, name, x):
        if not math.isfinite(x):
            self._refuse(name, f"must be a finite number, got {x}")

    def _input_check(self, name, base=None):
        """The check of input ``name`` (limits of :data:`INPUT_LIMITS` under its ``base`` name): a function
        returning the value as a float or refusing it."""
        base = base or name.split(".", 1)[-1]
        lo, hi = INPUT_LIMITS.get(base, (-math.inf, math.inf))

        def check(x):
            try:
                x = float(x)
            except (TypeError, ValueError, OverflowError):
                self._refuse(name, f"must be a number, got {x!r}", "input")
            if not lo <= x <= hi or not math.isfinite(x):  # also NaN
                if not math.isfinite(x):
                    self._refuse(name, f"must be a finite number, got {x}", "input")
                self._refuse(name, f"must be in {lo:g} .. {hi:g}, got {x:g}", "input")
            return x

        return check

    def _refuse(self, name, problem, what="parameter"):
        """Log and raise the refusal of a call about variable ``name``."""
        message = f"{name}: {problem}"
        self.log(f"invalid {what} {message}", Fmi2Status.error)
        raise RefusedCall(message)

    # ----------------------------------------------------------------------- FMI calls

    def get_real(self, vrs):
        get = self._get
        if len(vrs) == 1:  # the common query: one output
            return [float(get[vrs[0]]())]
        lo, hi = self._batch_out_vrs
        first, last = min(vrs), max(vrs)
        if lo <= first and last < hi:  # a block of batch answers only: each group computed once
            r0, r1 = (first - lo) // BATCH, (last - lo) // BATCH
            for group, (g0, g1) in interface.BATCH_GROUPS.items():
                if g0 <= r1 and r0 < g1:
                    self._batch(group)
            flat = self._batch(None)[1]
            return [flat[vr - lo] for vr in vrs]
        return [float(get[vr]()) for vr in vrs]

    def set_real(self, vrs, values):
        put = self._set
        try:
            if len(vrs) == 1:  # the common query: one input changed
                put[vrs[0]](values[0])
                return
            lo, hi = self._batch_in_vrs
            if lo <= min(vrs) and max(vrs) < hi:  # a block of batch inputs, vectorised
                x = np.asarray(values, dtype=float)
                at = np.asarray(vrs) - lo
                low, high = _BATCH_LOW[at // BATCH], _BATCH_HIGH[at // BATCH]
                ok = (x >= low) & (x <= high) & np.isfinite(x)  # False for NaN
                if not np.all(ok):
                    bad = int(np.nonzero(~ok)[0][0])
                    put[vrs[bad]](float(x[bad]))  # refuses it, naming the variable
                self._batch_in.flat[at] = x
                self._batch_version += 1
                return
            if self._input_vrs.issuperset(vrs):  # inputs only (a query): all set or, one refused, none
                saved = list(self._query), list(self._drive)
                try:
                    for vr, x in zip(vrs, values):
                        put[vr](x)
                except RefusedCall:
                    self._query[:], self._drive[:] = saved
                    raise
                return
        except KeyError as exc:
            self._not_settable(exc.args[0])
        self._set_each(vrs, values)

    def get_integer(self, vrs):
        get = self._get
        return [int(get[vr]()) for vr in vrs]

    def set_integer(self, vrs, values):
        self._set_each(vrs, values)

    def get_boolean(self, vrs):
        return [bool(self._get[vr]()) for vr in vrs]

    def set_boolean(self, vrs, values):
        self._set_each(vrs, values)

    def get_string(self, vrs):
        return [str(self._get[vr]()) for vr in vrs]

    def set_string(self, vrs, values):
        self._set_each(vrs, values)

    def _set_each(self, vrs, values):
        """Set several variables: all or, where one is refused, none (the parameters as they were)."""
        put = self._set
        saved = dict(self._par), list(self._query), list(self._drive)
        try:
            for vr, x in zip(vrs, values):
                if vr not in put:
                    self._not_settable(vr)
                put[vr](x)
        except Exception:
            self._par.clear()
            self._par.update(saved[0])
            self._query[:], self._drive[:] = saved[1], saved[2]
            self._config = None
            self._cache.clear()
            raise

    def _not_settable(self, vr):
        if vr not in self._var:
            self._fail(f"valueReference {vr}: no such variable")
        self._fail(f"{self.vars[vr].name}: cannot be set (causality {self._var[vr][0].causality})")

    def _fail(self, message):
        """Log and raise the refusal of a call (not about a parameter's value)."""
        self.log(message, Fmi2Status.error)
        raise RefusedCall(message) from None

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        start = _real_or_none(start_time)
        if start is None or not math.isfinite(start):
            self._fail(f"fmi2SetupExperiment: startTime must be a finite number, got {start_time!r}")
        stop = _real_or_none(stop_time)
        if stop_time is not None and (stop is None or not math.isfinite(stop) or stop < start):
            self._fail(f"fmi2SetupExperiment: stopTime must be a finite number >= startTime ({start:g}), "
                       f"got {stop_time!r}")
        tol = _real_or_none(tolerance)
        if tolerance is not None and (tol is None or not math.isfinite(tol) or tol < 0.0):
            self._fail(f"fmi2SetupExperiment: tolerance must be a finite number >= 0, got {tolerance!r}")
        self._state["t"] = self.last_successful_time = start

    def enter_initialization_mode(self):
        self._mode = INITIALISATION

    def exit_initialization_mode(self):
        _, p, _, _ = self._configured()
        if self._par["time_domain"] and self._par["v_start_mps"] > p.top_speed_mps:
            # the time domain holds v <= top speed, as the quasi-steady model caps every node at it
            self._refuse("v_start_mps", f"is above the top speed {p.top_speed_mps:.6g} m/s "
                                        f"(effective.top_speed_mps), got {self._par['v_start_mps']:g}")
        st = self._state
        st["v"], st["s"] = self._par["v_start_mps"], 0.0
        self._cache.clear()
        self._mode = STEP

    def do_step(self, current_time, step_size):
        if self._mode != STEP:
            self._fail(f"fmi2DoStep: not in step mode (mode {self._mode})")
        h, t = _real_or_none(step_size), _real_or_none(current_time)
        if h is None or not (math.isfinite(h) and h > 0.0):
            self._fail(f"fmi2DoStep: the step size must be a finite number > 0, got {step_size!r}")
        if t is None or not math.isfinite(t) or not math.isfinite(t + h):
            self._fail(f"fmi2DoStep: currentCommunicationPoint must be a finite number, got {current_time!r}")
        done = self._integrate(h) if self._par["time_domain"] else h
        self._state["t"] = t + done
        self.last_successful_time = t + done
        if done < h:  # too long for the sub-step budget: taken as far as it reaches, the rest discarded
            self.log(f"fmi2DoStep: a step of {h:g} s needs more than {MAX_SUBSTEPS_PER_STEP} sub-steps of "
                     f"max_substep_s = {self._par['max_substep_s']:g} s: taken to t = {t + done:.17g} s "
                     "(fmi2Discard; fmi2LastSuccessfulTime); go on from there", Fmi2Status.warning)
            return False
        return True

    def terminate(self):
        self._mode = TERMINATED

    def reset(self):
        """fmi2Reset: back to the state right after instantiation (parameters at their start values)."""
        self._set_fmu_state(self._initial_state)

    # ----------------------------------------------------------------------- configuration

    def _configured(self):
        """(vehicle, params, effective values) for the parameters as set: computed once per set of
        parameters; an invalid combination raises :class:`RefusedCall` naming the parameter."""
        cfg = self._config
        if cfg is None:
            try:
                cfg = self._config = self._configure()
            except errors.InputError as exc:
                if exc.source == PARAMETER_SOURCE:
                    self._refuse(exc.field or "parameters", exc.problem)
                self._refuse("vehicle_file", str(exc))
        return cfg

    def _configure(self):
        par = self._par
        if par["vehicle_file"]:
            vehicle = vehicle_mod.load_vehicle(self._find_file(par["vehicle_file"]))
            for key in interface.CAPACITY:
                val = vehicle.values.get(key)
                problem = None if val is None else interface.capacity_problem(key, len(val))
                if problem:
                    raise errors.InputError(PARAMETER_SOURCE, "vehicle_file", f"{vehicle.source}: {key} {problem}")
        else:
            vehicle = vehicle_mod.Vehicle.from_values(self._vehicle_name, self._parameter_values(), PARAMETER_SOURCE)
        if not par["use_stored_shift_speeds"]:
            vehicle = vehicle.without_overrides()
        p = vehicle.params()
        for key, val in vehicle.values.items():
            for x in (val if isinstance(val, tuple) else (val,)):
                note = schema.check_typical(key, float(x))
                if note:
                    self.log(f"{key}: {note}", Fmi2Status.warning)
                    break
        return vehicle, p, self._effective_values(vehicle, p), scalar_record(p)

    def _find_file(self, name):
        path = Path(name)
        if not path.is_absolute() and not path.exists() and self.resources is not None:
            in_resources = Path(self.resources) / path
            if in_resources.exists():
                return in_resources
        return path

    def _parameter_values(self):
        """The canonical values of the parameters (counts applied, overrides if used and given)."""
        par = self._par
        values = {}
        for k in schema.KEYS:
            if k.kind == "scalar":
                values[k.key] = float(par[k.key])
        n_gears, n_points = par["drivetrain.n_gears"], par["engine.n_points"]
        values["drivetrain.gear_ratios"] = tuple(par[f"drivetrain.gear_ratios[{i}]"] for i in range(1, n_gears + 1))
        values["engine.speed_rpm"] = tuple(par[f"engine.speed_rpm[{i}]"] for i in range(1, n_points + 1))
        values["engine.torque_Nm"] = tuple(par[f"engine.torque_Nm[{i}]"] for i in range(1, n_points + 1))
        if par["use_stored_shift_speeds"]:
            shifts = [par[f"drivetrain.shift_speeds_mps[{i}]"] for i in range(1, n_gears)]
            given = [x != 0.0 for x in shifts]
            if any(given) and not all(given):
                i = given.index(False)
                raise errors.InputError(PARAMETER_SOURCE, f"drivetrain.shift_speeds_mps[{i + 1}]",
                                        "is 0 (computed) while other up-shift speeds are given: give all or none")
            if shifts and all(given):
                values["drivetrain.shift_speeds_mps"] = tuple(shifts)
            if par["top_speed_mps"] != 0.0:
                values["top_speed_mps"] = par["top_speed_mps"]
        return values

    @staticmethod
    def _effective_values(vehicle, p):
        """effective.* of ``vehicle`` (the values in effect) and its derived shift speeds and top speed."""
        eff = {}
        for name, var, index in interface.scalar_names():
            if var.group != "effective":
                continue
            key = var.key
            if key == "drivetrain.shift_speeds_mps":
                val = p.shift_speeds_mps[index] if index < len(p.shift_speeds_mps) else 0.0
            elif key == "top_speed_mps":
                val = p.top_speed_mps
            elif key is None:  # a count
                val = len(vehicle["drivetrain.gear_ratios"] if "n_gears" in name else vehicle["engine.speed_rpm"])
            elif var.size:
                arr = vehicle[key]
                val = arr[index] if index < len(arr) else 0.0
            else:
                val = vehicle[key]
            eff[name] = _CONVERT[var.type](val)
        return eff

    def _effective(self):
        return self._configured()[2]

    def _params(self):
        """The parameter record of the scalar queries and the time domain."""
        cfg = self._config
        return cfg[3] if cfg is not None else self._configured()[3]

    def _array_params(self):
        """The parameter record with array tables (vectorised batch queries)."""
        return self._configured()[1]

    # ----------------------------------------------------------------------- queries

    def _group(self, name):
        """Output group ``name`` for the query inputs as they are now: computed on first use, then
        kept while the inputs it depends on stay the same (the corner limit does not depend on speed)."""
        q = self._query
        key = _KEY_OF[name](q)
        hit = self._cache.get(name)
        if hit is not None and hit[0] == key:
            return hit[1]
        out = self._compute(name, self._params(), *q)
        if not math.isfinite(sum(out)):  # NaN/inf never reaches an output: fmi2Error, naming it
            self._not_finite(_GROUP_OUTPUTS[name], out, interface.QUERY_INPUTS, q)
        self._cache[name] = (key, out)
        return out

    def _not_finite(self, names, values, inputs, at):
        bad = next(n for n, x in zip(names, values) if not math.isfinite(x))
        where = ", ".join(f"{n} = {x:g}" for n, x in zip(inputs, at))
        self._fail(f"{bad}: the physics gives a non-finite value ({values[names.index(bad)]}) at {where}")

    @staticmethod
    def _compute(name, p, k, v, g, a):
        if name == "corner":
            return (float(envelope.corner_speed_limit_mps(p, k, g)),)
        if name == "accel":
            return (float(envelope.accel_available_mps2(p, v, k, g)),)
        if name == "decel":
            return (float(envelope.decel_available_mps2(p, v, k, g)),)
        if name == "op":
            op = envelope.operating_point(p, v, k, g, a)
            return (int(op.gear),) + tuple(float(x) for x in op[1:])
        return (float(aero.drag_force_N(p, v)), float(aero.downforce_N(p, v)),
                float(tyre.normal_load_N(p, v, g)), float(envelope.resistance_N(p, v, g)))

    # ----------------------------------------------------------------------- time domain

    def _td(self, part):
        """A group of the time domain's outputs (``timedomain.DRIVE_GROUPS``: "forces", "op", "caps") at the
        current speed with the inputs as set: computed on first read, kept while speed and inputs stay (a host
        reading one output pays for its group only; the values are those of ``timedomain.drive_state``)."""
        d = self._drive
        key = (self._state["v"], d[0], d[1], d[2], d[3])
        hit = self._cache.get("td." + part)  # not the query groups' "op"/"forces"
        if hit is not None and hit[0] == key:
            return hit[1]
        p, v = self._params(), key[0]
        if part == "forces":
            out = timedomain.drive_forces(p, v, d[2], d[3], d[0], d[1])
        elif part == "op":
            out = timedomain.drive_operating_point(p, v, d[2], d[3], self._td("forces")[0])
        else:
            out = timedomain.drive_capabilities(p, v, d[2], d[3])
        if not math.isfinite(sum(out)):
            names = [_TD_OUTPUTS[timedomain.DriveState._fields.index(f)] for f in timedomain.DRIVE_GROUPS[part]]
            self._not_finite(names, out, ("v_mps",) + interface.DRIVE_INPUTS, key)
        self._cache["td." + part] = (key, out)
        return out

    def _integrate(self, step_size):
        """Classical Runge-Kutta in sub-steps of at most max_substep_s, the inputs held over the step; the
        time integrated: ``step_size``, or less where the step needs more than MAX_SUBSTEPS_PER_STEP
        sub-steps (then that many of max_substep_s)."""
        n = step_size / self._par["max_substep_s"] - 1e-9
        if n <= MAX_SUBSTEPS_PER_STEP:
            n = max(1, math.ceil(n))
            h, done = step_size / n, step_size
        else:
            n = MAX_SUBSTEPS_PER_STEP
            h = self._par["max_substep_s"]
            done = n * h
        st, d = self._state, self._drive
        v, s = timedomain.rk4_step(self._params(), st["v"], st["s"], h, n, d[2], d[3], d[0], d[1])
        if not (math.isfinite(v) and math.isfinite(s)):  # the state stays as it was
            self._fail(f"fmi2DoStep: the time-domain state is not finite after the step (v_mps = {v}, s_m = {s})")
        st["v"], st["s"] = v, s
        return done

    # ----------------------------------------------------------------------- batch

    def _batch(self, group):
        """(gears, Real answers row-major) of the batch inputs as set; group ``group`` computed if it is not
        (None: only what is computed already)."""
        key = (self._par["batch.n"], self._batch_version)
        hit = self._cache.get("batch")
        if hit is None or hit[0] != key:
            hit = self._cache["batch"] = (key, ([1] * BATCH, [0.0] * (len(interface.BATCH_OUTPUTS) * BATCH), set()))
        gears, flat, done = hit[1]
        if group is None or group in done:
            return hit[1]
        done.add(group)
        n = self._par["batch.n"]
        if n == 0:
            return hit[1]
        p = self._array_params()
        k, v, g, a = (self._batch_in[row, :n] for row in range(len(interface.BATCH_INPUTS)))
        if group == "op":
            op = envelope.operating_point(p, v, k, g, a)
            gears[:n] = np.asarray(op.gear).tolist()
            rows = op[1:]
        elif group == "forces":
            rows = (aero.drag_force_N(p, v), aero.downforce_N(p, v), tyre.normal_load_N(p, v, g),
                    envelope.resistance_N(p, v, g))
        elif group == "accel":
            rows = (envelope.accel_available_mps2(p, v, k, g),)
        elif group == "decel":
            rows = (envelope.decel_available_mps2(p, v, k, g),)
        else:
            rows = (envelope.corner_speed_limit_mps(p, k, g),)
        for r, values in enumerate(rows, start=interface.BATCH_GROUPS[group][0]):
            values = np.broadcast_to(values, (n,))
            if not np.all(np.isfinite(values)):
                i = int(np.nonzero(~np.isfinite(values))[0][0])
                done.discard(group)
                self._not_finite((f"batch.{interface.BATCH_OUTPUTS[r]}[{i + 1}]",), (float(values[i]),),
                                 [f"batch.{b}[{i + 1}]" for b in interface.BATCH_INPUTS], self._batch_in[:, i])
            flat[r * BATCH:r * BATCH + n] = values.tolist()
        return hit[1]

    # ----------------------------------------------------------------------- FMU state

    def _get_fmu_state(self):
        """A copy of the whole internal state (parameters, inputs, time-domain state, mode, configuration)."""
        return {"format": STATE_FORMAT, "build": BUILD_ID, "par": dict(self._par), "query": list(self._query),
                "drive": list(self._drive), "batch_in": self._batch_in.copy(), "state": dict(self._state),
                "mode": self._mode, "config": self._config}

    def _set_fmu_state(self, state):
        if state.get("format") != STATE_FORMAT or state.get("build") != BUILD_ID:
            self._fail(f"FMU state: made by another build ({state.get('build')!r}, this is {BUILD_ID!r})")
        self._par.clear()
        self._par.update(state["par"])
        self._query[:] = state["query"]
        self._drive[:] = state["drive"]
        self._batch_in[...] = state["batch_in"]
        self._state.clear()
        self._state.update(state["state"])
        self._mode = state["mode"]
        self._config = state["config"]
        self._cache.clear()

    @staticmethod
    def _fmu_state_to_bytes(state):
        portable = dict(state)
        cfg = state["config"]
        # the vehicle object holds mapping proxies (not picklable) and is not needed to step on
        portable["config"] = None if cfg is None else (None, tuple(cfg[1]), cfg[2], tuple(cfg[3]))
        return pickle.dumps(portable, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _fmu_state_from_bytes(data):
        try:
            state = pickle.loads(bytes(data))
            cfg = state["config"]
        except Exception as exc:  # noqa: BLE001 - any corruption is one refusal
            raise RefusedCall(f"FMU state: not a serialised QSSVehicle state ({exc})") from None
        if cfg is not None:
            state["config"] = (None, params_mod.VehicleParams(*cfg[1]), cfg[2], params_mod.VehicleParams(*cfg[3]))
        return state

    # ----------------------------------------------------------------------- model description

    def time_to_distance_s(self, distance_m=DISTANCE_75M):
        """Time of a standing-start full-throttle run to ``distance_m`` with the default vehicle."""
        return timedomain.time_to_distance_s(self._params(), distance_m, self._par["v_start_mps"])

    def default_experiment_s(self):
        """(start, stop, step size) [s] of the DefaultExperiment (both FMI versions): the default vehicle's
        75 m run and a quarter more, in whole seconds (60 s where it never gets there), steps of 0.01 s."""
        t75 = self.time_to_distance_s()
        return 0.0, (60.0 if t75 is None else float(max(1, math.ceil(1.25 * t75)))), 0.01

    def to_xml(self, model_options=None):
        """pythonfmu's description plus units, min/max, exact start values, ModelStructure with
        Outputs (dependencies from the interface table) and InitialUnknowns, the FMU-state
        capabilities and a DefaultExperiment sized to the default vehicle's 75 m run (called
        once, at build time)."""
        start, stop, step = self.default_experiment_s()
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop, step_size=step)
        options = dict(model_options or {})
        options.update(canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        root = super().to_xml(options)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, self._unit_definitions())
        for sv in root.find("ModelVariables"):
            var, index = self._var[int(sv.get("valueReference"))]
            typed = sv[0]
            if var.type == "Real":
                if var.unit is not None:
                    typed.set("unit", var.unit)
                    if var.unit in DISPLAY_UNITS:
                        typed.set("displayUnit", DISPLAY_UNITS[var.unit][0])
                if typed.get("start") is not None:
                    typed.set("start", repr(float(self._get[int(sv.get("valueReference"))]())))
            if var.type in ("Real", "Integer") and var.min is not None:
                fmt = repr if var.type == "Real" else (lambda x: str(int(x)))
                typed.set("min", fmt(var.min))
                typed.set("max", fmt(var.max))
            if var.causality == "input" and var.start is not None and var.type == "Real":
                typed.set("start", repr(float(var.start)))
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        self._model_structure(structure)
        return root

    @staticmethod
    def _unit_definitions():
        defs = Element("UnitDefinitions")
        for name in interface.UNITS:
            unit = SubElement(defs, "Unit", name=name)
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
        """Outputs with the dependencies of the interface table (state outputs: none); InitialUnknowns:
        every output and calculated parameter (no dependencies attribute: on every known)."""
        index = {v.name: vr + 1 for vr, v in self.vars.items()}  # pythonfmu numbers variables in order
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for vr in self.vars:
            var = self._var[vr][0]
            if var.causality == "output":
                deps = sorted(index[d] for d in var.depends)
                SubElement(outputs, "Unknown", index=str(vr + 1), dependencies=" ".join(map(str, deps)))
        for vr in self.vars:
            if self._var[vr][0].causality in ("output", "calculatedParameter"):
                SubElement(initial, "Unknown", index=str(vr + 1))
