"""The canonical vehicle parameters: one table, used by the file readers, the FMU, sweeps and docs.

Every key is the name a vehicle file uses (``section.key`` in TOML), the name of the FMU
parameter (arrays as ``key[1]``, ``key[2]`` ...) and the name a sweep varies.  The unit is
part of the key wherever the quantity has one; display units in file keys (``_rpm``) are
converted to SI (rad/s) when the file is read.
"""

from __future__ import annotations

from typing import NamedTuple

from .constants import CO2_GASOLINE_KGPL, GASOLINE_DENSITY_KGPL


class Key(NamedTuple):
    key: str  #: canonical name
    unit: str  #: unit of the value as written in the file ("1" = dimensionless)
    kind: str  #: "scalar" or "array"
    default: float | None  #: None = required
    low: float | None  #: smallest allowed value (inclusive unless strict)
    strict: bool  #: True: value must be > low
    description: str
    high: float | None = None  #: largest allowed value (inclusive): a hard limit, like low
    typical: tuple[float, float] | None = None  #: validated range: values outside it are allowed, with a warning
    #: smallest magnitude the numerics take (a hard limit above ``low``: a value > low below it is refused,
    #: with ``reason``); the FMU's ``min`` stays ``low``
    floor: float | None = None
    reason: str = ""  #: why ``floor`` (and ``high`` where it is tighter than physics needs) is where it is
    #: the vehicle model the key applies to: "" = every model, else :data:`POINT_MASS` or :data:`LOAD_TRANSFER`
    #: (a key of another model than the car's is refused unless it holds its default)
    model: str = ""


def _k(key, unit, default, low, strict, description, kind="scalar", high=None, typical=None, floor=None, reason="",
       model=""):
    return Key(key, unit, kind, default, low, strict, description, high, typical, floor, reason, model)


#: the vehicle models (the ``model`` key): its canonical value is the index in this tuple
POINT_MASS, LOAD_TRANSFER = "point_mass", "load_transfer"
MODELS = (POINT_MASS, LOAD_TRANSFER)
#: ``drivetrain.layout``: the driven axle(s); its canonical value is the index in this tuple
LAYOUTS = ("RWD", "FWD", "AWD")
#: keys whose file value is a name (a string) and whose canonical value is the name's index
CHOICES: dict[str, tuple[str, ...]] = {"model": MODELS, "drivetrain.layout": LAYOUTS}


KEYS: tuple[Key, ...] = (
    _k("model", "1", 0.0, 0.0, False,
       'vehicle model: 0 = point mass (OptimumLap\'s), 1 = load transfer (axle and wheel loads; a file writes '
       'model = "point_mass" | "load_transfer")', high=1.0),
    _k("mass_kg", "kg", None, 0.0, True, "vehicle mass with driver and fuel", high=10000.0, typical=(150.0, 450.0),
       floor=1.0, reason="the accelerations are F / m: 1e-300 kg covered 1.5e292 m in 6 s"),
    _k("aero.drag_coefficient", "1", None, 0.0, False, "drag coefficient CD (on aero.frontal_area_m2)",
       high=10.0, typical=(0.3, 2.5)),
    _k("aero.lift_coefficient", "1", 0.0, -20.0, False,
       "downforce coefficient CL (> 0 pushes the car down; OptimumLap's 'Downforce Coefficient')",
       high=20.0, typical=(-0.5, 6.0)),
    _k("aero.frontal_area_m2", "m2", None, 0.0, True, "frontal area A for drag and downforce",
       high=20.0, typical=(0.5, 2.0)),
    _k("aero.air_density_kgpm3", "kg/m3", 1.225, 0.0, True, "air density rho", high=5.0, typical=(0.9, 1.4)),
    _k("tyre.radius_m", "m", None, 0.0, True, "tyre rolling (dynamic) radius of the driven wheels",
       high=5.0, typical=(0.15, 0.35),
       floor=0.01, reason="the engine speed is v G / r"),
    _k("tyre.rolling_resistance_coefficient", "1", 0.0, 0.0, False,
       "rolling resistance coefficient Crr; Frr = Crr * normal load (downforce included)",
       high=1.0, typical=(0.0, 0.05)),
    _k("tyre.mu_long", "1", None, 0.0, True, "longitudinal friction coefficient at the reference mass",
       high=10.0, typical=(0.8, 2.5),
       floor=0.01, reason="without grip the car neither drives nor brakes"),
    _k("tyre.mu_lat", "1", None, 0.0, True, "lateral friction coefficient at the reference mass",
       high=10.0, typical=(0.8, 2.5),
       floor=0.01, reason="the corner speeds sqrt(mu g / kappa) tend to 0"),
    _k("tyre.load_sensitivity_long_per_kgf", "1/kgf", 0.0, -1.0, False,
       "drop of mu_long per kgf of load per wheel above the reference (0 = off)", high=1.0, typical=(0.0, 0.02)),
    _k("tyre.load_sensitivity_lat_per_kgf", "1/kgf", 0.0, -1.0, False,
       "drop of mu_lat per kgf of load per wheel above the reference (0 = off)", high=1.0, typical=(0.0, 0.02)),
    _k("tyre.reference_mass_long_kg", "kg", 0.0, 0.0, False,
       "reference mass for the longitudinal load sensitivity (OptimumLap 'Mass Longitudinal Friction')",
       high=10000.0, typical=(0.0, 450.0)),
    _k("tyre.reference_mass_lat_kg", "kg", 0.0, 0.0, False,
       "reference mass for the lateral load sensitivity (OptimumLap 'Mass Lateral Friction')",
       high=10000.0, typical=(0.0, 450.0)),
    _k("drivetrain.driven_weight_fraction", "1", 0.5, 0.0, True,
       "share of the normal load on the driven wheels (OptimumLap 'Percent Weight on Driven Wheel'; point mass only: "
       "the load-transfer model drives the axles of drivetrain.layout)",
       high=1.0, typical=(0.3, 1.0), model=POINT_MASS),
    _k("drivetrain.efficiency", "1", None, 0.0, True, "drivetrain efficiency, engine to wheels",
       high=1.0, typical=(0.7, 1.0)),
    _k("drivetrain.final_drive_ratio", "1", None, 0.0, True, "final drive ratio", high=100.0, typical=(1.0, 15.0),
       floor=0.01, reason="the top speed is rev limit x r / (gear x final drive)"),
    _k("drivetrain.gear_ratios", "1", None, 0.0, True, "gear ratios, first gear first", kind="array",
       high=100.0, typical=(0.5, 5.0)),
    _k("engine.speed_rpm", "rpm", None, 0.0, False,
       "engine speeds of the torque table, strictly increasing", kind="array", high=100000.0, typical=(0.0, 25000.0)),
    _k("engine.torque_Nm", "N.m", None, 0.0, False,
       "full-throttle engine torque at engine.speed_rpm (linear in between, held outside)", kind="array",
       high=100000.0, typical=(0.0, 500.0)),
    _k("engine.rev_limit_rpm", "rpm", None, 0.0, True, "rev limit", high=100000.0, typical=(3000.0, 25000.0),
       floor=500.0, reason="at 1 rpm the top speed is mm/s and the acceleration run takes hours"),
    _k("engine.thermal_efficiency", "1", 0.3, 0.0, True, "engine thermal efficiency (fuel energy to work)",
       high=1.0, typical=(0.15, 0.5),
       floor=0.01, reason="the fuel is the energy / efficiency"),
    _k("engine.fuel_energy_density_Jpkg", "J/kg", 47.2e6, 0.0, True, "fuel lower heating value",
       high=200000000.0, typical=(20000000.0, 50000000.0),
       floor=1000.0, reason="the fuel is the energy / heating value"),
    _k("engine.fuel_density_kgpl", "kg/l", GASOLINE_DENSITY_KGPL, 0.0, True,
       "fuel density (gasoline 0.745; ethanol E100 0.789), for the fuel volume and CO2", high=2.0, typical=(0.6, 0.9),
       floor=0.1, reason="the litres are kg / density"),
    _k("engine.fuel_co2_kgpl", "kg/l", CO2_GASOLINE_KGPL, 0.0, False,
       "CO2 per litre of fuel (FSAE D.13: gasoline 2.31, E85 1.65; E100 1.51)", high=10.0, typical=(1.0, 3.5)),
    _k("engine.electric", "1", 0.0, 0.0, False,
       "0 = combustion engine, 1 = electric motor (a file writes engine.kind = \"ic\" | \"electric\")", high=1.0),
    _k("engine.power_limit_W", "W", 0.0, 0.0, False,
       "power cap at every node (0 = none): electric: power drawn from the battery (FSAE EV 80 kW); "
       "ic: engine shaft power", high=10000000.0, typical=(0.0, 200000.0)),
    _k("engine.motor_efficiency", "1", 0.9, 0.0, True,
       "electric: motor and inverter efficiency, battery to motor shaft (unused for ic)", high=1.0, typical=(0.7, 1.0),
       floor=0.01, reason="the battery energy is the shaft energy / efficiency"),
    _k("battery.energy_kWh", "kWh", 0.0, 0.0, False, "electric: usable battery energy (0 = not given)",
       high=10000.0, typical=(0.0, 20.0)),
    _k("regen.efficiency", "1", 0.0, 0.0, False,
       "electric: share of the driven wheels' braking energy that reaches the battery (0 = no regeneration)",
       high=1.0, typical=(0.0, 0.9)),
    _k("regen.power_limit_W", "W", 0.0, 0.0, False, "electric: cap on the regenerated power at the battery (0 = none)",
       high=10000000.0, typical=(0.0, 200000.0)),
    # -- the load-transfer model (model = "load_transfer"; refused on a point mass unless at the default)
    _k("chassis.wheelbase_m", "m", 1.55, 0.0, True, "wheelbase l (front to rear axle)", high=10.0,
       typical=(1.5, 3.2), floor=0.1, reason="the longitudinal load transfer is m a_x h / l", model=LOAD_TRANSFER),
    _k("chassis.front_weight_fraction", "1", 0.5, 0.0, True,
       "static share of the weight on the front axle w_f (= CG to rear axle / wheelbase)", high=1.0,
       typical=(0.35, 0.6), model=LOAD_TRANSFER),
    _k("chassis.cg_height_m", "m", 0.0, 0.0, False, "height h of the centre of gravity above the ground", high=5.0,
       typical=(0.2, 0.45), model=LOAD_TRANSFER),
    _k("chassis.track_front_m", "m", 1.2, 0.0, True, "front track t_f (wheel centre to wheel centre)", high=5.0,
       typical=(1.0, 1.7), floor=0.1, reason="the lateral load transfer is lltd m a_y h / t", model=LOAD_TRANSFER),
    _k("chassis.track_rear_m", "m", 1.2, 0.0, True, "rear track t_r", high=5.0, typical=(1.0, 1.7), floor=0.1,
       reason="the lateral load transfer is (1 - lltd) m a_y h / t", model=LOAD_TRANSFER),
    _k("chassis.lltd_front", "1", 0.5, 0.0, False,
       "front share of the roll moment m a_y h (folds roll stiffness and roll centres): the front axle's wheel "
       "loads move by lltd m a_y h / t_f; default: chassis.front_weight_fraction", high=1.0, typical=(0.3, 0.7),
       model=LOAD_TRANSFER),
    _k("aero.balance_front", "1", 0.5, -1.0, False, "front axle's share of the downforce", high=2.0,
       typical=(0.3, 0.7), model=LOAD_TRANSFER),
    _k("drivetrain.layout", "1", 0.0, 0.0, False,
       'driven axle(s): 0 = rear, 1 = front, 2 = both, each up to its grip (a file writes "RWD" | "FWD" | "AWD")',
       high=2.0, model=LOAD_TRANSFER),
    _k("brakes.bias_front", "1", 0.0, 0.0, False,
       "fixed front share of the braking force (0 = ideal distribution: each axle up to its grip)", high=1.0,
       typical=(0.5, 0.8), model=LOAD_TRANSFER),
    _k("tyre.ellipse_exponent", "1", 2.0, 0.0, True,
       "exponent n of each axle's friction ellipse: F_x = F_x,max (1 - (F_y / F_y,max)^n)^(1/n)", high=10.0,
       typical=(1.5, 2.5), floor=1.0, reason="below 1 the friction ellipse is not convex", model=LOAD_TRANSFER),
    _k("scaling.power_factor", "1", 1.0, 0.0, True, "multiplies engine torque", high=100.0, typical=(0.5, 2.0)),
    _k("scaling.aero_factor", "1", 1.0, 0.0, False, "multiplies drag and downforce coefficients",
       high=100.0, typical=(0.5, 2.0)),
    _k("scaling.grip_factor", "1", 1.0, 0.0, True, "multiplies both friction coefficients",
       high=100.0, typical=(0.5, 2.0)),
)

#: optional overrides that OptimumLap stores in its files (used by compat="optimumlap")
OVERRIDE_KEYS: tuple[Key, ...] = (
    _k("drivetrain.shift_speeds_mps", "m/s", None, 0.0, True,
       "up-shift speeds 1->2, 2->3, ... (default: tractive-force crossover, computed)", kind="array",
       high=200.0, typical=(1.0, 60.0)),
    _k("top_speed_mps", "m/s", None, 0.0, True,
       "speed cap (default: rev-limited speed in top gear, computed)", high=200.0, typical=(10.0, 60.0)),
)

BY_NAME: dict[str, Key] = {k.key: k for k in KEYS + OVERRIDE_KEYS}
#: the load-transfer keys a vehicle file with model = "load_transfer" must give (the geometry)
LOAD_TRANSFER_REQUIRED = ("chassis.wheelbase_m", "chassis.front_weight_fraction", "chassis.cg_height_m",
                          "chassis.track_front_m", "chassis.track_rear_m")
SCALAR_KEYS = tuple(k.key for k in KEYS if k.kind == "scalar")
ARRAY_KEYS = tuple(k.key for k in KEYS if k.kind == "array")


def check_value(key: str, value: float) -> str | None:
    """What is wrong with ``value`` for ``key`` (an array key: one entry) against its hard limits, or None.

    The problem reads like the readers' messages: ``must be > 0, got -5``.
    """
    spec = BY_NAME[key]
    if value != value or value in (float("inf"), float("-inf")):
        return f"must be a finite number, got {value}"
    if spec.low is not None:
        if spec.strict and value <= spec.low:
            return f"must be > {spec.low:g}, got {value:g}"
        if not spec.strict and value < spec.low:
            return f"must be >= {spec.low:g}, got {value:g}"
    if spec.floor is not None and value < spec.floor:
        return f"must be >= {spec.floor:g} ({spec.reason}), got {value:g}"
    if spec.high is not None and value > spec.high:
        return f"must be <= {spec.high:g}, got {value:g}"
    return None


def check_typical(key: str, value: float) -> str | None:
    """A warning where ``value`` lies outside the validated (typical) range of ``key``, else None (also for a
    key of one vehicle model at its default: the other model's car holds it unused, ``brakes.bias_front`` 0 is
    the ideal distribution)."""
    spec = BY_NAME[key]
    if spec.typical is None or (spec.model and value == spec.default):
        return None
    lo, hi = spec.typical
    if lo <= value <= hi:
        return None
    return f"{value:g} is outside the validated range {lo:g} .. {hi:g} {spec.unit}".rstrip()
