"""Regenerate ``docs/validation.md``: the seed paper (SAE 2016-36-0164) reproduced with qsslap.

RS8 and RS9 (``vehicles/``) on the paper's tracks: the bundled 75 m acceleration straight and
9.125 m skid pad (OptimumLap numerics, ds = 0.1 m as OptimumLap 1.5.5 meshes them) and FSAE
Michigan Endurance 2014 from ``../shared/reference/optimumlap/raw/`` as a rolling-start lap
(the paper's "autocross"; OptimumLap numerics, ds = 0.25 m).  For every figure of Tables 2-8:
the paper's value, ours, the difference in %, and a generated sentence on each class of gap.

The paper's values below are the reference (typed from the paper); every other number in the
document is computed when this script runs.  Where ../shared is absent the autocross rows are
skipped with a note.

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
    return out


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
              f"{data['cars'][car]['vk']['braking_distance_100_0kph_exact_m']:.2f} m" for car in CARS) + ".", ""]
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
