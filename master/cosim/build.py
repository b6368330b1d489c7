"""Build the FMUs of a closed-loop lap: the driver FMU (with the QSS profile in its resources)
and the vehicle FMU (through ``qsslap.fmu.build``).

The driver FMU bundles ``qsslap_driver`` as ``qssdrv_<digest>_driver``, pythonfmu's Python side
as ``qssdrv_<digest>_pythonfmu`` and the slave ``qssdrv_<digest>_slave`` generated from the
template ``QSSDriver.py``; the digest hashes the controller sources, the template, the profile,
pythonfmu and the native layer, so two driver FMUs (other tracks, other cars) in one process never
share a module.  Its Linux binary is the vehicle FMU's native layer (``fmu_src/native``, compiled
for ``QSSDriver`` and the driver's prefix by ``qsslap.fmu.build.repackage``): C hosts (libcosim,
ecos) run it without LD_PRELOAD or Python paths.  The template and the controller are found in a
checkout and in an installed qsslap (package data, as for the vehicle).
"""

from __future__ import annotations

import hashlib
import math
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..fmu import build as fmu_build
from ..io.outputs import write_bytes
from . import names

PROFILE_RESOURCE = "profile.csv"
#: the DefaultExperiment covers the QSS lap time times this, plus STOP_MARGIN_S
STOP_FACTOR, STOP_MARGIN_S = 1.05, 2.0
DEFAULT_STEP_S = 0.01


class BuildError(Exception):
    """A co-simulation FMU cannot be built (or does not validate)."""


def qss_profile(vehicle, track, ds=None):
    """The QSS flying lap (``qsslap.simulate``, default numerics) and its profile columns."""
    from ..simulation.simulate import simulate

    res = simulate(vehicle, track, ds=ds)
    ch = res.channels
    grade = ch["grade_rad"].to_numpy() if "grade_rad" in ch else [0.0] * len(ch)
    pedal, brake = feed_forward(vehicle, ch)
    columns = {"s_m": ch["s_m"].to_numpy(), "v_mps": ch["v_mps"].to_numpy(),
               "curvature_1pm": ch["curvature_1pm"].to_numpy(), "grade_rad": grade,
               "throttle": pedal, "brake": brake}
    return res, columns


def feed_forward(vehicle, ch):
    """(throttle, brake) pedals at every node of the QSS profile ``ch``: what the time-domain car needs at
    the node (its speed and curvature) to take the profile's acceleration there (``ax_mps2``, the step
    that starts at the node) - the operating point of the same physics, evaluated at the node, as the
    time-domain car will be there.  Where the step is at full throttle (engine- or tyre-limited) the pedal
    is 1: the car's own traction limit then caps the drive.  (The result channels ``throttle``/``brake``
    are step values at the step's own state: a pedal read from them falls short of the profile as soon as
    the car's state differs a little from the QSS one.)"""
    from qsslap_vehicle import envelope

    p = vehicle.without_overrides().params()
    v = ch["v_mps"].to_numpy()
    op = envelope.operating_point(p, v, ch["curvature_1pm"].to_numpy(), np.zeros(len(v)), ch["ax_mps2"].to_numpy())
    full = (ch["traction_limited"].to_numpy() > 0.5) | (ch["throttle"].to_numpy() >= 1.0 - 1e-9)
    throttle = np.where(full, 1.0, np.clip(np.asarray(op.throttle, dtype=float), 0.0, 1.0))
    brake = np.clip(np.asarray(op.brake, dtype=float), 0.0, 1.0)
    return throttle, brake


def stop_time_s(lap_time_s: float) -> float:
    """The experiment's stop time: the QSS lap with a margin, rounded up to whole seconds."""
    return float(math.ceil(STOP_FACTOR * lap_time_s + STOP_MARGIN_S))


def driver_template() -> Path:
    """The slave template ``QSSDriver.py`` (checkout: fmu_src/; installed: qsslap/_fmu_src/)."""
    try:
        path = fmu_build._fmu_src() / "QSSDriver.py"
    except fmu_build.BuildError as exc:
        raise BuildError(str(exc)) from None
    if not path.is_file():
        raise BuildError(f"the driver FMU's template {path.name} is not installed with qsslap")
    return path


def driver_package_dir() -> Path:
    """The controller package ``qsslap_driver`` (the checkout's fmu_src/ or the installed package)."""
    try:
        return fmu_build.package_dir("qsslap_driver", "the driver's controller")
    except fmu_build.BuildError as exc:
        raise BuildError(str(exc)) from None


def _sources() -> list[Path]:
    return sorted(driver_package_dir().glob("*.py"))


def driver_digest(profile_bytes: bytes, *, native: bool = True) -> str:
    """sha256 (hex) over the driver's build inputs: template, controller, profile (and experiment),
    pythonfmu, the native layer's sources and flags."""
    h = hashlib.sha256()
    for f in [driver_template(), *_sources()]:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(profile_bytes)
    for f in fmu_build.pythonfmu_sources():
        h.update(b"pythonfmu\0" + f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    if native:
        root = fmu_build._fmu_src() / "native"
        for f in fmu_build.native_sources():
            h.update(b"native\0" + f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
        h.update(" ".join(fmu_build.CFLAGS + fmu_build.LIBS).encode())
    return h.hexdigest()


def render_driver(package: str, build_id: str, stop_s: float, step_s: float) -> str:
    template = driver_template()
    text = template.read_text(encoding="utf-8")
    for const, value in (("DRIVER_PACKAGE", package), ("PROFILE_FILE", PROFILE_RESOURCE), ("BUILD_ID", build_id),
                         ("STOP_TIME_S", float(stop_s)), ("STEP_S", float(step_s))):
        text, n = re.subn(rf"^{const} = .*$", f"{const} = {value!r}", text, count=1, flags=re.M)
        if n != 1:
            raise BuildError(f"{template}: constant {const} not found")
    return text


def validate(path: Path) -> None:
    """fmpy's validation; a problem keeps the file as ``<path>.invalid`` and raises BuildError."""
    from fmpy.validation import validate_fmu

    problems = [str(p) for p in validate_fmu(str(path))]
    if problems:
        bad = path.with_name(path.name + ".invalid")  # kept for a look, the good name freed
        write_bytes(bad, path.read_bytes(), "the invalid FMU")
        path.unlink()
        raise BuildError(f"{bad}: fmpy validate reports {len(problems)} problem(s):\n  " + "\n  ".join(problems))


def build_driver(profile_csv, output, *, stop_s: float, step_s: float = DEFAULT_STEP_S, validate_fmu=True,
                 native: bool = True) -> Path:
    """Build the driver FMU for one QSS profile.

    Parameters
    ----------
    profile_csv : str or os.PathLike
        The profile (``s_m``, ``v_mps``, ``curvature_1pm``, ``grade_rad``, ``throttle``, ``brake``),
        put in the FMU's resources.
    output : str or os.PathLike
        The FMU file; its folder is made.
    stop_s : float
        The DefaultExperiment's stop time [s].
    step_s : float, default 0.01
        The DefaultExperiment's step [s].
    validate_fmu : bool, default True
        Run fmpy's validation (a problem keeps the file as ``OUTPUT.invalid`` and raises).
    native : bool, default True
        The Linux binary is qsslap's native layer (C hosts need no set-up); False keeps
        pythonfmu's, which C hosts load only with libpython preloaded.

    Returns
    -------
    pathlib.Path
        The FMU.

    Raises
    ------
    qsslap.cosim.BuildError
        The build or the validation failed.
    """
    from pythonfmu import FmuBuilder

    profile_csv, output = Path(profile_csv), Path(output).resolve()
    data = profile_csv.read_bytes()
    digest = driver_digest(data + repr((stop_s, step_s)).encode(), native=native)
    short = digest[:12]
    prefix = f"qssdrv_{short}_"
    package, slave = f"{prefix}driver", f"{prefix}slave"
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="qssdrv_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        pkg = stage / package
        pkg.mkdir()
        for f in _sources():
            shutil.copyfile(f, pkg / f.name)
        prof = stage / PROFILE_RESOURCE
        prof.write_bytes(data)
        script = stage / f"{slave}.py"
        script.write_text(render_driver(package, short, stop_s, step_s), encoding="utf-8")
        raw = Path(tmp) / "pythonfmu.fmu"
        try:
            built = Path(FmuBuilder.build_FMU(script, dest=raw, project_files=[pkg, prof]))
        finally:
            for name in [m for m in sys.modules if m == slave or m.split(".")[0] == package]:
                del sys.modules[name]
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
        try:
            # the driver's Python state (integral, latched inputs) is not in pythonfmu's FMU state: no flags
            fmu_build.repackage(built, output, digest=digest, prefix=prefix, native=native,
                                model_identifier=names.DRIVER_MODEL, state_flags=False)
        except fmu_build.BuildError as exc:
            raise BuildError(str(exc)) from None
    if validate_fmu:
        validate(output)
    return output


def build_vehicle(vehicle_path, output) -> Path:
    """Build the vehicle FMU (FMI 2.0, the native layer) with a default vehicle, and validate it.

    Parameters
    ----------
    vehicle_path : str or os.PathLike
        The vehicle file whose values are the FMU's start values.
    output : str or os.PathLike
        The FMU file.

    Returns
    -------
    pathlib.Path
        The FMU.

    Raises
    ------
    qsslap.cosim.BuildError
        The build or the validation failed (`qsslap.fmu.build.build`).
    """
    try:
        return Path(fmu_build.build(vehicle_path=vehicle_path, output=output, validate=True))
    except fmu_build.BuildError as exc:
        raise BuildError(str(exc)) from None
