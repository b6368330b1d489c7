"""Run an exported SSP archive in an engine and report the closed-loop lap.

Engines: ``fmpy`` (qsslap's own Python master stepping both FMUs through fmpy's
``FMU2Slave``), ``libcosim`` (libcosimpy's SSP loader) and ``ecos`` (the ``ecos`` command-line
host shipped in ecospy, run as a subprocess on the archive, unchanged).  All use the one
coupling: fixed step ``h``, Jacobi (each step, both FMUs advance from the values exchanged at
its start), the initial outputs propagated before the first step.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import stat
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pandas as pd

from qsslap_vehicle.errors import ArgumentError, InputError

from . import names
from .format import FMU_TYPE, MAX_STEPS, OSP_NS, PROFILE, SSD_NAME, SSD_NS, SSV_NS

#: the engines an SSP archive runs in: qsslap's own Jacobi master on fmpy, libcosim, and the ``ecos`` host
ENGINES = ("fmpy", "libcosim", "ecos")
#: the speed trace counts as tracking where |v - v_qss| <= this share of v_qss
SPEED_TOLERANCE = 0.02


@dataclass
class CosimResult:
    """The closed-loop lap of one engine, as :func:`qsslap.cosim.run_ssp` returns it.

    Attributes
    ----------
    engine : str
        The engine that ran it (``fmpy``, ``libcosim`` or ``ecos``).
    lap_time_s : float
        Closed-loop lap time [s]: when ``s_m`` crosses the lap length (interpolated); NaN where
        the car did not finish the lap in the run's time.
    qss_lap_time_s : float
        The QSS flying lap the driver's profile comes from [s].
    channels : pandas.DataFrame
        One row per communication step: ``t_s`` [s], ``s_m`` [m], ``v_mps`` [m/s], ``throttle``,
        ``brake`` [0..1], ``curvature_1pm`` [1/m], ``grip_used``, ``v_qss_mps`` (the QSS speed at
        ``s_m``) and ``error_mps`` (``v_mps - v_qss_mps``) [m/s].
    step_s : float
        Communication step [s].
    wall_time_s : float
        Wall time of the run [s].
    stats : dict
        The speed tracking over the lap: ``distance_within_2pct_pct`` [%],
        ``speed_error_rms_mps``, ``speed_error_max_mps``, ``speed_error_mean_mps`` [m/s],
        ``grip_used_max`` and ``time_grip_above_1_s`` [s].
    """

    engine: str
    lap_time_s: float  #: time at which s_m crosses the lap length (interpolated) [s]
    qss_lap_time_s: float  #: the QSS flying lap the profile comes from [s]
    channels: pd.DataFrame  #: t_s, s_m, v_mps, throttle, brake, curvature_1pm, grip_used, v_qss_mps, error_mps
    step_s: float
    wall_time_s: float
    stats: dict = field(default_factory=dict)

    @property
    def kpis(self) -> dict:
        """The run's figures as one flat dict (what ``qsslap cosim run`` prints as JSON): ``engine``,
        ``lap_time_s``, ``qss_lap_time_s``, ``lap_time_delta_pct`` [%] (closed loop against QSS),
        ``step_s``, ``wall_time_s`` [s] and the entries of ``stats``.
        """
        return {"engine": self.engine, "lap_time_s": self.lap_time_s, "qss_lap_time_s": self.qss_lap_time_s,
                "lap_time_delta_pct": 100.0 * (self.lap_time_s / self.qss_lap_time_s - 1.0), "step_s": self.step_s,
                "wall_time_s": self.wall_time_s, **self.stats}


# --------------------------------------------------------------------------- the archive

#: an SSD, SSV or profile CSV in the archive larger than this is refused unread (qsslap's are 10-500 kB)
MAX_TEXT_BYTES = 64 * 2**20
#: the FMI version every engine here runs (fmpy's FMU2Slave; the archive qsslap writes)
FMI_VERSION = "2.0"
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


@dataclass
class Archive:
    folder: Path  #: the unpacked archive (checked)
    stop_s: float
    step_s: float
    components: dict  # name -> fmu path (inside ``folder`` unless outside sources were allowed)
    connections: list  # (from inst, from var, to inst, to var)
    car_values: dict
    source: Path = None  #: the archive file
    work: Path = None  #: the temporary folder the archive and its FMUs are unpacked in
    models: dict = field(default_factory=dict)  #: name -> fmpy ModelDescription (checked)
    profile: object = None  #: the driver's target profile (qsslap_driver.Profile)
    qss_lap_time_s: float = float("nan")


def _q(tag):
    return f"{{{SSD_NS}}}{tag}"


def _shown(text) -> str:
    """A name from the archive as an error shows it (one line, bounded)."""
    text = str(text).encode("unicode_escape").decode("ascii")
    return repr(text if len(text) <= 80 else text[:80] + "...")


def _number(source, field, text, what) -> float:
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise InputError(source, field, f"{what} {_shown(text)} is not a number") from None
    if not math.isfinite(x):
        raise InputError(source, field, f"{what} is {text!r}, not a finite number")
    return x


def check_steps(source, field, stop_s: float, step_s: float) -> int:
    """The number of communication steps of a run to ``stop_s`` by ``step_s`` (both finite, positive), or
    InputError: none at all, or more than :data:`MAX_STEPS`."""
    if not (math.isfinite(stop_s) and stop_s > 0):
        raise InputError(source, field, f"stop time {stop_s!r} s must be a finite number > 0")
    if not (math.isfinite(step_s) and step_s > 0):
        raise InputError(source, field, f"step {step_s!r} s must be a finite number > 0")
    steps = stop_s / step_s
    if steps > MAX_STEPS:
        raise InputError(source, field, f"stop time {stop_s:g} s at step {step_s:g} s is {steps:.3g} steps, more "
                                        f"than the {MAX_STEPS:,} a run may take")
    n = int(math.floor(steps + 1e-9))
    if n < 1:
        raise InputError(source, field, f"the step {step_s:g} s is longer than the stop time {stop_s:g} s")
    return n


def _experiment(path, root) -> tuple[float, float]:
    exp = root.find(_q("DefaultExperiment"))
    if exp is None:
        raise InputError(path, SSD_NAME, "has no DefaultExperiment (its stopTime ends the run)")
    if exp.get("stopTime") is None:
        raise InputError(path, f"{SSD_NAME}: DefaultExperiment", "has no stopTime")
    stop = _number(path, f"{SSD_NAME}: DefaultExperiment stopTime", exp.get("stopTime"), "stopTime")
    if exp.get("startTime") is not None and _number(path, f"{SSD_NAME}: DefaultExperiment startTime",
                                                   exp.get("startTime"), "startTime") != 0.0:
        raise InputError(path, f"{SSD_NAME}: DefaultExperiment startTime", "must be 0 (the engines start at 0 s)")
    algo = exp.find(f".//{{{OSP_NS}}}FixedStepAlgorithm")
    if algo is None or algo.get("baseStepSize") is None:
        raise InputError(path, f"{SSD_NAME}: DefaultExperiment", "has no fixed step (the OSP annotation "
                                                                 "FixedStepAlgorithm baseStepSize)")
    step = _number(path, f"{SSD_NAME}: FixedStepAlgorithm baseStepSize", algo.get("baseStepSize"), "baseStepSize")
    check_steps(path, f"{SSD_NAME}: DefaultExperiment", stop, step)
    return stop, step


def _resolve(path: Path, folder: Path, ref, field: str, allow_outside: bool) -> Path:
    """The file an archive's reference ``ref`` (a component's source, a parameter binding's) names: a path inside
    the unpacked archive ``folder``; an absolute one or one that leaves the archive only with ``allow_outside``
    (then relative to the archive file as if it were a folder: ``lap.ssp/../car.fmu`` is ``car.fmu`` beside it)."""
    if not ref or not ref.strip():
        raise InputError(path, field, "is empty")
    if "\0" in ref or "\\" in ref:
        raise InputError(path, field, f"{_shown(ref)} is not a path (a NUL or a backslash)")
    if _SCHEME.match(ref) and not ref.startswith("/"):
        raise InputError(path, field, f"{_shown(ref)} is a URI: only a path inside the archive is a source")
    root = folder.resolve()
    inside = (root / ref).resolve() if not ref.startswith("/") else None
    if inside is not None and inside.is_relative_to(root):
        if not inside.is_file():
            raise InputError(path, field, f"{_shown(ref)} is not a file in the archive")
        return inside
    if not allow_outside:
        raise InputError(path, field, f"{_shown(ref)} is outside the archive (refused: it would load a file from "
                                      "elsewhere; allowed only where asked for: allow_outside_sources)")
    outside = Path(os.path.normpath(ref if ref.startswith("/") else Path(path).absolute() / ref))
    if not outside.is_file():
        raise InputError(path, field, f"{_shown(ref)} ({outside}) is not a file")
    return outside


def _inside(root_dir: Path, element, source: Path, tag, moved: list) -> Path:
    """``source`` where it is inside the archive; an outside file (allowed by the caller) copied into it as
    ``resources/qsslap-outside-<tag><suffix>`` and ``element``'s source attribute changed to that, so every
    engine (libcosim and ecos read the SSD themselves) runs the same file (``moved`` gets ``tag``)."""
    root = root_dir.resolve()
    if source.is_relative_to(root):
        return source
    from ..io import archive
    from ..io.outputs import write_bytes

    archive.check_archive_file(source, archive.FMU_LIMITS)
    rel = f"resources/qsslap-outside-{tag}{source.suffix}"
    (root / "resources").mkdir(exist_ok=True)
    write_bytes(root / rel, source.read_bytes(), "a copy of an outside source", replace=False)
    element.set("source", rel)
    moved.append(tag)
    return root / rel


def _component_model(path, name, fmu: Path, field: str):
    """The checked model description of a component's FMU (names and sizes of its entries, modelDescription,
    FMI 2.0 co-simulation, GUID, a binary for this platform); a problem names the archive and the source."""
    from ..fmu.description import check_fmu_file, model_description
    from ..io import archive

    try:
        archive.scan(fmu, archive.FMU_LIMITS)
        check_fmu_file(fmu)
        md = model_description(fmu)
    except InputError as exc:
        raise InputError(path, f"{field} ({exc.field})" if exc.field else field, exc.problem) from None
    if md.fmiVersion != FMI_VERSION:
        raise InputError(path, field, f"is an FMI {md.fmiVersion} FMU; the co-simulation runs FMI {FMI_VERSION}")
    if not md.modelVariables:
        raise InputError(path, field, f"the FMU of component {_shown(name)} has no variables")
    return md


def _variable(path, where, md, comp, var, causalities):
    """The model variable ``var`` of component ``comp`` (a Real with one of ``causalities``), or InputError."""
    v = next((v for v in md.modelVariables if v.name == var), None)
    if v is None:
        raise InputError(path, where, f"component {_shown(comp)} has no variable {_shown(var)}")
    if v.type != "Real" or v.causality not in causalities:
        raise InputError(path, where, f"{comp}.{var} is a {v.type} {v.causality}, not a Real "
                                      f"{' or '.join(causalities)}")
    return v


_SSV_TYPES = ("Real", "Integer", "Boolean")


def _parameter_set(path, field, data: bytes, md) -> dict:
    """The values of the car's parameter set (``.ssv``), each a variable of the car FMU of the same type and
    a finite number; the vehicle they describe checked as a vehicle file is."""
    from ..io import archive

    root = archive.parse_xml(data, path, field)
    if root.tag != f"{{{SSV_NS}}}ParameterSet":
        raise InputError(path, field, f"root element is <{root.tag}>, not <ssv:ParameterSet>")
    by_name = {v.name: v for v in md.modelVariables}
    out = {}
    for p in root.iter(f"{{{SSV_NS}}}Parameter"):
        name = p.get("name")
        where = f"{field}: Parameter {_shown(name)}"
        if not name:
            raise InputError(path, field, "a Parameter has no name")
        if name in out:
            raise InputError(path, where, "is given twice")
        kids = [k for k in p if k.tag.startswith(f"{{{SSV_NS}}}")]
        tag = kids[0].tag.split("}")[1] if len(kids) == 1 else None
        if tag not in _SSV_TYPES:
            raise InputError(path, where, "needs exactly one Real, Integer or Boolean value")
        text = kids[0].get("value")
        var = by_name.get(name)
        if var is None:
            raise InputError(path, where, "the car FMU has no such variable")
        if var.type not in _SSV_TYPES or var.causality not in ("parameter", "input"):
            raise InputError(path, where, f"the car FMU's variable is a {var.type} {var.causality}, not a parameter")
        if tag == "Real":
            value = _number(path, where, text, "value")
        elif tag == "Integer":
            if text is None or not re.fullmatch(r"[+-]?\d{1,9}", text.strip()):
                raise InputError(path, where, f"value {_shown(text)} is not an integer")
            value = int(text)
        else:
            if text not in ("true", "false", "1", "0"):
                raise InputError(path, where, f"value {_shown(text)} is not true or false")
            value = text in ("true", "1")
        # set as the FMU's type (as the engines do): a Boolean from 0 or 1, an Integer from a whole number
        if var.type == "Boolean" and tag != "Boolean" and value not in (0, 1):
            raise InputError(path, where, f"value {value!r} for a Boolean variable is not 0 or 1")
        if var.type == "Integer" and (tag == "Boolean" or value != int(value)):
            raise InputError(path, where, f"value {value!r} for an Integer variable is not a whole number")
        if var.type == "Real" and tag == "Boolean":
            raise InputError(path, where, "is a Boolean, the car FMU's variable a Real")
        out[name] = value
    _check_car_values(path, field, out)
    return out


def _check_car_values(path, field, values: dict) -> None:
    """The parameter set's vehicle (qsslap's vehicle checks: positive masses, finite tables ...) and the car's
    start values (a speed >= 0, pedals in [0, 1])."""
    if names.CAR_V_START in values and not values[names.CAR_V_START] >= 0.0:
        raise InputError(path, f"{field}: {names.CAR_V_START}", f"is {values[names.CAR_V_START]!r}, must be >= 0")
    for pedal in (names.CAR_THROTTLE, names.CAR_BRAKE):
        if pedal in values and not 0.0 <= values[pedal] <= 1.0:
            raise InputError(path, f"{field}: {pedal}", f"is {values[pedal]!r}, must be in [0, 1]")
    from qsslap_vehicle import schema

    for name, x in values.items():  # each value within its hard limits (NaN, negative masses ...)
        key = name.split("[", 1)[0]
        if key in schema.BY_NAME and not isinstance(x, bool):
            problem = schema.check_value(key, float(x))
            if problem is None and key.endswith(("efficiency", "driven_weight_fraction")) and x > 1.0:
                problem = f"is a fraction and must be <= 1, got {x:g}"
            if problem:
                raise InputError(path, f"{field}: {name}", problem)
    complete = all(k.key in values or f"{k.key}[1]" in values or k.default is not None for k in schema.KEYS)
    if not complete:
        return  # a partial set: the rest is the FMU's default vehicle
    try:
        archive_vehicle(values)
    except InputError as exc:
        raise InputError(path, f"{field}: {exc.field}" if exc.field else field, exc.problem) from None


def _profile(path, folder: Path):
    from qsslap_driver import read_profile_text

    from ..io import archive

    data = archive.read_file(folder / PROFILE, path, PROFILE, MAX_TEXT_BYTES)
    try:
        text = data.decode("utf-8")
        profile = read_profile_text(text, PROFILE)
    except UnicodeDecodeError:
        raise InputError(path, PROFILE, "is not UTF-8 text") from None
    except ValueError as exc:
        problem = str(exc).removeprefix(f"{PROFILE}: ")
        raise InputError(path, PROFILE, problem) from None
    if not (math.isfinite(profile.length_m) and profile.length_m > 0):
        raise InputError(path, f"{PROFILE}: length_m", f"is {profile.length_m!r}, must be a finite length > 0")
    return profile, _qss_lap_time(text)


def unpack(path, folder, *, allow_outside_sources: bool = False) -> Archive:
    """The SSP archive ``path`` unpacked into ``folder`` (a work folder, made if missing: the archive goes to
    ``folder/ssp``) and checked before anything runs: the unpacker's rules (``qsslap.io.archive``), the SSD
    (well-formed, no DOCTYPE; a DefaultExperiment with a finite positive stopTime and fixed step, at most
    :data:`MAX_STEPS` steps), components ``car`` and ``driver`` whose sources are FMI 2.0 co-simulation FMUs
    inside the archive (outside only with ``allow_outside_sources``), connections between their Real
    variables, the car's parameter set, the profile.  Every problem is an InputError naming the archive and
    the element."""
    from ..io import archive

    path = Path(path)
    work = Path(folder)
    work.mkdir(parents=True, exist_ok=True)
    root_dir = archive.unpack(path, work / "ssp", archive.SSP_LIMITS)
    root = archive.parse_xml(archive.read_file(root_dir / SSD_NAME, path, SSD_NAME, MAX_TEXT_BYTES), path, SSD_NAME)
    if root.tag != _q("SystemStructureDescription"):
        raise InputError(path, SSD_NAME, f"root element is <{root.tag}>, not <ssd:SystemStructureDescription>")
    stop, step = _experiment(path, root)
    comps, models, bindings, moved = {}, {}, {}, []
    for c in root.iter(_q("Component")):
        name = c.get("name")
        if not name:
            raise InputError(path, SSD_NAME, "a Component has no name")
        where = f"{SSD_NAME}: Component {_shown(name)}"
        if name in comps:
            raise InputError(path, where, "is given twice")
        if c.get("type", FMU_TYPE) != FMU_TYPE:
            raise InputError(path, where, f"type {_shown(c.get('type'))} is not an FMU ({FMU_TYPE})")
        if c.get("source") is None:
            raise InputError(path, where, "has no source (the FMU it runs)")
        comps[name] = _inside(root_dir, c, _resolve(path, root_dir, c.get("source"), f"{where} source",
                                                    allow_outside_sources), len(comps), moved)
        bindings[name] = [_inside(root_dir, b, _resolve(path, root_dir, b.get("source"),
                                                        f"{where} ParameterBinding source", allow_outside_sources),
                                  f"{len(comps)}-{k}", moved)
                          for k, b in enumerate(c.iter(_q("ParameterBinding"))) if b.get("source") is not None]
    if moved:
        from ..io.outputs import write_bytes

        # every engine reads this SSD: the outside files, copied in, are named where they now are
        write_bytes(root_dir / SSD_NAME, ET.tostring(root, encoding="UTF-8", xml_declaration=True), "the SSD")
    for needed in (names.CAR, names.DRIVER):
        if needed not in comps:
            raise InputError(path, SSD_NAME, f"has no Component named {needed!r} (qsslap's closed loop: "
                                             f"{names.CAR} and {names.DRIVER})")
    extra = sorted(set(comps) - {names.CAR, names.DRIVER})
    if extra:
        raise InputError(path, f"{SSD_NAME}: Component {_shown(extra[0])}", f"is not one of qsslap's closed loop "
                                                                           f"({names.CAR}, {names.DRIVER})")
    for name, fmu in comps.items():
        models[name] = _component_model(path, name, fmu, f"{SSD_NAME}: Component {_shown(name)} source")
    conns = []
    for c in root.iter(_q("Connection")):
        a, av, b, bv = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
        where = f"{SSD_NAME}: Connection {_shown(a)}.{_shown(av)} -> {_shown(b)}.{_shown(bv)}"
        for inst in (a, b):
            if inst not in comps:
                raise InputError(path, where, f"names no component of the system ({_shown(inst)})")
        _variable(path, where, models[a], a, av, ("output",))
        _variable(path, where, models[b], b, bv, ("input",))
        conns.append((a, av, b, bv))
    for inst, var, _ in names.LOGGED:
        _variable(path, f"{SSD_NAME}: Component {inst!r}", models[inst], inst, var, ("output",))
    if not bindings[names.CAR]:
        raise InputError(path, f"{SSD_NAME}: Component {names.CAR!r}", "has no ParameterBinding source (the "
                                                                        "vehicle's parameter set, .ssv)")
    ssv = bindings[names.CAR][0]
    label = ssv.relative_to(root_dir.resolve()).as_posix() if ssv.is_relative_to(root_dir.resolve()) else str(ssv)
    values = _parameter_set(path, label, archive.read_file(ssv, path, label, MAX_TEXT_BYTES), models[names.CAR])
    profile, qss_lap = _profile(path, root_dir)
    return Archive(root_dir, stop, step, comps, conns, values, source=path, work=work, models=models,
                   profile=profile, qss_lap_time_s=qss_lap)


def archive_vehicle(values: dict):
    """The ``Vehicle`` of a parameter set (canonical keys; arrays from ``key[i]`` up to their counts)."""
    from qsslap_vehicle import schema
    from qsslap_vehicle.vehicle import Vehicle

    out = {}
    counts = {}
    for key, count in (("drivetrain.gear_ratios", "drivetrain.n_gears"), ("engine.speed_rpm", "engine.n_points"),
                       ("engine.torque_Nm", "engine.n_points")):
        have = 0
        while f"{key}[{have + 1}]" in values:
            have += 1
        n = values.get(count, have)
        if not 1 <= n <= have:
            raise InputError("car.ssv", count, f"is {n!r}: must be 1 to the {have} entries {key}[i] given")
        counts[key] = n
    for k in schema.KEYS:
        if k.kind == "scalar" and k.key in values:  # a Boolean (engine.electric) is the canonical 0/1
            out[k.key] = float(values[k.key]) if isinstance(values[k.key], bool) else values[k.key]
        elif k.kind == "array":
            out[k.key] = tuple(values[f"{k.key}[{i}]"] for i in range(1, counts[k.key] + 1))
    return Vehicle.from_values("ssv", out, "car.ssv")


# --------------------------------------------------------------------------- engines

def _fmi_error():
    try:
        from fmpy.fmi1 import FMICallException  # fmpy >= 0.3.20
    except ImportError:  # pragma: no cover - older fmpy raises plain exceptions
        return Exception
    return FMICallException


def _run_fmpy(ar: Archive, stop_s: float, step_s: float) -> pd.DataFrame:
    from fmpy.fmi2 import FMU2Slave

    from ..io import archive

    fmi_error = _fmi_error()
    slaves, vrs, types = {}, {}, {}
    where = None
    try:
        for i, (name, fmu) in enumerate(ar.components.items()):
            # unpacked by the one unpacker into a folder named by its index (never by the component's name)
            where = f"{SSD_NAME}: Component {_shown(name)}"
            md = ar.models[name]
            (ar.work / "fmus").mkdir(exist_ok=True)
            unz = archive.unpack(fmu, ar.work / "fmus" / str(i), archive.FMU_LIMITS)
            cwd = os.getcwd()
            try:
                sl = FMU2Slave(guid=md.guid, unzipDirectory=str(unz), modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=name)
                sl.instantiate()
            except fmi_error:
                raise
            except Exception as exc:  # noqa: BLE001 - fmpy: a plain Exception (NULL instance), OSError (library)
                os.chdir(cwd)  # fmpy leaves the process in the library's folder when loading it fails
                problem = " ".join(str(exc).replace(str(unz), "<its unpacked copy>").split())  # no temporary path
                raise InputError(ar.source, where, f"the FMU cannot be loaded or instantiated ({problem}; a GUID "
                                                   "that does not match its binary, or a binary for another "
                                                   "platform)") from None
            slaves[name] = sl
            sl.setupExperiment(startTime=0.0)
            vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
            types[name] = {v.name: v.type for v in md.modelVariables}
        where = f"{SSD_NAME}: the run"
        return _step_fmpy(ar, slaves, vrs, types, stop_s, step_s)
    except fmi_error as exc:
        raise InputError(ar.source, where, f"an FMU call failed ({' '.join(str(exc).split())})") from None
    finally:
        for sl in slaves.values():
            try:
                sl.freeInstance()
            except Exception:  # noqa: BLE001 - nothing more to do for an FMU that failed
                pass


def _step_fmpy(ar: Archive, slaves, vrs, types, stop_s: float, step_s: float) -> pd.DataFrame:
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
    # one getReal per source FMU and one setReal per destination FMU a step (not one call per variable)
    reads: dict = {}  # source instance -> its value references
    writes: dict = {}  # destination instance -> [(its value reference, position of the value in `reads`)]
    for a, av, b, bv in ar.connections:
        reads.setdefault(a, []).append(vrs[a][av])
        writes.setdefault(b, []).append((vrs[b][bv], (a, len(reads[a]) - 1)))
    logged_by = {}  # instance -> (value references, columns of `rows`)
    for col, (i, v, _) in enumerate(names.LOGGED, start=1):
        refs, cols = logged_by.setdefault(i, ([], []))
        refs.append(vrs[i][v])
        cols.append(col)

    def exchange():  # Jacobi: every output read, then every input set
        vals = {a: slaves[a].getReal(refs) for a, refs in reads.items()}
        for b, targets in writes.items():
            slaves[b].setReal([vr for vr, _ in targets], [vals[a][j] for _, (a, j) in targets])

    # the initial outputs, before the first step: propagated in initialisation mode (as libcosim and
    # ecos do) and again after it
    exchange()
    for sl in slaves.values():
        sl.exitInitializationMode()
    exchange()
    n = check_steps(ar.source, "the run", stop_s, step_s)
    rows = np.empty((n + 1, 1 + len(names.LOGGED)))
    t = 0.0
    for k in range(n + 1):
        rows[k, 0] = t
        for i, (refs, cols) in logged_by.items():
            rows[k, cols] = slaves[i].getReal(refs)
        if k == n:
            break
        for sl in slaves.values():
            sl.doStep(currentCommunicationPoint=t, communicationStepSize=step_s)
        t = (k + 1) * step_s
        exchange()
    for sl in slaves.values():
        sl.terminate()
    return pd.DataFrame(rows, columns=["t_s", *[ch for _, _, ch in names.LOGGED]])


def _run_libcosim(ar: Archive, stop_s: float, step_s: float) -> pd.DataFrame:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    try:
        ex = CosimExecution.from_ssp_file(ssp_path=str(ar.folder), step_size=int(round(step_s * 1e9)))
    except Exception as exc:  # noqa: BLE001 - libcosimpy asserts; the archive passed qsslap's checks: its FMUs
        raise InputError(ar.source, None, f"libcosim cannot load the archive ({exc}; an FMU whose library "
                                          "cannot be loaded?)") from None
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
    return pd.DataFrame(rows, columns=["t_s", *[ch for _, _, ch in names.LOGGED]])


#: system libraries the helper binaries need -> the Debian/Ubuntu package that installs each
SYSTEM_LIBRARIES = {"libtbb.so.12": "libtbb12", "libstdc++.so.6": "libstdc++6", "libgcc_s.so.1": "libgcc-s1"}
_MISSING_LIBRARY = re.compile(r"error while loading shared libraries: ([^\s:]+)|([\w.+-]+\.so[.\d]*): cannot open "
                              r"shared object file")
_digests: dict[tuple, str] = {}  # (path, mtime, size) -> sha256 of an installed package's file


def missing_library(text: str, engine: str):
    """An ArgumentError (of ``engine``) naming the system library a loader message in ``text`` says is missing
    and the package that installs it, or None."""
    m = _MISSING_LIBRARY.search(text or "")
    if not m:
        return None
    lib = m.group(1) or m.group(2)
    package = SYSTEM_LIBRARIES.get(lib)
    how = f"apt-get install {package}" if package else f"install the package that provides {lib}"
    return ArgumentError("engine", f"{engine} needs the system library {lib}, which is not installed ({how})")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _package_digest(path: Path) -> str:
    st = os.stat(path)
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _digests:
        _digests[key] = _sha256(path)
    return _digests[key]


def ecos_binaries() -> Path:
    """The ``binaries`` folder of the installed ecospy (found without importing it: its import loads
    libecosc.so, which a missing libtbb12 makes fail)."""
    import importlib.util

    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.origin:
        raise ArgumentError("engine", "ecos needs ecospy, which is not installed (pip install ecospy)")
    src = Path(spec.origin).parent / "binaries"
    if not (src / "ecos").is_file():
        raise ArgumentError("engine", f"ecos: ecospy has no ecos command line ({src / 'ecos'} is missing)")
    return src


def ecos_binary() -> Path:
    """The ``ecos`` CLI of ecospy, copied with the execute bit (the wheel lacks it) into this user's private
    helper folder (``qsslap.io.cache.private_dir("helpers", "ecos")``: 0700, this user's, no link followed).

    Before every run each copy is compared with the sha256 of the installed package's own file: a copy that
    differs (or a link, or anything else planted there) is replaced through the one writer (a temporary
    file created with O_EXCL, renamed over it: a link is replaced, never followed), never run."""
    from ..io.cache import private_dir
    from ..io.outputs import atomic_write

    src = ecos_binaries()
    dest = private_dir("helpers", "ecos")
    for f in sorted(src.iterdir()):
        if not f.is_file() or f.suffix in (".exe", ".dll"):
            continue
        want = _package_digest(f)
        target = dest / f.name
        try:
            st = os.lstat(target)
        except FileNotFoundError:
            st = None
        if st is not None and stat.S_ISREG(st.st_mode) and _sha256(target) == want:
            if stat.S_IMODE(st.st_mode) != 0o700:
                os.chmod(target, 0o700)
            continue
        data = f.read_bytes()
        if hashlib.sha256(data).hexdigest() != want:  # the package changed under us: refuse to guess
            raise InputError(f, None, "changed while it was copied (ecospy being reinstalled?)")

        def write(out, data=data):
            out.write(data)
            os.fchmod(out.fileno(), 0o700)

        if st is not None and stat.S_ISDIR(st.st_mode):
            raise InputError(target, None, "is a folder (refused as a helper binary; remove it)")
        atomic_write(target, write, "the helper binary")
        if _sha256(target) != want:
            raise InputError(target, None, "does not match the installed ecospy's copy after copying")
    return dest / "ecos"


#: ecos applies an SSP parameter set only when it is named on its command line
ECOS_PARAMETER_SET = "vehicle"


ECOS_CSV_NS = "http://github.com/Ecos-platform/libecos/resources/schema/CsvConfig"


def write_ecos_csv_config(path) -> Path:
    """ecos's CSV configuration (``--csvConfig``): the car's public outputs and the driver's logged outputs, not
    every variable (ecos writes all of them otherwise: 1,063 columns, 65 MB for a Michigan lap)."""
    from qsslap_vehicle import interface

    wanted = {names.CAR: [v.name for v in interface.variables("public") if v.causality == "output"]}
    for inst, var, _ in names.LOGGED:
        if var not in wanted.setdefault(inst, []):
            wanted[inst].append(var)
    root = ET.Element(f"{{{ECOS_CSV_NS}}}CsvConfig")
    comps = ET.SubElement(root, f"{{{ECOS_CSV_NS}}}components")
    for inst, variables in wanted.items():
        comp = ET.SubElement(comps, f"{{{ECOS_CSV_NS}}}component", {"name": inst})
        for var in variables:
            ET.SubElement(comp, f"{{{ECOS_CSV_NS}}}variable", {"name": var})
    from ..io.outputs import write_bytes

    return write_bytes(Path(path), ET.tostring(root, encoding="UTF-8", xml_declaration=True), "ecos CSV configuration")


def ecos_command(ssp_path, step_s: float, stop_s: float, csv_config=None) -> list:
    """The ``ecos`` command line that runs the archive (the parameter set named: ecos applies none otherwise;
    single-threaded: two FMUs gain nothing from its thread pool; ``csv_config``: the columns to write)."""
    opts = {"path": str(Path(ssp_path).resolve()), "stepSize": repr(step_s), "stopTime": repr(stop_s),
            "parameterSet": ECOS_PARAMETER_SET, "noParallel": None}
    if csv_config is not None:
        opts["csvConfig"] = str(Path(csv_config).resolve())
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


def _run_ecos(ar: Archive, stop_s: float, step_s: float) -> tuple[pd.DataFrame, float]:
    """ecos on the checked, unpacked archive (ecos reads a folder as it reads an archive; it writes
    ``<folder>.csv`` of the outputs :func:`write_ecos_csv_config` names into its working folder): (the channels,
    the wall time [s] of the ecos process)."""
    out = ar.work / "ecos"
    out.mkdir()
    config = write_ecos_csv_config(ar.work / "ecos_csv.xml")
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD",)}
    t0 = time.perf_counter()
    proc = subprocess.run(ecos_command(ar.folder, step_s, stop_s, config), cwd=out, capture_output=True, text=True,
                          env=env)
    wall = time.perf_counter() - t0
    err = missing_library(proc.stderr, "ecos")
    if proc.returncode != 0 and err is not None:
        raise err
    if proc.returncode != 0:  # the archive passed qsslap's checks: what ecos cannot run is in its FMUs
        last = next((line.strip() for line in reversed(proc.stderr.splitlines()) if line.strip()), "")
        last = last.replace(str(ar.work), "<the archive's copy>")
        raise InputError(ar.source, None, f"ecos ended with status {proc.returncode} ({last[-300:] or 'no message'};"
                                          " an FMU whose library cannot be loaded?)")
    try:
        return read_ecos_csv(out), wall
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
    profile, qss_lap = ar.profile, ar.qss_lap_time_s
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


def _qss_lap_time(text: str) -> float:
    """The QSS lap time in the profile's comment (``..., lap 12.345 s``), else nan."""
    for line in text.splitlines():
        if line.startswith("#") and ", lap " in line:
            try:
                return float(line.rsplit(", lap ", 1)[1].split()[0])
            except (ValueError, IndexError):
                return float("nan")
    return float("nan")


def run_ssp(path, engine: str = "fmpy", *, stop_s=None, step_s=None, allow_outside_sources: bool = False
            ) -> CosimResult:
    """Run an SSP archive of the closed loop in an engine and analyse the lap.

    The archive is unpacked and checked first (every problem an `qsslap.InputError` naming the
    archive and the element: its entries kept inside its folder, links and bombs refused, XML with
    a DOCTYPE refused, FMU sources inside the archive).

    Parameters
    ----------
    path : str or os.PathLike
        The archive (`qsslap.cosim.export_ssp`, or any with the same components and connections).
    engine : {"fmpy", "libcosim", "ecos"}, default "fmpy"
        qsslap's own Jacobi master on fmpy, libcosim (libcosimpy), or the ``ecos`` command line
        (ecospy).
    stop_s : float, optional
        Stop time [s], instead of the archive's DefaultExperiment.
    step_s : float, optional
        Communication step [s], instead of the archive's; at most 10,000,000 steps in all.
    allow_outside_sources : bool, default False
        Let components load FMUs from outside the archive (they run native code with your rights).

    Returns
    -------
    CosimResult
        The closed-loop lap, its channels and the speed tracking against the QSS lap.

    Raises
    ------
    qsslap.ArgumentError
        An unknown engine, one that is not installed, or a bad ``stop_s``/``step_s``.
    qsslap.InputError
        A bad archive, naming it and the element.
    """
    if engine not in ENGINES:
        raise ArgumentError("engine", f"must be one of {', '.join(ENGINES)}, got {engine!r}")
    for name, value in (("stop_s", stop_s), ("step_s", step_s)):
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ArgumentError(name, f"must be a finite number > 0 s, got {value!r}")
    if engine != "ecos":
        _need_engine(engine)
    with tempfile.TemporaryDirectory(prefix="qsslap_cosim_") as tmp:
        ar = unpack(path, tmp, allow_outside_sources=allow_outside_sources)
        stop = float(stop_s) if stop_s is not None else ar.stop_s
        step = float(step_s) if step_s is not None else ar.step_s
        check_steps(path, "stop_s/step_s" if stop_s is not None or step_s is not None else SSD_NAME, stop, step)
        ar.step_s = step
        t0 = time.perf_counter()
        if engine == "fmpy":
            ch = _run_fmpy(ar, stop, step)
        elif engine == "libcosim":
            ch = _run_libcosim(ar, stop, step)
        else:  # the wall time of the ecos process (its CSV of the public outputs written), not of reading it
            ch, ecos_wall = _run_ecos(ar, stop, step)
        wall = ecos_wall if engine == "ecos" else time.perf_counter() - t0
        return analyse(engine, ch, ar, wall)


def _need_engine(engine: str) -> None:
    """The Python package of ``engine`` importable, else InputError naming what to install."""
    import importlib

    module, install = {"fmpy": ("fmpy", "pip install 'qsslap[fmu]'"),
                       "libcosim": ("libcosimpy", "pip install libcosimpy")}[engine]
    try:
        importlib.import_module(module)
    except ImportError:
        raise ArgumentError("engine", f"{engine} needs {module}, which is not installed ({install})") from None
    except OSError as exc:
        raise missing_library(str(exc), engine) or ArgumentError("engine", f"{engine}: {module} cannot be loaded "
                                                                           f"({exc})") from None
