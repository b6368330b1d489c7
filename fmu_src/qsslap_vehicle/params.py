"""The vehicle as the physics functions see it: one flat record of SI quantities.

Built from a :class:`~qsslap_vehicle.vehicle.Vehicle` by ``Vehicle.params()``.  A plain
``NamedTuple`` of floats and float arrays, so numba compiles functions that take it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .constants import (
    CO2_GASOLINE_KGPL,
    G_MPS2,  # noqa: F401  (gravity, re-exported for the physics modules)
    GASOLINE_DENSITY_KGPL,
)


class VehicleParams(NamedTuple):
    mass_kg: float
    drag_coefficient: float  #: CD x aero factor
    lift_coefficient: float  #: CL x aero factor (> 0 downforce)
    frontal_area_m2: float
    air_density_kgpm3: float
    tyre_radius_m: float
    rolling_resistance_coefficient: float
    mu_long: float  #: x grip factor
    mu_lat: float  #: x grip factor
    load_sensitivity_long_per_kgf: float  #: x grip factor
    load_sensitivity_lat_per_kgf: float  #: x grip factor
    reference_mass_long_kg: float
    reference_mass_lat_kg: float
    driven_weight_fraction: float
    drivetrain_efficiency: float
    final_drive_ratio: float
    gear_ratios: np.ndarray  #: [-], first gear first
    shift_speeds_mps: np.ndarray  #: up-shift speeds, len(gear_ratios) - 1
    engine_speed_radps: np.ndarray  #: torque-table speeds [rad/s], increasing
    engine_torque_Nm: np.ndarray  #: full-throttle torque x power factor [N.m]
    rev_limit_radps: float
    top_speed_mps: float  #: speed cap of the corner limit
    thermal_efficiency: float
    fuel_energy_density_Jpkg: float
    # energy and electric powertrain (defaults: a combustion car without a power cap)
    fuel_density_kgpl: float = GASOLINE_DENSITY_KGPL
    fuel_co2_kgpl: float = CO2_GASOLINE_KGPL
    electric: float = 0.0  #: 1.0 = electric motor
    power_limit_W: float = np.inf  #: battery (electric) or shaft (ic) power cap; inf = none
    motor_efficiency: float = 1.0  #: battery to motor shaft (electric)
    battery_energy_J: float = 0.0  #: usable battery energy (0 = not given)
    regen_efficiency: float = 0.0  #: driven wheels' braking energy to the battery (0 = off)
    regen_power_limit_W: float = np.inf  #: cap on regenerated power at the battery; inf = none
    # the load-transfer model (defaults: the point mass; :mod:`.loadtransfer`)
    load_transfer: float = 0.0  #: 1.0 = model "load_transfer", 0.0 = the point mass
    wheelbase_m: float = 1.55
    front_weight_fraction: float = 0.5  #: static front axle share w_f
    cg_height_m: float = 0.0
    track_front_m: float = 1.2
    track_rear_m: float = 1.2
    lltd_front: float = 0.5  #: front share of the roll moment
    aero_balance_front: float = 0.5  #: front share of the downforce
    drive_layout: float = 0.0  #: 0 = RWD, 1 = FWD, 2 = AWD
    brake_bias_front: float = 0.0  #: fixed front braking share; 0 = ideal
    ellipse_exponent: float = 2.0
