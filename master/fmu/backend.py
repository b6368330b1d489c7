"""The FMU backend: the vehicle's capabilities queried from an FMI 2.0 or 3.0 co-simulation FMU through fmpy.

:class:`FMUVehicle` loads an FMU that implements qsslap's vehicle interface (docs/fmu.md; the
project's own ``dist/QSSVehicle.fmu`` from ``python build_fmu.py``, or any other FMU with the
same variables), sets the vehicle's parameters, initialises it and offers what
:class:`~qsslap.solver.native.NativeVehicle` offers: ``corner``, ``accel`` and ``decel`` as plain functions of
``(p, ...)`` with ``p`` the FMUVehicle itself (the pass loops of :mod:`qsslap.solver.passes` run them as plain
Python), ``operating_points``, ``forces``, ``resistance`` and the constants ``mass_kg``,
``efficiency``, ``fuel_energy_density_Jpkg``, ``thermal_efficiency`` and ``n_gears``.  The instance itself,
its loading, calls and life cycle, is :class:`~.host.FMUInstance`'s.

Everything comes from FMU variables: this module does not import the physics; it takes the
variable names from the interface table ``qsslap_vehicle.interface`` (names only) and reads the
vehicle only as a mapping of canonical keys to values.  The values in effect (mass,
efficiencies, number of gears) are read from the calculated parameters ``effective.<key>``
where the FMU has them, else from the parameters.

A query sets the query inputs that changed and reads the outputs asked for.  Where the FMU
declares those outputs dependent on the query inputs (direct feedthrough, as QSSVehicle does)
that is all (set -> get, 2 FMI calls); an FMU that declares no such dependency (it computes in
doStep, like the MiniCar of the tests) gets a doStep in between (set -> doStep -> get).  The
calls go straight to the FMU's C functions with preallocated buffers (fmpy's Python wrappers
cost more than the query).  Corner limits are cached per (curvature, grade), full-throttle
and full-braking answers per (speed, curvature, grade).  Where the FMU has the optional
``batch.*`` block, the array methods (``operating_points``, ``forces``, ``resistance``,
``corner_many``, ``accel_many``, ``decel_many``) ask up to 32 points per set -> get.

An FMI 3.0 FMU (``qsslap.fmu.build.build(..., fmi=3)``, or another FMU with the same variables, arrays
with ``<Dimension>`` for ``key[1..n]``) is detected from its modelDescription's ``fmiVersion`` and
run through fmpy's ``FMU3Slave`` and ``fmi3GetFloat64``/``fmi3SetFloat64`` (:class:`.fmi3.Element`
maps the FMI 2.0 names ``key[i]`` to an array's value reference and index).

At process exit a pythonfmu FMU's native library can abort after all work is done (see
docs/fmu.md); a command line that used this backend ends with :func:`.host.safe_exit`.
"""

from __future__ import annotations

import ctypes
import os
import warnings
import weakref
from pathlib import Path

import numpy as np

from qsslap_vehicle import interface

from .description import check_fmu_file
from .errors import input_error
from .host import FMI_OK_OR_WARNING, FMUInstance

# the names come from the FMU interface's one table (qsslap_vehicle.interface: names only, no physics)
QUERY_INPUTS = interface.QUERY_INPUTS  #: in the order the buffers hold them
OP_OUTPUTS = interface.OP_OUTPUTS  #: Real operating-point outputs, envelope.OperatingPoint order after the gear
FORCE_OUTPUTS = interface.FORCE_OUTPUTS
REQUIRED = interface.REQUIRED
BATCH_INPUTS = interface.BATCH_INPUTS
BATCH_OP_OUTPUTS = interface.OP_FIELDS
BATCH_FORCE_OUTPUTS = interface.FORCE_FIELDS
BATCH_ACCEL_OUTPUTS = (interface.ACCEL,)
BATCH_DECEL_OUTPUTS = (interface.DECEL,)
BATCH_CORNER_OUTPUTS = (interface.CORNER,)
COUNT_PARAMETERS = interface.COUNT_PARAMETERS
OVERRIDE_KEYS = interface.OVERRIDE_NAMES
EFFECTIVE = interface.EFFECTIVE
#: the query outputs and the query inputs each is computed from: where an FMU declares these
#: dependencies (direct feedthrough), a query is set -> get; otherwise set -> doStep -> get
FEEDTHROUGH_OUTPUTS = {v.name: v.depends for v in interface.VARIABLES
                       if v.group in ("corner", "accel", "decel", "op", "forces")}

CACHE_LIMIT = 500_000  #: entries per answer cache before it is emptied


def resolve_fmu_path(fmu_path=None) -> Path:
    """The FMU file: ``fmu_path``, else the one default FMU (:func:`qsslap.fmu.build.default_fmu_path`, in the
    user cache), built on first use from the installed package (template, physics, default vehicle)."""
    if fmu_path is not None:
        path = Path(fmu_path)
        if not path.is_file():
            raise input_error(path, None, "FMU file not found" if not path.exists() else
                              "is not a regular file (an FMU is a .fmu zip file)")
        check_fmu_file(path)
        return path
    from . import build as fmu_build

    try:
        path = fmu_build.default_fmu_path()  # the master's own FMU (profile "master": with the batch block)
        if not path.is_file():
            fmu_build.build(output=path, profile="master")
    except (fmu_build.BuildError, ImportError, OSError) as exc:
        problem = f"cannot build the default FMU ({exc}); name an FMU file (python build_fmu.py -o PATH builds one)"
        try:
            from qsslap_vehicle.errors import ArgumentError
        except ImportError:
            raise input_error("fmu_path", None, problem) from None
        raise ArgumentError("fmu_path", problem) from None  # the command line shows it under its flag
    return path


# ----------------------------------------------------------------------------- capability functions
# plain functions of (p, ...), p the FMUVehicle: what the pass loops call


def corner(p, curvature_1pm, grade_rad):
    """Corner speed limit [m/s] (cached per curvature and grade)."""
    key = (curvature_1pm, grade_rad)
    r = p._corner_cache.get(key)
    if r is None:
        r = p._corner_cache[key] = p._ask(curvature_1pm, None, grade_rad, p._vr_corner)
    return r


def _cached(cache_name, vr_name, doc):
    """A capability function of (p, v, curvature, grade) answered by one FMU output, cached per arguments."""
    def query(p, v_mps, curvature_1pm, grade_rad):
        cache = getattr(p, cache_name)
        key = (v_mps, curvature_1pm, grade_rad)
        r = cache.get(key)
        if r is None:
            if len(cache) > CACHE_LIMIT:
                cache.clear()
            r = cache[key] = p._ask(curvature_1pm, v_mps, grade_rad, getattr(p, vr_name))
        return r

    query.__doc__ = doc
    return query


accel = _cached("_accel_cache", "_vr_accel", "Full-throttle acceleration [m/s^2].")
decel = _cached("_decel_cache", "_vr_decel", "Full-braking deceleration [m/s^2], positive.")


class _BatchPlan:
    """Value references and buffers of one batch layout (m entries)."""

    def __init__(self, m, in_vrs, out_vrs, gear_vrs):
        self.n_in, self.n_out = len(in_vrs), len(out_vrs)
        self.in_vr = (ctypes.c_uint * len(in_vrs))(*in_vrs)
        self.out_vr = (ctypes.c_uint * len(out_vrs))(*out_vrs)
        self.inputs = np.zeros(len(in_vrs))
        self.outputs = np.zeros(len(out_vrs))
        self.in_ptr = self.inputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.out_ptr = self.outputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        if gear_vrs is not None:
            self.gear_vr = (ctypes.c_uint * m)(*gear_vrs)
            self.gears = np.zeros(m, dtype=np.int32)
            self.gear_ptr = self.gears.ctypes.data_as(ctypes.POINTER(ctypes.c_int))



class FMUVehicle(FMUInstance):
    """The capability interface answered by an FMU instance.

    ``fmu_path``: the FMU (default ``dist/QSSVehicle.fmu``).  ``vehicle``: a
    :class:`~qsslap_vehicle.vehicle.Vehicle` (anything with ``values`` and ``source``), a path
    to a vehicle file (passed to the FMU's ``vehicle_file``) or None (the FMU's default
    vehicle).  ``compat="optimumlap"`` uses the vehicle's stored shift speeds and top speed
    (parameter ``use_stored_shift_speeds``); otherwise the FMU computes them.

    A Vehicle is passed parameter by parameter (exact: what the vehicle holds, also after
    ``Vehicle.replace``); only where its tables are longer than the FMU's array parameters is
    its file handed over instead, and the values the FMU then reports are checked against
    the vehicle.  Bad parameters raise :class:`InputError` with the FMU's own message.
    """

    backend = "fmu"

    def __init__(self, fmu_path=None, vehicle=None, compat=None, *, instance_name="qsslap"):
        self.ignored_parameters: tuple[str, ...] = ()
        super().__init__(resolve_fmu_path(fmu_path), instance_name=instance_name, check=self._check_interface,
                         setup=lambda: self._set_vehicle(vehicle, compat))
        self._bind()
        self.p = weakref.proxy(self)  # what the pass loops pass back as p (a proxy: no reference cycle)
        self.corner = corner
        self.accel = accel
        self.decel = decel
        self._corner_cache: dict = {}
        self._accel_cache: dict = {}
        self._decel_cache: dict = {}
        self._forces_memo: list = []
        # the values in effect: the calculated parameters effective.<key> where the FMU has them
        # (a vehicle_file, derived values), else the parameters as set
        self.mass_kg = self.get_real(self._effective_name("mass_kg"))
        self.efficiency = self.get_real(self._effective_name("drivetrain.efficiency"))
        self.fuel_energy_density_Jpkg = self.get_real(self._effective_name("engine.fuel_energy_density_Jpkg"))
        self.thermal_efficiency = self.get_real(self._effective_name("engine.thermal_efficiency"))
        self.n_gears = self.get_integer(self._effective_name("drivetrain.n_gears"))

    # ----------------------------------------------------------------------- set-up

    def _check_interface(self):
        missing = [f"{name} ({kind})" for kind, names in REQUIRED.items() for name in names
                   if name not in self._vars or self._vars[name].type != kind]
        if missing:
            raise input_error(self.path, missing[0], "the FMU lacks this variable of qsslap's vehicle interface "
                              f"(docs/fmu.md){' and ' + str(len(missing) - 1) + ' more' if len(missing) > 1 else ''}")

    def _effective_name(self, name):
        """``effective.<name>`` where the FMU reports the value in effect, else ``name``."""
        return EFFECTIVE + name if EFFECTIVE + name in self._vars else name

    def _set_vehicle(self, vehicle, compat):
        """Set the parameters for ``vehicle`` (a Vehicle, a vehicle file or None)."""
        reals, ints, bools, strings = {}, {}, {}, {}
        stored = compat == "optimumlap"
        if not stored and hasattr(vehicle, "without_overrides"):  # user-set shift speeds / top speed act here too
            vehicle = vehicle.without_overrides()
            stored = any(k in vehicle.values for k in OVERRIDE_KEYS)
        if "use_stored_shift_speeds" in self._vars:
            bools["use_stored_shift_speeds"] = stored
        elif stored and (not hasattr(vehicle, "values") or any(k in vehicle.values for k in OVERRIDE_KEYS)):
            raise input_error(self.path, "use_stored_shift_speeds",
                              "compat='optimumlap' needs it for the vehicle's stored shift speeds")
        if "time_domain" in self._vars:
            bools["time_domain"] = False  # queries only: doStep must not integrate
        if vehicle is None:
            pass
        elif isinstance(vehicle, (str, os.PathLike)):
            if "vehicle_file" not in self._vars:
                raise input_error(self.path, "vehicle_file", "this FMU cannot read vehicle files")
            strings["vehicle_file"] = str(Path(vehicle).resolve())
        else:
            self._parameter_values(dict(vehicle.values), stored, reals, ints, bools)
        self.set_parameters(reals, ints, bools, strings)

    def _parameter_values(self, values, stored, reals, ints, bools):
        """Fill ``reals``/``ints``/``bools`` with the FMU parameters of ``values`` (canonical key -> value)."""
        ignored = []
        for key, val in values.items():
            if key in OVERRIDE_KEYS:
                continue
            if isinstance(val, tuple):
                n = len(val)
                if n and f"{key}[1]" not in self._vars:
                    ignored.append(key)
                    continue
                size = self._array_size(key)
                if n > size:
                    raise input_error(self.path, key, f"the vehicle has {n} entries, more than the FMU's capacity "
                                      f"of {size}")
                for i, x in enumerate(val):
                    reals[f"{key}[{i + 1}]"] = float(x)
                count = COUNT_PARAMETERS.get(key)
                if count in self._vars:
                    ints[count] = n
                elif n != size:
                    raise input_error(self.path, key, f"the vehicle has {n} entries, the FMU {size}"
                                      f" and no parameter {count} to use fewer")
            elif key in self._vars:
                if self._vars[key].type == "Boolean":  # canonical 0/1 (engine.electric)
                    bools[key] = bool(val)
                else:
                    reals[key] = float(val)
            else:
                ignored.append(key)
        if stored and "use_stored_shift_speeds" in self._vars:  # each override: the vehicle's value or 0 (computed)
            for key in OVERRIDE_KEYS:
                val = values.get(key)
                if key in self._vars:
                    reals[key] = float(val or 0.0)
                    continue
                size = self._array_size(key)
                val = tuple(val or ())
                if len(val) > size:
                    raise input_error(self.path, key, f"the vehicle has {len(val)} entries, more than the FMU's "
                                      f"capacity of {size}")
                for i in range(size):
                    reals[f"{key}[{i + 1}]"] = float(val[i]) if i < len(val) else 0.0
        if ignored:
            self.ignored_parameters = tuple(ignored)
            warnings.warn(f"{self.path}: the FMU has no parameter for {', '.join(ignored)} (not used by its model; "
                          "an FMU built from older sources? rebuild: python build_fmu.py)", stacklevel=6)

    def _bind(self):
        """The value references and buffers of the hot path (the C functions: :meth:`FMUInstance._bind_calls`)."""
        self._vr_all = (ctypes.c_uint * 4)(*(self._vr(n) for n in QUERY_INPUTS))
        self._vr_corner = (ctypes.c_uint * 1)(self._vr("corner_speed_limit_mps"))
        self._vr_accel = (ctypes.c_uint * 1)(self._vr("accel_available_mps2"))
        self._vr_decel = (ctypes.c_uint * 1)(self._vr("decel_available_mps2"))
        self._vr_op = (ctypes.c_uint * len(OP_OUTPUTS))(*(self._vr(n) for n in OP_OUTPUTS))
        self._vr_forces = (ctypes.c_uint * len(FORCE_OUTPUTS))(*(self._vr(n) for n in FORCE_OUTPUTS))
        self._vr_gear = (ctypes.c_uint * 1)(self._vr("op.gear"))
        self._buf_in = (ctypes.c_double * 4)()
        self._buf_vr = (ctypes.c_uint * 4)()
        self._buf_out = (ctypes.c_double * 8)()
        self._buf_int = (ctypes.c_int * 1)()
        # the inputs as last set (None: unknown) - only changed ones are set again
        self._last = [None, None, None, None]
        # the batch interface, where the FMU has it (all of it)
        size = self._array_size("batch.v_mps")
        names = [f"batch.{n}[{size}]" for n in BATCH_INPUTS + BATCH_OP_OUTPUTS + BATCH_FORCE_OUTPUTS
                 + BATCH_ACCEL_OUTPUTS + BATCH_DECEL_OUTPUTS + BATCH_CORNER_OUTPUTS + ("gear",)]
        self._batch_size = size if size and "batch.n" in self._vars and all(n in self._vars for n in names) else 0
        self._batch_n = None
        self._batch_plans: dict = {}
        self._feedthrough = self._declares_feedthrough()
        self.fmi_calls_per_query = 2 if self._feedthrough else 3  #: set, [doStep,] get

    def _declares_feedthrough(self) -> bool:
        """True where the FMU declares every query output dependent on the query inputs it is computed
        from (ModelStructure/Outputs): it answers the inputs as set, no doStep needed."""
        declared = {u.variable.name: u.dependencies for u in self._md.outputs}
        for name, needed in FEEDTHROUGH_OUTPUTS.items():
            deps = declared.get(name)
            if deps is None or not set(needed) <= {d.name for d in deps}:
                return False
        return True

    # ----------------------------------------------------------------------- the hot path

    def _ask(self, k, v, g, out_vr, a=None, n_out=1):
        """Set the query inputs that changed (None = not needed), doStep unless the FMU declares feedthrough,
        read ``n_out`` Reals of ``out_vr``."""
        last, buf, vrs, vr_all = self._last, self._buf_in, self._buf_vr, self._vr_all
        n = 0
        if k is not None and k != last[0]:
            buf[n] = last[0] = k
            vrs[n] = vr_all[0]
            n += 1
        if v is not None and v != last[1]:
            buf[n] = last[1] = v
            vrs[n] = vr_all[1]
            n += 1
        if g is not None and g != last[2]:
            buf[n] = last[2] = g
            vrs[n] = vr_all[2]
            n += 1
        if a is not None and a != last[3]:
            buf[n] = last[3] = a
            vrs[n] = vr_all[3]
            n += 1
        c = self._c
        if n:
            status = self._c_set(c, vrs, n, buf)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi2SetReal", status)
        if not self._feedthrough:
            self._step()
        out = self._buf_out
        status = self._c_get(c, out_vr, n_out, out)
        if status > FMI_OK_OR_WARNING:
            self._call_failed("fmi2GetReal", status)
        return out[0] if n_out == 1 else out[:n_out]

    # ----------------------------------------------------------------------- arrays

    def operating_points(self, v, kappa, grade, ax):
        """Arrays of the operating point at every node (as ``envelope.operating_point``):
        (gear, engine speed, torque, power, fuel rate, throttle, brake, traction limited, grip used)."""
        v, kappa, grade, ax = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (v, kappa, grade, ax)))
        shape = v.shape
        v, kappa, grade, ax = (x.ravel() for x in (v, kappa, grade, ax))
        if self._batch_size:
            gear, rest = self._batched((kappa, v, grade, ax), BATCH_OP_OUTPUTS, gears=True)
        else:
            gear = np.empty(v.size, dtype=np.int64)
            rest = np.empty((len(OP_OUTPUTS), v.size))
            gi = self._buf_int
            for i, (vi, ki, gr, ai) in enumerate(zip(v, kappa, grade, ax)):
                rest[:, i] = self._ask(ki, vi, gr, self._vr_op, a=ai, n_out=len(OP_OUTPUTS))
                status = self._c_get_int(self._c, self._vr_gear, 1, gi)
                if status > FMI_OK_OR_WARNING:
                    self._call_failed("fmi2GetInteger", status)
                gear[i] = gi[0]
        return (gear.reshape(shape),) + tuple(r.reshape(shape) for r in rest)

    def _forces(self, v, grade):
        """(drag, downforce, normal load, resistance) [N] at ``v`` on ``grade`` (the last two calls are kept)."""
        v, grade = np.broadcast_arrays(np.asarray(v, dtype=float), np.asarray(grade, dtype=float))
        key = (v.shape, v.tobytes(), grade.tobytes())
        for k, out in self._forces_memo:
            if k == key:
                return out
        flat_v, flat_g = v.ravel(), grade.ravel()
        if self._batch_size:
            out = self._batched((None, flat_v, flat_g, None), BATCH_FORCE_OUTPUTS)[1]
        else:
            out = np.empty((len(FORCE_OUTPUTS), v.size))
            for i, (vi, gi) in enumerate(zip(flat_v, flat_g)):
                out[:, i] = self._ask(None, vi, gi, self._vr_forces, n_out=len(FORCE_OUTPUTS))
        out = out.reshape((len(FORCE_OUTPUTS),) + v.shape)
        self._forces_memo = [(key, out)] + self._forces_memo[:1]
        return out

    def _batched(self, inputs, outputs, gears=False):
        """Answer len(v) queries ``batch.n`` at a time: set the given input columns (None = leave),
        doStep (unless feedthrough), read the Real ``outputs`` (names after ``batch.``) and, with ``gears``,
        the gears."""
        if self._fmi3:
            return self._batched_fmi3(inputs, outputs, gears)
        size, vr = self._batch_size, self._vr
        n = next(len(x) for x in inputs if x is not None)
        names = [f"batch.{BATCH_INPUTS[j]}" for j, x in enumerate(inputs) if x is not None]
        columns = [np.asarray(x, dtype=float) for x in inputs if x is not None]
        out = np.empty((len(outputs), n))
        gear = np.empty(n, dtype=np.int64) if gears else None
        for lo in range(0, n, size):
            m = min(size, n - lo)
            plan = self._batch_plans.get((m, tuple(names), outputs, gears))
            if plan is None:
                plan = self._batch_plans[(m, tuple(names), outputs, gears)] = _BatchPlan(
                    m, [vr(f"{name}[{i + 1}]") for name in names for i in range(m)],
                    [vr(f"batch.{name}[{i + 1}]") for name in outputs for i in range(m)],
                    [vr(f"batch.gear[{i + 1}]") for i in range(m)] if gears else None)
            if m != self._batch_n:
                self._fmu.setInteger([vr("batch.n")], [m])
                self._batch_n = m
            for j, col in enumerate(columns):
                plan.inputs[j * m:(j + 1) * m] = col[lo:lo + m]
            status = self._c_set(self._c, plan.in_vr, plan.n_in, plan.in_ptr)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi2SetReal", status)
            if not self._feedthrough:  # QSSVehicle's batch answers follow the batch inputs as set
                self._step()
            status = self._c_get(self._c, plan.out_vr, plan.n_out, plan.out_ptr)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi2GetReal", status)
            out[:, lo:lo + m] = plan.outputs.reshape(len(outputs), m)
            if gears:
                status = self._c_get_int(self._c, plan.gear_vr, m, plan.gear_ptr)
                if status > FMI_OK_OR_WARNING:
                    self._call_failed("fmi2GetInteger", status)
                gear[lo:lo + m] = plan.gears
        return gear, out

    def _batched_fmi3(self, inputs, outputs, gears=False):
        """:meth:`_batched` on an FMI 3.0 FMU: each batch input and answer is one array of ``batch_size``
        entries (one value reference), set and read whole (entries past ``batch.n`` unused)."""
        size, vr = self._batch_size, self._vr
        n = next(len(x) for x in inputs if x is not None)
        names = [f"batch.{BATCH_INPUTS[j]}[1]" for j, x in enumerate(inputs) if x is not None]
        columns = [np.asarray(x, dtype=float) for x in inputs if x is not None]
        out = np.empty((len(outputs), n))
        gear = np.empty(n, dtype=np.int64) if gears else None
        key = ("fmi3", tuple(names), outputs, gears)
        plan = self._batch_plans.get(key)
        if plan is None:
            plan = self._batch_plans[key] = _BatchPlan(
                size, [vr(name) for name in names for _ in range(size)],
                [vr(f"batch.{name}[1]") for name in outputs for _ in range(size)],
                [vr("batch.gear[1]")] * size if gears else None)
            plan.in_vr = (ctypes.c_uint * len(names))(*(vr(name) for name in names))
            plan.out_vr = (ctypes.c_uint * len(outputs))(*(vr(f"batch.{name}[1]") for name in outputs))
            plan.gear_vr = (ctypes.c_uint * 1)(vr("batch.gear[1]"))
        for lo in range(0, n, size):
            m = min(size, n - lo)
            if m != self._batch_n:
                self._fmu.setInt32([vr("batch.n")], [m])
                self._batch_n = m
            for j, col in enumerate(columns):
                plan.inputs[j * size:j * size + m] = col[lo:lo + m]
            status = self._c_set64(self._c, plan.in_vr, len(names), plan.in_ptr, plan.n_in)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi3SetFloat64", status)
            if not self._feedthrough:
                self._step()
            status = self._c_get64(self._c, plan.out_vr, len(outputs), plan.out_ptr, plan.n_out)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi3GetFloat64", status)
            out[:, lo:lo + m] = plan.outputs.reshape(len(outputs), size)[:, :m]
            if gears:
                status = self._c_get32(self._c, plan.gear_vr, 1, plan.gear_ptr, size)
                if status > FMI_OK_OR_WARNING:
                    self._call_failed("fmi3GetInt32", status)
                gear[lo:lo + m] = plan.gears[:m]
        return gear, out

    def corner_many(self, kappa, grade):
        """Corner speed limit [m/s] at every (curvature, grade) (one query per distinct pair)."""
        kappa, grade = np.broadcast_arrays(np.asarray(kappa, dtype=float), np.asarray(grade, dtype=float))
        shape = kappa.shape
        pairs = list(zip(kappa.ravel().tolist(), grade.ravel().tolist()))
        cache = self._corner_cache
        todo = sorted({pair for pair in pairs if pair not in cache})
        if todo:
            k, g = np.array(todo).T
            if self._batch_size:
                got = self._batched((k, None, g, None), BATCH_CORNER_OUTPUTS)[1][0].tolist()
            else:
                got = [self._ask(ki, None, gi, self._vr_corner) for ki, gi in zip(k, g)]
            cache.update(zip(todo, got))
        return np.array([cache[pair] for pair in pairs]).reshape(shape)

    def accel_many(self, v, kappa, grade):
        """Full-throttle acceleration [m/s^2] at every (speed, curvature, grade) (cached answers reused)."""
        return self._many(v, kappa, grade, self._accel_cache, self._vr_accel, BATCH_ACCEL_OUTPUTS)

    def decel_many(self, v, kappa, grade):
        """Full-braking deceleration [m/s^2], positive, at every (speed, curvature, grade)."""
        return self._many(v, kappa, grade, self._decel_cache, self._vr_decel, BATCH_DECEL_OUTPUTS)

    def _many(self, v, kappa, grade, cache, out_vr, batch_outputs):
        v, kappa, grade = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (v, kappa, grade)))
        shape = v.shape
        v, kappa, grade = v.ravel(), kappa.ravel(), grade.ravel()
        out = np.empty(v.size)
        missing = []
        for i, key in enumerate(zip(v.tolist(), kappa.tolist(), grade.tolist())):
            r = cache.get(key)
            if r is None:
                missing.append(i)
            else:
                out[i] = r
        if missing:
            idx = np.array(missing)
            if self._batch_size:
                got = self._batched((kappa[idx], v[idx], grade[idx], None), batch_outputs)[1][0]
            else:
                got = np.array([self._ask(kappa[i], v[i], grade[i], out_vr) for i in idx])
            out[idx] = got
            if len(cache) > CACHE_LIMIT:
                cache.clear()
            cache.update(zip(zip(v[idx].tolist(), kappa[idx].tolist(), grade[idx].tolist()), got.tolist()))
        return out.reshape(shape)

    def forces(self, v, grade):
        """(drag [N], downforce [N], normal load [N]) at speeds ``v`` on grades ``grade``."""
        f = self._forces(v, grade)
        return f[0], f[1], f[2]

    def resistance(self, v, grade):
        """Drag + rolling resistance + grade force [N]."""
        return self._forces(v, grade)[3]
