"""Figures of the seed paper (SAE 2016-36-0164, Figs. 3-8) and the g-g diagram, with matplotlib.

Every function draws one figure, writes it as PNG and SVG (``save_as`` = a path without suffix,
or None to only draw; ``formats`` to choose) and returns the data it drew, read back from the plotted artists:
``{label: {column: array}}`` (column names are the result's channel names where they are
channels), so a test can check the figure shows the result's channels.

Vehicle figures take :class:`~qsslap_vehicle.vehicle.Vehicle` objects, run figures take
:class:`~qsslap.results.Result` objects; ``labels`` name them in the legends (the CLI passes
the vehicle file names).  Axes are in display units (rpm, N.m, kW, km/h, m, g).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from qsslap_vehicle.units import G_MPS2, MPS2_TO_G, MPS_TO_KMH, RADPS_TO_RPM, W_TO_KW  # noqa: E402

FORMATS = ("png", "svg")
DPI = 110


def _labels(items, labels):
    if labels is None:
        return [getattr(x, "vehicle_name", None) or getattr(x, "name", None) or f"car {i + 1}"
                for i, x in enumerate(items)]
    if len(labels) != len(items):
        raise ValueError(f"{len(labels)} labels for {len(items)} items")
    return list(labels)


def _list(x):
    return list(x) if isinstance(x, (list, tuple)) else [x]


def save(fig, save_as, formats=FORMATS) -> list[Path]:
    """Write ``fig`` as ``save_as``.png and .svg (``formats``); close it.  Returns the paths."""
    paths = []
    if save_as is not None:
        base = Path(save_as)
        base.parent.mkdir(parents=True, exist_ok=True)
        for ext in formats:
            p = base.with_name(base.name + "." + ext)
            fig.savefig(p, dpi=DPI)
            paths.append(p)
    plt.close(fig)
    return paths


def _xy(line):
    return np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)


# ----------------------------------------------------------------------------- vehicle figures

def engine_curve(vehicle, n=200):
    """(rpm, torque [N.m], power [W]) of the full-throttle curve up to the rev limit (power cap applied)."""
    from qsslap_vehicle.powertrain import engine_torque_Nm, shaft_power_limit_W

    p = vehicle.without_overrides().params()
    lo = min(float(p.engine_speed_radps[0]), p.rev_limit_radps)
    omega = np.linspace(max(lo, 1e-6), p.rev_limit_radps, n)
    torque = np.asarray(engine_torque_Nm(p, omega), dtype=float)
    torque = np.minimum(torque, shaft_power_limit_W(p) / omega)
    return omega * RADPS_TO_RPM, torque, torque * omega


def plot_engine(vehicles, save_as=None, labels=None, formats=FORMATS):
    """Fig. 3: engine torque and power vs engine speed."""
    vehicles = _list(vehicles)
    fig, ax1 = plt.subplots(figsize=(7, 4.5), layout="constrained")
    ax2 = ax1.twinx()
    out = {}
    for i, (veh, lab) in enumerate(zip(vehicles, _labels(vehicles, labels))):
        rpm, tq, pw = engine_curve(veh)
        c = f"C{i}"
        lt, = ax1.plot(rpm, tq, color=c, label=f"{lab} torque")
        lp, = ax2.plot(rpm, pw * W_TO_KW, color=c, ls="--", label=f"{lab} power")
        out[lab] = {"engine_speed_rpm": _xy(lt)[0], "torque_Nm": _xy(lt)[1], "power_W": _xy(lp)[1] / W_TO_KW}
    ax1.set_xlabel("engine speed [rpm]")
    ax1.set_ylabel("torque [N.m] (solid)")
    ax2.set_ylabel("power [kW] (dashed)")
    ax1.grid(alpha=0.3)
    h1, l1 = ax1.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax1.legend(h1 + h2, l1 + l2, fontsize=8, loc="lower center")
    ax1.set_title("Full-throttle engine torque and power")
    save(fig, save_as, formats)
    return out


def tractive_curves(vehicle, n=200):
    """(speeds [m/s], [force per gear [N]], resistance [N]) from 0 to the top speed, flat road."""
    from qsslap_vehicle.envelope import resistance_N
    from qsslap_vehicle.powertrain import engine_force_in_gear_N, rev_limit_speed_mps

    p = vehicle.without_overrides().params()
    v_top = float(rev_limit_speed_mps(p, len(p.gear_ratios) - 1))
    v = np.linspace(0.0, v_top, n)
    forces = []
    for g in range(len(p.gear_ratios)):
        vg = v[v <= rev_limit_speed_mps(p, g) * (1 + 1e-12)]
        forces.append((vg, np.asarray(engine_force_in_gear_N(p, vg, g), dtype=float) * np.ones_like(vg)))
    return v, forces, np.asarray(resistance_N(p, v, 0.0), dtype=float) * np.ones_like(v)


def plot_tractive_force(vehicles, save_as=None, labels=None, formats=FORMATS):
    """Fig. 4: full-throttle tractive force per gear and the resistive force (drag + rolling) vs speed."""
    vehicles = _list(vehicles)
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    out = {}
    styles = ("-", "--", ":", "-.")
    for i, (veh, lab) in enumerate(zip(vehicles, _labels(vehicles, labels))):
        v, forces, res = tractive_curves(veh)
        d = {}
        ls = styles[i % len(styles)]
        for g, (vg, f) in enumerate(forces):
            line, = ax.plot(vg * MPS_TO_KMH, f, ls=ls, color=f"C{g}", label=f"{lab} gear {g + 1}")
            x, y = _xy(line)
            d[f"gear_{g + 1}"] = {"v_mps": x / MPS_TO_KMH, "force_N": y}
        line, = ax.plot(v * MPS_TO_KMH, res, ls=ls, color="k", label=f"{lab} resistance")
        x, y = _xy(line)
        d["resistance"] = {"v_mps": x / MPS_TO_KMH, "force_N": y}
        out[lab] = d
    ax.set_xlabel("speed [km/h]")
    ax.set_ylabel("force at the wheels [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("Tractive force per gear and resistive force")
    save(fig, save_as, formats)
    return out


# ----------------------------------------------------------------------------- run figures

def track_xy(s_m, curvature_1pm, step_curvature_1pm=None):
    """Track coordinates [m] from heading = integral of curvature ds, starting at (0, 0) heading +x.

    With ``step_curvature_1pm`` (the mesh's curvature of each step, n - 1 values) every step is
    an exact arc (heading +k ds, chord at the mid heading), so a closed lap of arcs closes;
    otherwise the node curvatures are integrated by the trapezoid rule.
    """
    s = np.asarray(s_m, dtype=float)
    h = np.diff(s)
    if step_curvature_1pm is not None:
        kc = np.asarray(step_curvature_1pm, dtype=float)
    else:
        k = np.asarray(curvature_1pm, dtype=float)
        kc = 0.5 * (k[1:] + k[:-1])
    psi = np.concatenate(([0.0], np.cumsum(kc * h)))
    psi_mid = 0.5 * (psi[1:] + psi[:-1])
    chord = h * np.sinc(kc * h / (2.0 * np.pi))  # 2 sin(k h / 2) / k
    x = np.concatenate(([0.0], np.cumsum(np.cos(psi_mid) * chord)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(psi_mid) * chord)))
    return x, y


def plot_track_map(result, save_as=None, label=None, formats=FORMATS):
    """Fig. 5: the track map coloured by speed."""
    ch = result.channels
    mesh = result.info.get("mesh")
    step_k = getattr(mesh, "cell_curvature_1pm", None)
    if step_k is not None and len(step_k) != len(ch) - 1:
        step_k = None
    x, y = track_xy(ch["s_m"], ch["curvature_1pm"], step_k)
    v = ch["v_mps"].to_numpy()
    fig, ax = plt.subplots(figsize=(6.5, 5.5), layout="constrained")
    sc = ax.scatter(x, y, c=v * MPS_TO_KMH, s=4, cmap="viridis")
    ax.plot([x[0]], [y[0]], "r>", ms=8, label="start")
    cb = fig.colorbar(sc, ax=ax)
    cb.set_label("speed [km/h]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    lab = label or result.vehicle_name
    ax.set_title(f"{result.track_name}: speed of {lab}")
    ax.legend(fontsize=8)
    off = sc.get_offsets()
    out = {lab: {"x_m": np.asarray(off[:, 0], dtype=float), "y_m": np.asarray(off[:, 1], dtype=float),
                 "v_mps": np.asarray(sc.get_array(), dtype=float) / MPS_TO_KMH}}
    save(fig, save_as, formats)
    return out


def _overlay(results, labels, save_as, xcol, ycol, xlabel, ylabel, title, fx=1.0, fy=1.0, style="-",
             formats=FORMATS):
    results = _list(results)
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    out = {}
    for res, lab in zip(results, _labels(results, labels)):
        ch = res.channels
        x, y = ch[xcol].to_numpy(), ch[ycol].to_numpy()
        line, = ax.plot(x * fx, y * fy, style, ms=3, label=lab)
        xd, yd = _xy(line)
        out[lab] = {"x": xd / fx, ycol: yd / fy}
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    save(fig, save_as, formats)
    return out


def plot_speed(results, save_as=None, labels=None, formats=FORMATS):
    """Fig. 6: speed vs distance, several cars overlaid."""
    out = _overlay(results, labels, save_as, "s_m", "v_mps", "distance [m]", "speed [km/h]",
                   f"Speed vs distance: {_list(results)[0].track_name}", fy=MPS_TO_KMH, formats=formats)
    return {k: {"s_m": d["x"], "v_mps": d["v_mps"]} for k, d in out.items()}


def plot_lateral(results, save_as=None, labels=None, formats=FORMATS):
    """Fig. 7: lateral acceleration vs distance."""
    out = _overlay(results, labels, save_as, "s_m", "ay_mps2", "distance [m]", "lateral acceleration [g]",
                   f"Lateral acceleration vs distance: {_list(results)[0].track_name}", fy=MPS2_TO_G,
                   formats=formats)
    return {k: {"s_m": d["x"], "ay_mps2": d["ay_mps2"]} for k, d in out.items()}


def _radius(ch):
    k = ch["curvature_1pm"].to_numpy()
    mask = k != 0.0
    return 1.0 / np.abs(k[mask]), mask


def plot_ay_vs_radius(results, save_as=None, labels=None, formats=FORMATS):
    """Fig. 8: lateral acceleration (magnitude) vs corner radius, at every cornering node."""
    results = _list(results)
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    out = {}
    for res, lab in zip(results, _labels(results, labels)):
        ch = res.channels
        r, mask = _radius(ch)
        ay = np.abs(ch["ay_mps2"].to_numpy()[mask])
        line, = ax.plot(r, ay * MPS2_TO_G, "o", ms=3, alpha=0.6, label=lab)
        x, y = _xy(line)
        out[lab] = {"radius_m": x, "ay_abs_mps2": y * G_MPS2}
    ax.set_xscale("log")
    ax.set_xlabel("corner radius [m]")
    ax.set_ylabel("|lateral acceleration| [g]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"Lateral acceleration vs corner radius: {results[0].track_name}")
    save(fig, save_as, formats)
    return out


def plot_gg(results, save_as=None, labels=None, formats=FORMATS):
    """The g-g diagram: longitudinal vs lateral acceleration at every node."""
    results = _list(results)
    fig, ax = plt.subplots(figsize=(5.5, 5.5), layout="constrained")
    out = {}
    for res, lab in zip(results, _labels(results, labels)):
        ch = res.channels
        line, = ax.plot(ch["ay_mps2"] * MPS2_TO_G, ch["ax_mps2"] * MPS2_TO_G, ".", ms=2, label=lab)
        x, y = _xy(line)
        out[lab] = {"ay_mps2": x * G_MPS2, "ax_mps2": y * G_MPS2}
    ax.axhline(0, color="0.5", lw=0.5)
    ax.axvline(0, color="0.5", lw=0.5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("lateral acceleration [g]")
    ax.set_ylabel("longitudinal acceleration [g]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"g-g diagram: {results[0].track_name}")
    save(fig, save_as, formats)
    return out


RUN_FIGURES = {
    "speed": plot_speed,
    "lateral": plot_lateral,
    "ay_vs_radius": plot_ay_vs_radius,
    "gg": plot_gg,
}


def write_plots(results, directory, *, vehicles=(), labels=None, prefix="") -> list[Path]:
    """Write every figure for ``results`` (one Result per car, same track) to ``directory``.

    ``vehicles`` (the Vehicle objects, same order) adds the engine and tractive-force figures;
    ``labels`` name the cars in the legends (default: the vehicle names); ``prefix`` starts
    every file name (e.g. ``"endurance_"``).  Returns the written paths (PNG and SVG).
    """
    from qsslap_vehicle.errors import InputError

    results = _list(results)
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(directory, None, f"cannot create the plots directory ({exc.strerror})") from None
    labels = _labels(results, labels) if results else (labels or None)
    written = []

    def stem(name):
        return d / f"{prefix}{name}"

    if vehicles:
        vl = labels if labels is not None and len(labels) == len(vehicles) else None
        plot_engine(vehicles, stem("engine"), vl)
        plot_tractive_force(vehicles, stem("tractive_force"), vl)
        written += [stem("engine"), stem("tractive_force")]
    for name, func in RUN_FIGURES.items():
        if results:
            func(results, stem(name), labels)
            written.append(stem(name))
    for i, (res, lab) in enumerate(zip(results, labels or [])):
        name = "track_map" if len(results) == 1 else f"track_map_{i + 1}"
        plot_track_map(res, stem(name), lab)
        written.append(stem(name))
    return [w.with_name(w.name + "." + ext) for w in written for ext in FORMATS]
