"""Every name the co-simulation depends on, in one place.

The vehicle FMU's variables are read from its interface table (:mod:`qsslap_vehicle.interface`: the names the
slave registers), not copied: a change there is a change here.  The driver's are those its slave
(``fmu_src/QSSDriver.py``) registers; the instances, the closed loop's connections and the logged channels are
the co-simulation's own.
"""

from __future__ import annotations

from qsslap_vehicle import interface as vehicle_fmu

CAR = "car"  #: instance name of the vehicle FMU in the SSP and the engines
DRIVER = "driver"  #: instance name of the driver FMU

DRIVER_MODEL = "QSSDriver"  #: the driver FMU's model identifier (the vehicle's: qsslap.fmu.build.MODEL_IDENTIFIER)

#: vehicle FMU variables (its interface table's); CAR_GRADE, the time-domain grade input: only in a vehicle FMU
#: that has it (connected when present)
CAR_THROTTLE, CAR_BRAKE, CAR_CURVATURE, CAR_GRADE = vehicle_fmu.DRIVE_INPUTS
CAR_S, CAR_V, CAR_GEAR = vehicle_fmu.STATE_S, vehicle_fmu.STATE_V, vehicle_fmu.STATE_GEAR
CAR_V_START = vehicle_fmu.V_START
CAR_TIME_DOMAIN = vehicle_fmu.TIME_DOMAIN
CAR_MAX_SUBSTEP = "max_substep_s"  #: the time domain's longest Runge-Kutta sub-step (a setting)
#: the time-domain grip use output: sqrt((Fx/Fx_max)^2 + (ay/ay_max)^2) at the car's speed with its inputs as set
CAR_GRIP_USED = vehicle_fmu.TD_GRIP_USED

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
