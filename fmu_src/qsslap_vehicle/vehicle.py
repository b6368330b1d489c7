"""The vehicle data class and its file readers (qsslap TOML and OptimumLap ``.OLVeh``).

A :class:`Vehicle` is a name plus the canonical parameters of :mod:`.schema`, in the units
of the schema (rpm for ``*_rpm`` keys, SI otherwise).  :meth:`Vehicle.params` turns it into the
flat SI record the physics functions take.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType

import numpy as np

from .errors import MAX_TOML_FILE_BYTES, InputError, input_path, parse_toml, read_text_file
from .schema import (
    BY_NAME,
    CHOICES,
    KEYS,
    LOAD_TRANSFER,
    LOAD_TRANSFER_REQUIRED,
    MODELS,
    OVERRIDE_KEYS,
    check_value,
)
from .units import KWH_TO_J, RPM_TO_RADPS

#: ``engine.kind`` in a file -> the canonical ``engine.electric``
ENGINE_KINDS = {"ic": 0.0, "electric": 1.0}


@dataclass(frozen=True)
class Vehicle:
    """A vehicle: a name and the canonical parameters (`qsslap_vehicle.schema`), checked and immutable.

    Read one with `qsslap.load_vehicle`; change it with :meth:`replace`. The values are in the
    units of the schema, the unit in every key's name: SI, except where the name says otherwise
    (``engine.rev_limit_rpm`` in rpm, ``battery.energy_kWh`` in kWh, ``engine.fuel_density_kgpl``
    in kg/l, ...). :meth:`params` turns them into the flat SI record the physics functions take.

    Attributes
    ----------
    name : str
        The car's name (the file's ``name`` key, an ``.OLVeh`` file's header name).
    values : types.MappingProxyType
        Canonical key -> float, or tuple of floats for an array key (``drivetrain.gear_ratios``,
        ``engine.speed_rpm``, ``engine.torque_Nm``, ...).
    source : str, default "<vehicle>"
        Where the car came from (its file), named by errors.
    stored : types.MappingProxyType
        What an OptimumLap file stored beside the inputs (shift speeds, top speed, ...), for reference.

    Examples
    --------
    >>> import qsslap
    >>> car = qsslap.load_vehicle("vehicles/rs8.toml")
    >>> car["mass_kg"], car.replace({"mass_kg": 265.0})["mass_kg"]
    (255.0, 265.0)
    """

    name: str
    values: MappingProxyType
    source: str = "<vehicle>"
    #: what OptimumLap stored beside the inputs (shift speeds, top speed ...), for reference
    stored: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))

    @classmethod
    def from_values(cls, name, values, source="<vehicle>", stored=None, _checked=None):
        """Build and check a vehicle from canonical keys (optional keys left out take their defaults).

        Parameters
        ----------
        name : str
            The car's name.
        values : collections.abc.Mapping
            Canonical key -> value, in the schema's units (``engine.kind`` "ic" or "electric" is
            accepted for ``engine.electric``).
        source : str, default "<vehicle>"
            Where the values came from, named by errors.
        stored : collections.abc.Mapping, optional
            What an OptimumLap file stored beside the inputs.

        Returns
        -------
        Vehicle
            The checked vehicle.

        Raises
        ------
        qsslap.InputError
            A required key missing, an unknown key, or a value outside what the schema allows, naming
            the key.
        """
        values = _choices(source, _engine_kind(source, values))
        unknown = sorted(set(values) - set(BY_NAME))
        if unknown:  # before the required keys: a misspelled required key is reported as written
            raise _unknown_key(source, unknown[0])
        full = {}
        for k in KEYS:
            if k.key in values:
                full[k.key] = values[k.key]
            elif k.key == "chassis.lltd_front":  # default: the static weight distribution
                wf = "chassis.front_weight_fraction"
                full[k.key] = values.get(wf, BY_NAME[wf].default)
            elif k.default is not None:
                full[k.key] = k.default
            else:
                raise InputError(source, k.key, "required parameter is missing")
        for k in OVERRIDE_KEYS:
            if values.get(k.key) is not None:
                full[k.key] = values[k.key]
        checked = _checked or {}
        clean = {key: (val if checked.get(key, _MISSING) is val else _check(source, key, val))
                 for key, val in full.items()}
        _check_tables(source, clean)
        _check_model(source, clean, values)
        return cls(name, MappingProxyType(clean), str(source), MappingProxyType(dict(stored or {})))

    def __getitem__(self, key):
        return self.values[key]

    def replace(self, changes: dict | None = None, **kw) -> Vehicle:
        """A copy with some canonical parameters changed (the changed ones checked again).

        Parameters
        ----------
        changes : collections.abc.Mapping, optional
            Canonical key -> new value, in the schema's units (``{"mass_kg": 265.0}``).
        **kw
            More changes, for keys that are Python names (``mass_kg=265.0``).

        Returns
        -------
        Vehicle
            The changed car (same name and source).

        Raises
        ------
        qsslap.InputError
            An unknown key or a bad value, naming the key (`qsslap.ArgumentError` for ``changes``
            that is not a mapping).
        """
        if changes is not None and not isinstance(changes, Mapping):
            from .errors import ArgumentTypeError

            raise ArgumentTypeError("changes", f"must be a mapping of canonical keys to values, got "
                                               f"{type(changes).__name__}")
        changes = {**(changes or {}), **kw}
        new = dict(self.values)
        new.update(changes)
        new = _model_change(self.source, self.values, new, changes)
        return Vehicle.from_values(self.name, new, self.source, self.stored, _checked=self.values)

    def without_overrides(self) -> Vehicle:
        """The vehicle with OptimumLap's stored shift speeds and top speed left out, computed afresh (itself if it
        has none): those an ``.OLVeh`` or a TOML file's compat-only ``[optimumlap]`` table holds (OptimumLap's own
        crossover search lands a few rpm off), while unchanged.  Shift speeds and a top speed set by the user
        (``drivetrain.shift_speeds_mps`` / ``top_speed_mps`` in a file, or by :meth:`replace`) stay: the default
        numerics use them.

        Made once per vehicle, so that its parameter record is computed once too.

        Returns
        -------
        Vehicle
            The car without OptimumLap's stored ``drivetrain.shift_speeds_mps`` and ``top_speed_mps``.
        """
        return self._without_overrides

    @cached_property
    def _without_overrides(self) -> Vehicle:
        compat = self.stored.get(COMPAT_ONLY, {})
        keys = {k for k, v in compat.items() if self.values.get(k) == v}  # an OptimumLap file's, unchanged
        if keys.isdisjoint(self.values):
            return self
        new = {k: v for k, v in self.values.items() if k not in keys}
        return Vehicle.from_values(self.name, new, self.source, self.stored, _checked=self.values)

    def params(self):
        """The flat SI record the physics functions take.

        Computed once per vehicle (the vehicle is immutable) and shared: do not modify its arrays.
        The scaling factors are applied (grip on the friction coefficients, aero on the drag and lift
        coefficients, power on the torque curve), rpm are rad/s, kWh are J, and the up-shift speeds
        are computed where the file does not store them.

        Returns
        -------
        qsslap_vehicle.params.VehicleParams
            A NamedTuple of floats and float arrays, SI.
        """
        return self._params

    @cached_property
    def _params(self):
        return self._make_params()

    def _make_params(self):
        from .params import VehicleParams
        from .powertrain import crossover_shift_speeds_mps

        v = self.values
        grip, aero = v["scaling.grip_factor"], v["scaling.aero_factor"]
        gears = np.array(v["drivetrain.gear_ratios"], dtype=float)
        rev = v["engine.rev_limit_rpm"] * RPM_TO_RADPS
        top_rev = rev * v["tyre.radius_m"] / (gears[-1] * v["drivetrain.final_drive_ratio"])
        p = VehicleParams(
            mass_kg=float(v["mass_kg"]),
            drag_coefficient=v["aero.drag_coefficient"] * aero,
            lift_coefficient=v["aero.lift_coefficient"] * aero,
            frontal_area_m2=float(v["aero.frontal_area_m2"]),
            air_density_kgpm3=float(v["aero.air_density_kgpm3"]),
            tyre_radius_m=float(v["tyre.radius_m"]),
            rolling_resistance_coefficient=float(v["tyre.rolling_resistance_coefficient"]),
            mu_long=v["tyre.mu_long"] * grip,
            mu_lat=v["tyre.mu_lat"] * grip,
            load_sensitivity_long_per_kgf=v["tyre.load_sensitivity_long_per_kgf"] * grip,
            load_sensitivity_lat_per_kgf=v["tyre.load_sensitivity_lat_per_kgf"] * grip,
            reference_mass_long_kg=float(v["tyre.reference_mass_long_kg"]),
            reference_mass_lat_kg=float(v["tyre.reference_mass_lat_kg"]),
            driven_weight_fraction=float(v["drivetrain.driven_weight_fraction"]),
            drivetrain_efficiency=float(v["drivetrain.efficiency"]),
            final_drive_ratio=float(v["drivetrain.final_drive_ratio"]),
            gear_ratios=gears,
            shift_speeds_mps=np.zeros(len(gears) - 1),
            engine_speed_radps=np.array(v["engine.speed_rpm"], dtype=float) * RPM_TO_RADPS,
            engine_torque_Nm=np.array(v["engine.torque_Nm"], dtype=float) * v["scaling.power_factor"],
            rev_limit_radps=rev,
            top_speed_mps=float(v.get("top_speed_mps", top_rev)),
            thermal_efficiency=float(v["engine.thermal_efficiency"]),
            fuel_energy_density_Jpkg=float(v["engine.fuel_energy_density_Jpkg"]),
            fuel_density_kgpl=float(v["engine.fuel_density_kgpl"]),
            fuel_co2_kgpl=float(v["engine.fuel_co2_kgpl"]),
            electric=float(v["engine.electric"]),
            power_limit_W=float(v["engine.power_limit_W"]) or math.inf,
            motor_efficiency=float(v["engine.motor_efficiency"]) if v["engine.electric"] else 1.0,
            battery_energy_J=float(v["battery.energy_kWh"]) * KWH_TO_J,
            regen_efficiency=float(v["regen.efficiency"]) if v["engine.electric"] else 0.0,
            regen_power_limit_W=float(v["regen.power_limit_W"]) or math.inf,
            load_transfer=float(v["model"]),
            wheelbase_m=float(v["chassis.wheelbase_m"]),
            front_weight_fraction=float(v["chassis.front_weight_fraction"]),
            cg_height_m=float(v["chassis.cg_height_m"]),
            track_front_m=float(v["chassis.track_front_m"]),
            track_rear_m=float(v["chassis.track_rear_m"]),
            lltd_front=float(v["chassis.lltd_front"]),
            aero_balance_front=float(v["aero.balance_front"]),
            drive_layout=float(v["drivetrain.layout"]),
            brake_bias_front=float(v["brakes.bias_front"]),
            ellipse_exponent=float(v["tyre.ellipse_exponent"]),
        )
        shifts = v.get("drivetrain.shift_speeds_mps")
        shifts = crossover_shift_speeds_mps(p) if shifts is None else np.array(shifts, dtype=float)
        return p._replace(shift_speeds_mps=np.ascontiguousarray(shifts, dtype=float))


def _choices(source, values):
    """Turn the names of :data:`.schema.CHOICES` (``model = "load_transfer"``, ``drivetrain.layout = "AWD"``)
    into their canonical index; a number is taken as the index itself (checked in :func:`_check`)."""
    if not any(isinstance(values.get(key), str) for key in CHOICES):
        return values
    values = dict(values)
    for key, names in CHOICES.items():
        val = values.get(key)
        if isinstance(val, str):
            if val not in names:
                raise InputError(source, key, f"must be one of {', '.join(map(repr, names))}, got {_short(val)}")
            values[key] = float(names.index(val))
    return values


def model_name(values) -> str:
    """The vehicle model of canonical ``values``: ``"point_mass"`` or ``"load_transfer"``."""
    return MODELS[int(values.get("model", 0.0))]


def _check_model(source, clean, given):
    """The keys of the other vehicle model hold their defaults; a load-transfer car gives its geometry."""
    model = model_name(clean)
    for k in KEYS:
        if not k.model or k.model == model:
            continue
        default = clean["chassis.front_weight_fraction"] if k.key == "chassis.lltd_front" else k.default
        if clean[k.key] != default:
            raise InputError(source, k.key, f'applies only to model = "{k.model}" (this car is model = "{model}")')
    if model == LOAD_TRANSFER:
        for key in LOAD_TRANSFER_REQUIRED:
            if key not in given:
                raise InputError(source, key, 'required with model = "load_transfer" (the car\'s geometry)')


def _model_change(source, old, new, changes):
    """``replace()``'s values: where the model changes, the old model's own keys not in ``changes`` go back to
    their defaults; ``chassis.lltd_front`` follows ``chassis.front_weight_fraction`` where it did."""
    if new.get("model") != old.get("model") and "model" in changes:
        was = model_name(_choices(source, {"model": old.get("model", 0.0)}))
        for k in KEYS:
            if k.model == was and k.key not in changes:
                new[k.key] = k.default
    wf = "chassis.front_weight_fraction"
    if (wf in changes and "chassis.lltd_front" not in changes
            and old.get("chassis.lltd_front") == old.get(wf)):
        new["chassis.lltd_front"] = new[wf]
    return new


#: canonical values a choice key may take (its names' indices)
_CHOICE_VALUES = {key: tuple(float(i) for i in range(len(names))) for key, names in CHOICES.items()}


def _engine_kind(source, values):
    """Turn ``engine.kind = "ic" | "electric"`` into the numeric ``engine.electric``."""
    if "engine.kind" not in values:
        return values
    values = dict(values)
    kind = values.pop("engine.kind")
    if not isinstance(kind, str) or kind not in ENGINE_KINDS:
        raise InputError(source, "engine.kind", f"must be one of {', '.join(map(repr, ENGINE_KINDS))}, "
                                                f"got {_short(kind)}")
    if "engine.electric" in values:
        electric = _check(source, "engine.electric", values["engine.electric"])
        if electric != ENGINE_KINDS[kind]:
            raise InputError(source, "engine.kind", "contradicts engine.electric")
    values["engine.electric"] = ENGINE_KINDS[kind]
    return values


_MISSING = object()


#: Most points of the engine's torque table (``engine.speed_rpm``, ``engine.torque_Nm``).  A dyno
#: curve has tens to hundreds of points (the RS8's: 18); 10,000 is one every 2 rpm up to 20,000 rpm.
#: The table is searched per query (binary search) but scanned whole per gear pair for the
#: up-shift speeds: a 200,000-point table took ~20 s before the first lap, 2 million points ~45 s.
MAX_TABLE_POINTS = 10_000
#: Most gears (``drivetrain.gear_ratios``; the up-shift speeds are one fewer).  FSAE gearboxes have
#: 4-6, road cars up to 10, trucks 18; every gear pair scans the torque table for its shift speed.
MAX_GEARS = 20
#: longest vehicle name [characters] (a name is a legend entry, a table header and a file's header line)
MAX_NAME_CHARS = 255
#: the most values of each array key
MAX_ARRAY_VALUES = {"engine.speed_rpm": MAX_TABLE_POINTS, "engine.torque_Nm": MAX_TABLE_POINTS,
                    "drivetrain.gear_ratios": MAX_GEARS, "drivetrain.shift_speeds_mps": MAX_GEARS - 1}


def _check(source, key, val):
    spec = BY_NAME[key]
    if spec.kind == "array":
        if isinstance(val, (str, bytes, dict)) or not hasattr(val, "__len__"):
            raise InputError(source, key, f"must be a list of numbers, got {_short(val)}")
        if len(val) == 0 and key != "drivetrain.shift_speeds_mps":  # one gear: no shifts
            raise InputError(source, key, "is empty")
        most = MAX_ARRAY_VALUES.get(key, MAX_TABLE_POINTS)
        if len(val) > most:  # before any value is looked at
            raise InputError(source, key, f"has {len(val):,} values, more than the limit of {most:,}")
        return tuple(_number(source, f"{key}[{i + 1}]", x, spec) for i, x in enumerate(val))
    val = _number(source, key, val, spec)
    if key == "engine.electric" and val not in (0.0, 1.0):
        raise InputError(source, key, f"must be 0 (ic) or 1 (electric), got {val:g}")
    if key in _CHOICE_VALUES and val not in _CHOICE_VALUES[key]:
        names = ", ".join(f"{i} = {n!r}" for i, n in enumerate(CHOICES[key]))
        raise InputError(source, key, f"must be one of {names}, got {val:g}")
    if key == "battery.energy_kWh" and 0.0 < val < MIN_BATTERY_KWH:
        # the share of the battery used is energy / battery: a vanishing battery makes it overflow
        raise InputError(source, key, f"must be 0 (not given) or >= {MIN_BATTERY_KWH:g} kWh, got {val:g}")
    return val


#: smallest battery that is not "not given" [kWh] (1 Wh)
MIN_BATTERY_KWH = 1e-3


def _number(source, key, val, spec):
    """``val`` as a float within the hard limits of ``spec`` (:func:`.schema.check_value`), else an
    :class:`InputError` naming ``key``."""
    if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
        raise InputError(source, key, f"must be a number, got {_short(val)}")
    try:
        val = float(val)
    except OverflowError:  # an integer beyond the float range (TOML: mass_kg = 10**400 written out)
        raise InputError(source, key, f"must be a finite number, got an integer of {len(str(abs(val)))} digits") \
            from None
    if key.endswith(("efficiency", "driven_weight_fraction")) and val > 1.0:
        raise InputError(source, key, f"is a fraction and must be <= 1, got {val:g}")
    problem = check_value(spec.key, val)
    if problem:
        raise InputError(source, key, problem)
    return val


def _unknown_key(source, key: str) -> InputError:
    """The error for an unknown key of a vehicle file: the key as written, and the canonical key it is closest
    to where one is close (a misspelling), else where the keys are listed."""
    import difflib

    shown = key if key.isprintable() and len(key) <= 60 else _short(key)
    close = difflib.get_close_matches(key, list(BY_NAME), n=1, cutoff=0.75) if len(key) <= 200 else []
    if not close and "." not in key:  # a key written without its table ([tyre] mu_lat as mu_lat)
        close = [k for k in BY_NAME if k.rsplit(".", 1)[-1] == key][:1]
    hint = f"did you mean {close[0]}?" if close else "the keys: docs/files.md, 'Vehicle files'"
    return InputError(source, shown, f"unknown parameter ({hint})")


def _short(val, limit=60):
    """``repr(val)`` cut to one short line (a file may hold a huge string or table)."""
    text = repr(val).replace("\n", " ")
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _check_tables(source, v):
    rpm, torque = v["engine.speed_rpm"], v["engine.torque_Nm"]
    if len(rpm) != len(torque):
        raise InputError(source, "engine.torque_Nm",
                         f"has {len(torque)} values but engine.speed_rpm has {len(rpm)}")
    for i in range(1, len(rpm)):
        if rpm[i] <= rpm[i - 1]:
            raise InputError(source, f"engine.speed_rpm[{i + 1}]",
                             f"rpm table must be strictly increasing ({rpm[i]:g} after {rpm[i - 1]:g})")
    gears = v["drivetrain.gear_ratios"]
    for i in range(1, len(gears)):
        if gears[i] >= gears[i - 1]:  # the shift logic and the top speed take the last gear as the tallest
            raise InputError(source, f"drivetrain.gear_ratios[{i + 1}]",
                             f"gear ratios must decrease from first gear ({gears[i]:g} after {gears[i - 1]:g})")
    shifts = v.get("drivetrain.shift_speeds_mps")
    if shifts is not None and len(shifts) != len(gears) - 1:
        raise InputError(source, "drivetrain.shift_speeds_mps",
                         f"needs {len(gears) - 1} values (one per up-shift), got {len(shifts)}")
    for i in range(1, len(shifts or ())):
        if shifts[i] <= shifts[i - 1]:
            raise InputError(source, f"drivetrain.shift_speeds_mps[{i + 1}]",
                             f"up-shift speeds must increase ({shifts[i]:g} after {shifts[i - 1]:g})")


# ----------------------------------------------------------------------------- readers

def load_vehicle(path) -> Vehicle:
    """Read a vehicle file: qsslap TOML (``.toml``) or OptimumLap (``.OLVeh``), by its extension.

    Parameters
    ----------
    path : str or os.PathLike
        The file. A TOML file's tables are the sections of the canonical keys (README, "Vehicle
        files"); at most 1 MiB.

    Returns
    -------
    qsslap.Vehicle
        The checked car.

    Raises
    ------
    qsslap.InputError
        An unknown extension, or a file that is not a valid vehicle, naming the file, the key and
        what is wrong (`qsslap.ArgumentError` for a ``path`` that is not a path).

    Examples
    --------
    >>> import qsslap
    >>> qsslap.load_vehicle("vehicles/rs8.toml").name
    'RS8'
    """
    path = input_path(path)
    ext = path.suffix.lower()
    if ext == ".toml":
        return read_toml(path)
    if ext == ".olveh":
        return read_olveh(path)
    raise InputError(path, None, f"unknown vehicle file type {path.suffix!r} (expected .toml or .OLVeh)")


def read_toml(path) -> Vehicle:
    """Read a qsslap vehicle file (TOML; tables are the sections of the canonical keys).

    A file larger than :data:`~.errors.MAX_TOML_FILE_BYTES`, a key nested deeper than
    :data:`~.errors.MAX_TOML_KEY_DEPTH` or arrays nested too deeply are refused before any value is
    read (:func:`~.errors.parse_toml`).
    """
    path = Path(path)
    doc = parse_toml(path, read_text_file(path, max_bytes=MAX_TOML_FILE_BYTES))
    name = doc.pop("name", path.stem)
    if not isinstance(name, str):
        raise InputError(path, "name", "must be a string")
    check_name(path, "name", name)
    doc.pop("description", None)
    compat_keys = _optimumlap_table(path, doc)
    flat = {}

    def walk(prefix, table):
        for k, val in table.items():
            key = f"{prefix}{k}"
            if isinstance(val, dict):
                if key in BY_NAME:  # [mass_kg] as a table
                    what = "list of numbers" if BY_NAME[key].kind == "array" else "number"
                    raise InputError(path, key, f"must be a {what}, got a table")
                walk(key + ".", val)
            else:
                flat[key] = val

    walk("", doc)
    return _mark_compat_only(Vehicle.from_values(name, flat, path), compat_keys)


#: ``[optimumlap]`` key of a TOML file -> (table, override key it sets)
OPTIMUMLAP_TABLE_KEYS = {"shift_speeds_mps": ("drivetrain", "shift_speeds_mps"),
                         "top_speed_mps": (None, "top_speed_mps")}


def _optimumlap_table(path, doc):
    """The compat-only ``[optimumlap]`` table (``qsslap vehicle convert`` writes it): the shift
    speeds and top speed OptimumLap stored become the overrides ``drivetrain.shift_speeds_mps`` and
    ``top_speed_mps`` (used by compat="optimumlap" only, as for the .OLVeh itself);
    ``[optimumlap.file]`` (what the .OLVeh held beside the inputs) is for the writer, ignored here."""
    table = doc.pop("optimumlap", None)
    if table is None:
        return ()
    if not isinstance(table, dict):
        raise InputError(path, "optimumlap", "must be a table")
    keys = []
    for k, val in table.items():
        if k == "file":
            continue
        if k not in OPTIMUMLAP_TABLE_KEYS:
            raise InputError(path, f"optimumlap.{k}",
                             f"unknown key (expected {', '.join(OPTIMUMLAP_TABLE_KEYS)}, file)")
        section, leaf = OPTIMUMLAP_TABLE_KEYS[k]
        target = doc if section is None else doc.setdefault(section, {})
        if not isinstance(target, dict) or leaf in target:
            raise InputError(path, f"optimumlap.{k}", f"given twice (also as {section + '.' if section else ''}{leaf})")
        target[leaf] = val
        keys.append(f"{section}.{leaf}" if section else leaf)
    return tuple(keys)


#: ``Vehicle.stored`` key: the overrides an OptimumLap file stored (key -> value), compat-only while unchanged
COMPAT_ONLY = "compat_only"


def _mark_compat_only(vehicle, keys):
    """``vehicle`` with its overrides ``keys`` (what an OptimumLap file stored) marked compat-only in ``stored``."""
    import dataclasses

    marked = {k: vehicle.values[k] for k in keys if k in vehicle.values}
    if not marked:
        return vehicle
    return dataclasses.replace(vehicle, stored=MappingProxyType({**vehicle.stored, COMPAT_ONLY: marked}))


#: OptimumLap .OLVeh record key -> (canonical key, factor to the canonical unit)
OLVEH_KEYS = {
    "mass": ("mass_kg", 1.0),
    "dragcoefficient": ("aero.drag_coefficient", 1.0),
    "liftcoefficient": ("aero.lift_coefficient", 1.0),
    "frontarea": ("aero.frontal_area_m2", 1.0),
    "airdensity": ("aero.air_density_kgpm3", 1.0),
    "tireradius": ("tyre.radius_m", 1.0),
    "tirerollingdrag": ("tyre.rolling_resistance_coefficient", 1.0),
    "longfriction": ("tyre.mu_long", 1.0),
    "latfriction": ("tyre.mu_lat", 1.0),
    "sensitivitylongfriction": ("tyre.load_sensitivity_long_per_kgf", 1.0),
    "sensitivitylatfriction": ("tyre.load_sensitivity_lat_per_kgf", 1.0),
    "masslongfriction": ("tyre.reference_mass_long_kg", 1.0),
    "masslatfriction": ("tyre.reference_mass_lat_kg", 1.0),
    "weightdrivenwheel": ("drivetrain.driven_weight_fraction", 1.0),
    "driveefficiency": ("drivetrain.efficiency", 1.0),
    "finaldriveratio": ("drivetrain.final_drive_ratio", 1.0),
    "gearratiodata": ("drivetrain.gear_ratios", 1.0),
    "rpmdata": ("engine.speed_rpm", 1.0 / RPM_TO_RADPS),
    "torquedata": ("engine.torque_Nm", 1.0),
    "revlimit": ("engine.rev_limit_rpm", 1.0 / RPM_TO_RADPS),
    "engineefficiency": ("engine.thermal_efficiency", 1.0),
    "fuelenergydensity": ("engine.fuel_energy_density_Jpkg", 1.0),
    "powerfactor": ("scaling.power_factor", 1.0),
    "aerofactor": ("scaling.aero_factor", 1.0),
    "gripfactor": ("scaling.grip_factor", 1.0),
}
OLVEH_HEADER_STRINGS = 13
#: OptimumLap has no electric flag: a "fuel" energy density below this is a battery's (a battery
#: stores ~0.2-0.7 MJ/kg, OptimumLap's EV files 0.72 MJ/kg; any liquid fuel >= 20 MJ/kg)
OLVEH_BATTERY_MAX_JPKG = 5.0e6


def check_name(path, field, name: str) -> None:
    """A vehicle's name is printable text of at most :data:`MAX_NAME_CHARS` characters, else InputError."""
    if not name.isprintable() or len(name) > MAX_NAME_CHARS:
        raise InputError(path, field, f"must be printable text of at most {MAX_NAME_CHARS} characters (no "
                                      "control characters such as NUL, CR or LF)")


def read_olveh(path) -> Vehicle:
    """Read an OptimumLap 1.0.5 vehicle file.

    The shift speeds and top speed OptimumLap computed and stored are kept in
    ``Vehicle.stored`` and set as the overrides ``drivetrain.shift_speeds_mps`` and
    ``top_speed_mps`` (OptimumLap's own crossover search lands a few rpm off an exact one;
    :meth:`Vehicle.without_overrides` computes them afresh).  A thermal efficiency or fuel
    energy density of 0 (OptimumLap's "not set") takes the schema default; the keys so
    defaulted are listed in ``stored["defaulted"]``.

    OptimumLap stores no electric flag.  A file whose fuel energy density is below
    :data:`OLVEH_BATTERY_MAX_JPKG` (5 MJ/kg) describes a battery: the car is read as electric
    (``engine.electric = 1``), its ``engineefficiency`` as ``engine.motor_efficiency`` (battery to
    shaft), no fuel keys; OptimumLap stores no battery capacity, so ``battery.energy_kWh`` stays 0
    (not given).  ``stored["electric_rule"]`` records why the car was read as electric.
    """
    from .dotnet import read_checked, read_records

    s = read_checked(path)
    if s.byte("header") != 0:
        raise InputError(path, "header", "not an OptimumLap vehicle file (first byte is not 0)")
    header = [s.string(f"header string {i + 1}") for i in range(OLVEH_HEADER_STRINGS)]
    rec = read_records(s, ())
    rec.update(read_records(s, ()))
    if s.pos != len(s.data):
        raise InputError(path, "records", f"{len(s.data) - s.pos} unexpected bytes after the last record")
    values = {}
    defaulted = []
    for ol, (key, factor) in OLVEH_KEYS.items():
        if ol in ("engineefficiency", "fuelenergydensity") and rec.get(ol, 1.0) <= 0.0:
            defaulted.append(key)  # OptimumLap leaves these 0 when unused: take the default
            continue
        if ol not in rec:
            if BY_NAME[key].default is None:
                raise InputError(path, ol, "record is missing")
            continue
        val = rec[ol]
        values[key] = [x * factor for x in val] if isinstance(val, list) else val * factor
    density = rec.get("fuelenergydensity", 0.0)
    electric_rule = None
    if isinstance(density, (int, float)) and 0.0 < density < OLVEH_BATTERY_MAX_JPKG:
        values["engine.electric"] = 1.0
        eff = values.pop("engine.thermal_efficiency", None)
        if eff is not None:
            values["engine.motor_efficiency"] = eff
        values.pop("engine.fuel_energy_density_Jpkg", None)
        electric_rule = (f"fuelenergydensity = {density:g} J/kg < {OLVEH_BATTERY_MAX_JPKG:g} J/kg: a battery; "
                         "engineefficiency read as engine.motor_efficiency; no battery capacity stored")
    gears = values.get("drivetrain.gear_ratios") or [1.0]
    n_shift = max(len(gears) - 1, 0)
    stored = {k: v for k, v in rec.items() if k not in OLVEH_KEYS}
    stored["defaulted"] = defaulted
    if electric_rule:
        stored["electric_rule"] = electric_rule
    shifts = [rec[f"shiftSpeed{i}to{i + 1}"] for i in range(1, n_shift + 1) if f"shiftSpeed{i}to{i + 1}" in rec]
    if len(shifts) != n_shift and "gearshiftpoints" in rec and len(rec["gearshiftpoints"]) >= n_shift:
        fd, r = values["drivetrain.final_drive_ratio"], values["tyre.radius_m"]
        shifts = [w * r / (g * fd) for w, g in zip(rec["gearshiftpoints"][:n_shift], gears)]
    if len(shifts) == n_shift:
        values["drivetrain.shift_speeds_mps"] = shifts
    if "topSpeed" in rec:
        values["top_speed_mps"] = rec["topSpeed"]
    name = header[4] or Path(path).stem
    check_name(path, "header string 5 (the vehicle's name)", name)
    return _mark_compat_only(Vehicle.from_values(name, values, path, stored), [k.key for k in OVERRIDE_KEYS])
