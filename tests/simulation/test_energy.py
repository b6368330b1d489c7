"""Energy from the power actually delivered: the balance of a closed lap, fuel, CO2."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import qsslap
from qsslap import Segment, Track
from qsslap_vehicle.envelope import resistance_N

ROOT = Path(__file__).resolve().parents[2]


def oval(r=12.0, straight=80.0):
    """A closed flat track with braking: two straights and two hairpins."""
    bend = Segment(math.pi * r, r, 1)
    return Track("oval", True, (Segment(straight), bend, Segment(straight), bend))


@pytest.fixture(scope="module")
def rs8():
    return qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")


@pytest.fixture(scope="module")
def lap(rs8):
    return qsslap.simulate(rs8, oval(), ds=0.5)


def test_closed_lap_energy_balance(lap):
    k = lap.kpis
    v = lap.channels["v_mps"].to_numpy()
    assert v[-1] == pytest.approx(v[0], rel=1e-12)  # periodic: no kinetic energy left over
    assert k["braking_energy_J"] > 0.1 * k["wheel_energy_J"]  # the lap brakes: the balance is not trivial
    assert k["grade_energy_J"] == 0.0
    lhs = k["wheel_energy_J"]
    rhs = k["drag_energy_J"] + k["rolling_energy_J"] + k["braking_energy_J"]
    assert abs(lhs - rhs) <= 1e-6 * lhs


def test_wheel_energy_from_the_channels(lap, rs8):
    """Wheel work of every step, rebuilt from the channels: m a ds + resistance(mean speed) ds."""
    ch = lap.channels
    p = rs8.without_overrides().params()
    v, s, ax = ch["v_mps"].to_numpy(), ch["s_m"].to_numpy(), ch["ax_mps2"].to_numpy()
    h = np.diff(s)
    work = p.mass_kg * ax[:-1] * h + resistance_N(p, 0.5 * (v[1:] + v[:-1]), 0.0) * h
    assert lap.kpis["wheel_energy_J"] == pytest.approx(np.sum(np.maximum(work, 0.0)), rel=1e-9)
    assert lap.kpis["braking_energy_J"] == pytest.approx(np.sum(np.maximum(-work, 0.0)), rel=1e-9)
    # kinetic energy over the lap: sum of m a ds is zero
    assert abs(np.sum(p.mass_kg * ax[:-1] * h)) <= 1e-9 * lap.kpis["wheel_energy_J"]


def test_fuel_and_co2_chain(lap, rs8):
    k = lap.kpis
    v = rs8.values
    assert k["energy_J"] == pytest.approx(k["wheel_energy_J"] / v["drivetrain.efficiency"], rel=1e-12)
    assert k["tank_energy_J"] == pytest.approx(k["energy_J"] / v["engine.thermal_efficiency"], rel=1e-12)
    assert k["fuel_kg"] == pytest.approx(k["tank_energy_J"] / v["engine.fuel_energy_density_Jpkg"], rel=1e-12)
    assert k["fuel_l"] == pytest.approx(k["fuel_kg"] / v["engine.fuel_density_kgpl"], rel=1e-12)
    assert k["co2_kg"] == pytest.approx(k["fuel_l"] * v["engine.fuel_co2_kgpl"], rel=1e-12)
    assert k["battery_energy_J"] == 0.0 and k["regen_energy_J"] == 0.0


def test_ethanol_co2(rs8):
    car = rs8.replace({"engine.fuel_density_kgpl": 0.789, "engine.fuel_co2_kgpl": 1.51})
    res = qsslap.simulate(car, oval(), ds=1.0)
    assert res.kpis["co2_kg"] == pytest.approx(res.kpis["fuel_kg"] / 0.789 * 1.51, rel=1e-12)


def test_no_negative_energy(lap):
    ch = lap.channels
    assert (ch["power_W"] >= 0).all() and (ch["fuel_rate_kgps"] >= 0).all() and (ch["torque_Nm"] >= 0).all()
    for key in ("energy_J", "wheel_energy_J", "braking_energy_J", "tank_energy_J", "fuel_kg", "co2_kg"):
        assert lap.kpis[key] >= 0.0, key


def test_endurance_totals_add_the_laps(rs8):
    from qsslap.analysis.points import endurance_totals
    from qsslap.simulation.events import run_event

    ev = run_event("endurance", rs8, oval(), ds=1.0, laps=3)
    tot = endurance_totals(ev)
    first, fly = ev.runs["first_lap"].kpis, ev.runs["lap"].kpis
    assert tot["co2_kg"] == pytest.approx(first["co2_kg"] + 2 * fly["co2_kg"], rel=1e-12)
    assert tot["fuel_kg"] == pytest.approx(ev.kpis["fuel_kg"], rel=1e-12)
    assert tot["energy_J"] == pytest.approx(ev.kpis["energy_J"], rel=1e-12)


def test_optimumlap_energy_definition_kept(rs8):
    """compat='optimumlap' keeps OptimumLap's own energy: (m a + drag) ds over accelerating nodes / eta."""
    res = qsslap.simulate(rs8, oval(), compat="optimumlap")
    ch = res.channels
    ax, drag = ch["ax_mps2"].to_numpy(), ch["drag_N"].to_numpy()
    h = np.diff(ch["s_m"].to_numpy())
    spent = np.sum(np.where(ax[1:] > 0, rs8["mass_kg"] * ax[1:] + drag[1:], 0.0) * h) / rs8["drivetrain.efficiency"]
    assert res.kpis["energy_J"] == pytest.approx(spent, rel=1e-12)
