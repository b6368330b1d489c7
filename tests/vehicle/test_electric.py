"""The electric powertrain: power cap at every node, motor efficiency, battery, regeneration."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import qsslap
from qsslap import InputError, Segment, Track
from qsslap_vehicle import envelope
from qsslap_vehicle.vehicle import read_toml

ROOT = Path(__file__).resolve().parents[2]
EV = ROOT / "vehicles" / "ev_example.toml"


def oval(r=12.0, straight=120.0):
    bend = Segment(math.pi * r, r, 1)
    return Track("oval", True, (Segment(straight), bend, Segment(straight), bend))


@pytest.fixture(scope="module")
def ev():
    return qsslap.load_vehicle(EV)


def test_example_reads_as_electric(ev):
    p = ev.params()
    assert ev["engine.electric"] == 1.0
    assert p.power_limit_W == 80e3 and p.motor_efficiency == 0.92
    assert p.battery_energy_J == pytest.approx(7.0 * 3.6e6)
    assert p.regen_efficiency == 0.6 and p.regen_power_limit_W == 40e3


def test_old_files_stay_combustion():
    p = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml").params()
    assert p.electric == 0.0 and math.isinf(p.power_limit_W) and p.regen_efficiency == 0.0


def test_power_cap_in_the_envelope(ev):
    p = ev.params()
    v = np.linspace(0.5, 45.0, 300)
    wheel = envelope.accel_available_mps2(p, v, 0.0, 0.0) * p.mass_kg + envelope.resistance_N(p, v, 0.0)
    battery = wheel * v / (p.drivetrain_efficiency * p.motor_efficiency)
    assert battery.max() <= 80e3 * (1 + 1e-9)
    assert battery.max() >= 80e3 * (1 - 1e-6)  # the cap binds somewhere


@pytest.mark.parametrize("which", ["acceleration", "lap"])
def test_power_cap_at_every_node(ev, which):
    if which == "acceleration":
        res = qsslap.simulate(ev, Track("75 m", False, (Segment(75.0),)), ds=0.25)
    else:
        res = qsslap.simulate(ev, oval(), ds=0.5)
    battery_W = res.channels["power_W"].to_numpy() / ev["engine.motor_efficiency"]
    assert battery_W.max() <= 80e3 * (1 + 1e-9)
    assert battery_W.max() > 0.95 * 80e3
    assert (res.channels["fuel_rate_kgps"] == 0.0).all()


def test_uncapped_motor_is_faster(ev):
    track = Track("75 m", False, (Segment(75.0),))
    capped = qsslap.simulate(ev, track, ds=0.25)
    free = qsslap.simulate(ev.replace({"engine.power_limit_W": 0.0}), track, ds=0.25)
    assert free.lap_time < capped.lap_time
    assert (free.channels["power_W"] / 0.92).max() > 80e3 * 1.05


def test_battery_energy_and_regen(ev):
    on = qsslap.simulate(ev, oval(), ds=0.5)
    off = qsslap.simulate(ev.replace({"regen.efficiency": 0.0}), oval(), ds=0.5)
    ko, kf = on.kpis, off.kpis
    assert kf["regen_energy_J"] == 0.0
    assert kf["battery_energy_J"] == pytest.approx(kf["energy_J"] / 0.92, rel=1e-12)
    assert kf["battery_energy_J"] > 0.0 and kf["fuel_kg"] == 0.0 and kf["tank_energy_J"] == 0.0
    assert kf["co2_kg"] == pytest.approx(kf["battery_energy_J"] / 3.6e6 * 0.65, rel=1e-12)
    # regeneration: the same lap (it changes no force), less from the battery
    assert on.lap_time == off.lap_time
    assert 0.0 < ko["regen_energy_J"] <= 0.6 * 0.5 * ko["braking_energy_J"] * (1 + 1e-12)
    assert ko["battery_energy_J"] == pytest.approx(ko["battery_out_energy_J"] - ko["regen_energy_J"], rel=1e-12)
    # the regen power cap: at most 40 kW over the braking time
    dt = on.info["dt_s"]
    braking_time = float(np.sum(dt[on.channels["ax_mps2"].to_numpy()[:-1] < 0]))
    assert ko["regen_energy_J"] <= 40e3 * braking_time
    tight = qsslap.simulate(ev.replace({"regen.power_limit_W": 5e3}), oval(), ds=0.5)
    assert tight.kpis["regen_energy_J"] < ko["regen_energy_J"]
    assert ko["battery_used_pct"] == pytest.approx(100 * ko["battery_energy_J"] / (7 * 3.6e6))


def test_energy_balance_closes_for_the_ev(ev):
    k = qsslap.simulate(ev, oval(), ds=0.5).kpis
    rhs = k["drag_energy_J"] + k["rolling_energy_J"] + k["braking_energy_J"]
    assert abs(k["wheel_energy_J"] - rhs) <= 1e-6 * k["wheel_energy_J"]


def test_engine_kind_in_files(tmp_path):
    text = EV.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('kind = "electric"', 'kind = "steam"'))
    with pytest.raises(InputError) as exc:
        read_toml(bad)
    assert exc.value.field == "engine.kind"
    ic = tmp_path / "ic.toml"
    ic.write_text(text.replace('kind = "electric"', 'kind = "ic"'))
    assert read_toml(ic)["engine.electric"] == 0.0
    frac = tmp_path / "frac.toml"
    frac.write_text(text.replace("efficiency = 0.6 ", "efficiency = 1.6 "))
    with pytest.raises(InputError) as exc:
        read_toml(frac)
    assert exc.value.field == "regen.efficiency"


# ----------------------------------------------------------------------------- an EV from .OLVeh

@pytest.mark.requires_shared
def test_optimumlap_ev_file_reads_as_electric():
    """OptimumLap has no electric flag: its EV file stores a battery's 0.72 MJ/kg as the fuel energy
    density and 0.97 as the engine efficiency; read as electric, it reports battery energy, no fuel,
    and the rules' electric CO2 (0.65 kg/kWh)."""
    from qsslap.simulation.events import run_event
    from qsslap_vehicle.vehicle import OLVEH_BATTERY_MAX_JPKG
    from tests.helpers import shared_path

    path = shared_path("reference", "optimumlap", "raw", "FSAE No Aero EV - Emrax - 200V.OLVeh")
    car = qsslap.load_vehicle(path)
    assert car["engine.electric"] == 1.0
    assert car["engine.motor_efficiency"] == pytest.approx(0.97)
    assert car["battery.energy_kWh"] == 0.0  # OptimumLap stores no capacity: not given
    assert "fuelenergydensity" in car.stored["electric_rule"]
    k = run_event("skidpad", car).kpis
    assert k["fuel_kg"] == 0.0 and k["fuel_l"] == 0.0 and k["tank_energy_J"] == 0.0
    assert k["battery_energy_J"] > 0
    assert k["co2_kg"] == pytest.approx(k["battery_energy_J"] / 3.6e6 * 0.65)
    assert "battery_used_pct" not in k
    # the combustion files stay combustion
    for name in ("FSAE No Aero.OLVeh", "FSAE Aero.OLVeh", "2013.OLVeh"):
        ic = qsslap.load_vehicle(shared_path("reference", "optimumlap", "raw", name))
        assert ic["engine.electric"] == 0.0 and "electric_rule" not in ic.stored
        assert ic["engine.fuel_energy_density_Jpkg"] >= OLVEH_BATTERY_MAX_JPKG


def test_over_capacity_ev_warns_dnf(capsys):
    """vehicles/ev_example.toml needs ~109 % of its 7 kWh over the ~22 km endurance: the command says
    the car does not finish, and scores it so."""
    import json

    from qsslap.cli import main

    comp = str(ROOT / "examples" / "competition.toml")
    assert main(["event", "endurance", str(EV), "--competition", comp, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["battery_used_pct"] > 100
    assert "battery_over_capacity" in {w["code"] for w in doc["warnings"]}
    end = doc["points"]["endurance"]
    assert end["finished"] is False and end["time_points"] == 0.0 and 0 < end["laps_points"] < 25
    assert doc["points"]["efficiency"]["points"] == 0.0
    assert "points_at_cap" not in {w["code"] for w in doc["warnings"] if w["subject"] == "endurance"}


def test_an_electric_car_burns_no_fuel_in_either_numerics(ev):
    """Electric cars are reported in battery energy, never as fuel: also with OptimumLap's numerics."""
    for compat in (None, "optimumlap"):
        k = qsslap.simulate(ev, oval(), compat=compat).kpis
        assert k["fuel_kg"] == 0.0 and k["fuel_l"] == 0.0 and k["battery_energy_J"] > 0.0, compat
