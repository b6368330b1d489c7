"""Every canonical vehicle key set to another valid value moves some KPI, or the reader refuses it (a key of
the other vehicle model is refused unless that model is chosen).

:data:`INERT` names the keys that are accepted and move nothing on a car, each with why; the test holds them to
it (a key that starts to act, or becomes refused, must leave the list)."""

from __future__ import annotations

import math

import pytest

import qsslap
from qsslap.model.vehicle_kpis import vehicle_kpis
from qsslap.simulation.events import run_event
from qsslap_vehicle.errors import InputError
from qsslap_vehicle.schema import CHOICES, KEYS
from tests.helpers import ROOT

pytestmark = pytest.mark.integration  # ~130 cars x three events: minutes

CARS = {"point mass": "rs8.toml", "load transfer": "rs8_load_transfer.toml", "electric": "ev_example.toml"}
EVENTS = ("acceleration", "skidpad", "autocross")
_ELECTRIC_ONLY = ("engine.motor_efficiency", "battery.energy_kWh", "regen.efficiency", "regen.power_limit_W")
_FUEL = ("engine.thermal_efficiency", "engine.fuel_energy_density_Jpkg", "engine.fuel_density_kgpl",
         "engine.fuel_co2_kgpl")
#: (car, key) -> why it is accepted and moves nothing (not refused: a gap left for the next round)
INERT = {
    **{("point mass", k): "electric-only key on a combustion car" for k in _ELECTRIC_ONLY},
    **{("load transfer", k): "electric-only key on a combustion car" for k in _ELECTRIC_ONLY},
    **{("electric", k): "fuel key on an electric car" for k in _FUEL},
    ("electric", "tyre.reference_mass_long_kg"): "the reference mass of a load sensitivity of 0",
    ("electric", "tyre.reference_mass_lat_kg"): "the reference mass of a load sensitivity of 0",
    ("electric", "engine.torque_Nm"): "more torque under the 80 kW power cap, which binds wherever the tyres do not",
    ("electric", "scaling.power_factor"): "more torque under the 80 kW power cap (binds wherever the tyres do not)",
}


def _changed(key, val):
    """Another valid value of ``key`` (``val`` its current value)."""
    spec = next(k for k in KEYS if k.key == key)
    if key in CHOICES:
        return float((int(val) + 1) % len(CHOICES[key]))
    if key == "engine.electric":
        return 1.0 - val
    if isinstance(val, tuple):
        factor = {"engine.torque_Nm": 1.1, "engine.speed_rpm": 0.9}.get(key, 1.05)
        return tuple(x * factor for x in val)
    if key == "model":  # to the load-transfer model with a CG height (with h = 0 it is the point mass, by design)
        return val
    if key == "scaling.power_factor":
        return 1.1
    if not val:  # a value inside the validated range, near its low end (a power cap that binds)
        lo, hi = spec.typical or (0.0, 1.0)
        return lo + 0.05 * (hi - lo)
    return val * 0.9


def _figures(car):
    out = {}
    for e in EVENTS:
        out.update({f"{e}:{k}": v for k, v in run_event(e, car).kpis.items()})
    out.update({f"vehicle:{k}": v for k, v in vehicle_kpis(car).items()})
    return out


def _moved(a, b):
    for k, x in a.items():
        y = b.get(k)
        if isinstance(x, (list, tuple)) or isinstance(y, (list, tuple)):
            if list(x or ()) != list(y or ()):
                return True
            continue
        if x is None or y is None:
            if x is not y:
                return True
            continue
        if isinstance(x, float) and math.isnan(x) and isinstance(y, float) and math.isnan(y):
            continue
        if x != y:
            return True
    return False


@pytest.fixture(scope="module", params=list(CARS))
def base(request):
    car = qsslap.load_vehicle(ROOT / "vehicles" / CARS[request.param])
    return request.param, car, _figures(car)


@pytest.mark.parametrize("key", [k.key for k in KEYS])
def test_every_key_moves_a_kpi_or_is_refused(base, key):
    name, car, before = base
    value = _changed(key, car[key])
    changes = {key: value}
    if key == "model":
        changes = {"model": 1.0 - car["model"], "chassis.cg_height_m": 0.0 if car["model"] else 0.3}
    try:
        changed = car.replace(changes)
    except InputError:
        return  # refused (a key of the other model, ...)
    moved = _moved(before, _figures(changed))
    if (name, key) in INERT:
        assert not moved, f"{key} now moves a KPI on the {name} car: take it off INERT"
    else:
        assert moved, f"{key} = {value} is accepted but moves no KPI on the {name} car"
