"""The vehicle as the physics functions see it: one flat record of SI quantities.

Built from a :class:`~qsslap_vehicle.vehicle.Vehicle` by ``Vehicle.params()``.  A plain
``NamedTuple`` of floats and float arrays, so numba compiles functions that take it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

G_MPS2 = 9.81  #: gravity [m/s^2], as OptimumLap uses it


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
