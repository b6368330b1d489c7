"""The capability contract: everything :func:`qsslap.simulate`, the results, events and sweeps may
ask of a vehicle backend.

A backend is one vehicle (one parameter set) behind the capability queries of
:mod:`qsslap_vehicle.envelope`.  Two implement it: :class:`~.native.NativeVehicle` (the compiled
physics, in process) and :class:`~qsslap.fmu.backend.FMUVehicle` (an FMI 2.0 or 3.0 FMU).  The master knows the
vehicle only through the members of :class:`Backend`; nothing else is probed.

Two kinds of member:

* the **capability functions** ``corner``, ``accel`` and ``decel`` are plain functions of
  ``(p, ...)``, with ``p`` the backend's own handle (``Backend.p``): the pass loops of
  :mod:`.passes` call them once per node, and the native backend compiles them into those loops,
  so they are functions, not bound methods;
* the **array methods** answer many queries at once (numpy arrays of any shape, broadcast
  together; the result has their shape).  They are all required: every backend answers arrays,
  even if only by looping over its scalar queries, so no caller needs a fallback.

Units: SI throughout; curvature signed, left positive [1/m]; grade [rad], uphill positive.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

#: the backend names :func:`qsslap.simulate` dispatches on: "native" runs the compiled passes of
#: :mod:`.native` on ``Backend.p`` (a :class:`~qsslap_vehicle.params.VehicleParams`); any other
#: name runs the same passes as plain Python (:class:`~.python.PythonSolver`) over the
#: capability functions
NATIVE = "native"


@runtime_checkable
class Backend(Protocol):
    """The capability interface of one vehicle (see the module docstring).

    ``isinstance(obj, Backend)`` checks that every member is present (not their signatures).
    """

    #: backend name: "native" (compiled passes over a VehicleParams) or e.g. "fmu" (plain-Python passes)
    backend: str
    #: the handle passed back as the first argument of ``corner``/``accel``/``decel``: the parameter
    #: record (:class:`~qsslap_vehicle.params.VehicleParams`) for "native", the FMU instance for "fmu"
    p: Any
    #: ``corner(p, curvature_1pm, grade_rad) -> v_max [m/s]``: highest steady speed on the
    #: curvature (capped at the top speed)
    corner: Callable[[Any, float, float], float]
    #: ``accel(p, v_mps, curvature_1pm, grade_rad) -> a [m/s^2]``: full-throttle acceleration
    #: within the friction ellipse (may be < 0 where resistance wins)
    accel: Callable[[Any, float, float, float], float]
    #: ``decel(p, v_mps, curvature_1pm, grade_rad) -> d [m/s^2]``: full-braking deceleration, > 0
    decel: Callable[[Any, float, float, float], float]
    #: vehicle mass with driver and fuel [kg]
    mass_kg: float
    #: drivetrain efficiency, engine to wheels [1]
    efficiency: float
    #: fuel lower heating value [J/kg]
    fuel_energy_density_Jpkg: float
    #: engine thermal efficiency, fuel energy to work [1]
    thermal_efficiency: float
    #: number of gears in use
    n_gears: int

    def corner_many(self, kappa: np.ndarray, grade: np.ndarray) -> np.ndarray:
        """Corner speed limit [m/s] at every (curvature [1/m], grade [rad])."""

    def accel_many(self, v: np.ndarray, kappa: np.ndarray, grade: np.ndarray) -> np.ndarray:
        """Full-throttle acceleration [m/s^2] at every (speed [m/s], curvature [1/m], grade [rad])."""

    def decel_many(self, v: np.ndarray, kappa: np.ndarray, grade: np.ndarray) -> np.ndarray:
        """Full-braking deceleration [m/s^2], positive, at every (speed, curvature, grade)."""

    def operating_points(self, v: np.ndarray, kappa: np.ndarray, grade: np.ndarray,
                         ax: np.ndarray) -> tuple[np.ndarray, ...]:
        """The operating point at every (speed [m/s], curvature [1/m], grade [rad], demanded
        acceleration [m/s^2]), as ``envelope.operating_point``: (gear (1 = first), engine speed
        [rad/s], torque delivered [N.m], power delivered [W], fuel rate [kg/s], throttle [0..1],
        brake [0..1], traction limited (1.0/0.0), grip used [1])."""

    def forces(self, v: np.ndarray, grade: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(aerodynamic drag [N], downforce [N], total normal load [N]) at speeds [m/s] on grades [rad]."""

    def resistance(self, v: np.ndarray, grade: np.ndarray) -> np.ndarray:
        """Drag + rolling resistance + grade force [N] at speeds [m/s] on grades [rad]."""


#: every member of the contract, in the order of :class:`Backend`: its attributes, then its methods
MEMBERS = tuple(Backend.__annotations__) + tuple(
    name for name, value in vars(Backend).items() if callable(value) and not name.startswith("_"))


def missing_members(obj) -> list[str]:
    """The members of :class:`Backend` that ``obj`` lacks (empty: it implements the contract)."""
    return [name for name in MEMBERS if not hasattr(obj, name)]


def check_backend(caps, argument="caps") -> Backend:
    """``caps`` if it implements :class:`Backend`, else an ArgumentTypeError naming what is missing."""
    missing = missing_members(caps)
    if missing:
        from qsslap_vehicle.errors import ArgumentTypeError

        raise ArgumentTypeError(argument, f"{type(caps).__name__} is not a qsslap backend: it lacks "
                                          f"{', '.join(missing)} (see qsslap.solver.contract.Backend)")
    return caps
