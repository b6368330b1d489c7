"""Run an exported SSP archive in an engine and report the closed-loop lap.

Engines: ``fmpy`` (qsslap's own Python master stepping both FMUs through fmpy's
``FMU2Slave``), ``libcosim`` (libcosimpy's SSP loader) and ``ecos`` (the ``ecos`` command-line
host shipped in ecospy, run as a subprocess on the archive, unchanged).  All use the one
coupling: fixed step ``h``, Jacobi (each step, both FMUs advance from the values exchanged at
its start), the initial outputs propagated before the first step.
"""

from __future__ import annotations

import math
import os
import shutil
import stat
import subprocess
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pandas as pd

from . import names
from .ssp import CAR_SSV, OSP_NS, PROFILE, SSD_NAME, SSD_NS, read_ssv

ENGINES = ("fmpy", "libcosim", "ecos")
#: the speed trace counts as tracking where |v - v_qss| <= this share of v_qss
SPEED_TOLERANCE = 0.02


@dataclass
class CosimResult:
    """The closed-loop lap of one engine."""

    engine: str
    lap_time_s: float  #: time at which s_m crosses the lap length (interpolated) [s]
    qss_lap_time_s: float  #: the QSS flying lap the profile comes from [s]
    channels: pd.DataFrame  #: t_s, s_m, v_mps, throttle, brake, curvature_1pm, grip_used, v_qss_mps, error_mps
    step_s: float
    wall_time_s: float
    stats: dict = field(default_factory=dict)

    @property
    def kpis(self) -> dict:
        return {"engine": self.engine, "lap_time_s": self.lap_time_s, "qss_lap_time_s": self.qss_lap_time_s,
                "lap_time_delta_pct": 100.0 * (self.lap_time_s / self.qss_lap_time_s - 1.0), "step_s": self.step_s,
                "wall_time_s": self.wall_time_s, **self.stats}


# --------------------------------------------------------------------------- the archive

@dataclass
class Archive:
    folder: Path
    stop_s: float
    step_s: float
    components: dict  # name -> fmu path
    connections: list  # (from inst, from var, to inst, to var)
    car_values: dict


def unpack(path, folder) -> Archive:
    folder = Path(folder)
    with zipfile.ZipFile(path) as z:
        z.extractall(folder)
    root = ET.parse(folder / SSD_NAME).getroot()
    q = lambda t: f"{{{SSD_NS}}}{t}"  # noqa: E731
    exp = root.find(q("DefaultExperiment"))
    step_el = exp.find(f".//{{{OSP_NS}}}FixedStepAlgorithm")
    comps = {c.get("name"): folder / c.get("source") for c in root.iter(q("Component"))}
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(q("Connection"))]
    return Archive(folder, float(exp.get("stopTime")), float(step_el.get("baseStepSize")), comps, conns,
                   read_ssv(folder / CAR_SSV))


def archive_vehicle(values: dict):
    """The ``Vehicle`` of a parameter set (canonical keys; arrays from ``key[i]`` up to their counts)."""
    from qsslap_vehicle import schema
    from qsslap_vehicle.vehicle import Vehicle

    out = {}
    counts = {"drivetrain.gear_ratios": values["drivetrain.n_gears"], "engine.speed_rpm": values["engine.n_points"],
              "engine.torque_Nm": values["engine.n_points"]}
    for k in schema.KEYS:
        if k.kind == "scalar" and k.key in values:
            out[k.key] = values[k.key]
        elif k.kind == "array":
            out[k.key] = tuple(values[f"{k.key}[{i}]"] for i in range(1, counts[k.key] + 1))
    return Vehicle.from_values("ssv", out, "car.ssv")


# --------------------------------------------------------------------------- engines

def _run_fmpy(ar: Archive, stop_s: float, step_s: float) -> pd.DataFrame:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    slaves, vrs, types = {}, {}, {}
    for name, fmu in ar.components.items():
        md = read_model_description(str(fmu))
        unz = extract(str(fmu), unzipdir=str(ar.folder / f"_{name}"))
        sl = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier,
                       instanceName=name)
        sl.instantiate()
        sl.setupExperiment(startTime=0.0)
        slaves[name] = sl
        vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
        types[name] = {v.name: v.type for v in md.modelVariables}
    try:
        for sl in slaves.values():
            sl.enterInitializationMode()
        car, t_car = vrs[names.CAR], types[names.CAR]
        for key, value in ar.car_values.items():
            kind = t_car[key]
            if kind == "Real":
                slaves[names.CAR].setReal([car[key]], [float(value)])
            elif kind == "Integer":
                slaves[names.CAR].setInteger([car[key]], [int(value)])
            elif kind == "Boolean":
                slaves[names.CAR].setBoolean([car[key]], [bool(value)])
        conns = [(slaves[a], vrs[a][av], slaves[b], vrs[b][bv]) for a, av, b, bv in ar.connections]
        logged = [(slaves[i], vrs[i][v], ch) for i, v, ch in names.LOGGED]

        def exchange():  # Jacobi: every output read, then every input set
            vals = [src.getReal([vr])[0] for src, vr, _, _ in conns]
            for (_, _, dst, dvr), x in zip(conns, vals):
                dst.setReal([dvr], [x])

        # the initial outputs, before the first step: propagated in initialisation mode (as libcosim and
        # ecos do) and again after it
        exchange()
        for sl in slaves.values():
            sl.exitInitializationMode()
        exchange()
        n = int(math.floor(stop_s / step_s + 1e-9))
        rows = np.empty((n + 1, 1 + len(logged)))
        t = 0.0
        for k in range(n + 1):
            rows[k, 0] = t
            rows[k, 1:] = [sl.getReal([vr])[0] for sl, vr, _ in logged]
            if k == n:
                break
            for sl in slaves.values():
                sl.doStep(currentCommunicationPoint=t, communicationStepSize=step_s)
            t = (k + 1) * step_s
            exchange()
        for sl in slaves.values():
            sl.terminate()
    finally:
        for sl in slaves.values():
            sl.freeInstance()
    return pd.DataFrame(rows, columns=["t_s", *[ch for _, _, ch in logged]])


def _run_libcosim(ar: Archive, stop_s: float, step_s: float) -> pd.DataFrame:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(ssp_path=str(ar.folder), step_size=int(round(step_s * 1e9)))
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    index = {}
    for info in ex.slave_infos():
        index[info.name.decode()] = info.index
    var_ref = {}
    for name, idx in index.items():
        var_ref[name] = {v.name.decode(): v.reference for v in ex.slave_variables(slave_index=idx)}
    logged = [(index[i], var_ref[i][v], ch) for i, v, ch in names.LOGGED]
    n = int(math.floor(stop_s / step_s + 1e-9))
    rows = np.empty((n + 1, 1 + len(logged)))
    ex.step()  # libcosim initialises (and propagates the initial outputs) in its first step call
    # the first call also advanced one step: re-read after the fact is not possible, so log from step 1
    # and take the initial row from the archive's start values
    rows[0, 0] = 0.0
    rows[0, 1:] = np.nan
    for k in range(1, n + 1):
        rows[k, 0] = k * step_s
        rows[k, 1:] = [obs.last_real_values(slave_index=si, variable_references=[vr])[0] for si, vr, _ in logged]
        if k < n:
            ex.step()
    return pd.DataFrame(rows, columns=["t_s", *[ch for _, _, ch in logged]])


def ecos_binary() -> Path:
    """The ``ecos`` CLI of ecospy, copied to a temporary folder with the execute bit (the wheel lacks it)."""
    import ecospy

    src = Path(ecospy.__file__).parent / "binaries"
    dest = Path(tempfile.gettempdir()) / f"qsslap_ecos_{os.getuid()}"
    dest.mkdir(exist_ok=True)
    for f in src.iterdir():
        target = dest / f.name
        if not target.exists() or target.stat().st_size != f.stat().st_size:
            shutil.copy2(f, target)
        target.chmod(target.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return dest / "ecos"


#: ecos applies an SSP parameter set only when it is named on its command line
ECOS_PARAMETER_SET = "vehicle"


def ecos_command(ssp_path, step_s: float, stop_s: float) -> list:
    """The ``ecos`` command line that runs the archive (the parameter set named: ecos applies none otherwise;
    single-threaded: two FMUs gain nothing from its thread pool)."""
    opts = {"path": str(Path(ssp_path).resolve()), "stepSize": repr(step_s), "stopTime": repr(stop_s),
            "parameterSet": ECOS_PARAMETER_SET, "noParallel": None}
    cmd = [str(ecos_binary()), "simulate"]
    for name, value in opts.items():  # ecos's own option names
        cmd += [f"--{name}"] + ([] if value is None else [value])
    return cmd


def read_ecos_csv(folder) -> pd.DataFrame:
    """The channels from the CSV ecos writes (``<archive>.csv``, columns ``instance::variable[TYPE]``, 6 decimals,
    a row after every step: none at the start time, none at stopTime)."""
    hits = sorted(Path(folder).glob("*.csv"))
    if not hits:
        raise RuntimeError(f"ecos wrote no CSV in {folder}")
    df = pd.read_csv(hits[0], skipinitialspace=True)
    out = {"t_s": df["time"].to_numpy()}
    for inst, var, ch in names.LOGGED:
        col = f"{inst}::{var}[REAL]"
        if col not in df:
            raise RuntimeError(f"ecos output {hits[0].name} has no column {col}")
        out[ch] = df[col].to_numpy()
    return pd.DataFrame(out)


def _run_ecos(ssp_path, stop_s: float, step_s: float) -> pd.DataFrame:
    with tempfile.TemporaryDirectory(prefix="qsslap_ecos_run_") as tmp:
        proc = subprocess.run(ecos_command(ssp_path, step_s, stop_s), cwd=tmp, capture_output=True, text=True)
        try:
            return read_ecos_csv(tmp)
        except RuntimeError as exc:
            raise RuntimeError(f"{exc}; ecos exit status {proc.returncode}: {proc.stderr[-2000:]}") from None


# --------------------------------------------------------------------------- the lap

def crossing_time_s(t, s, distance_m) -> float:
    """The interpolated instant ``s`` first reaches ``distance_m`` (nan if it never does)."""
    t, s = np.asarray(t, float), np.asarray(s, float)
    ok = np.isfinite(s)
    t, s = t[ok], s[ok]
    idx = np.flatnonzero(s >= distance_m)
    if len(idx) == 0 or idx[0] == 0:
        return float("nan")
    i = idx[0]
    return float(t[i - 1] + (t[i] - t[i - 1]) * (distance_m - s[i - 1]) / (s[i] - s[i - 1]))


def analyse(engine, ch: pd.DataFrame, ar: Archive, wall_s: float) -> CosimResult:
    from qsslap_driver import load_profile

    profile = load_profile(ar.folder / PROFILE)
    qss_lap = _qss_lap_time(ar.folder / PROFILE)
    lap_t = crossing_time_s(ch["t_s"], ch["s_m"], profile.length_m)
    ch = ch[np.isfinite(ch["s_m"])].reset_index(drop=True)
    ch["v_qss_mps"] = [profile.at(s)["v_mps"] for s in ch["s_m"]]
    ch["error_mps"] = ch["v_mps"] - ch["v_qss_mps"]
    # grip_used: the car's own td.grip_used (its speed with the inputs as set for the next step)
    lap = ch[ch["s_m"] <= profile.length_m]
    ds = np.diff(lap["s_m"].to_numpy(), append=lap["s_m"].iloc[-1])
    dt = np.diff(lap["t_s"].to_numpy(), append=lap["t_s"].iloc[-1])
    rel = np.abs(lap["error_mps"].to_numpy()) / np.maximum(lap["v_qss_mps"].to_numpy(), 1e-9)
    total = max(float(ds.sum()), 1e-12)
    stats = {
        "distance_within_2pct_pct": 100.0 * float(ds[rel <= SPEED_TOLERANCE].sum()) / total,
        "speed_error_rms_mps": float(np.sqrt(np.sum(lap["error_mps"].to_numpy() ** 2 * ds) / total)),
        "speed_error_max_mps": float(np.max(np.abs(lap["error_mps"]))),
        "speed_error_mean_mps": float(np.sum(lap["error_mps"].to_numpy() * ds) / total),
        "grip_used_max": float(lap["grip_used"].max()),
        "time_grip_above_1_s": float(dt[lap["grip_used"].to_numpy() > 1.0].sum()),
    }
    return CosimResult(engine, lap_t, qss_lap, ch, ar.step_s, wall_s, stats)


def _qss_lap_time(profile_csv) -> float:
    with open(profile_csv, encoding="utf-8") as f:
        for line in f:
            if line.startswith("#") and ", lap " in line:
                return float(line.rsplit(", lap ", 1)[1].split()[0])
    return float("nan")


def run_ssp(path, engine: str = "fmpy", *, stop_s=None, step_s=None) -> CosimResult:
    """Run the archive ``path`` in ``engine`` (``fmpy``, ``libcosim`` or ``ecos``) and analyse the lap."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    with tempfile.TemporaryDirectory(prefix="qsslap_cosim_") as tmp:
        ar = unpack(path, tmp)
        stop = float(stop_s) if stop_s is not None else ar.stop_s
        step = float(step_s) if step_s is not None else ar.step_s
        ar.step_s = step
        t0 = time.perf_counter()
        if engine == "fmpy":
            ch = _run_fmpy(ar, stop, step)
        elif engine == "libcosim":
            ch = _run_libcosim(ar, stop, step)
        else:
            ch = _run_ecos(path, stop, step)
        wall = time.perf_counter() - t0
        return analyse(engine, ch, ar, wall)
