"""Every name the co-simulation depends on, in one place.

The vehicle FMU's time-domain interface (``fmu_src/QSSVehicle.py``) and the driver's
(``fmu_src/QSSDriver.py``).  When the vehicle's interface changes (a ``grade_rad``
time-domain input, ``td.*`` outputs such as ``td.grip_used``), this module is the one place
to adapt.
"""

from __future__ import annotations

CAR = "car"  #: instance name of the vehicle FMU in the SSP and the engines
DRIVER = "driver"  #: instance name of the driver FMU

CAR_MODEL = "QSSVehicle"
DRIVER_MODEL = "QSSDriver"

#: vehicle FMU variables
CAR_THROTTLE, CAR_BRAKE, CAR_CURVATURE = "throttle", "brake", "curvature_1pm"
CAR_GRADE = "grade_rad"  #: time-domain grade input: only in a vehicle FMU that has it (connected when present)
CAR_S, CAR_V = "s_m", "v_mps"
CAR_GEAR = "gear"
CAR_V_START = "v_start_mps"
CAR_TIME_DOMAIN = "time_domain"
#: the time-domain grip use output: sqrt((Fx/Fx_max)^2 + (ay/ay_max)^2) at the car's speed with its inputs as set
CAR_GRIP_USED = "td.grip_used"

#: driver FMU variables
DRV_S, DRV_V = "s_m", "v_mps"
DRV_THROTTLE, DRV_BRAKE, DRV_CURVATURE, DRV_GRADE = "throttle", "brake", "curvature_1pm", "grade_rad"
DRV_TARGET, DRV_ERROR = "v_target_mps", "speed_error_mps"

#: (from instance, from variable, to instance, to variable): the closed loop
CONNECTIONS = (
    (DRIVER, DRV_THROTTLE, CAR, CAR_THROTTLE),
    (DRIVER, DRV_BRAKE, CAR, CAR_BRAKE),
    (DRIVER, DRV_CURVATURE, CAR, CAR_CURVATURE),
    (CAR, CAR_S, DRIVER, DRV_S),
    (CAR, CAR_V, DRIVER, DRV_V),
)
#: connected only when the vehicle FMU has the input
OPTIONAL_CONNECTIONS = ((DRIVER, DRV_GRADE, CAR, CAR_GRADE),)

#: the channels every engine logs: (instance, variable, channel name)
LOGGED = (
    (CAR, CAR_S, "s_m"),
    (CAR, CAR_V, "v_mps"),
    (DRIVER, DRV_THROTTLE, "throttle"),
    (DRIVER, DRV_BRAKE, "brake"),
    (DRIVER, DRV_CURVATURE, "curvature_1pm"),
    (DRIVER, DRV_TARGET, "v_target_mps"),
    (CAR, CAR_GRIP_USED, "grip_used"),
)
