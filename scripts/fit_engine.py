"""Fit the RS8/RS9 engine and gearing (not published in SAE 2016-36-0164) to the paper's tables.

The paper gives the vehicles' Table 1 data but only a plot of the engine curves (Fig. 3) and
no gear ratios.  Both cars share the engine and gearbox, so one set of few, physically
plausible parameters is fitted to the engine-dependent figures of both cars at once:

fixed (public data, estimated): rev limit 11 500 rpm, 5th gear 0.950 (Yamaha YZ450F 5-speed,
19/20), drivetrain efficiency 0.90 (gearbox + chain), primary reduction included in the final
drive; the top-gear overall ratio then follows exactly from Table 3's rev-limited top speed
133.08 km/h.
fitted (8): gears 1-4; a smooth torque curve T(n) = T_pk (1 - a (n/n_pk - 1)^2), with its own
curvature a below and above the torque peak n_pk.
targets (14, relative residuals): Table 2's OptimumLap shift speeds (crossover), Table 3's
drag-limited top speeds (RS8) and Table 5's highest speed (RS9), Table 5's traction-limit
speeds (both cars), and, at half weight, Table 5's 0-100 km/h and 0-100 m times.
The torque below the peak (a_lo) is not determined by these figures (at full throttle the
engine only runs below ~7 700 rpm in traction-limited first gear) and stays at its start value.

    python scripts/fit_engine.py          # prints the fitted parameters as TOML lines
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from qsslap_vehicle.units import KMH_TO_MPS, RPM_TO_RADPS

ROOT = Path(__file__).resolve().parents[1]
KPH = KMH_TO_MPS
REV_LIMIT_RPM = 11500.0
GEAR5 = 0.950
EFFICIENCY = 0.90
V_TOP_REV_MPS = 133.08 * KPH
RPM = np.arange(3000.0, REV_LIMIT_RPM + 1.0, 500.0)

SHIFTS_KPH = (44.90, 60.76, 77.73, 97.13)  # Table 2, OptimumLap
TOPS_RS8_KPH = {"aero": 106.43, "rolling_aero_no_downforce": 105.38, "rolling_aero": 104.67}  # Table 3
TOP_RS9_KPH = 121.56  # Table 5
TRACTION_KPH = {"rs8": 52.78, "rs9": 54.58}  # Table 5
T100_S = {"rs8": 6.99, "rs9": 4.56}
T100M_S = {"rs8": 5.48, "rs9": 5.30}


def torque_curve(t_pk, n_pk, a_lo, a_hi, rpm=RPM):
    x = rpm / n_pk - 1.0
    return t_pk * (1.0 - np.where(x < 0.0, a_lo, a_hi) * x * x)


def engine_values(theta):
    g1, g2, g3, g4, t_pk, n_pk, a_lo, a_hi = theta
    r = 0.226
    fd = REV_LIMIT_RPM * RPM_TO_RADPS * r / (V_TOP_REV_MPS * GEAR5)
    return {
        "drivetrain.efficiency": EFFICIENCY,
        "drivetrain.final_drive_ratio": fd,
        "drivetrain.gear_ratios": [g1, g2, g3, g4, GEAR5],
        "engine.rev_limit_rpm": REV_LIMIT_RPM,
        "engine.speed_rpm": list(RPM),
        "engine.torque_Nm": list(np.maximum(torque_curve(t_pk, n_pk, a_lo, a_hi), 1.0)),
    }


def residuals(theta, cars, with_times=True):
    from qsslap.model import vehicle_kpis as vk

    ev = engine_values(theta)
    res = []
    out = {}
    for name, car in cars.items():
        v = car.replace(ev)
        out[name] = v
    sh = vk.shift_speeds(out["rs8"])["crossover"]
    res += [(s / KPH - ref) / ref for s, ref in zip(sh, SHIFTS_KPH)]
    p8, p9 = out["rs8"].params(), out["rs9"].params()
    tops = vk.top_speeds_by_resistance_mps(p8)
    res += [(tops[k] / KPH - ref) / ref for k, ref in TOPS_RS8_KPH.items()]
    res.append((vk.top_speed_mps(p9) / KPH - TOP_RS9_KPH) / TOP_RS9_KPH)
    for name, p in (("rs8", p8), ("rs9", p9)):
        v_tl, _ = vk.traction_limit(p)
        res.append((v_tl / KPH - TRACTION_KPH[name]) / TRACTION_KPH[name] if math.isfinite(v_tl) else 1.0)
        if with_times:
            t100, t100m = vk.euler_acceleration(p)
            t100 = min(t100, 30.0)
            res.append(0.5 * (t100 - T100_S[name]) / T100_S[name])
            res.append(0.5 * (t100m - T100M_S[name]) / T100M_S[name])
    return np.array(res)


def main() -> int:
    from qsslap import load_vehicle

    cars = {n: load_vehicle(ROOT / "vehicles" / f"{n}.toml") for n in ("rs8", "rs9")}
    theta0 = np.array([2.5, 1.75, 1.32, 1.10, 45.0, 8000.0, 0.5, 0.5])
    lo = np.array([1.5, 1.2, 1.0, 0.96, 25.0, 5000.0, 0.0, 0.0])
    hi = np.array([3.5, 2.5, 1.8, 1.4, 80.0, 11000.0, 3.0, 3.0])
    fit = least_squares(residuals, theta0, bounds=(lo, hi), args=(cars,), diff_step=1e-4, x_scale="jac")
    theta = fit.x
    r = residuals(theta, cars)
    print(f"# fitted by scripts/fit_engine.py: cost {fit.cost:.3e}, {fit.nfev} evaluations", file=sys.stderr)
    print("# residuals [%]: " + ", ".join(f"{100 * x:+.2f}" for x in r), file=sys.stderr)
    ev = engine_values(theta)
    print(f"# torque curve: T_pk = {theta[4]:.3f} N.m at n_pk = {theta[5]:.1f} rpm, "
          f"a_lo = {theta[6]:.4f}, a_hi = {theta[7]:.4f}")
    print(f"efficiency = {ev['drivetrain.efficiency']:.3f}")
    print(f"final_drive_ratio = {ev['drivetrain.final_drive_ratio']:.5f}")
    print("gear_ratios = [" + ", ".join(f"{g:.5f}" for g in ev["drivetrain.gear_ratios"]) + "]")
    print(f"rev_limit_rpm = {REV_LIMIT_RPM:.1f}")
    print("speed_rpm = [" + ", ".join(f"{x:.0f}" for x in RPM) + "]")
    print("torque_Nm = [" + ", ".join(f"{x:.3f}" for x in ev["engine.torque_Nm"]) + "]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
