"""Build the vehicle FMU (FMI 2.0 co-simulation; pythonfmu exports it, this project's native layer runs it).

    from qsslap.fmu.build import build, default_fmu_path
    build()                                  # the default FMU in the user cache (default_fmu_path())
    build("my_car.toml", "dist/my_car.fmu")  # another default vehicle, another place

Works from a checkout and from an installed qsslap: the slave template, the native layer's C
sources, the default vehicles and the physics (``qsslap_vehicle``) are package data.

What goes into the FMU (docs/fmu.md, "Building" and "The native layer"):

* the physics ``qsslap_vehicle`` copied as ``qssfmu_<digest>_vehicle`` (plain Python, no numba)
  and pythonfmu's Python side copied as ``qssfmu_<digest>_pythonfmu``; the slave script
  ``qssfmu_<digest>_slave.py`` generated from the template imports those two, so neither a host's
  own ``qsslap_vehicle``/``pythonfmu`` nor another QSSVehicle FMU can shadow them;
* ``binaries/linux64/QSSVehicle.so``: the native layer ``fmu_src/native/qssfmu.c`` over the one core
  ``qsscore.h`` (shared with the FMI 3.0 entry file ``qssfmu3.c``), compiled with
  gcc (GUID check, state machine, statuses, errors always logged, libpython found and loaded by
  ``qsspython.h``, which the FMI 3.0 layer ``qssfmu3.c`` shares);
  ``binaries/win64/QSSVehicle.dll`` stays pythonfmu's;
* ``resources/requirements.txt`` (for ``pythonfmu deploy``), the requirements in the
  modelDescription ``description`` (no path of the build machine is in the FMU);
* a reproducible GUID (a digest of the build inputs), no ``generationDateAndTime``, sorted zip
  entries with fixed timestamps (``SOURCE_DATE_EPOCH`` or 1980-01-01).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree import ElementTree

from qsslap_vehicle.errors import InputError
from qsslap_vehicle.interface import PROFILES

from ..io.outputs import write_bytes
from .cache import fmu_dir

MODEL_IDENTIFIER = "QSSVehicle"
MIN_PYTHON = (3, 11)
#: numpy's declared minimum where the FMU runs (the oldest it is tested with: Debian 12's 1.24.2, by
#: tests/fmu/test_build.py); requirements.txt, and the native layer checks it (a Python with an older
#: numpy is passed over in the search, or refused with one logged line)
NUMPY_MINIMUM = "1.24"
NUMPY_REQUIREMENT = f"numpy>={NUMPY_MINIMUM}"
REQUIREMENTS_TEXT = (f"CPython >= {MIN_PYTHON[0]}.{MIN_PYTHON[1]} with {NUMPY_REQUIREMENT} where the FMU runs "
                     "(the Linux binary finds a libpython itself; QSSFMU_PYTHON overrides)")
#: gcc flags of the native layer (part of the GUID: other flags, another binary)
CFLAGS = ("-std=gnu11", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-s", "-Wl,--build-id=none",
          "-fno-ident")
LIBS = ("-ldl", "-lpthread")
MARKER = '''"""Marks this copy of qsslap_vehicle as bundled in an FMU: the physics runs as plain Python
(``_jit.ENABLED`` is False), the FMU's host need not have numba."""
'''
_PACKAGE_ROOT = Path(__file__).resolve().parents[1]  #: the package qsslap (master/ in a checkout)


class BuildError(Exception):
    """The FMU cannot be built (bad arguments, no compiler, or it does not validate)."""


# ----------------------------------------------------------------------------- where the inputs are

def _fmu_src() -> Path:
    """The folder with the slave template and native/ (checkout: fmu_src/; installed: qsslap/_fmu_src/)."""
    for d in (_PACKAGE_ROOT.parent / "fmu_src", _PACKAGE_ROOT / "_fmu_src"):
        if (d / "QSSVehicle.py").is_file():
            return d
    raise BuildError("the FMU sources (QSSVehicle.py, native/) are not installed with qsslap")


def data_dir(name: str) -> Path:
    """The bundled ``vehicles`` or ``tracks`` folder (checkout or installed package data)."""
    from ..io.bundled import bundled_dir

    d = bundled_dir(name)
    if not d.is_dir():
        raise BuildError(f"the bundled {name}/ folder is not installed with qsslap")
    return d


def template_path() -> Path:
    return _fmu_src() / "QSSVehicle.py"


def template3_path() -> Path:
    """The FMI 3.0 slave template (an FMI 3.0 face on the FMI 2.0 slave of :func:`template_path`)."""
    return _fmu_src() / "QSSVehicle3.py"


def native_sources() -> list[Path]:
    """The native layer's sources (C file and the FMI headers), in a fixed order."""
    native = _fmu_src() / "native"
    return sorted([*native.glob("*.c"), *native.glob("*.h"), *(native / "fmi2").glob("*.h"),
                   *(native / "fmi3").glob("*.h")])


def package_dir(name: str, what: str) -> Path:
    """The folder of the importable package ``name`` (checkout or installed), or a :class:`BuildError`
    saying that ``what`` it holds is missing."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise BuildError(f"{name} ({what}) is not importable")
    return Path(spec.origin).parent


def physics_dir() -> Path:
    return package_dir("qsslap_vehicle", "the physics")


def package_sources() -> list[Path]:
    """The physics sources that go into the FMU (no caches, no marker of an earlier copy)."""
    return sorted(f for f in physics_dir().glob("*.py") if f.name != "_bundled.py")


def pythonfmu_sources() -> list[Path]:
    pythonfmu = _need("pythonfmu", FMU_EXTRA, "the FMU build")
    return sorted(Path(pythonfmu.__file__).parent.glob("*.py"))


def pythonfmu3_sources() -> list[Path]:
    pythonfmu3 = _need("pythonfmu3", FMU3_EXTRA, "the FMI 3.0 build")
    return sorted(Path(pythonfmu3.__file__).parent.glob("*.py"))


def default_vehicle_path() -> Path:
    return data_dir("vehicles") / "rs8.toml"


# ----------------------------------------------------------------------------- the digest and GUID

def build_digest(vehicle_path=None, fmi: int = 2, profile: str = "public") -> str:
    """sha256 (hex) over every build input: template, physics, default vehicle, pythonfmu (version and
    sources), the native layer's sources and flags, the profile (``fmi=3``: also the FMI 3.0 template and
    pythonfmu3). Same inputs, same digest, same GUID."""
    from importlib.metadata import version

    vehicle_path = Path(vehicle_path) if vehicle_path is not None else default_vehicle_path()
    h = hashlib.sha256()

    def add(tag, name, data):
        h.update(tag.encode() + b"\0" + name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)

    add("template", "QSSVehicle.py", template_path().read_bytes())
    for f in package_sources():
        add("physics", f.name, f.read_bytes())
    add("vehicle", vehicle_path.name, vehicle_path.read_bytes())
    add("pythonfmu", "version", version("pythonfmu").encode())
    for f in pythonfmu_sources():
        add("pythonfmu", f.name, f.read_bytes())
    native = _fmu_src() / "native"
    for f in native_sources():
        add("native", f.relative_to(native).as_posix(), f.read_bytes())
    add("native", "flags", " ".join(CFLAGS + LIBS).encode())
    if profile != "public":  # the public FMU's digest is as before the profiles
        add("profile", profile, profile.encode())
    if fmi == 3:
        add("fmi3", "QSSVehicle3.py", template3_path().read_bytes())
        add("pythonfmu3", "version", version("pythonfmu3").encode())
        for f in pythonfmu3_sources():
            add("pythonfmu3", f.name, f.read_bytes())
    return h.hexdigest()


def guid_of(digest: str) -> str:
    d = digest[:32]
    return "{" + f"{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}" + "}"


#: what to install where the build's Python packages are missing (the extras of pyproject.toml)
FMU_EXTRA = "pip install 'qsslap[fmu]'"
FMU3_EXTRA = "pip install 'qsslap[fmu3]'"


def _need(module: str, extra: str, what: str):
    """``import module``, or a BuildError naming what to install."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise BuildError(f"{what} needs {module}, which is not installed ({extra})") from None


def default_fmu_path(fmi: int = 2, profile: str = "master") -> Path:
    """Where the default FMU lives: ``cache_root()/fmu/QSSVehicle-<digest>.fmu``: the master's own FMU
    (profile ``master``: the public interface and the master's batch block and ``effective.*``; never shipped).

    Built on first use by the FMU backend (:func:`qsslap.fmu.backend.resolve_fmu_path`); the digest
    changes with the build inputs (sources, physics, default vehicle), so a changed qsslap builds
    a new one. The cache root is `qsslap.io.cache.cache_root` (``$XDG_CACHE_HOME/qsslap``, default
    ``~/.cache/qsslap``).

    Parameters
    ----------
    fmi : {2, 3}, default 2
        FMI 2.0, or FMI 3.0 (``QSSVehicle3-<digest>.fmu``).
    profile : {"master", "public"}, default "master"
        The profile (``qsslap_vehicle.interface.PROFILES``).

    Returns
    -------
    pathlib.Path
        The path (the file may not exist yet).
    """
    tag = "" if profile == "master" else f"-{profile}"
    if fmi == 3:
        return fmu_dir(make=False) / f"{MODEL_IDENTIFIER}3{tag}-{build_digest(fmi=3, profile=profile)[:12]}.fmu"
    return fmu_dir(make=False) / f"{MODEL_IDENTIFIER}{tag}-{build_digest(profile=profile)[:12]}.fmu"


# ----------------------------------------------------------------------------- pieces

def render_slave(package_name: str, vehicle_resource: str, build_id: str, profile: str = "public") -> str:
    """The slave script: the template with its four build constants replaced."""
    text = template_path().read_text(encoding="utf-8")
    for const, value in (("VEHICLE_PACKAGE", package_name), ("DEFAULT_VEHICLE_FILE", vehicle_resource),
                         ("BUILD_ID", build_id), ("PROFILE", profile)):
        text, n = re.subn(rf'^{const} = "[^"\n]*"$', f"{const} = {value!r}", text, count=1, flags=re.M)
        if n != 1:
            raise BuildError(f"{template_path()}: constant {const} not found (the template and the builder disagree)")
    return text


def bundle_imports(text: str, pythonfmu_name: str, package: str = "pythonfmu") -> str:
    """``from pythonfmu...`` / ``import pythonfmu`` -> the bundled copy's name (the FMU's own pythonfmu;
    ``package="pythonfmu3"`` for the FMI 3.0 build's copy of pythonfmu3)."""
    text = re.sub(rf"^(\s*)from {package}(?=[\s.])", rf"\1from {pythonfmu_name}", text, flags=re.M)
    return re.sub(rf"^(\s*)import {package}\b(?!\s+as)", rf"\1import {pythonfmu_name} as {package}", text,
                  flags=re.M)


def check_vehicle(vehicle_path: Path) -> None:
    """Read the default vehicle with the physics being bundled (clear error if it is bad)."""
    from qsslap_vehicle.errors import InputError
    from qsslap_vehicle.vehicle import load_vehicle

    try:
        load_vehicle(vehicle_path)
    except InputError as exc:
        raise BuildError(f"default vehicle: {exc}") from None


def compile_native(out: Path, digest: str, *, min_minor: int = MIN_PYTHON[1],
                   model_identifier: str = MODEL_IDENTIFIER, prefix: str | None = None, fmi: int = 2,
                   numpy_minimum: str = NUMPY_MINIMUM) -> None:
    """Compile the native layer for this build (GUID and module prefix compiled in) into ``out``
    (``min_minor``: the oldest CPython 3.x it accepts, ``numpy_minimum`` the oldest numpy; other values
    only for tests; ``fmi``: 2 for ``qssfmu.c``, 3 for the FMI 3.0 entry file ``qssfmu3.c``; both are thin
    layers over the one core ``qsscore.h``, which includes ``qsspython.h``).

    ``model_identifier`` (the slave class and the library's name) and ``prefix`` (the bundled modules'
    prefix, default ``qssfmu_<digest[:12]>_``; the layer imports ``<prefix>slave``) serve other FMUs on
    the same layer (the co-simulation's driver FMU)."""
    prefix = prefix if prefix is not None else f"qssfmu_{digest[:12]}_"
    gcc = shutil.which(os.environ.get("CC") or "gcc") or shutil.which("gcc")
    if gcc is None:
        raise BuildError("gcc not found: the FMU's native layer (fmu_src/native) is compiled with gcc "
                         "(Debian/Ubuntu: apt-get install gcc); or build with native=False for pythonfmu's "
                         "prebuilt library, without the guarantees of docs/fmu.md 'The native layer'")
    native = _fmu_src() / "native"
    with tempfile.TemporaryDirectory(prefix="qssfmu_cc_") as tmp:
        work = Path(tmp) / "src"
        shutil.copytree(native, work)
        defines = [f'-DQSS_GUID="{guid_of(digest)}"', f'-DQSS_MODEL_IDENTIFIER="{model_identifier}"',
                   f'-DQSS_PREFIX="{prefix}"', f"-DQSS_MIN_MINOR={int(min_minor)}",
                   f'-DQSS_NUMPY_MIN="{numpy_minimum}"']
        source = "qssfmu3.c" if fmi == 3 else "qssfmu.c"
        cmd = [gcc, *CFLAGS, *defines, "-o", f"{model_identifier}.so", source, *LIBS]
        proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True,
                              env={**os.environ, "LC_ALL": "C", "SOURCE_DATE_EPOCH": "0"})
        if proc.returncode != 0:
            raise BuildError(f"compiling the native layer failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")
        shutil.copyfile(work / f"{model_identifier}.so", out)


def requirements_txt(model_identifier: str = MODEL_IDENTIFIER) -> str:
    return (f"# {model_identifier} FMU: runs in CPython >= {MIN_PYTHON[0]}.{MIN_PYTHON[1]} (3.11 and later) "
            "with numpy\n"
            f"# (pythonfmu deploy {model_identifier}.fmu installs these into the Python that runs it)\n"
            f"{NUMPY_REQUIREMENT}\n")


def _reproducible_model_description(data: bytes, token_attribute: str, digest: str, edit) -> bytes:
    """The builder's modelDescription of either FMI version, the same for the same inputs: the GUID of
    ``digest`` in ``token_attribute`` (``guid``, FMI 3.0 ``instantiationToken``), no generation date,
    the requirements in the description, ``edit(root)`` for the rest, pretty-printed afresh."""
    root = ElementTree.fromstring(data)
    for el in root.iter():  # pretty-printed again below: drop the old indentation
        if el.text is not None and not el.text.strip():
            el.text = None
        if el.tail is not None and not el.tail.strip():
            el.tail = None
    root.set(token_attribute, guid_of(digest))
    root.attrib.pop("generationDateAndTime", None)
    desc = root.get("description") or ""
    root.set("description", (desc.rstrip(". ") + ". " if desc else "") + "Requires " + REQUIREMENTS_TEXT + ".")
    edit(root)
    return parseString(ElementTree.tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8")


def _fix_model_description(data: bytes, digest: str, native: bool) -> bytes:
    def edit(root):
        cs = root.find("CoSimulation")
        if cs is not None:
            flag = "true" if native else "false"
            cs.set("canGetAndSetFMUstate", flag)
            cs.set("canSerializeFMUstate", flag)

    return _reproducible_model_description(data, "guid", digest, edit)


def _zip_time() -> tuple:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch:
        t = time.gmtime(max(int(epoch), 315532800))
        return (t.tm_year, t.tm_mon, t.tm_mday, t.tm_hour, t.tm_min, t.tm_sec - t.tm_sec % 2)
    return (1980, 1, 1, 0, 0, 0)


def _write_zip(path: Path, entries: dict[str, bytes]) -> None:
    """``entries`` (sorted, fixed timestamps and modes) as the zip ``path``, through the one writer
    (``qsslap.io.outputs.atomic_write``: a temporary file beside it, renamed into place)."""
    from ..io.outputs import atomic_write

    stamp = _zip_time()

    def write(f):
        with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
            for name in sorted(entries):
                info = zipfile.ZipInfo(name, stamp)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (0o755 if name.endswith((".so", ".dll")) else 0o644) << 16
                info.create_system = 3
                z.writestr(info, entries[name])

    try:
        atomic_write(path, write, "the FMU")
    except InputError as exc:
        raise BuildError(str(exc)) from None


# ----------------------------------------------------------------------------- the build

def build(vehicle_path=None, output=None, validate=True, *, native: bool = True, fmi: int = 2,
          profile: str = "public") -> Path:
    """Build the vehicle FMU (FMI 2.0 co-simulation, the native layer) from the installed package.

    Parameters
    ----------
    vehicle_path : str or os.PathLike, optional
        The default vehicle: the FMU's start values and its ``vehicle_file`` resource (default: the
        bundled ``vehicles/rs8.toml``).
    output : str or os.PathLike, optional
        The FMU file (default: :func:`default_fmu_path`); its folder is made.
    validate : bool or callable, default True
        Run fmpy's validation (True), skip it (False), or a callable ``path -> list of problems``;
        a problem raises :class:`BuildError` and keeps the file as ``OUTPUT.invalid``.
    native : bool, default True
        The Linux binary is qsslap's native layer (compiled with gcc; C hosts need no set-up);
        False keeps pythonfmu's prebuilt library (no gcc needed; docs/fmu.md lists what is lost).
    fmi : {2, 3}, default 2
        2: FMI 2.0 (pythonfmu and the native layer); 3: FMI 3.0 (:func:`build3`).
    profile : {"public", "master"}, default "public"
        ``public``: the FMU to ship (the plant, the physical parameters, the derived values, the scalar
        capability queries; docs/fmu.md "Interface"); ``master``: the master's own FMU, with its private
        batch block and ``effective.*`` (the default FMU of ``backend="fmu"``; never shipped).

    Returns
    -------
    pathlib.Path
        The FMU.

    Raises
    ------
    BuildError
        A bad ``fmi``, a missing extra (``pip install 'qsslap[fmu]'``), no compiler, or an FMU that
        does not validate.
    qsslap.InputError
        A bad default vehicle file, or an output that cannot be written.

    Examples
    --------
    >>> from qsslap.fmu.build import build
    >>> build()                                   # the default FMU in the user cache
    >>> build("my_car.toml", "dist/my_car.fmu")   # another default vehicle, another place
    """
    if fmi not in (2, 3):
        raise BuildError(f"fmi must be 2 or 3, got {fmi!r}")
    if profile not in PROFILES:
        raise BuildError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    if fmi == 3:
        return build3(vehicle_path, output, validate, profile=profile)
    _need("pythonfmu", FMU_EXTRA, "the FMU build")
    if validate is True:
        _need("fmpy", FMU_EXTRA, "the FMU build's validation")
    from pythonfmu import FmuBuilder

    vehicle_path, output = _vehicle_and_output(vehicle_path, output, 2, profile)
    digest = build_digest(vehicle_path, profile=profile)
    short = digest[:12]
    package_name, slave_name = f"qssfmu_{short}_vehicle", f"qssfmu_{short}_slave"
    _output_folder(output)
    with tempfile.TemporaryDirectory(prefix="qssfmu_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        pkg, vehicles = _stage_physics(stage, package_name, vehicle_path)
        script = stage / f"{slave_name}.py"
        script.write_text(render_slave(package_name, f"vehicles/{vehicle_path.name}", short, profile),
                          encoding="utf-8")
        raw = Path(tmp) / "pythonfmu.fmu"
        try:
            FmuBuilder.build_FMU(script, dest=raw, project_files=[pkg, vehicles])
        finally:
            # the build imported the slave and its package: forget them (and the staging path)
            for name in [m for m in sys.modules if m == slave_name or m.split(".")[0] == package_name]:
                del sys.modules[name]
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
        repackage(raw, output, digest=digest, prefix=f"qssfmu_{short}_", native=native)
    _check(output, validate)
    return output


def _stage_physics(stage: Path, package_name: str, vehicle_path: Path) -> tuple[Path, Path]:
    """The bundled physics package ``stage/package_name`` (marked as bundled: never compiled) and the
    default vehicle in ``stage/vehicles``: ``(package dir, vehicles dir)``, the same in both builds."""
    pkg = stage / package_name
    pkg.mkdir()
    for f in package_sources():
        shutil.copyfile(f, pkg / f.name)
    (pkg / "_bundled.py").write_text(MARKER, encoding="utf-8")
    vehicles = stage / "vehicles"
    vehicles.mkdir()
    shutil.copyfile(vehicle_path, vehicles / vehicle_path.name)
    return pkg, vehicles


def _output_folder(output: Path) -> None:
    """Make the folder of ``output``: the private cache folder (``qsslap.io.cache.private_dir``) where it is the
    cache's, else the folder named (parents made)."""
    try:
        if output.parent == fmu_dir(make=False).absolute():
            fmu_dir()  # made private
        else:
            output.parent.mkdir(parents=True, exist_ok=True)
    except InputError as exc:
        raise BuildError(str(exc)) from None
    except OSError as exc:
        raise BuildError(f"cannot make the folder {output.parent} ({exc.strerror or exc})") from None


def _vehicle_and_output(vehicle_path, output, fmi, profile="public"):
    """The default vehicle (checked) and the output path of a build."""
    vehicle_path = Path(vehicle_path).resolve() if vehicle_path is not None else default_vehicle_path()
    if not vehicle_path.is_file():
        raise BuildError(f"default vehicle file {vehicle_path} not found (pass a vehicle file)")
    if output is None:
        output = default_fmu_path(fmi=fmi, profile=profile)
    output = Path(output).resolve()
    if output.suffix != ".fmu":
        raise BuildError(f"output {output} must end in .fmu")
    check_vehicle(vehicle_path)
    return vehicle_path, output


def _check(output: Path, validate) -> None:
    checker = validate_fmu if validate is True else (validate or None)
    if checker is not None:
        problems = checker(output)
        if problems:
            bad = output.with_name(output.name + ".invalid")  # kept for a look, the good name freed
            write_bytes(bad, output.read_bytes(), "the invalid FMU")
            output.unlink()
            raise BuildError(f"{bad}: fmpy validate reports {len(problems)} problem(s):\n  " + "\n  ".join(problems))


def build3(vehicle_path=None, output=None, validate=True, *, profile: str = "public") -> Path:
    """The FMI 3.0 build (pythonfmu3): the same physics, interface table and slave logic as :func:`build`.

    The FMU's resources hold the physics as ``qssfmu3_<digest>_vehicle`` (plain Python), pythonfmu's
    Python side as ``qssfmu3_<digest>_pythonfmu``, the FMI 2.0 slave rendered from its template as
    ``qssfmu3_<digest>_core`` and the FMI 3.0 slave ``qssfmu3_<digest>_slave`` (template
    ``fmu_src/QSSVehicle3.py``), which answers every call through the core; pythonfmu3's own Python side
    (``pythonfmu3/``) is its base class.  ``binaries/x86_64-linux/QSSVehicle.so`` is the FMI 3.0 native
    layer ``fmu_src/native/qssfmu3.c`` (compiled with gcc: it finds and loads a libpython itself, a Python
    exception is fmi3Error with its reason logged; docs/fmu.md, "FMI 3.0 build"), the Windows library stays
    pythonfmu3's; no path of the build machine is in the FMU (as in the FMI 2.0 build).  Arrays are
    FMI 3.0 arrays (``<Dimension start>``); the instantiationToken is the digest's GUID, no generation date,
    sorted entries with fixed timestamps.

    Parameters
    ----------
    vehicle_path : str or os.PathLike, optional
        The default vehicle (default: the bundled ``vehicles/rs8.toml``).
    output : str or os.PathLike, optional
        The FMU file (default: ``default_fmu_path(fmi=3)``).
    validate : bool or callable, default True
        As for :func:`build` (fmpy's validation and :func:`array_problems`).
    profile : {"public", "master"}, default "public"
        As for :func:`build`: ``public`` the FMU to ship, ``master`` the master's own (never shipped).

    Returns
    -------
    pathlib.Path
        The FMU.

    Raises
    ------
    BuildError
        pythonfmu3 or fmpy missing (``pip install 'qsslap[fmu3]'``), no compiler, or an FMU that
        does not validate.
    """
    pythonfmu3_sources()  # a clear error where pythonfmu3 is missing
    _need("fmpy", FMU3_EXTRA, "the FMI 3.0 build")
    from pythonfmu3 import FmuBuilder

    vehicle_path, output = _vehicle_and_output(vehicle_path, output, 3, profile)
    digest = build_digest(vehicle_path, fmi=3, profile=profile)
    prefix = f"qssfmu3_{digest[:12]}_"
    package_name, core_name, slave_name, pfmu_name, pfmu3_name = (
        prefix + n for n in ("vehicle", "core", "slave", "pythonfmu", "pythonfmu3"))
    _output_folder(output)
    with tempfile.TemporaryDirectory(prefix="qssfmu3_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        pkg, vehicles = _stage_physics(stage, package_name, vehicle_path)
        pfmu = stage / pfmu_name
        pfmu.mkdir()
        for f in pythonfmu_sources():
            shutil.copyfile(f, pfmu / f.name)
        core = stage / f"{core_name}.py"
        core.write_text(bundle_imports(render_slave(package_name, f"vehicles/{vehicle_path.name}", digest[:12],
                                                    profile), pfmu_name), encoding="utf-8")
        text = template3_path().read_text(encoding="utf-8")
        text, n = re.subn(r'^CORE_MODULE = "[^"\n]*"$', f"CORE_MODULE = {core_name!r}", text, count=1, flags=re.M)
        if n != 1:
            raise BuildError(f"{template3_path()}: constant CORE_MODULE not found (the template and the builder "
                             "disagree)")
        script = stage / f"{slave_name}.py"
        script.write_text(text, encoding="utf-8")
        dest = Path(tmp) / "out"
        try:
            raw = FmuBuilder.build_FMU(script, dest=dest, project_files=[pkg, pfmu, core, vehicles])
        finally:
            for name in [m for m in sys.modules if m in (slave_name, core_name) or m.split(".")[0] in (
                    package_name, pfmu_name)]:
                del sys.modules[name]
        with zipfile.ZipFile(raw) as z:
            entries = {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}
        entries["modelDescription.xml"] = _fix_model_description3(entries["modelDescription.xml"], digest)
        # the native layer (qssfmu3.c) replaces pythonfmu3's Linux library, which needs a Python host;
        # the Windows library stays pythonfmu3's (as the FMI 2.0 build keeps pythonfmu's); pythonfmu3's
        # C++ sources (sources/) no longer describe the Linux binary: left out, as the FMI 2.0 FMU has none
        entries = {n: d for n, d in entries.items() if "/__pycache__/" not in n and not n.startswith("sources/")}
        entries = _rename_pythonfmu3(entries, slave_name, pfmu3_name)
        so = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        compile_native(so, digest, prefix=prefix, fmi=3)
        entries[f"binaries/x86_64-linux/{MODEL_IDENTIFIER}.so"] = so.read_bytes()
        entries["resources/requirements.txt"] = requirements_txt().encode()
        _write_zip(output, entries)
    _check(output, validate)
    return output


def _rename_pythonfmu3(entries: dict[str, bytes], slave_name: str, pfmu3_name: str) -> dict[str, bytes]:
    """pythonfmu3's Python side, which pythonfmu3's builder puts in as ``resources/pythonfmu3/``, as the FMU's
    own ``resources/<prefix>pythonfmu3/``, the slave script (and the package's own absolute imports) pointing
    at it: a host that imported its own pythonfmu3 keeps it, and the FMU's copy leaves with the last instance."""
    out = {}
    for name, data in entries.items():
        if name.startswith("resources/pythonfmu3/"):
            name = f"resources/{pfmu3_name}/" + name[len("resources/pythonfmu3/"):]
        own = name.startswith(f"resources/{pfmu3_name}/") and name.endswith(".py")
        if own or name == f"resources/{slave_name}.py":
            data = bundle_imports(data.decode("utf-8"), pfmu3_name, "pythonfmu3").encode("utf-8")
        out[name] = data
    if not any(n.startswith(f"resources/{pfmu3_name}/") for n in out):
        raise BuildError("pythonfmu3's builder put no resources/pythonfmu3/ into the FMU (another pythonfmu3 "
                         "version?): the FMU's copy could not be given its own name")
    return out


def _fix_model_description3(data: bytes, digest: str) -> bytes:
    def edit(root):
        # pythonfmu3 0.3.4 writes the last common option's value here (false); the slave takes any step size
        root.find("CoSimulation").set("canHandleVariableCommunicationStepSize", "true")

    return _reproducible_model_description(data, "instantiationToken", digest, edit)


def repackage(raw: Path, output: Path, *, digest: str, prefix: str, native: bool = True,
              model_identifier: str = MODEL_IDENTIFIER, state_flags: bool | None = None) -> None:
    """Turn pythonfmu's FMU ``raw`` (slave ``<prefix>slave``) into the reproducible FMU ``output``.

    pythonfmu's Python side moves to ``resources/<prefix>pythonfmu/`` and the slave imports it from there;
    the modelDescription gets the GUID of ``digest`` (no date, the requirements); with ``native`` the
    native layer, compiled for ``model_identifier`` and ``prefix``, replaces the Linux library; then the
    requirements and libpython hint resources, and sorted entries with fixed timestamps.  Shared by the
    vehicle FMU (:func:`build`) and the co-simulation's driver FMU (``qsslap.cosim.build``).
    ``state_flags``: canGetAndSetFMUstate/canSerializeFMUstate (default: ``native``)."""
    slave_name, pfmu_name = f"{prefix}slave", f"{prefix}pythonfmu"
    with zipfile.ZipFile(raw) as z:
        raw_entries = {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}
    entries: dict[str, bytes] = {}
    for name, data in raw_entries.items():
        if name.startswith("resources/pythonfmu/"):
            name = f"resources/{pfmu_name}/" + name[len("resources/pythonfmu/"):]
        elif name == f"resources/{slave_name}.py":
            data = bundle_imports(data.decode("utf-8"), pfmu_name).encode("utf-8")
        elif name == "modelDescription.xml":
            data = _fix_model_description(data, digest, native if state_flags is None else state_flags)
        entries[name] = data
    if native:
        with tempfile.TemporaryDirectory(prefix="qssfmu_so_") as tmp:
            so = Path(tmp) / f"{model_identifier}.so"
            compile_native(so, digest, model_identifier=model_identifier, prefix=prefix)
            entries[f"binaries/linux64/{model_identifier}.so"] = so.read_bytes()
    entries["resources/requirements.txt"] = requirements_txt(model_identifier).encode()
    _write_zip(output, entries)


def validate_fmu(path: Path) -> list[str]:
    """fmpy's validation of an FMU; for FMI 3.0 also :func:`array_problems` (fmpy 0.3 does not
    compare an array's start values with its Dimension).

    Parameters
    ----------
    path : str or os.PathLike
        The FMU file.

    Returns
    -------
    list of str
        The problems (empty: nothing to say).
    """
    from fmpy.validation import validate_fmu as fmpy_validate

    problems = [str(p) for p in fmpy_validate(str(path))]
    if not problems:
        with zipfile.ZipFile(path) as z:
            problems = array_problems(z.read("modelDescription.xml"))
    return problems


def array_problems(model_description: bytes) -> list[str]:
    """FMI 3.0 arrays whose ``<Dimension>`` is not a positive ``start`` or a structural parameter's value
    reference, or whose ``start`` does not have one value per entry."""
    root = ElementTree.fromstring(model_description)
    if not (root.get("fmiVersion") or "").startswith("3."):
        return []
    variables = list(root.find("ModelVariables"))
    by_vr = {el.get("valueReference"): el for el in variables}
    problems = []
    for el in variables:
        dims = el.findall("Dimension")
        if not dims:
            continue
        size = 1
        for d in dims:
            if d.get("start") is not None:
                n = d.get("start")
            else:
                ref = by_vr.get(d.get("valueReference"))
                if ref is None or (ref.get("causality") != "structuralParameter"
                                   and ref.get("variability") != "constant"):
                    problems.append(f'{el.get("name")}: Dimension valueReference {d.get("valueReference")} is not '
                                    "a structural parameter or constant")
                    break
                n = ref.get("start")
            if not (n or "").isdigit() or int(n) < 1:
                problems.append(f'{el.get("name")}: Dimension size {n!r} is not a positive integer')
                break
            size *= int(n)
        else:
            start = el.get("start")
            if start is not None and len(start.split()) != size:
                problems.append(f'{el.get("name")}: start has {len(start.split())} values for {size} entries')
    return problems


def interface_table(path: Path) -> str:
    """An FMU's variables as a Markdown table (arrays folded into one row ``key[1..n]``).

    Parameters
    ----------
    path : str or os.PathLike
        The FMU file.

    Returns
    -------
    str
        The table: name, type, causality, unit (display unit), meaning; as ``qsslap build-fmu``
        prints it.
    """
    from fmpy import read_model_description

    md = read_model_description(str(path))
    rows, seen = [], {}
    for v in md.modelVariables:
        base, idx = re.match(r"^(.*?)(?:\[(\d+)\])?$", v.name).groups()
        unit = v.declaredType.unit if v.declaredType is not None else v.unit
        unit = (unit or "") + (f" ({v.displayUnit})" if getattr(v, "displayUnit", None) else "")
        if idx is not None:
            if base in seen:
                rows[seen[base]][0] = f"`{base}[1..{idx}]`"
                continue
            seen[base] = len(rows)
            desc = re.sub(r" \((entry|up-shift) 1( to 2)?\)$", "", v.description or "")
            rows.append([f"`{base}[1]`", v.type, v.causality, unit, desc])
            continue
        dims = getattr(v, "dimensions", None) or []  # an FMI 3.0 array: key[1..n], as the FMI 2.0 rows
        name = f"{v.name}[1..{dims[0].start}]" if len(dims) == 1 and dims[0].start is not None else v.name
        rows.append([f"`{name}`", v.type, v.causality, unit, v.description or ""])
    lines = ["| name | type | causality | unit (display) | meaning |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)
