"""Build the FMUs of a closed-loop lap: the driver FMU (with the QSS profile in its resources)
and the vehicle FMU (through the repository's vehicle builder).

The driver FMU bundles ``fmu_src/qsslap_driver`` as ``qssdrv_<digest>_driver`` and the slave
``qssdrv_<digest>_slave`` generated from ``fmu_src/QSSDriver.py``; the digest hashes the
controller sources, the template and the profile, so two driver FMUs (other tracks, other
cars) in one process never share a module.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import re
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "fmu_src"
DRIVER_PACKAGE = SRC / "qsslap_driver"
DRIVER_TEMPLATE = SRC / "QSSDriver.py"
PROFILE_RESOURCE = "profile.csv"
#: the DefaultExperiment covers the QSS lap time times this, plus STOP_MARGIN_S
STOP_FACTOR, STOP_MARGIN_S = 1.05, 2.0
DEFAULT_STEP_S = 0.01


class BuildError(Exception):
    """A co-simulation FMU cannot be built (or does not validate)."""


def qss_profile(vehicle, track, ds=None):
    """The QSS flying lap (``qsslap.simulate``, default numerics) and its profile columns."""
    import qsslap

    res = qsslap.simulate(vehicle, track, ds=ds)
    ch = res.channels
    grade = ch["grade_rad"].to_numpy() if "grade_rad" in ch else [0.0] * len(ch)
    columns = {"s_m": ch["s_m"].to_numpy(), "v_mps": ch["v_mps"].to_numpy(),
               "curvature_1pm": ch["curvature_1pm"].to_numpy(), "grade_rad": grade,
               "throttle": ch["throttle"].to_numpy(), "brake": ch["brake"].to_numpy()}
    return res, columns


def stop_time_s(lap_time_s: float) -> float:
    """The experiment's stop time: the QSS lap with a margin, rounded up to whole seconds."""
    return float(math.ceil(STOP_FACTOR * lap_time_s + STOP_MARGIN_S))


def _sources() -> list[Path]:
    return sorted(DRIVER_PACKAGE.glob("*.py"))


def driver_digest(profile_bytes: bytes) -> str:
    h = hashlib.sha256()
    for f in [DRIVER_TEMPLATE, *_sources()]:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(profile_bytes)
    return h.hexdigest()[:12]


def render_driver(package: str, build_id: str, stop_s: float, step_s: float) -> str:
    text = DRIVER_TEMPLATE.read_text(encoding="utf-8")
    for const, value in (("DRIVER_PACKAGE", package), ("PROFILE_FILE", PROFILE_RESOURCE), ("BUILD_ID", build_id),
                         ("STOP_TIME_S", float(stop_s)), ("STEP_S", float(step_s))):
        text, n = re.subn(rf"^{const} = .*$", f"{const} = {value!r}", text, count=1, flags=re.M)
        if n != 1:
            raise BuildError(f"{DRIVER_TEMPLATE}: constant {const} not found")
    return text


def validate(path: Path) -> None:
    """fmpy's validation; a problem keeps the file as ``<path>.invalid`` and raises BuildError."""
    from fmpy.validation import validate_fmu

    problems = [str(p) for p in validate_fmu(str(path))]
    if problems:
        bad = path.with_name(path.name + ".invalid")
        shutil.move(path, bad)
        raise BuildError(f"{bad}: fmpy validate reports {len(problems)} problem(s):\n  " + "\n  ".join(problems))


def build_driver(profile_csv, output, *, stop_s: float, step_s: float = DEFAULT_STEP_S, validate_fmu=True) -> Path:
    """The driver FMU at ``output`` with the profile CSV ``profile_csv`` in its resources."""
    from pythonfmu import FmuBuilder

    profile_csv, output = Path(profile_csv), Path(output).resolve()
    data = profile_csv.read_bytes()
    digest = driver_digest(data + repr((stop_s, step_s)).encode())
    package, slave = f"qssdrv_{digest}_driver", f"qssdrv_{digest}_slave"
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="qssdrv_build_") as tmp:
        stage = Path(tmp)
        pkg = stage / package
        pkg.mkdir()
        for f in _sources():
            shutil.copy2(f, pkg / f.name)
        prof = stage / PROFILE_RESOURCE
        prof.write_bytes(data)
        script = stage / f"{slave}.py"
        script.write_text(render_driver(package, digest, stop_s, step_s), encoding="utf-8")
        try:
            built = Path(FmuBuilder.build_FMU(script, dest=output, project_files=[pkg, prof]))
        finally:
            for name in [m for m in sys.modules if m == slave or m.split(".")[0] == package]:
                del sys.modules[name]
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
    if built != output:
        shutil.move(built, output)
    if validate_fmu:
        validate(output)
    return output


def _vehicle_builder():
    """The vehicle FMU's builder: ``qsslap.fmu_build.build`` once it exists, else ``build_fmu.py``'s."""
    try:
        from qsslap.fmu_build import build  # noqa: PLC0415 (after the native-layer merge)

        return build
    except ImportError:
        pass
    spec = importlib.util.spec_from_file_location("qsslap_build_fmu_script", ROOT / "build_fmu.py")
    if spec is None or not (ROOT / "build_fmu.py").is_file():
        raise BuildError("no vehicle FMU builder (neither qsslap.fmu_build nor build_fmu.py)")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build


def build_vehicle(vehicle_path, output) -> Path:
    """The vehicle FMU with default vehicle ``vehicle_path`` at ``output`` (validated)."""
    try:
        return Path(_vehicle_builder()(vehicle_path=vehicle_path, output=output, validate=True))
    except Exception as exc:  # the builder's own BuildError class lives in its module
        if type(exc).__name__ == "BuildError":
            raise BuildError(str(exc)) from None
        raise
