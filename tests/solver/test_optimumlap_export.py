"""qsslap against OptimumLap 1.0.5's own CSV export (FSAE No Aero on FSAE Endurance Nebraska 2012).

The reference numbers are read from the export itself (../shared), never from qsslap.
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import pytest

import qsslap
from tests.helpers import shared_path


def read_export():
    text = shared_path("reference", "optimumlap", "exports", "endurance-ic-FsaeNoAero.csv").read_text()
    lines = text.splitlines()
    kpis = {}
    section = None
    for line in lines:
        if line.startswith("["):
            section = line
            continue
        if section == "[KPI Values]" and "," in line:
            key, val = line.split(",")[:2]
            kpis[key] = float(val)
    i = lines.index("[Simulation Results]")
    nodes = pd.read_csv(io.StringIO("\n".join([lines[i + 1]] + lines[i + 4:])))
    return kpis, nodes


@pytest.fixture(scope="module")
def compat_run():
    veh = qsslap.load_vehicle(shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh"))
    track = qsslap.load_track(shared_path("reference", "optimumlap", "raw", "FSAE Endurance Nebraska 2012.OLTra"))
    return veh, track, qsslap.simulate(veh, track, ds=0.25, compat="optimumlap")


def test_nodes_speed_and_lap_time(compat_run):
    _, _, res = compat_run
    kpis, nodes = read_export()
    ch = res.channels
    assert len(ch) == len(nodes)
    np.testing.assert_array_equal(ch["s_m"].to_numpy(), nodes["elapsedDistance"].to_numpy())
    assert np.max(np.abs(ch["v_mps"].to_numpy() - nodes["speed"].to_numpy() / 3.6)) < 1e-6
    assert abs(res.lap_time - 68.594233) < 1e-5
    assert abs(res.lap_time - kpis["Lap time [s]"]) < 1e-5
    assert np.max(np.abs(ch["t_s"].to_numpy() - nodes["elapsedTime"].to_numpy())) < 1e-6
    # the export's longitudinal acceleration channel, node for node
    assert np.max(np.abs(ch["ax_mps2"].to_numpy() - nodes["longitudinalAcceleration"].to_numpy())) < 1e-4


def test_mesh_radii(compat_run):
    _, _, res = compat_run
    _, nodes = read_export()
    k = res.channels["curvature_1pm"].to_numpy()
    r_export = nodes["cornerRadius"].to_numpy()
    r_ours = np.where(k != 0, 1.0 / np.where(k != 0, np.abs(k), 1.0), 0.0)
    np.testing.assert_allclose(r_ours, np.abs(r_export), rtol=1e-12, atol=1e-12)


#: export KPI -> (our key, factor from SI to the export's unit)
KPI_MAP = {
    "Lap time [s]": ("lap_time_s", 1.0),
    "Percent in Corners [%]": ("optimumlap_time_in_corners_pct", 1.0),
    "Percent Accelerating [%]": ("optimumlap_time_accelerating_pct", 1.0),
    "Percent Braking [%]": ("optimumlap_time_braking_pct", 1.0),
    "Percent 100% Throttle [%]": ("optimumlap_time_full_throttle_pct", 1.0),
    "Lowest Speed [km/h]": ("v_min_mps", 3.6),
    "Highest Speed [km/h]": ("v_max_mps", 3.6),
    "Average Speed [km/h]": ("v_mean_nodes_mps", 3.6),  # OptimumLap's mean of node speeds
    "Gear Shifts [-]": ("gear_shifts", 1.0),
    "Maximum Longitudinal Acceleration [m/s^2]": ("ax_max_mps2", 1.0),
    "Maximum Longitudinal Deceleration [m/s^2]": ("ax_min_mps2", 1.0),
    "Time in Sector 1 [s]": ("lap_time_s", 1.0),
    "Maximum Speed in Sector 1 [km/h]": ("v_max_mps", 3.6),
    "Minimum Speed in Sector 1 [km/h]": ("v_min_mps", 3.6),
    "Percent in Gear 1 [%]": ("nodes_in_gear_1_pct", 1.0),
    "Percent in Gear 2 [%]": ("nodes_in_gear_2_pct", 1.0),
    "Percent in Gear 3 [%]": ("nodes_in_gear_3_pct", 1.0),
}


@pytest.mark.parametrize("name", sorted(KPI_MAP))
def test_kpis_within_0_1_percent(compat_run, name):
    _, _, res = compat_run
    kpis, _ = read_export()
    key, factor = KPI_MAP[name]
    ours = res.kpis[key] * factor
    assert ours == pytest.approx(kpis[name], rel=1e-3, abs=1e-9), (name, ours, kpis[name])


def test_max_lateral_acceleration(compat_run):
    _, _, res = compat_run
    kpis, _ = read_export()
    # OptimumLap prints it signed (the tightest right-hand turn); ours is the magnitude
    assert res.kpis["ay_max_mps2"] == pytest.approx(abs(kpis["Maximum Lateral Acceleration [m/s^2]"]), rel=1e-3)


def test_energy_and_fuel_within_0_5_percent(compat_run):
    _, _, res = compat_run
    kpis, _ = read_export()
    assert res.kpis["energy_J"] == pytest.approx(kpis["Energy Spent [kJ]"] * 1e3, rel=5e-3)
    assert res.kpis["fuel_kg"] == pytest.approx(kpis["Fuel Consumption [kg]"], rel=5e-3)


def test_default_numerics_within_2_percent(compat_run):
    veh, track, res = compat_run
    default = qsslap.simulate(veh, track)
    assert default.lap_time == pytest.approx(res.lap_time, rel=0.02)
