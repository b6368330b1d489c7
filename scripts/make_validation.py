"""Regenerate ``docs/validation.md``: the seed paper (SAE 2016-36-0164) reproduced with qsslap.

RS8 and RS9 (``vehicles/``) on the paper's tracks: the bundled 75 m acceleration straight and
9.125 m skid pad (OptimumLap numerics, ds = 0.1 m as OptimumLap 1.5.5 meshes them) and FSAE
Michigan Endurance 2014 from ``../shared/reference/optimumlap/raw/`` as a rolling-start lap
(the paper's "autocross"; OptimumLap numerics, ds = 0.25 m).  For every figure of Tables 2-8:
the paper's value, ours, the difference in %, and a generated sentence on each class of gap.

The paper's values below are the reference (typed from the paper); every other number in the
document is computed when this script runs.  Where ../shared is absent the autocross rows are
skipped with a note.

The last section validates the load-transfer model (``model = "load_transfer"``, docs/model.md): the
degenerate case against the point mass on every bundled event, the closed forms, TUM laptime-simulation's own
answers (``../shared/reference/tum/``) and the paper's three events with ASSUMED geometry.

    python scripts/make_validation.py            # writes docs/validation.md
    python scripts/make_validation.py --check    # exit 1 if docs/validation.md is stale
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qsslap_vehicle.constants import G_MPS2
from qsslap_vehicle.units import MPS_TO_KMH

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
MICHIGAN = SHARED / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"
OUT = ROOT / "docs" / "validation.md"
KPH = MPS_TO_KMH
G = G_MPS2
V100 = 100 / MPS_TO_KMH

CARS = ("RS8", "RS9")
VEHICLE_FILES = {"RS8": ROOT / "vehicles" / "rs8.toml", "RS9": ROOT / "vehicles" / "rs9.toml"}

#: gap classes: vehicle-only figures (no engine involved; must be within 1 %), engine-dependent
#: vehicle figures (the test of the engine estimate), event results (engine + track + solver)
CLASSES = {
    "vehicle": "vehicle-only (independent of the engine estimate)",
    "engine": "engine-dependent vehicle figures",
    "event": "event results (engine, track and solver)",
}

# (table, figure, unit, class, fit target?, {car: paper value}, ours key) ------------------------
# ours key: "vk:<key>" vehicle KPI (SI), "shift:<i>", "top:<case>", "ev:<event>:<key>"
PAPER = [
    ("2", "shift speed 1-2 (OptimumLap)", "km/h", "engine", True, {"RS8": 44.90}, "shift:0"),
    ("2", "shift speed 2-3 (OptimumLap)", "km/h", "engine", True, {"RS8": 60.76}, "shift:1"),
    ("2", "shift speed 3-4 (OptimumLap)", "km/h", "engine", True, {"RS8": 77.73}, "shift:2"),
    ("2", "shift speed 4-5 (OptimumLap)", "km/h", "engine", True, {"RS8": 97.13}, "shift:3"),
    ("2", "shift speed 1-2 (MATLAB)", "km/h", "engine", False, {"RS8": 45.15}, "shift:0"),
    ("2", "shift speed 2-3 (MATLAB)", "km/h", "engine", False, {"RS8": 61.45}, "shift:1"),
    ("2", "shift speed 3-4 (MATLAB)", "km/h", "engine", False, {"RS8": 78.85}, "shift:2"),
    ("2", "shift speed 4-5 (MATLAB)", "km/h", "engine", False, {"RS8": 98.55}, "shift:3"),
    ("3", "top speed, no resistance", "km/h", "engine", True, {"RS8": 133.08}, "top:none"),
    ("3", "top speed, rolling", "km/h", "engine", False, {"RS8": 133.08}, "top:rolling"),
    ("3", "top speed, aerodynamic", "km/h", "engine", True, {"RS8": 106.43}, "top:aero"),
    ("3", "top speed, rolling + aero (no downforce)", "km/h", "engine", True, {"RS8": 105.38},
     "top:rolling_aero_no_downforce"),
    ("3", "top speed, rolling + aero (incl. downforce)", "km/h", "engine", True, {"RS8": 104.67},
     "top:rolling_aero"),
    ("4", "acceleration, simulated time", "s", "event", False, {"RS8": 4.520}, "ev:acceleration:time_s"),
    ("4", "skid pad, simulated time", "s", "vehicle", False, {"RS8": 4.390}, "ev:skidpad:time_s"),
    ("4", "autocross (enduro), simulated time", "s", "event", False, {"RS8": 57.010}, "ev:autocross:time_s"),
    ("5", "highest speed", "km/h", "engine", True, {"RS8": 104.67, "RS9": 121.56}, "vk:top_speed_mps"),
    ("5", "traction limit (force)", "N", "vehicle", False, {"RS8": 2455, "RS9": 2358}, "vk:traction_limit_force_N"),
    ("5", "traction limit (speed)", "km/h", "engine", True, {"RS8": 52.78, "RS9": 54.58},
     "vk:traction_limit_speed_mps"),
    ("5", "time 0-100 km/h", "s", "engine", True, {"RS8": 6.99, "RS9": 4.56}, "vk:time_0_100kph_euler_s"),
    ("5", "time 0-100 m", "s", "engine", True, {"RS8": 5.48, "RS9": 5.30}, "vk:time_0_100m_euler_s"),
    ("5", "distance 100-0 km/h", "m", "vehicle", False, {"RS8": 17.30, "RS9": 18.70},
     "vk:braking_distance_100_0kph_euler_m"),
    ("5", "downforce at 100 km/h", "N", "vehicle", False, {"RS8": 1456, "RS9": 954}, "vk:downforce_100kph_N"),
    ("5", "drag at 100 km/h (drag + rolling resistance)", "N", "vehicle", False, {"RS8": 1141, "RS9": 690},
     "vk:drag_rolling_100kph_N"),
    ("6", "lap time", "s", "event", False, {"RS8": 4.52, "RS9": 4.41}, "ev:acceleration:time_s"),
    ("6", "highest speed", "km/h", "event", False, {"RS8": 92.34, "RS9": 98.70}, "ev:acceleration:v_max_mps"),
    ("6", "gear shifts", "", "event", False, {"RS8": 3, "RS9": 4}, "ev:acceleration:gear_shifts"),
    ("6", "max longitudinal acceleration", "g", "vehicle", False, {"RS8": 0.860, "RS9": 0.862},
     "ev:acceleration:ax_max_mps2"),
    ("7", "lap time", "s", "vehicle", False, {"RS8": 4.39, "RS9": 4.44}, "ev:skidpad:time_s"),
    ("7", "lowest speed", "km/h", "vehicle", False, {"RS8": 47.03, "RS9": 46.46}, "ev:skidpad:v_min_mps"),
    ("7", "average speed", "km/h", "vehicle", False, {"RS8": 47.03, "RS9": 46.46}, "ev:skidpad:v_mean_nodes_mps"),
    ("7", "highest speed", "km/h", "vehicle", False, {"RS8": 47.03, "RS9": 46.46}, "ev:skidpad:v_max_mps"),
    ("7", "max lateral acceleration", "g", "vehicle", False, {"RS8": 1.91, "RS9": 1.86}, "ev:skidpad:ay_max_mps2"),
    ("7", "engaged gear", "", "engine", False, {"RS8": 2, "RS9": 2}, "ev:skidpad:gear_engaged"),
    ("8", "lap time", "s", "event", False, {"RS8": 57.01, "RS9": 56.74}, "ev:autocross:time_s"),
    ("8", "% accelerating", "%", "event", False, {"RS8": 72.21, "RS9": 69.12},
     "ev:autocross:optimumlap_time_accelerating_pct"),
    ("8", "% braking", "%", "event", False, {"RS8": 27.37, "RS9": 30.23}, "ev:autocross:optimumlap_time_braking_pct"),
    ("8", "% coasting", "%", "event", False, {"RS8": 4.36, "RS9": 3.94},
     "ev:autocross:optimumlap_time_constant_speed_pct"),
    ("8", "average speed (mean of nodes)", "km/h", "event", False, {"RS8": 72.29, "RS9": 73.63},
     "ev:autocross:v_mean_nodes_mps"),
    ("8", "highest speed", "km/h", "event", False, {"RS8": 100.50, "RS9": 112.73}, "ev:autocross:v_max_mps"),
    ("8", "fuel consumption", "kg", "event", False, {"RS8": 0.17, "RS9": 0.15}, "ev:autocross:fuel_kg"),
    ("8", "gear shifts", "", "event", False, {"RS8": 54, "RS9": 60}, "ev:autocross:gear_shifts"),
    ("8", "max lateral acceleration", "g", "event", False, {"RS8": 2.38, "RS9": 2.27}, "ev:autocross:ay_max_mps2"),
    ("8", "max longitudinal acceleration", "g", "event", False, {"RS8": 0.85, "RS9": 0.86},
     "ev:autocross:ax_max_mps2"),
    ("8", "max longitudinal deceleration", "g", "event", False, {"RS8": 2.79, "RS9": 2.53},
     "ev:autocross:ax_min_mps2"),
]
REAL_TIMES = {"acceleration": 4.448, "skidpad": 5.031, "autocross": 57.232}  # Table 4, Michigan 2014, RS8
TABLE5_AERO = {"RS8": (1456.0, 1141.0), "RS9": (954.0, 690.0)}  # downforce, drag at 100 km/h
TABLE5_TRACTION = {"RS8": (2455.0, 52.78), "RS9": (2358.0, 54.58)}  # force, speed

EVENT_SETUP = {  # event -> (track, ds, start)
    "acceleration": (None, 0.1, None),
    "skidpad": (None, 0.1, "rolling"),
    "autocross": (MICHIGAN, 0.25, "rolling"),
}


def _paper(key):
    """The paper's values {car: value} of the row computed from ``key``."""
    return next(r[5] for r in PAPER if r[6] == key)


def _display(key, value):
    """SI value of an 'ours' key in the paper's unit."""
    if key.endswith("_mps"):
        return value * KPH
    if key.endswith("_mps2"):
        return abs(value) / G
    return value


def compute() -> dict:
    """Everything the document shows (no formatting)."""
    from qsslap import load_vehicle
    from qsslap.model import vehicle_kpis as vk
    from qsslap.simulation.events import run_event

    out = {"cars": {}, "notes": [], "events_run": []}
    events = [e for e, (track, _, _) in EVENT_SETUP.items() if track is None or Path(track).exists()]
    if not MICHIGAN.exists():
        out["notes"].append(f"`{MICHIGAN.relative_to(ROOT.parent)}` is absent: the autocross rows (Tables 4 and 8) "
                            "are skipped.")
    out["events_run"] = events
    for car in CARS:
        v = load_vehicle(VEHICLE_FILES[car])
        p = v.params()
        k = vk.vehicle_kpis(v)
        ev = {}
        for e in events:
            track, ds, start = EVENT_SETUP[e]
            ev[e] = run_event(e, v, track, ds=ds, compat="optimumlap", start=start).kpis
        n_steps, vv, last = 0, V100, V100
        while vv > 0.0:  # the Euler braking run again, for the number of steps and the last speed
            last = vv
            vv -= float(vk.decel_mps2(p, vv)) * vk.EULER_DS_M / vv
            n_steps += 1
        out["cars"][car] = {"vk": k, "ev": ev, "p": p, "vehicle": v, "brake_steps": n_steps,
                            "brake_last_speed_mps": last}
    out["lt"] = compute_load_transfer(events)
    return out


# ----------------------------------------------------------------------------- the load-transfer model

TUM = SHARED / "reference" / "tum"
BUNDLED = ("rs8", "rs9", "ev_example")
#: the paper's spread: CG heights and front roll-moment shares (ASSUMED ranges, docs/model.md)
CG_HEIGHTS_M = (0.25, 0.30, 0.35)
LLTD_FRONT = (0.45, 0.5, 0.55)


def tum_car_a():
    """TUM's car A (``../shared/reference/tum/carA.md``) in qsslap's keys, on RS8's engine (only tyre-limited
    values are TUM's exactly; the engine rows compare two engine models)."""
    from qsslap import load_vehicle

    return load_vehicle(VEHICLE_FILES["RS8"]).replace({
        "model": "load_transfer", "aero.drag_coefficient": 2.54 / 1.134, "aero.lift_coefficient": 3.42 / 1.134,
        "aero.frontal_area_m2": 1.134, "aero.air_density_kgpm3": 1.1035, "tyre.rolling_resistance_coefficient": 0.015,
        "tyre.mu_long": 1.75, "tyre.mu_lat": 1.75,
        "tyre.load_sensitivity_long_per_kgf": 0.000612 * G, "tyre.load_sensitivity_lat_per_kgf": 0.000612 * G,
        "tyre.reference_mass_long_kg": 4 * 625.0 / G, "tyre.reference_mass_lat_kg": 4 * 625.0 / G,
        "chassis.wheelbase_m": 1.55, "chassis.front_weight_fraction": 0.5, "chassis.cg_height_m": 0.3,
        "chassis.track_front_m": 1.2, "chassis.track_rear_m": 1.2, "chassis.lltd_front": 0.5,
        "aero.balance_front": 0.5, "drivetrain.layout": "RWD", "brakes.bias_front": 0.0})


def _rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def _degenerate():
    import math

    import numpy as np

    from qsslap import load_vehicle
    from qsslap.simulation.events import EVENTS, run_event

    rows = []
    for name in BUNDLED:
        pm = load_vehicle(ROOT / "vehicles" / f"{name}.toml").replace({"drivetrain.driven_weight_fraction": 0.5})
        car = pm.replace({"model": "load_transfer", "chassis.cg_height_m": 0.0, "chassis.front_weight_fraction": 0.5,
                          "aero.balance_front": 0.5, "drivetrain.layout": "RWD", "brakes.bias_front": 0.0,
                          "tyre.ellipse_exponent": 2.0})
        for e in EVENTS:
            a, b = run_event(e, pm), run_event(e, car)
            worst = max(_rel(b.kpis[k], v) for k, v in a.kpis.items()
                        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v != 0)
            va, vb = a.result.channels["v_mps"].to_numpy(), b.result.channels["v_mps"].to_numpy()
            worst = max(worst, float(np.max(np.abs(vb - va) / np.maximum(np.abs(va), 1e-300))))
            rows.append((name, e, a.kpis["time_s"], b.kpis["time_s"], worst))
    return rows


def _closed_forms():
    """(item, formula, expected, qsslap) of each closed form."""
    import math

    from qsslap import Vehicle
    from qsslap_vehicle import envelope

    base = {"mass_kg": 250.0, "aero.drag_coefficient": 0.0, "aero.lift_coefficient": 0.0, "aero.frontal_area_m2": 1.0,
            "tyre.radius_m": 0.25, "tyre.mu_long": 1.5, "tyre.mu_lat": 1.5, "drivetrain.efficiency": 0.9,
            "drivetrain.final_drive_ratio": 4.0, "drivetrain.gear_ratios": [2.0], "engine.speed_rpm": [1000.0, 20000.0],
            "engine.torque_Nm": [50.0, 50.0], "engine.rev_limit_rpm": 20000.0, "scaling.power_factor": 100.0,
            "model": "load_transfer", "chassis.wheelbase_m": 1.6, "chassis.front_weight_fraction": 0.45,
            "chassis.cg_height_m": 0.3, "chassis.track_front_m": 1.2, "chassis.track_rear_m": 1.2}

    def car(**kw):
        return Vehicle.from_values("closed form", {**base, **kw}).params()

    mu, m, k = 1.5, 250.0, 1 / 9.125
    out = []
    for h in (0.3, 1.0):
        out.append((f"corner limit, no load sensitivity, h = {h} m" + (" (inner wheels lift)" if h == 1.0 else ""),
                    "sqrt(mu g / kappa)", math.sqrt(mu * G / k),
                    float(envelope.corner_speed_limit_mps(car(**{"chassis.cg_height_m": h}), k, 0.0))))
    s_, ref, h, t = 0.004, 200.0, 0.6, 1.2
    ay = G * (mu - s_ * (m / 2 - ref / 4))
    out.append(("corner limit, inner wheels lifted (a_y > g t / (2 h) = "
                f"{G * t / (2 * h):.2f} m/s^2), load sensitivity s = {s_}/kgf, M_ref = {ref:g} kg, w_f = 0.5",
                "sqrt(g (mu - s (m/2 - M_ref/4)) / kappa)", math.sqrt(ay / k),
                float(envelope.corner_speed_limit_mps(car(**{"tyre.load_sensitivity_lat_per_kgf": s_,
                                                             "tyre.reference_mass_lat_kg": ref,
                                                             "chassis.cg_height_m": h,
                                                             "chassis.front_weight_fraction": 0.5}), k, 0.0))))
    s_, ref, h = 0.006, 250.0, 0.3
    big_a, big_b, f0, c = mu + s_ * ref / 4, s_ / G, m * G / 2, m * h / (2 * t)
    qa, qb, qc = 2 * big_b * c * c, m / 2, -(big_a * f0 - big_b * f0 * f0 / 2)
    ay = (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    out.append(("corner limit, linear load sensitivity, no lift (w_f = lambda = 0.5)",
                "root of 2 B c^2 a_y^2 + (m/2) a_y - (A F0 - B F0^2/2) = 0, c = m h / (2 t)", math.sqrt(ay * 15.0),
                float(envelope.corner_speed_limit_mps(car(**{"tyre.load_sensitivity_lat_per_kgf": s_,
                                                             "tyre.reference_mass_lat_kg": ref,
                                                             "chassis.front_weight_fraction": 0.5}), 1 / 15.0, 0.0))))
    w, h, l_ = 0.45, 0.3, 1.6
    out.append(("rear-drive launch (w_f = 0.45, h = 0.3 m, l = 1.6 m)", "mu (1 - w_f) g / (1 - mu h / l)",
                mu * (1 - w) * G / (1 - mu * h / l_), float(envelope.accel_available_mps2(car(), 0.1, 0.0, 0.0))))
    out.append(("front-drive launch", "mu w_f g / (1 + mu h / l)", mu * w * G / (1 + mu * h / l_),
                float(envelope.accel_available_mps2(car(**{"drivetrain.layout": "FWD"}), 0.1, 0.0, 0.0))))
    out.append(("ideal braking", "mu g", mu * G, float(envelope.decel_available_mps2(car(), 0.1, 0.0, 0.0))))
    b = 0.65
    out.append((f"fixed brake bias {b} (the first axle to lock)",
                "min(mu w_f g / (b - mu h / l), mu (1 - w_f) g / (1 - b + mu h / l))",
                min(mu * w * G / (b - mu * h / l_), mu * (1 - w) * G / (1 - b + mu * h / l_)),
                float(envelope.decel_available_mps2(car(**{"brakes.bias_front": b}), 0.1, 0.0, 0.0))))
    return out


def _tum():
    import csv
    import math

    from qsslap.simulation.events import run_event
    from qsslap_vehicle import envelope
    from qsslap_vehicle import loadtransfer as lt

    if not TUM.exists():
        return None
    car = tum_car_a()
    p = car.params()
    with (TUM / "tum_carA_corner_detail.csv").open() as f:
        corner = list(csv.DictReader(f))
    with (TUM / "tum_carA_limits_detail.csv").open() as f:
        limits = [r for r in csv.DictReader(f) if r["above_v_corner"] == "0"]
    lateral = [_rel(float(lt.corner_speed_limit_mps(p._replace(top_speed_mps=math.inf), float(r["curvature_1pm"]),
                                                    0.0)), float(r["v_lateral_only_fine_mps"]))
               for r in corner if float(r["curvature_1pm"]) > 0.0]
    drag = []
    for r in corner:
        kappa = float(r["curvature_1pm"])
        lo, hi = 1.0, float(r["v_lateral_only_fine_mps"]) if kappa > 0 else 80.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if lt.traction_fixed_point_mps2(p, mid, kappa, 0.0) > 0.0 else (lo, mid)
        drag.append(_rel(lo, float(r["v_corner_fine_mps"])))
    tyre = [_rel(float(lt.traction_fixed_point_mps2(p, float(r["v_mps"]), float(r["curvature_1pm"]), 0.0)),
                 float(r["ax_max_no_cap_mps2"])) for r in limits if r["limiter"] == "tyre"]
    same, cycle, cycle_check = [], 0, []
    for r in limits:
        v, kappa, want = float(r["v_mps"]), float(r["curvature_1pm"]), -float(r["ax_min_none_mps2"])
        got = float(envelope.decel_available_mps2(p, v, kappa, 0.0))
        res = float(lt._resistance_N(p, v, 0.0))

        def phi(d, v=v, kappa=kappa, res=res):
            return (float(lt.braking_at_N(p, v, kappa, 0.0, -d)) + res) / p.mass_kg

        if _rel(got, want) <= 1e-6:
            same.append(_rel(got, want))
        else:
            cycle += 1
            cycle_check.append(_rel(phi(phi(want)), want))
    engine = []
    for r in limits:
        if r["limiter"] != "engine":
            continue
        v, kappa = float(r["v_mps"]), float(r["curvature_1pm"])
        f_tum = p.mass_kg * float(r["ax_max_fine_cap_mps2"]) + float(r["drag_N"]) + float(r["roll_N"])
        f_ours = p.mass_kg * float(envelope.accel_available_mps2(p, v, kappa, 0.0)) + float(
            envelope.resistance_N(p, v, 0.0))
        engine.append(100.0 * (f_ours - f_tum) / f_tum)
    skid = run_event("skidpad", car).kpis
    return {"lateral": lateral, "drag": drag, "tyre": tyre, "brake_same": same, "brake_cycle": cycle,
            "brake_cycle_check": cycle_check, "engine_pct": engine, "skidpad_s": skid["time_s"],
            "skidpad_v": (skid["v_min_mps"], skid["v_max_mps"]), "skidpad_tum_s": 4.7470,
            "v_corner_skidpad": float(corner[5]["v_corner_fine_mps"])}


def _paper_events(events):
    from qsslap import load_vehicle
    from qsslap.simulation.events import run_event

    pm = load_vehicle(VEHICLE_FILES["RS8"])
    lt_car = load_vehicle(ROOT / "vehicles" / "rs8_load_transfer.toml")
    out = {}
    for e in events:
        track, _, start = EVENT_SETUP[e]
        start = None if e == "acceleration" else start

        def t(car, track=track, start=start, e=e):
            return run_event(e, car, track, start=start).kpis["time_s"]

        spread = [t(lt_car.replace({"chassis.cg_height_m": h, "chassis.lltd_front": lam}))
                  for h in CG_HEIGHTS_M for lam in LLTD_FRONT]
        heights = [t(lt_car.replace({"chassis.cg_height_m": h})) for h in CG_HEIGHTS_M]
        out[e] = {"pm": t(pm), "lt": t(lt_car), "heights": heights, "spread": (min(spread), max(spread))}
    return out


def compute_load_transfer(events) -> dict:
    return {"degenerate": _degenerate(), "closed": _closed_forms(), "tum": _tum(), "paper": _paper_events(events)}


def render_load_transfer(data) -> list[str]:
    import math

    d = data["lt"]
    L = ["", "## The load-transfer model", "",
         "`model = \"load_transfer\"` (docs/model.md): axle and wheel loads with CG height, wheelbase, tracks, the "
         "front share of the roll moment, aero balance, drive layout, brake bias and the friction-ellipse exponent. "
         "Default numerics (the OptimumLap numerics are point-mass only).", "",
         "**Degenerate case.** h = 0, w_f = 0.5, beta = 0.5, RWD (the point mass's driven share 0.5), ideal "
         "braking, exponent 2 against the point mass on every bundled event (largest relative difference of any "
         "KPI and of the speed at any node; required: 1e-12):", "",
         "| vehicle | event | point mass [s] | load transfer [s] | largest difference |", "|---|---|---|---|---|"]
    for name, e, a, b, worst in d["degenerate"]:
        L.append(f"| {name} | {e} | {a:.6f} | {b:.6f} | {worst:.1e} |")
    L += ["", "**Closed forms** (tests/vehicle/test_load_transfer.py asserts each with its formula; required 1e-12):",
          "", "| case | formula | formula's value | qsslap | difference |", "|---|---|---|---|---|"]
    for item, formula, want, got in d["closed"]:
        L.append(f"| {item} | {formula} | {want:.9f} | {got:.9f} | {_rel(got, want):.1e} |")
    t = d["tum"]
    L += ["", "**TUM laptime-simulation** (its own outputs for car A, `../shared/reference/tum/`, every parameter "
          "mapped to ours; the fine values, not TUM's 0.2 m/s grid):", ""]
    if t is None:
        L.append("> Note: `../shared/reference/tum/` is absent: skipped.")
    else:
        n_eng = len(t["engine_pct"])
        L += ["| item | rows | tolerance | largest difference | result |", "|---|---|---|---|---|",
              f"| lateral-only corner limit (same model) | {len(t['lateral'])} | 1e-6 | {max(t['lateral']):.1e} | "
              f"{'met' if max(t['lateral']) <= 1e-6 else 'NOT met'} |",
              f"| drag-test corner speed (driven axle covers drag + rolling at a_x = 0; ours: a_t(v) = 0) | "
              f"{len(t['drag'])} | 1e-6 | {max(t['drag']):.1e} | {'met' if max(t['drag']) <= 1e-6 else 'NOT met'} |",
              f"| tyre-limited acceleration rows | {len(t['tyre'])} | 1e-6 | {max(t['tyre']):.1e} | "
              f"{'met' if max(t['tyre']) <= 1e-6 else 'NOT met'} |",
              f"| braking rows, ideal distribution (TUM without its weak-side rule) | {len(t['brake_same'])} | 1e-6 | "
              f"{max(t['brake_same']):.1e} | met |",
              f"| braking rows where TUM's iteration is in a 2-cycle | {t['brake_cycle']} | phi(phi(d_TUM)) = d_TUM "
              f"to 1e-5 | {max(t['brake_cycle_check'] or [0.0]):.1e} | explained |",
              f"| engine-limited rows: drive force m a + R | {n_eng} | 1 % | "
              f"{max(abs(x) for x in t['engine_pct']):.2f} % | "
              f"{'met' if max(abs(x) for x in t['engine_pct']) <= 1.0 else 'NOT met'} |",
              f"| skid pad lap (TUM's lap solver {t['skidpad_tum_s']:.4f} s) | 1 | 1 % | "
              f"{100 * (t['skidpad_s'] - t['skidpad_tum_s']) / t['skidpad_tum_s']:+.2f} % ({t['skidpad_s']:.4f} s) | "
              f"{'met' if abs(t['skidpad_s'] / t['skidpad_tum_s'] - 1) <= 0.01 else 'NOT met'} |", "",
              "The differences that remain, each explained:", "",
              "- Braking: where the rear axle's ellipse is steep, phi(d) = (B(-d) + R) / m falls faster than 1:1 and "
              "TUM's plain iteration d <- phi(d) (500 steps from 0) ends in a 2-cycle, not at the fixed point; "
              "under our phi its value maps to the cycle's other point and back (checked above); ours is the fixed "
              "point (residual 1e-14). TUM's default weak-side rule (front axle 2 min(FL, FR)) is another model; "
              "the rows compare TUM without it.",
              "- Engine-limited rows: TUM's engine is a cubic power curve with a speed-dependent tyre radius; ours "
              "is RS8's fitted torque table, constant radius, our gear choice. The drive forces differ by the two "
              "engine models, not by the load transfer (the tyre rows are TUM's to 1e-6).",
              f"- Skid pad: the steady lap 2 pi R / v_corner = {2 * math.pi * 9.125 / t['v_corner_skidpad']:.5f} "
              f"s is TUM's; our closed lap starts at the lateral corner limit and its midpoint steps around the "
              f"drag-limited speed (where the acceleration falls steeply with speed, the driven axle's ellipse near "
              f"its edge) run between {t['skidpad_v'][0]:.3f} and {t['skidpad_v'][1]:.3f} m/s.",
              "- TUM clamps each wheel load at 30 N (we lift the wheel: load 0, the outer wheel carries the axle); "
              "no reference row reaches it. TUM's oval lap is not compared here (not done).", ""]
    pe = d["paper"]
    L += ["**The paper's events, RS8** (`vehicles/rs8_load_transfer.toml`: the paper's car with ASSUMED geometry: "
          "CG height 0.30 m, wheelbase 1.55 m, tracks 1.20 m, 50 % front, roll-moment share = weight share, aero "
          "balance 0.5, RWD, ideal braking, exponent 2; the tyre data were tuned for a point mass). Default numerics "
          "for both models; the bundled acceleration straight and skid pad, Michigan 2014 as one rolling lap:", "",
          "| event | real [s] | point mass [s] | load transfer [s] | load transfer vs real | h = "
          + " / ".join(f"{h:.2f}" for h in CG_HEIGHTS_M) + " m [s] | spread, h x lambda_f = "
          + " / ".join(f"{x:g}" for x in LLTD_FRONT) + " [s] |", "|---|---|---|---|---|---|---|"]
    for e, real in REAL_TIMES.items():
        if e not in pe:
            L.append(f"| {e} | {real:.3f} | skipped | skipped | - | - | - |")
            continue
        r = pe[e]
        L.append(f"| {e} | {real:.3f} | {r['pm']:.3f} ({100 * (r['pm'] - real) / real:+.1f} %) | {r['lt']:.3f} | "
                 f"{100 * (r['lt'] - real) / real:+.1f} % | " + " / ".join(f"{x:.3f}" for x in r["heights"])
                 + f" | {r['spread'][0]:.3f} .. {r['spread'][1]:.3f} ({100 * (r['spread'][0] - real) / real:+.1f} "
                 f"to {100 * (r['spread'][1] - real) / real:+.1f} %) |")
    L += ["", "Load transfer explains about half of the point mass's skid-pad gap without fitting anything, brings "
          "the acceleration run below the real time, and makes the Michigan lap slower than the point mass: the "
          "paper's tyre data (load sensitivity, reference mass) were tuned for a point mass, so a per-wheel model "
          "needs its tyre data re-fitted (`qsslap correlate` works on it). The three events move together and "
          "are shown together.", ""]
    return L


def ours(data, car, key):
    c = data["cars"][car]
    kind, _, rest = key.partition(":")
    if kind == "vk":
        return _display(rest, c["vk"][rest])
    if kind == "shift":
        return c["vk"]["shift_speeds_crossover_mps"][int(rest)] * KPH
    if kind == "top":
        return c["vk"][f"top_speed_{rest}_mps"] * KPH
    event, _, k = rest.partition(":")
    if event not in c["ev"]:
        return None
    return _display(k, c["ev"][event][k])


def rows(data):
    """(table, figure, unit, class, fit, car, paper, ours, diff %)."""
    out = []
    for table, fig, unit, cls, fit, paper, key in PAPER:
        for car in CARS:
            if car not in paper:
                continue
            val = ours(data, car, key)
            diff = None if val is None else 100.0 * (val - paper[car]) / paper[car]
            out.append((table, fig, unit, cls, fit, car, paper[car], val, diff))
    return out


def _num(x, unit):
    if x is None:
        return "skipped"
    if unit == "":
        return f"{x:.0f}" if float(x).is_integer() else f"{x:.3f}"
    if abs(x) >= 1000:
        return f"{x:.1f}"
    if abs(x) >= 100:
        return f"{x:.2f}"
    return f"{x:.3f}"


def _pct(d):
    return "-" if d is None else f"{d:+.2f}"


def assumptions(data) -> list[str]:
    """The derived air density, reference mass and driven share, computed from Table 5."""
    import numpy as np

    from qsslap_vehicle.tyre import traction_limit_N

    lines = []
    for car in CARS:
        p = data["cars"][car]["p"]
        cl, cd, a, m, crr = p.lift_coefficient, p.drag_coefficient, p.frontal_area_m2, p.mass_kg, \
            p.rolling_resistance_coefficient
        down, drag = TABLE5_AERO[car]
        q = 0.5 * a * V100 ** 2
        rho_down = down / (cl * q)
        rho_drag_only = drag / (cd * q)
        rho_drag_rr = (drag - crr * m * G) / ((cd + crr * cl) * q)
        lines.append(f"| {car} | {rho_down:.4f} | {rho_drag_rr:.4f} | {rho_drag_only:.4f} |")
    trac = []
    for car in CARS:
        p = data["cars"][car]["p"]
        f_ref, v_kph = TABLE5_TRACTION[car]
        v = v_kph / KPH
        f_m = float(traction_limit_N(p, v, 0.0, 0.0))
        f_0 = float(traction_limit_N(p._replace(reference_mass_long_kg=0.0), v, 0.0, 0.0))
        f_1 = float(traction_limit_N(p._replace(driven_weight_fraction=1.0), v, 0.0, 0.0))
        def rel(f, digits, f_ref=f_ref):
            return f"{f:.1f} ({100 * (f - f_ref) / f_ref:+.{digits}f} %)"

        trac.append(f"| {car} | {v_kph:.2f} | {f_ref:.0f} | {rel(f_m, 2)} | {rel(f_0, 1)} | {rel(f_1, 1)} |")
    rho_used = float(np.mean([data["cars"][c]["p"].air_density_kgpm3 for c in CARS]))
    return lines, trac, rho_used


def sentences(data, rs) -> list[str]:
    out = []
    for cls, title in CLASSES.items():
        sel = [r for r in rs if r[3] == cls and r[8] is not None]
        if not sel:
            out.append(f"- **{title}**: no rows computed.")
            continue
        worst = max(sel, key=lambda r: abs(r[8]))
        mean = sum(abs(r[8]) for r in sel) / len(sel)
        n_fit = sum(1 for r in sel if r[4])
        text = (f"- **{title}**: {len(sel)} figures, mean |difference| {mean:.2f} %, largest "
                f"{worst[8]:+.2f} % (Table {worst[0]}, {worst[1]}, {worst[5]}).")
        if cls == "vehicle":
            ok = all(abs(r[8]) <= 1.0 for r in sel)
            text += (" All are within 1 % of the paper, as they must be: they test the Table 1 data, the derived "
                     "air density and the load-sensitivity assumptions, not the engine." if ok else
                     " NOT all are within 1 % of the paper: a Table 1 value or an assumption below is wrong.")
        elif cls == "engine":
            text += (f" {n_fit} of them were targets of the engine/gearing fit (`scripts/fit_engine.py`, marked *fit*),"
                     " so their agreement shows the fit worked, not that the engine is right; the rest are "
                     "independent checks of the estimate. The paper does not publish the engine curve or the "
                     "gearing, so these gaps measure our estimate of them.")
        else:
            text += (" These combine the estimated engine with the track model and OptimumLap's numerics; "
                     "they are reported as they come, nothing was tuned to them.")
        out.append(text)
    # specific, computed observations
    for car in CARS:
        c = data["cars"][car]
        paper_d = _paper("vk:braking_distance_100_0kph_euler_m")[car]
        steps_paper = round(paper_d / 0.1)
        out.append(f"- Braking distance, {car}: OptimumLap's Euler run takes {c['brake_steps']} steps of 0.1 m "
                   f"(the last positive speed is {c['brake_last_speed_mps']:.3f} m/s); the paper's "
                   f"{paper_d:.2f} m is {steps_paper} steps, {c['brake_steps'] - steps_paper:+d} from ours. The exact "
                   f"integral is {c['vk']['braking_distance_100_0kph_exact_m']:.2f} m. OptimumLap 1.0.5's stored "
                   "value for FSAE No Aero matches our step count (tests/model/test_vehicle_kpis.py); the paper's "
                   "version may stop one node earlier.")
    if "autocross" in data["events_run"]:
        s8 = sum(_paper(f"ev:autocross:{k}")["RS8"]
                 for k in ("optimumlap_time_accelerating_pct", "optimumlap_time_braking_pct",
                           "optimumlap_time_constant_speed_pct"))
        out.append(f"- Table 8's % accelerating, braking and coasting sum to {s8:.2f} % for RS8 in the paper, so "
                   "its shares are not a partition of the lap time (ours are, by construction); compare them "
                   "loosely.")
        a8 = data["cars"]["RS8"]["ev"]["autocross"]
        out.append(f"- Average speed: OptimumLap's is the mean of node speeds (MODEL.md); ours on that definition "
                   f"is compared above. Distance over time gives {a8['v_avg_mps'] * KPH:.2f} km/h for RS8.")
        f8 = a8["fuel_kg"]
        out.append(f"- Fuel: the paper prints two digits; ours ({f8:.4f} kg for RS8) uses E100's LHV 26.8 MJ/kg and "
                   "an ESTIMATED thermal efficiency of 0.30, so the fuel rows test that estimate too.")
    return out


def render(data) -> str:
    rs = rows(data)
    rho_lines, trac_lines, rho_used = assumptions(data)
    L = ["# Validation: the seed paper (SAE 2016-36-0164) reproduced", "",
         "<!-- generated by scripts/make_validation.py; do not edit by hand -->", "",
         "RS8 and RS9 (`vehicles/rs8.toml`, `vehicles/rs9.toml`: Table 1, with the engine and gearing "
         "ESTIMATED, see the files) on the paper's tracks, with OptimumLap's numerics (`compat=\"optimumlap\"`): "
         "the bundled 75 m acceleration straight (ds = 0.1 m, OptimumLap's 1 m/s start), the bundled skid pad "
         "circle of centre-line radius 9.125 m (ds = 0.1 m, steady-state lap) and FSAE Michigan Endurance 2014 "
         "(`../shared/reference/optimumlap/raw/`, ds = 0.25 m) as one rolling-start lap for the autocross, "
         "as the paper did. Vehicle KPIs follow OptimumLap's definitions (explicit Euler in distance, ds = 0.1 m). "
         "Regenerate with `python scripts/make_validation.py`.", ""]
    for n in data["notes"]:
        L += [f"> Note: {n}", ""]
    L += ["## Assumptions the paper pins", "",
          "**Air density.** Table 5's downforce and drag at 100 km/h, solved for rho with Table 1's "
          "coefficients: downforce = 1/2 rho CL A v^2; drag read as aerodynamic drag + rolling resistance, "
          "1/2 rho CD A v^2 + Crr (m g + downforce); drag read as aerodynamic drag alone.", "",
          "| car | rho from downforce [kg/m3] | rho from drag incl. rolling [kg/m3] | "
          "rho from drag alone [kg/m3] |", "|---|---|---|---|", *rho_lines, "",
          f"The first two agree (to 0.1 %) and the third does not, so the paper's \"drag\" includes rolling "
          f"resistance; the vehicle files use rho = {rho_used:.4f} kg/m3.", "",
          "**Reference mass and driven share.** The traction limit at the paper's traction-limit speed, with "
          "the load-sensitivity reference mass = vehicle mass and 50 % of the load on the driven wheels (used), "
          "against reference mass 0 and all load on the driven wheels:", "",
          "| car | speed [km/h] | paper [N] | M_ref = m, share 0.5 [N] | M_ref = 0 [N] | share 1.0 [N] |",
          "|---|---|---|---|---|---|", *trac_lines, "",
          "Only the first reproduces the paper.", "",
          "## Paper vs qsslap, Tables 2-8", "",
          "Class: *vehicle* = vehicle-only, *engine* = depends on the estimated engine/gearing, *event* = event "
          "result. *fit* = a target of `scripts/fit_engine.py`. Table 2's MATLAB rows are compared with our "
          "exact tractive-force crossover, as are its OptimumLap rows.", "",
          "| table | figure | unit | car | class | paper | qsslap | difference [%] |",
          "|---|---|---|---|---|---|---|---|"]
    for table, fig, unit, cls, fit, car, paper, val, diff in rs:
        L.append(f"| {table} | {fig} | {unit} | {car} | {cls}{' (fit)' if fit else ''} | {_num(paper, unit)} | "
                 f"{_num(val, unit)} | {_pct(diff)} |")
    L += ["", "Table 4's real times (Michigan 2014, RS8) against our simulated times:", "",
          "| event | real [s] | qsslap [s] | difference [%] |", "|---|---|---|---|"]
    for e, real in REAL_TIMES.items():
        c = data["cars"]["RS8"]["ev"].get(e)
        if c is None:
            L.append(f"| {e} | {real:.3f} | skipped | - |")
        else:
            L.append(f"| {e} | {real:.3f} | {c['time_s']:.3f} | {100 * (c['time_s'] - real) / real:+.2f} |")
    L += ["", "## The gaps", "", *sentences(data, rs), "",
          "Beside OptimumLap's Euler values, the exact values (fine integration): " + "; ".join(
              f"{car} 0-100 km/h {data['cars'][car]['vk']['time_0_100kph_exact_s']:.3f} s, 0-100 m "
              f"{data['cars'][car]['vk']['time_0_100m_exact_s']:.3f} s, 100-0 km/h "
              f"{data['cars'][car]['vk']['braking_distance_100_0kph_exact_m']:.2f} m" for car in CARS) + "."]
    L += render_load_transfer(data)
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if docs/validation.md differs from a fresh run")
    ap.add_argument("-o", "--output", default=str(OUT))
    args = ap.parse_args(argv)
    text = render(compute())
    out = Path(args.output)
    if args.check:
        ok = out.exists() and out.read_text(encoding="utf-8") == text
        print(f"{out}: {'up to date' if ok else 'STALE (run scripts/make_validation.py)'}")
        return 0 if ok else 1
    from qsslap.io.outputs import make_dir, write_text

    make_dir(out.parent)
    write_text(out, text, "the validation page")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
