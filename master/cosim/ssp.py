"""Export a closed-loop lap as an SSP 1.0 archive: the vehicle FMU, the driver FMU, their
connections, the vehicle's parameter set and a DefaultExperiment that covers the lap.

Layout of ``lap.ssp`` (a zip):

    SystemStructure.ssd          system "lap": components car and driver, 5 connections,
                                 DefaultExperiment (start 0, stop = lap + margin) with the
                                 fixed step as an OSP annotation (libcosim reads it)
    resources/car.fmu            QSSVehicle (time domain)
    resources/driver.fmu         QSSDriver with the QSS profile in its resources
    resources/car.ssv            the vehicle's canonical values (arrays as key[i]), v_start_mps,
                                 time_domain, and the car's inputs at the driver's initial outputs
    resources/profile.csv        the QSS profile (also inside driver.fmu), for the report

The coupling every engine uses: fixed step, Jacobi (both FMUs step from the values at the
start of the step), the initial outputs propagated before the first step; the car's inputs
also start (in ``car.ssv``) at the driver's initial outputs, so an engine that does not
propagate at initialisation starts from the same values.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from qsslap_vehicle import interface
from qsslap_vehicle.errors import ArgumentError

from . import names
from .build import DEFAULT_STEP_S, build_driver, build_vehicle, qss_profile, stop_time_s
from .format import CAR_FMU, CAR_SSV, DRIVER_FMU, FMU_TYPE, MAX_STEPS, OSP_NS, PROFILE, SSC_NS, SSD_NAME, SSD_NS, SSV_NS


def _q(ns, tag):
    return f"{{{ns}}}{tag}"


@dataclass(frozen=True)
class ExportInfo:
    """What :func:`qsslap.cosim.export_ssp` wrote, besides the archive.

    Attributes
    ----------
    path : pathlib.Path
        The SSP archive.
    qss_lap_time_s : float
        The QSS flying lap the driver tracks [s].
    stop_time_s : float
        The DefaultExperiment's stop time [s]: 1.05 times the QSS lap plus 2 s, rounded up to whole seconds.
    step_s : float
        Communication step [s].
    v_start_mps : float
        The car's start speed [m/s] (the QSS profile's at s = 0).
    """

    path: Path
    qss_lap_time_s: float
    stop_time_s: float
    step_s: float
    v_start_mps: float


#: the car's longest Runge-Kutta sub-step in the closed loop (max_substep_s): chosen by the convergence study of
#: docs/cosim.md ("Sub-step"): at h = 0.01 s one sub-step of 0.01 s and ten of 1 ms give the Michigan 2014 lap to
#: 4e-8 relative, and halving 0.01 s changes it by 1.5e-7 (< 1e-4); a longer communication step keeps 0.01 s
CLOSED_LOOP_MAX_SUBSTEP_S = 0.01


def vehicle_parameters(vehicle) -> dict:
    """The vehicle's canonical values as FMU parameters: ``name -> float|int|bool`` (arrays ``key[i]``, counts)."""
    out = {}
    for key, value in vehicle.values.items():
        if isinstance(value, (tuple, list)):
            for i, x in enumerate(value, 1):
                out[f"{key}[{i}]"] = float(x)
        else:
            out[key] = float(value)
    for key in interface.BOOLEAN_KEYS:  # Boolean FMU variables (engine.electric): a Boolean, not a Real 0/1
        if key in out:
            out[key] = bool(out[key])
    out["drivetrain.n_gears"] = len(vehicle.values["drivetrain.gear_ratios"])
    out["engine.n_points"] = len(vehicle.values["engine.speed_rpm"])
    return out


def write_ssv(path, values: dict, name: str) -> None:
    """An SSP 1.0 parameter set (``.ssv``) of ``values`` (float: Real, bool: Boolean, int: Integer)."""
    root = ET.Element(_q(SSV_NS, "ParameterSet"), {"version": "1.0", "name": name})
    params = ET.SubElement(root, _q(SSV_NS, "Parameters"))
    for key, value in values.items():
        p = ET.SubElement(params, _q(SSV_NS, "Parameter"), {"name": key})
        if isinstance(value, bool):
            ET.SubElement(p, _q(SSV_NS, "Boolean"), {"value": "true" if value else "false"})
        elif isinstance(value, int):
            ET.SubElement(p, _q(SSV_NS, "Integer"), {"value": str(value)})
        else:
            ET.SubElement(p, _q(SSV_NS, "Real"), {"value": repr(float(value))})
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)


def read_ssv(path) -> dict:
    """The values of an SSP parameter set (as :func:`write_ssv` writes them)."""
    out = {}
    for p in ET.parse(path).getroot().iter(_q(SSV_NS, "Parameter")):
        (v,) = list(p)
        tag, text = v.tag.split("}")[1], v.get("value")
        out[p.get("name")] = {"Real": float, "Integer": int, "Boolean": lambda t: t == "true"}.get(tag, str)(text)
    return out


#: the driver FMU's connectors' units (QSSDriver.py)
_DRIVER_UNITS = {names.DRV_S: "m", names.DRV_V: "m/s", names.DRV_THROTTLE: "1", names.DRV_BRAKE: "1",
                 names.DRV_CURVATURE: "1/m", names.DRV_GRADE: "rad", names.DRV_TARGET: "m/s"}


def car_unit(name: str) -> str | None:
    """The unit of the vehicle FMU's variable ``name`` (``key[i]``: the array's), from the interface table."""
    var = interface.BY_VARIABLE.get(name.split("[", 1)[0])
    return None if var is None or var.type != "Real" else var.unit


def _connectors(comp, variables, unit_of, used):
    conns = ET.SubElement(comp, _q(SSD_NS, "Connectors"))
    for name, kind, typ in variables:
        c = ET.SubElement(conns, _q(SSD_NS, "Connector"), {"name": name, "kind": kind})
        unit = unit_of(name) if typ == "Real" else None
        attrs = {}
        if unit in interface.UNIT_BASES:
            attrs["unit"] = unit
            used.add(unit)
        ET.SubElement(c, _q(SSC_NS, typ), attrs)


def _units(root, used):
    """``ssd:Units``: the definition of every unit a connector names."""
    if not used:
        return
    units = ET.SubElement(root, _q(SSD_NS, "Units"))
    for name in sorted(used):
        exps, factor = interface.UNIT_BASES[name]  # as the FMU's UnitDefinitions
        base = {k: str(e) for k, e in exps.items()}
        if factor != 1.0:
            base["factor"] = repr(factor)
        ET.SubElement(ET.SubElement(units, _q(SSC_NS, "Unit"), {"name": name}), _q(SSC_NS, "BaseUnit"), base)


def _fmu_variables(fmu_path) -> set:
    """The variable names of an FMU (a given ``car_fmu`` is a file from outside: checked as the backend checks
    one, ``qsslap.fmu.description.model_description``)."""
    from ..fmu.description import model_description

    return {v.name for v in model_description(fmu_path).modelVariables}


def write_ssd(path, *, stop_s: float, step_s: float, connections, car_params: list, has_grade: bool) -> None:
    root = ET.Element(_q(SSD_NS, "SystemStructureDescription"), {"version": "1.0", "name": "lap"})
    system = ET.SubElement(root, _q(SSD_NS, "System"), {"name": "lap",
                                                        "description": "qsslap closed-loop lap: driver and car"})
    elements = ET.SubElement(system, _q(SSD_NS, "Elements"))
    car = ET.SubElement(elements, _q(SSD_NS, "Component"), {"name": names.CAR, "type": FMU_TYPE, "source": CAR_FMU})
    car_vars = [(names.CAR_THROTTLE, "input", "Real"), (names.CAR_BRAKE, "input", "Real"),
                (names.CAR_CURVATURE, "input", "Real"), (names.CAR_S, "output", "Real"),
                (names.CAR_V, "output", "Real")]
    if has_grade:
        car_vars.append((names.CAR_GRADE, "input", "Real"))
    used = set()
    _connectors(car, car_vars + car_params, car_unit, used)
    bindings = ET.SubElement(car, _q(SSD_NS, "ParameterBindings"))
    ET.SubElement(bindings, _q(SSD_NS, "ParameterBinding"), {"source": CAR_SSV})
    drv = ET.SubElement(elements, _q(SSD_NS, "Component"), {"name": names.DRIVER, "type": FMU_TYPE,
                                                            "source": DRIVER_FMU})
    _connectors(drv, [(names.DRV_S, "input", "Real"), (names.DRV_V, "input", "Real"),
                      (names.DRV_THROTTLE, "output", "Real"), (names.DRV_BRAKE, "output", "Real"),
                      (names.DRV_CURVATURE, "output", "Real"), (names.DRV_GRADE, "output", "Real"),
                      (names.DRV_TARGET, "output", "Real")], _DRIVER_UNITS.get, used)
    conns = ET.SubElement(system, _q(SSD_NS, "Connections"))
    for a, av, b, bv in connections:
        ET.SubElement(conns, _q(SSD_NS, "Connection"), {"startElement": a, "startConnector": av,
                                                        "endElement": b, "endConnector": bv})
    _units(root, used)
    ET.SubElement(root, _q(SSD_NS, "DefaultExperiment"), {"startTime": "0.0", "stopTime": repr(float(stop_s))})
    # libcosim's fixed step (OSP annotation); ecos takes --stepSize, the fmpy engine reads it from here
    ann = ET.SubElement(ET.SubElement(root.find(_q(SSD_NS, "DefaultExperiment")), _q(SSD_NS, "Annotations")),
                        _q(SSC_NS, "Annotation"), {"type": "com.opensimulationplatform"})
    alg = ET.SubElement(ann, _q(OSP_NS, "Algorithm"))
    ET.SubElement(alg, _q(OSP_NS, "FixedStepAlgorithm"), {"baseStepSize": repr(float(step_s))})
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)


def export_ssp(vehicle, track, output, *, ds=None, step_s=None, car_fmu=None, driver_fmu=None) -> ExportInfo:
    """Write the SSP 1.0 archive of a closed-loop lap: the vehicle FMU driven by a driver FMU.

    The driver tracks the QSS speed profile of ``vehicle`` on ``track`` (feed-forward pedal and a
    PI on the speed, a 0.01 s braking reserve); both FMUs have the native layer, and the archive
    holds their connections, the vehicle's parameter set (``.ssv``) and a DefaultExperiment
    covering the lap (docs/cosim.md). Written by the one writer, atomically.

    Parameters
    ----------
    vehicle : qsslap.Vehicle or str or os.PathLike
        The car, or its vehicle file.
    track : qsslap.Track or str or os.PathLike
        The track (closed: the flying lap), or its file.
    output : str or os.PathLike
        The archive (``.ssp``); its folder is made.
    ds : float, optional
        Mesh spacing [m] of the QSS lap (default 0.5 m).
    step_s : float, optional
        Communication step [s] (default 0.01 s); at most 10,000,000 steps in the run.
    car_fmu : str or os.PathLike, optional
        A vehicle FMU built already, copied in (default: built from the vehicle's file; a Vehicle
        without a file needs one).
    driver_fmu : str or os.PathLike, optional
        A driver FMU built already for this profile, copied in (default: built).

    Returns
    -------
    ExportInfo
        The archive's path, the QSS lap time, the stop time, the step and the start speed.

    Raises
    ------
    qsslap.ArgumentError
        A bad ``step_s``.
    qsslap.InputError
        A bad vehicle or track, or an output that cannot be written.
    qsslap.cosim.BuildError
        An FMU that cannot be built, or a vehicle FMU without the parameters the car needs.
    """
    from qsslap_driver import Profile, profile_text

    from qsslap_vehicle.vehicle import load_vehicle

    from ..io.outputs import atomic_write, check_destination, make_dir, write_text
    from ..io.track_files import load_track
    from .build import BuildError

    vehicle_path = None
    if isinstance(vehicle, (str, Path)):
        vehicle_path, vehicle = Path(vehicle), load_vehicle(vehicle)
    if isinstance(track, (str, Path)):
        track = load_track(track)
    step = float(step_s) if step_s is not None else DEFAULT_STEP_S
    if not (math.isfinite(step) and step > 0):
        raise ArgumentError("step_s", f"must be a finite number > 0 s, got {step_s!r}")
    res, cols = qss_profile(vehicle, track, ds)
    stop = stop_time_s(res.lap_time)
    if stop / step > MAX_STEPS:
        raise ArgumentError("step_s", f"{step:g} s makes {stop / step:.3g} steps of the {stop:g} s run, more than "
                                      f"the {MAX_STEPS:,} a run may take")
    output = Path(output)
    make_dir(output.parent)
    check_destination(output)  # before the FMUs are built: a device, a FIFO or a folder is refused now
    with tempfile.TemporaryDirectory(prefix="qsslap_ssp_") as tmp:
        stage = Path(tmp)
        (stage / "resources").mkdir()
        prof = stage / PROFILE
        write_text(prof, profile_text(cols, track.length_m, track.closed,
                                      comment=f"qsslap QSS profile: {vehicle.name} on {track.name}, lap "
                                              f"{res.lap_time!r} s"), "the QSS profile")
        if driver_fmu is None:
            build_driver(prof, stage / DRIVER_FMU, stop_s=stop, step_s=step)
        else:
            shutil.copy2(driver_fmu, stage / DRIVER_FMU)
        if car_fmu is None:
            source = vehicle_path or (Path(vehicle.source) if vehicle.source else None)
            if source is None or not source.is_file():
                raise BuildError("a Vehicle without a file needs car_fmu (a built vehicle FMU)")
            build_vehicle(source, stage / CAR_FMU)
        else:
            shutil.copy2(car_fmu, stage / CAR_FMU)
        car_vars = _fmu_variables(stage / CAR_FMU)
        has_grade = names.CAR_GRADE in car_vars
        profile = Profile(*(tuple(map(float, cols[c])) for c in ("s_m", "v_mps", "curvature_1pm", "grade_rad",
                                                                   "throttle", "brake")),
                          length_m=track.length_m, closed=track.closed)
        v0 = profile.v_mps[0]
        params = vehicle_parameters(vehicle)
        missing = [k for k in params if k not in car_vars]
        if missing:
            raise BuildError(f"the vehicle FMU has no parameter(s) {', '.join(missing[:5])} (arrays too short?)")
        first = _initial_driver_outputs(profile, step)
        values = {**params, names.CAR_TIME_DOMAIN: True, names.CAR_V_START: v0,
                  names.CAR_MAX_SUBSTEP: min(step, CLOSED_LOOP_MAX_SUBSTEP_S),
                  names.CAR_THROTTLE: first[0], names.CAR_BRAKE: first[1], names.CAR_CURVATURE: first[2]}
        write_ssv(stage / CAR_SSV, values, "vehicle")
        connections = list(names.CONNECTIONS) + (list(names.OPTIONAL_CONNECTIONS) if has_grade else [])
        car_params = [(k, "parameter", "Integer" if isinstance(v, int) and not isinstance(v, bool) else
                       "Boolean" if isinstance(v, bool) else "Real")
                      for k, v in values.items() if k not in (names.CAR_THROTTLE, names.CAR_BRAKE, names.CAR_CURVATURE)]
        write_ssd(stage / SSD_NAME, stop_s=stop, step_s=step, connections=connections, car_params=car_params,
                  has_grade=has_grade)

        def write(f):  # the archive written to the one writer's open temporary file, renamed when complete
            with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
                for name in (SSD_NAME, CAR_FMU, DRIVER_FMU, CAR_SSV, PROFILE):
                    z.write(stage / name, name)

        atomic_write(output, write, "the SSP archive")
    return ExportInfo(output, float(res.lap_time), stop, step, float(v0))


def _initial_driver_outputs(profile, step_s):
    """The driver's outputs at initialisation (car at s = 0 at the profile's speed): throttle, brake, curvature."""
    from qsslap_driver import ControllerState
    from qsslap_driver.controller import DEFAULTS, drive

    throttle, brake, _, target = drive(profile, 0.0, profile.v_mps[0], ControllerState(), step_s, 0.0, **DEFAULTS)
    return throttle, brake, target["curvature_1pm"]
