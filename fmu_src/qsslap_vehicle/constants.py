"""Physical constants and the rules' factors, once, each with its source.

The physics and the master read them from here (the FMU too: this module is part of the package it bundles);
unit factors are in :mod:`.units`.  Two gravities, each for its purpose:

* :data:`G_MPS2`, 9.81 m/s^2: gravity as OptimumLap uses it, in the model (weight, grade force, the
  kilogram-force of the load sensitivity) and for "g" wherever qsslap shows an acceleration in g;
* :data:`STANDARD_GRAVITY_MPS2`, 9.80665 m/s^2: the standard gravity an accelerometer's "g" is, for a sensor log
  that records accelerations in g (``qsslap.io.importers.log``).
"""

from __future__ import annotations

#: gravity [m/s^2] as OptimumLap 1.0.5 uses it (its vehicle model and its "g"; the seed paper, SAE 2016-36-0164,
#: reproduces OptimumLap with it): the model's weight m g, grade force and kilogram-force, and the display "g"
G_MPS2 = 9.81
#: standard gravity [m/s^2] (3rd CGPM 1901; ISO 80000-3): what 1 g of an accelerometer log is
STANDARD_GRAVITY_MPS2 = 9.80665

#: kg CO2 per kWh of electric energy taken from the battery (FSAE Rules 2024 D.13.4.a)
CO2_ELECTRIC_KGPKWH = 0.65
#: kg CO2 per litre of gasoline (FSAE Rules 2024 D.13.4.a); qsslap's default ``engine.fuel_co2_kgpl``
CO2_GASOLINE_KGPL = 2.31
#: kg CO2 per litre of E85 (FSAE Rules 2024 D.13.4.a)
CO2_E85_KGPL = 1.65
#: density of gasoline [kg/l], within EN 228's 0.720-0.775 kg/l at 15 degC; qsslap's default
#: ``engine.fuel_density_kgpl``
GASOLINE_DENSITY_KGPL = 0.745
