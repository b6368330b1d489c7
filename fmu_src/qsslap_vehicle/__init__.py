"""qsslap_vehicle: the quasi-steady-state point-mass vehicle of qsslap.

The physics lives here once: :mod:`.aero`, :mod:`.tyre`, :mod:`.powertrain` and
:mod:`.envelope` (the capability interface the master queries), over the flat SI record
:class:`.params.VehicleParams`.  :mod:`.vehicle` holds the vehicle data class and the readers
of vehicle files (qsslap TOML and OptimumLap ``.OLVeh``).  The same source runs natively
(numba-compiled) and inside the FMU (plain Python).

This ``__init__`` imports nothing, so that helpers such as :mod:`.dotnet` can be used without
loading the physics.
"""
