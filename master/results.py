"""The result of a run: channels at every node (a pandas DataFrame) and KPIs (a dict, SI).

Channel and KPI names carry their unit (``_s``, ``_m``, ``_mps``, ``_mps2``, ``_N``, ``_W``,
``_J``, ``_kg``, ``_radps``, ``_pct``; no suffix = dimensionless).  Display units (km/h, rpm,
kW, g) appear only in the command line's tables and plots.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from qsslap_vehicle.params import G_MPS2

#: channel name -> description (units in the names)
CHANNELS = {
    "s_m": "distance along the line",
    "t_s": "elapsed time",
    "v_mps": "speed",
    "v_limit_mps": "corner speed limit at the node",
    "ax_mps2": "longitudinal acceleration (of the step that starts at the node)",
    "ay_mps2": "lateral acceleration v^2 * curvature (left positive)",
    "curvature_1pm": "signed curvature (left positive)",
    "gear": "engaged gear (1 = first)",
    "engine_speed_radps": "engine speed",
    "torque_Nm": "engine torque delivered",
    "power_W": "engine power delivered",
    "drag_N": "aerodynamic drag",
    "downforce_N": "aerodynamic downforce",
    "normal_load_N": "total normal load on the tyres",
    "grip_used": "combined friction use sqrt((Fx/Fx_max)^2 + (ay/ay_max)^2)",
    "throttle": "throttle, delivered over full-throttle torque [0..1]",
    "brake": "brake, braking force over the braking limit [0..1]",
    "traction_limited": "1 where the tyres, not the engine, limit full throttle",
    "fuel_rate_kgps": "fuel mass flow",
}


@dataclass
class Result:
    """One simulated run.  ``lap_time`` [s], ``kpis`` (dict), ``channels`` (DataFrame)."""

    lap_time: float
    kpis: dict
    channels: pd.DataFrame
    vehicle_name: str = ""
    track_name: str = ""
    compat: str | None = None
    info: dict = field(default_factory=dict)

    @property
    def lap_time_s(self) -> float:
        return self.lap_time

    def to_csv(self, path) -> None:
        """Write the channels as CSV (atomically: a temporary file, then renamed)."""
        from pathlib import Path

        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        self.channels.to_csv(tmp, index=False, float_format="%.10g")
        tmp.replace(path)


def build_result(caps, vehicle, track, mesh, v, vlim, dt, *, compat, sweeps, lowered=None) -> Result:
    """Channels and KPIs of a solved profile ``v`` with step times ``dt``.

    Default numerics: step i (node i to i+1) has the constant acceleration
    (v_i+1^2 - v_i^2) / (2 ds), shown at node i, and its time counts for node i.
    OptimumLap numerics: its export's acceleration channel (the Euler step that reached the
    node, or for nodes the braking pass lowered, the step that leaves it) and its attribution
    of each step's time to the step's end node.
    """
    s = mesh.s_m
    n = len(s)
    h = np.diff(s)
    t = np.concatenate(([0.0], np.cumsum(dt)))
    kappa = mesh.curvature_1pm
    grade = mesh.grade_rad
    drag, downforce, fz = caps.forces(v, grade)
    if compat == "optimumlap":
        ax = optimumlap_ax(v, h, lowered, v == vlim, mesh.closed)
        step_node = np.arange(1, n)
        # OptimumLap's "energy spent": (m a + drag) ds over accelerating nodes, over the driveline
        wheel = np.where(ax[1:] > 0.0, caps.mass_kg * ax[1:] + drag[1:], 0.0) * h
        res_work = np.zeros(n - 1)
        demand = ax
    else:
        ax_step = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * h)
        ax = np.append(ax_step, ax_step[0] if mesh.closed else ax_step[-1])
        step_node = np.arange(0, n - 1)
        # work of each step: m a ds + resistance at the step's mean speed x ds
        res_work = caps.resistance(0.5 * (v[1:] + v[:-1]), 0.5 * (grade[1:] + grade[:-1])) * h
        wheel = caps.mass_kg * ax_step * h + res_work
        # steps taken at full throttle: the operating point shows full throttle there, not the
        # step's mean acceleration (which sits a little below the node's full-throttle value)
        a_full = full_throttle_accel(caps, v, h, mesh.cell_curvature_1pm, grade)
        demand = ax.copy()
        demand[:-1] = np.where(np.isnan(a_full), ax[:-1], a_full)
    op = caps.operating_points(v, kappa, grade, demand)
    gear, omega, torque, power, fuel_rate, throttle, brake, limited, grip = (np.asarray(x, dtype=float) for x in op)
    throttle = throttle.copy()
    if compat != "optimumlap":  # the driver is flat out on full-throttle steps, also where the tyres limit
        throttle[:-1][~np.isnan(a_full)] = 1.0
    else:  # OptimumLap: flat out on the straights the forward pass reached uncapped
        throttle[mesh.straight & (lowered == 0) & (v < vlim)] = 1.0
    ch = pd.DataFrame({
        "s_m": s, "t_s": t, "v_mps": v, "v_limit_mps": vlim, "ax_mps2": ax, "ay_mps2": v * v * kappa,
        "curvature_1pm": kappa, "gear": gear.astype(int), "engine_speed_radps": omega, "torque_Nm": torque,
        "power_W": power, "drag_N": drag, "downforce_N": downforce, "normal_load_N": fz, "grip_used": grip,
        "throttle": throttle, "brake": brake, "traction_limited": limited, "fuel_rate_kgps": fuel_rate,
    })
    wheel_J = float(np.sum(np.maximum(wheel, 0.0)))
    energy_J = wheel_J / caps.efficiency
    kpis = make_kpis(ch, dt, h, step_node, energy_J, caps, compat)
    kpis["wheel_energy_J"] = wheel_J
    kpis["braking_energy_J"] = float(np.sum(np.maximum(-wheel, 0.0)))
    kpis["resistance_energy_J"] = float(np.sum(res_work))
    if compat != "optimumlap":
        v_mid, g_mid = 0.5 * (v[1:] + v[:-1]), 0.5 * (grade[1:] + grade[:-1])
        drag_work = caps.forces(v_mid, g_mid)[0] * h
        grade_work = caps.mass_kg * G_MPS2 * np.sin(g_mid) * h
        kpis["drag_energy_J"] = float(np.sum(drag_work))
        kpis["rolling_energy_J"] = float(np.sum(res_work - drag_work - grade_work))
        kpis["grade_energy_J"] = float(np.sum(grade_work))
    kpis.update(energy_kpis(_energy_params(caps, vehicle), energy_J, wheel, dt, compat))
    kpis["sweeps"] = int(sweeps)
    return Result(float(t[-1]), kpis, ch, getattr(vehicle, "name", ""), track.name, compat,
                  {"mesh": mesh, "dt_s": dt})


#: kg CO2 per kWh of electric energy (FSAE 2024 D.13.4)
CO2_KGPKWH = 0.65
J_PER_KWH = 3.6e6
#: energy KPIs that add up over the runs of an event (endurance: first lap + (n - 1) flying laps)
ADDITIVE_KPIS = ("energy_J", "fuel_kg", "wheel_energy_J", "braking_energy_J", "resistance_energy_J",
                 "drag_energy_J", "rolling_energy_J", "grade_energy_J", "tank_energy_J", "battery_energy_J",
                 "battery_out_energy_J", "regen_energy_J", "fuel_l", "co2_kg")


def _energy_params(caps, vehicle):
    """The parameter record with the energy fields: the backend's own, else the vehicle's (None: defaults)."""
    from qsslap_vehicle.params import VehicleParams

    p = getattr(caps, "p", None)
    if isinstance(p, VehicleParams):
        return p
    if hasattr(vehicle, "params"):
        return vehicle.params()
    base = {f: 0.0 for f in VehicleParams._fields if f not in VehicleParams._field_defaults}
    base.update(drivetrain_efficiency=caps.efficiency, thermal_efficiency=caps.thermal_efficiency,
                fuel_energy_density_Jpkg=caps.fuel_energy_density_Jpkg, driven_weight_fraction=0.5)
    return VehicleParams(**base)


def energy_kpis(p, energy_J, wheel_J, dt, compat=None) -> dict:
    """Energy at the tank or battery, fuel volume and CO2 from the shaft energy ``energy_J`` [J].

    ``wheel_J`` is the work at the wheels of every step [J] (< 0: braking), ``dt`` the step
    times [s].  Combustion: tank energy = shaft energy / thermal efficiency, fuel mass = tank
    energy / energy density, CO2 = fuel volume x ``engine.fuel_co2_kgpl``.  Electric: battery
    energy = shaft energy / motor efficiency - regenerated energy; regeneration recovers
    ``regen.efficiency`` of the braking work of the driven wheels (their share of the braking is
    ``drivetrain.driven_weight_fraction``), capped at ``regen.power_limit_W`` at the battery;
    CO2 = battery energy [kWh] x 0.65 kg/kWh.  With ``compat="optimumlap"`` the shaft energy is
    OptimumLap's "energy spent" and no energy is regenerated.
    """
    k = {}
    if p.electric:
        out = energy_J / p.motor_efficiency
        regen_J = 0.0
        if compat != "optimumlap" and p.regen_efficiency > 0.0:
            brake_J = np.maximum(-np.asarray(wheel_J), 0.0)
            regen = brake_J * p.driven_weight_fraction * p.regen_efficiency
            regen_J = float(np.sum(np.minimum(regen, p.regen_power_limit_W * dt)))
        batt = out - regen_J
        k.update(tank_energy_J=0.0, battery_out_energy_J=out, regen_energy_J=regen_J, battery_energy_J=batt,
                 fuel_l=0.0, co2_kg=batt / J_PER_KWH * CO2_KGPKWH)
        if compat != "optimumlap":
            k["fuel_kg"] = 0.0
        if p.battery_energy_J > 0.0:
            k["battery_used_pct"] = 100.0 * batt / p.battery_energy_J
    else:
        tank = energy_J / p.thermal_efficiency
        fuel_l = tank / p.fuel_energy_density_Jpkg / p.fuel_density_kgpl
        k.update(tank_energy_J=tank, battery_out_energy_J=0.0, regen_energy_J=0.0, battery_energy_J=0.0,
                 fuel_l=fuel_l, co2_kg=fuel_l * p.fuel_co2_kgpl)
    return k


def _accel_many(caps, v, k, g):
    many = getattr(caps, "accel_many", None)
    if many is not None:
        return np.asarray(many(v, k, g), dtype=float)
    return np.array([caps.accel(caps.p, a, b, c) for a, b, c in zip(v, k, g)])


def full_throttle_accel(caps, v, h, kappa_cell, grade):
    """Per step: the full-throttle acceleration at its start node [m/s^2] where the step was
    taken at full throttle (the forward pass's midpoint step from v_i reproduces v_i+1), else NaN."""
    g = grade[:-1]
    v0 = v[:-1]
    a1 = _accel_many(caps, v0, kappa_cell, g)
    u_mid = np.maximum(v0 * v0 + a1 * h, 0.0)
    a2 = _accel_many(caps, np.sqrt(u_mid), kappa_cell, g)
    v1 = np.sqrt(np.maximum(v0 * v0 + 2.0 * a2 * h, 0.0))
    full = (np.abs(v[1:] - v1) <= 1e-12 * np.maximum(v1, 1.0)) & (a1 > 0.0)
    return np.where(full, a1, np.nan)


def optimumlap_ax(v, h, lowered, at_limit, closed):
    """OptimumLap's longitudinal acceleration channel [m/s^2].

    At a node the braking pass lowered: the braking step that leaves it,
    (v_i+1 - v_i) v_i+1 / ds; elsewhere the Euler step that reached it, (v_i - v_i-1) v_i-1 / ds.
    """
    n = len(v)
    ax = np.empty(n)
    fwd = (v[1:] - v[:-1]) * v[1:] / h  # leaving node i, braking form
    back = (v[1:] - v[:-1]) * v[:-1] / h  # reaching node i+1, driving form
    ax[1:] = back
    low = np.nonzero(lowered[:-1])[0]
    ax[low] = fwd[low]
    ax[at_limit] = 0.0
    if closed:
        ax[0] = ax[-1]
    elif not lowered[0]:
        ax[0] = back[0]
    return ax


def make_kpis(ch, dt, h, step_node, energy_J, caps, compat=None) -> dict:
    """OptimumLap's KPIs (MODEL.md "Solver" 7) and the honest ones beside them.

    Time shares count each step's time for the node ``step_node`` names.  With
    ``compat="optimumlap"`` a step at constant speed below the corner limit (the Euler
    iteration's traction-limited equilibrium in a tight corner) counts as braking, as it does
    in OptimumLap, whose round-off leaves it at ax ~ -4e-14 m/s^2 there.
    """
    T = float(np.sum(dt))
    v = ch["v_mps"].to_numpy()
    ax = ch["ax_mps2"].to_numpy()[step_node]
    braking = ax < 0.0
    if compat == "optimumlap":
        braking |= (ax == 0.0) & (v[step_node] < ch["v_limit_mps"].to_numpy()[step_node])

    def pct(mask):
        return float(100.0 * np.sum(dt[mask]) / T)

    gear = ch["gear"].to_numpy()
    dist = float(np.sum(h))
    kp = {
        "lap_time_s": T,
        "distance_m": dist,
        "v_max_mps": float(v.max()),
        "v_min_mps": float(v.min()),
        "v_avg_mps": dist / T,
        "v_mean_nodes_mps": float(v.mean()),
        "energy_J": energy_J,
        "fuel_kg": energy_J / (caps.fuel_energy_density_Jpkg * caps.thermal_efficiency),
        "gear_shifts": int(np.count_nonzero(gear[1:] != gear[:-1])),
        "ay_max_mps2": float(np.abs(ch["ay_mps2"]).max()),
        "ax_max_mps2": float(max(ch["ax_mps2"].max(), 0.0)),
        "ax_min_mps2": float(min(ch["ax_mps2"].min(), 0.0)),
        "time_in_corners_pct": pct(ch["curvature_1pm"].to_numpy()[step_node] != 0.0),
        "time_accelerating_pct": pct(ax > 0.0),
        "time_braking_pct": pct(braking),
        "time_constant_speed_pct": pct((ax == 0.0) & ~braking),
        "time_full_throttle_pct": pct(ch["throttle"].to_numpy()[step_node] >= 1.0 - 1e-9),
        "time_traction_limited_pct": pct(ch["traction_limited"].to_numpy()[step_node] > 0.5),
    }
    kp["ay_max_g"] = kp["ay_max_mps2"] / G_MPS2
    for g in range(1, caps.n_gears + 1):
        kp[f"nodes_in_gear_{g}_pct"] = float(100.0 * np.mean(gear == g))
    return kp
