"""The FMU backend: the vehicle's capabilities queried from an FMI 2.0 or 3.0 co-simulation FMU through fmpy.

:class:`FMUVehicle` loads an FMU that implements qsslap's vehicle interface (docs/fmu.md; the
project's own ``dist/QSSVehicle.fmu`` from ``python build_fmu.py``, or any other FMU with the
same variables), sets the vehicle's parameters, initialises it and offers what
:class:`~.native.NativeVehicle` offers: ``corner``, ``accel`` and ``decel`` as plain functions of
``(p, ...)`` with ``p`` the FMUVehicle itself (the pass loops of :mod:`.passes` run them as plain
Python), ``operating_points``, ``forces``, ``resistance`` and the constants ``mass_kg``,
``efficiency``, ``fuel_energy_density_Jpkg``, ``thermal_efficiency`` and ``n_gears``.

Everything comes from FMU variables: this module does not import the physics; it takes the
variable names from the interface table ``qsslap_vehicle.interface`` (names only) and reads the
vehicle only as a mapping of canonical keys to values.  The values in effect (mass,
efficiencies, number of gears) are read from the calculated parameters ``effective.<key>``
where the FMU has them, else from the parameters.

A query sets the query inputs that changed and reads the outputs asked for.  Where the FMU
declares those outputs dependent on the query inputs (direct feedthrough, as QSSVehicle does)
that is all (set -> get, 2 FMI calls); an FMU that declares no such dependency (it computes in
doStep, like the MiniCar of the tests) gets a doStep in between (set -> doStep -> get).  The
calls go straight to the FMU's C functions with preallocated buffers (fmpy's Python wrappers
cost more than the query).  Corner limits are cached per (curvature, grade), full-throttle
and full-braking answers per (speed, curvature, grade).  Where the FMU has the optional
``batch.*`` block, the array methods (``operating_points``, ``forces``, ``resistance``,
``corner_many``, ``accel_many``, ``decel_many``) ask up to 32 points per set -> get.

An FMI 3.0 FMU (``qsslap.fmu.build.build(..., fmi=3)``, or another FMU with the same variables, arrays
with ``<Dimension>`` for ``key[1..n]``) is detected from its modelDescription's ``fmiVersion`` and
run through fmpy's ``FMU3Slave`` and ``fmi3GetFloat64``/``fmi3SetFloat64`` (:class:`_Element`
maps the FMI 2.0 names ``key[i]`` to an array's value reference and index).

At process exit a pythonfmu FMU's native library can abort after all work is done (see
docs/fmu.md); a command line that used this backend ends with :func:`safe_exit`.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import re
import shutil
import stat
import sys
import tempfile
import threading
import warnings
import weakref
from collections import deque
from pathlib import Path

import numpy as np

from qsslap_vehicle import interface

# the names come from the FMU interface's one table (qsslap_vehicle.interface: names only, no physics)
QUERY_INPUTS = interface.QUERY_INPUTS  #: in the order the buffers hold them
OP_OUTPUTS = interface.OP_OUTPUTS  #: Real operating-point outputs, envelope.OperatingPoint order after the gear
FORCE_OUTPUTS = interface.FORCE_OUTPUTS
REQUIRED = interface.REQUIRED
BATCH_INPUTS = interface.BATCH_INPUTS
BATCH_OP_OUTPUTS = interface.OP_FIELDS
BATCH_FORCE_OUTPUTS = interface.FORCE_FIELDS
BATCH_ACCEL_OUTPUTS = (interface.ACCEL,)
BATCH_DECEL_OUTPUTS = (interface.DECEL,)
BATCH_CORNER_OUTPUTS = (interface.CORNER,)
COUNT_PARAMETERS = interface.COUNT_PARAMETERS
OVERRIDE_KEYS = interface.OVERRIDE_NAMES
EFFECTIVE = interface.EFFECTIVE
#: the query outputs and the query inputs each is computed from: where an FMU declares these
#: dependencies (direct feedthrough), a query is set -> get; otherwise set -> doStep -> get
FEEDTHROUGH_OUTPUTS = {v.name: v.depends for v in interface.VARIABLES
                       if v.group in ("corner", "accel", "decel", "op", "forces")}

FMI_OK_OR_WARNING = 1
FMI_FATAL = 4
STEP_S = 1e-3  #: communication step of a query (any positive value: nothing integrates)
CACHE_LIMIT = 500_000  #: entries per answer cache before it is emptied
_INVALID = re.compile(r"invalid parameter (\S+): (.*)", re.S)


class FMUInputError(ValueError):
    """Stand-in for qsslap's InputError where ``qsslap_vehicle`` cannot be imported (same attributes)."""

    def __init__(self, source, field, problem):
        self.source, self.field, self.problem = str(source), field, problem
        super().__init__(f"{self.source}: {field}: {problem}" if field else f"{self.source}: {problem}")


def _input_error(source, field, problem):
    """qsslap's InputError, imported only when there is an error to report: the type lives beside
    the physics, which this module does not load otherwise."""
    try:
        from qsslap_vehicle.errors import InputError
    except ImportError:
        return FMUInputError(source, field, problem)
    return InputError(source, field, problem)


def resolve_fmu_path(fmu_path=None) -> Path:
    """The FMU file: ``fmu_path``, else the one default FMU (:func:`qsslap.fmu.build.default_fmu_path`, in the
    user cache), built on first use from the installed package (template, physics, default vehicle)."""
    if fmu_path is not None:
        path = Path(fmu_path)
        if not path.is_file():
            raise _input_error(path, None, "FMU file not found" if not path.exists() else
                               "is not a regular file (an FMU is a .fmu zip file)")
        check_fmu_file(path)
        return path
    from . import build as fmu_build

    try:
        path = fmu_build.default_fmu_path()
        if not path.is_file():
            fmu_build.build(output=path)
    except (fmu_build.BuildError, ImportError, OSError) as exc:
        problem = f"cannot build the default FMU ({exc}); name an FMU file (python build_fmu.py -o PATH builds one)"
        try:
            from qsslap_vehicle.errors import ArgumentError
        except ImportError:
            raise _input_error("fmu_path", None, problem) from None
        raise ArgumentError("fmu_path", problem) from None  # the command line shows it under its flag
    return path


# ----------------------------------------------------------------------------- the file itself

MAX_MODEL_DESCRIPTION_BYTES = 64 * 2**20  #: a larger modelDescription.xml is refused unread
_checked: dict[tuple, tuple] = {}  # (path, mtime, size) -> (model identifier, modelDescription bytes)


def _file_key(path: Path) -> tuple:
    st = os.stat(path)
    return (str(path.resolve()), st.st_mtime_ns, st.st_size)


def check_fmu_file(path) -> str:
    """Check that ``path`` is an FMI 2.0 or 3.0 co-simulation FMU with a binary for this platform, before
    anything is extracted or instantiated; its model identifier, or InputError naming the file and
    what is wrong: larger than ``qsslap.io.archive.FMU_LIMITS``, not a zip, an entry that could leave the
    folder it is unpacked into (``qsslap.io.archive``), no or a broken ``modelDescription.xml`` (a document
    type declaration is refused: no entities), another FMI version or no co-simulation, no GUID (FMI 3.0:
    instantiationToken), no binary for this platform."""
    _model_description_bytes(Path(path))
    return _checked[_file_key(Path(path))][0]


def _model_description_bytes(path: Path) -> bytes:
    """The checked modelDescription.xml of ``path`` (see :func:`check_fmu_file`)."""
    from qsslap.io import archive

    limits = archive.FMU_LIMITS
    archive.check_archive_file(path, limits)
    key = _file_key(path)
    if key in _checked:
        return _checked[key][1]
    paths = archive.entry_names(path, limits)
    if "modelDescription.xml" not in paths:
        raise _input_error(path, None, "not an FMU: the zip has no modelDescription.xml")
    text = archive.read_entry(path, "modelDescription.xml", MAX_MODEL_DESCRIPTION_BYTES, limits)
    root = archive.parse_xml(text, path, "modelDescription.xml")
    if root.tag != "fmiModelDescription":
        raise _input_error(path, "modelDescription.xml", f"root element is <{root.tag}>, not <fmiModelDescription>")
    version = root.get("fmiVersion") or ""
    fmi3 = version.startswith("3.")
    cs = root.find("CoSimulation")
    if (version != "2.0" and not fmi3) or cs is None:
        what = f"FMI {version}" if version == "2.0" or fmi3 else f"FMI {version or '(no fmiVersion)'}"
        raise _input_error(path, None, f"not an FMI 2.0 or 3.0 co-simulation FMU ({what}"
                           f"{' without co-simulation' if cs is None and (version == '2.0' or fmi3) else ''})")
    token = "instantiationToken" if fmi3 else "guid"
    if not (root.get(token) or "").strip():
        raise _input_error(path, "modelDescription.xml", f"has no {token}")
    ident = cs.get("modelIdentifier")
    if not ident:
        raise _input_error(path, "modelDescription.xml", "CoSimulation has no modelIdentifier")
    if "/" in ident or ident in (".", ".."):
        raise _input_error(path, "modelDescription.xml", f"modelIdentifier {ident[:80]!r} is not a file name")
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    binary = f"binaries/{platform_tuple if fmi3 else platform}/{ident}{sharedLibraryExtension}"
    if binary not in paths:
        have = sorted({n.split("/")[1] for n in paths if n.startswith("binaries/") and n.count("/") >= 2})
        raise _input_error(path, None, f"has no binary for this platform ({binary}; it has "
                           f"{', '.join(have) if have else 'no binaries'})")
    _checked[key] = (ident, text)
    return text


def model_description(path):
    """fmpy's ModelDescription of the FMU ``path``, read from its checked modelDescription.xml (never from a
    file it names); fmpy's own problems with it (schema validation, values) as InputError."""
    import io
    import zipfile

    from fmpy import read_model_description

    text = _model_description_bytes(Path(path))
    only = io.BytesIO()  # fmpy reads a file object as a zip: one holding the checked modelDescription alone
    with zipfile.ZipFile(only, "w", zipfile.ZIP_STORED) as z:
        z.writestr("modelDescription.xml", text)
    only.seek(0)
    try:
        return read_model_description(only)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions (and ValidationError) for bad content
        problem = " ".join(str(exc).split())
        raise _input_error(path, "modelDescription.xml", f"fmpy cannot read it ({problem[:300]})") from None


# ----------------------------------------------------------------------------- extraction cache
# An FMU is unzipped once per content into qsslap.io.cache.cache_root()/fmu/<digest>/ (a private
# folder: 0700, this user's), shared by processes and kept (worker processes that are killed
# cannot clean up after themselves); every extraction goes through qsslap.io.archive.unpack (names
# kept inside, no links, size caps; a failure leaves nothing).  The unpacked FMUs there are kept
# under MAX_CACHE_BYTES in all (the least recently used removed first) and for KEEP_DAYS unused.
# Where that folder cannot be used, into a temporary folder removed at exit.

_lock = threading.Lock()
_extracted: dict[tuple, str] = {}  # (path, mtime, size) -> unzip dir
_temporary: list[tuple[str, int]] = []  # (fallback temporary folder, pid that made it)
_live: weakref.WeakSet = weakref.WeakSet()
KEEP_DAYS = 30  #: extracted FMUs not used for this long are removed when another one is extracted
MAX_CACHE_BYTES = 2 * 2**30  #: the unpacked FMUs in the cache, in all (least recently used removed first)
IN_USE_S = 3600  #: a folder used this recently is never removed (another process may still load from it)
STALE_PARTIAL_S = 3600  #: a partial extraction this old is abandoned (its process was killed) and removed


def _cache_root() -> Path:
    """The FMU cache folder (``qsslap.io.cache.cache_root()/fmu``), made private (0700, this user's) here."""
    from qsslap.io.cache import private_dir

    return private_dir("fmu")


def _unzip(path: Path) -> str:
    """The folder holding ``path`` unzipped (extracted now if this content was not yet)."""
    import hashlib

    from qsslap.io import archive
    from qsslap_vehicle.errors import InputError

    h = hashlib.sha256()
    with open(path, "rb") as f:  # the size is bounded: check_fmu_file ran first
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    digest = h.hexdigest()[:20]
    try:
        root = _cache_root()
    except InputError:  # the cache folder is refused (not this user's, a link, ...): a private temporary one
        root = None
    if root is not None:
        target = root / digest
        try:
            if not (target / "modelDescription.xml").is_file():
                try:
                    archive.unpack(path, target, archive.FMU_LIMITS)
                except FileExistsError:  # another process extracted it meanwhile
                    pass
                _prune(root, keep=target)
            os.utime(target)
            return str(target)
        except OSError:
            pass
    tmp = tempfile.mkdtemp(prefix="qsslap_fmu_")
    _temporary.append((tmp, os.getpid()))
    return str(archive.unpack(path, Path(tmp) / "fmu", archive.FMU_LIMITS))


def _tree_bytes(folder: Path) -> int:
    total = 0
    for dirpath, _, filenames in os.walk(folder):
        for name in filenames:
            try:
                total += os.lstat(os.path.join(dirpath, name)).st_size
            except OSError:
                pass
    return total


def _prune(root: Path, keep: Path, *, max_bytes: int | None = None, now: float | None = None):
    """Bound the cache ``root``: remove unpacked FMUs unused for KEEP_DAYS, then the least recently used
    ones until the rest is at most ``max_bytes`` (default MAX_CACHE_BYTES), and partial extractions
    abandoned for STALE_PARTIAL_S; ``keep`` and folders used in the last IN_USE_S stay.  Built FMU files
    (``*.fmu``) are left alone.  Links are removed, never followed."""
    import time

    max_bytes = MAX_CACHE_BYTES if max_bytes is None else max_bytes
    now = time.time() if now is None else now
    folders = []
    for d in root.iterdir():
        try:
            st = os.lstat(d)
        except OSError:
            continue
        if d == keep:
            folders.append((st.st_mtime, d, _tree_bytes(d), True))
            continue
        if stat.S_ISLNK(st.st_mode):
            _remove(d)
            continue
        if not stat.S_ISDIR(st.st_mode):
            continue
        if d.name.startswith("."):  # a partial extraction (archive.unpack's mkdtemp)
            if st.st_mtime < now - STALE_PARTIAL_S:
                _remove(d)
            continue
        if st.st_mtime < now - KEEP_DAYS * 86400:
            _remove(d)
            continue
        folders.append((st.st_mtime, d, _tree_bytes(d), st.st_mtime >= now - IN_USE_S))
    total = sum(size for _, _, size, _ in folders)
    for _, d, size, busy in sorted(folders, key=lambda f: f[0]):
        if total <= max_bytes:
            break
        if not busy:
            _remove(d)
            total -= size


def _remove(path: Path) -> None:
    try:
        if os.path.islink(path) or not os.path.isdir(path):
            os.unlink(path)
        else:
            shutil.rmtree(path, ignore_errors=True)
    except OSError:
        pass


def _load(path: Path):
    """(unzip directory, model description) of ``path`` (see :func:`_unzipped`, :func:`model_description`)."""
    return _unzipped(path), model_description(path)


def _unzipped(path: Path) -> str:
    """The folder of ``path`` unzipped, looked up once per process and file version (the file checked by
    :func:`check_fmu_file` first)."""
    check_fmu_file(path)
    key = _file_key(path)
    with _lock:
        if key not in _extracted:
            _extracted[key] = _unzip(path)
        return _extracted[key]


def _cleanup():
    """Free every live FMU instance and remove this process's temporary extractions."""
    for fv in list(_live):
        fv.close()
    with _lock:
        for tmp, pid in _temporary:
            if pid == os.getpid():  # a forked child leaves its parent's folders alone
                shutil.rmtree(tmp, ignore_errors=True)
        _temporary.clear()
        _extracted.clear()


atexit.register(_cleanup)


def safe_exit(code: int = 0):
    """End the process with status ``code`` after freeing the FMUs and flushing stdout/stderr.

    pythonfmu's own native library (a plain pythonfmu FMU, e.g. tests/fmu/other/minicar_slave.py)
    can abort in its destructors at interpreter exit (reading freed memory: ``free(): corrupted
    ...``) after all results are written; ``os._exit`` skips them, so a command line that used the
    FMU backend exits with its own status every time.  QSSVehicle's own native layer does not need
    this (docs/fmu.md, "The native layer"); other FMUs the backend may load still can.
    """
    try:
        _cleanup()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001 - a closed stream must not change the exit status
                pass
        os._exit(int(code))


# ----------------------------------------------------------------------------- capability functions
# plain functions of (p, ...), p the FMUVehicle: what the pass loops call


def corner(p, curvature_1pm, grade_rad):
    """Corner speed limit [m/s] (cached per curvature and grade)."""
    key = (curvature_1pm, grade_rad)
    r = p._corner_cache.get(key)
    if r is None:
        r = p._corner_cache[key] = p._ask(curvature_1pm, None, grade_rad, p._vr_corner)
    return r


def _cached(cache_name, vr_name, doc):
    """A capability function of (p, v, curvature, grade) answered by one FMU output, cached per arguments."""
    def query(p, v_mps, curvature_1pm, grade_rad):
        cache = getattr(p, cache_name)
        key = (v_mps, curvature_1pm, grade_rad)
        r = cache.get(key)
        if r is None:
            if len(cache) > CACHE_LIMIT:
                cache.clear()
            r = cache[key] = p._ask(curvature_1pm, v_mps, grade_rad, getattr(p, vr_name))
        return r

    query.__doc__ = doc
    return query


accel = _cached("_accel_cache", "_vr_accel", "Full-throttle acceleration [m/s^2].")
decel = _cached("_decel_cache", "_vr_decel", "Full-braking deceleration [m/s^2], positive.")


def _c_function(dll, name, value_type):
    """A fresh ctypes handle (``dll[name]``, not fmpy's) of fmi2Get/SetXXX(c, vr[], n, value[])."""
    f = dll[name]
    f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t] + value_type
    f.restype = ctypes.c_int
    return f


class _BatchPlan:
    """Value references and buffers of one batch layout (m entries)."""

    def __init__(self, m, in_vrs, out_vrs, gear_vrs):
        self.n_in, self.n_out = len(in_vrs), len(out_vrs)
        self.in_vr = (ctypes.c_uint * len(in_vrs))(*in_vrs)
        self.out_vr = (ctypes.c_uint * len(out_vrs))(*out_vrs)
        self.inputs = np.zeros(len(in_vrs))
        self.outputs = np.zeros(len(out_vrs))
        self.in_ptr = self.inputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.out_ptr = self.outputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        if gear_vrs is not None:
            self.gear_vr = (ctypes.c_uint * m)(*gear_vrs)
            self.gears = np.zeros(m, dtype=np.int32)
            self.gear_ptr = self.gears.ctypes.data_as(ctypes.POINTER(ctypes.c_int))


class _Element:
    """One FMI 2.0-style scalar name of an FMI 3.0 FMU: an array entry ``key[i]`` (value reference of the
    array, 0-based ``index``, ``size`` entries) or a scalar (index -1, size 1), with the FMI 2.0 type name."""

    __slots__ = ("name", "valueReference", "type", "index", "size")
    TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}

    def __init__(self, name, vr, type_, index=-1, size=1):
        self.name, self.valueReference, self.type, self.index, self.size = name, vr, type_, index, size


def _fmi3_elements(md) -> dict:
    """name -> :class:`_Element` of an FMI 3.0 model description (arrays of fixed ``<Dimension start>``,
    or sized by a structural parameter's start value, expand to ``key[1]`` ... ``key[n]``)."""
    by_vr = {v.valueReference: v for v in md.modelVariables}
    out = {}
    for v in md.modelVariables:
        kind = _Element.TYPES.get(v.type, v.type)
        dims = getattr(v, "dimensions", None) or []
        if not dims:
            out[v.name] = _Element(v.name, v.valueReference, kind)
            continue
        size = 1
        for d in dims:
            n = d.start if d.start is not None else by_vr[d.valueReference].start
            size *= int(n)
        for i in range(size):
            out[f"{v.name}[{i + 1}]"] = _Element(v.name, v.valueReference, kind, i, size)
    return out


class FMUVehicle:
    """The capability interface answered by an FMU instance.

    ``fmu_path``: the FMU (default ``dist/QSSVehicle.fmu``).  ``vehicle``: a
    :class:`~qsslap_vehicle.vehicle.Vehicle` (anything with ``values`` and ``source``), a path
    to a vehicle file (passed to the FMU's ``vehicle_file``) or None (the FMU's default
    vehicle).  ``compat="optimumlap"`` uses the vehicle's stored shift speeds and top speed
    (parameter ``use_stored_shift_speeds``); otherwise the FMU computes them.

    A Vehicle is passed parameter by parameter (exact: what the vehicle holds, also after
    ``Vehicle.replace``); only where its tables are longer than the FMU's array parameters is
    its file handed over instead, and the values the FMU then reports are checked against
    the vehicle.  Bad parameters raise :class:`InputError` with the FMU's own message.
    """

    backend = "fmu"

    def __init__(self, fmu_path=None, vehicle=None, compat=None, *, instance_name="qsslap"):
        try:
            from fmpy.fmi1 import FMICallException  # fmpy >= 0.3.20
        except ImportError:  # pragma: no cover - older fmpy raises plain exceptions
            FMICallException = Exception

        self.path = resolve_fmu_path(fmu_path)
        md = model_description(self.path)
        self.fmi_version = 3 if md.fmiVersion.startswith("3.") else 2  #: the FMU's FMI major version
        if (md.fmiVersion != "2.0" and self.fmi_version != 3) or md.coSimulation is None:
            raise _input_error(self.path, None, "not an FMI 2.0 or 3.0 co-simulation FMU")
        self._md = md
        self._fmi3 = self.fmi_version == 3
        self._vars = _fmi3_elements(md) if self._fmi3 else {v.name: v for v in md.modelVariables}
        self._check_interface()  # before anything is extracted: a refused FMU leaves nothing in the cache
        unzip = _unzipped(self.path)
        self.ignored_parameters: tuple[str, ...] = ()
        self.log = deque(maxlen=200)  #: (status, message) the FMU logged
        self._log_key = None
        cwd = os.getcwd()
        try:
            if self._fmi3:
                from fmpy.fmi3 import FMU3Slave

                log = self.log

                def on_message(env, status, category, message):
                    log.append((int(status), message.decode("utf-8", "replace") if message else ""))

                self._fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip,
                                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
                self._fmu.instantiate(loggingOn=True, logMessage=on_message)
            else:
                from fmpy.fmi2 import FMU2Slave

                self._log_key, self._callbacks = _make_callbacks(self.log)
                self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
                self._fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions (and OSError for a bad library)
            os.chdir(cwd)  # fmpy leaves the process in the library's folder when loading it fails
            _logs.pop(self._log_key, None)
            logged = "; ".join(msg for _, msg in self.log if msg)
            raise _input_error(self.path, None, f"the FMU cannot be loaded or instantiated ({exc}"
                               f"{': ' + logged if logged else ''}; a GUID that does not match its binary, "
                               "or a binary for another platform)") from None
        self._closed = False
        self._initialised = False
        self._fatal = False
        _live.add(self)
        try:
            if self._fmi3:
                self._fmu.enterInitializationMode(startTime=0.0)
            else:
                self._fmu.setupExperiment(startTime=0.0)
                self._fmu.enterInitializationMode()
            self._set_vehicle(vehicle, compat)
            if not self._fmi3:
                _claim_logger()
            self._fmu.exitInitializationMode()
            self._initialised = True
        except FMICallException as exc:
            err = self._error(exc)
            self._fatal = getattr(exc, "status", FMI_FATAL) >= FMI_FATAL
            self.close()
            raise err from None
        except Exception:
            self.close()
            raise
        self._bind()
        self.p = weakref.proxy(self)  # what the pass loops pass back as p (a proxy: no reference cycle)
        self.corner = corner
        self.accel = accel
        self.decel = decel
        self._corner_cache: dict = {}
        self._accel_cache: dict = {}
        self._decel_cache: dict = {}
        self._forces_memo: list = []
        # the values in effect: the calculated parameters effective.<key> where the FMU has them
        # (a vehicle_file, derived values), else the parameters as set
        self.mass_kg = self.get_real(self._effective_name("mass_kg"))
        self.efficiency = self.get_real(self._effective_name("drivetrain.efficiency"))
        self.fuel_energy_density_Jpkg = self.get_real(self._effective_name("engine.fuel_energy_density_Jpkg"))
        self.thermal_efficiency = self.get_real(self._effective_name("engine.thermal_efficiency"))
        self.n_gears = self.get_integer(self._effective_name("drivetrain.n_gears"))

    # ----------------------------------------------------------------------- set-up

    def _check_interface(self):
        missing = [f"{name} ({kind})" for kind, names in REQUIRED.items() for name in names
                   if name not in self._vars or self._vars[name].type != kind]
        if missing:
            raise _input_error(self.path, missing[0], "the FMU lacks this variable of qsslap's vehicle interface "
                               f"(docs/fmu.md){' and ' + str(len(missing) - 1) + ' more' if len(missing) > 1 else ''}")

    def _vr(self, name):
        return self._vars[name].valueReference

    def _array_size(self, key):
        n = 0
        while f"{key}[{n + 1}]" in self._vars:
            n += 1
        return n

    def _effective_name(self, name):
        """``effective.<name>`` where the FMU reports the value in effect, else ``name``."""
        return EFFECTIVE + name if EFFECTIVE + name in self._vars else name

    def _set_vehicle(self, vehicle, compat):
        """Set the parameters for ``vehicle`` (a Vehicle, a vehicle file or None)."""
        reals, ints, bools, strings = {}, {}, {}, {}
        stored = compat == "optimumlap"
        if "use_stored_shift_speeds" in self._vars:
            bools["use_stored_shift_speeds"] = stored
        elif stored and (not hasattr(vehicle, "values") or any(k in vehicle.values for k in OVERRIDE_KEYS)):
            raise _input_error(self.path, "use_stored_shift_speeds",
                               "compat='optimumlap' needs it for the vehicle's stored shift speeds")
        if "time_domain" in self._vars:
            bools["time_domain"] = False  # queries only: doStep must not integrate
        if vehicle is None:
            pass
        elif isinstance(vehicle, (str, os.PathLike)):
            if "vehicle_file" not in self._vars:
                raise _input_error(self.path, "vehicle_file", "this FMU cannot read vehicle files")
            strings["vehicle_file"] = str(Path(vehicle).resolve())
        else:
            self._parameter_values(dict(vehicle.values), stored, reals, ints, bools)
        for kind, table in (("Real", reals), ("Integer", ints), ("Boolean", bools), ("String", strings)):
            if not table:
                continue
            if self._fmi3:
                self._set_fmi3(kind, table)
            else:
                vrs = [self._vr(n) for n in table]
                getattr(self._fmu, f"set{kind}")(vrs, list(table.values()))

    _FMI3_NAMES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}

    def _set_fmi3(self, kind, table):
        """Set ``table`` (FMI 2.0-style names -> values) of one type in one FMI 3.0 call: an array whole, the
        entries not in ``table`` as the FMU has them."""
        fmi3 = self._FMI3_NAMES[kind]
        arrays: dict = {}
        for name, x in table.items():
            e = self._vars[name]
            if e.index < 0:
                arrays[e.valueReference] = [x]
                continue
            if e.valueReference not in arrays:
                arrays[e.valueReference] = list(getattr(self._fmu, f"get{fmi3}")([e.valueReference], nValues=e.size))
            arrays[e.valueReference][e.index] = x
        values = [x for vals in arrays.values() for x in vals]
        getattr(self._fmu, f"set{fmi3}")(list(arrays), values)

    def _parameter_values(self, values, stored, reals, ints, bools):
        """Fill ``reals``/``ints``/``bools`` with the FMU parameters of ``values`` (canonical key -> value)."""
        ignored = []
        for key, val in values.items():
            if key in OVERRIDE_KEYS:
                continue
            if isinstance(val, tuple):
                n = len(val)
                if n and f"{key}[1]" not in self._vars:
                    ignored.append(key)
                    continue
                size = self._array_size(key)
                if n > size:
                    raise _input_error(self.path, key, f"the vehicle has {n} entries, more than the FMU's capacity "
                                       f"of {size}")
                for i, x in enumerate(val):
                    reals[f"{key}[{i + 1}]"] = float(x)
                count = COUNT_PARAMETERS.get(key)
                if count in self._vars:
                    ints[count] = n
                elif n != size:
                    raise _input_error(self.path, key, f"the vehicle has {n} entries, the FMU {size}"
                                       f" and no parameter {count} to use fewer")
            elif key in self._vars:
                if self._vars[key].type == "Boolean":  # canonical 0/1 (engine.electric)
                    bools[key] = bool(val)
                else:
                    reals[key] = float(val)
            else:
                ignored.append(key)
        if stored and "use_stored_shift_speeds" in self._vars:  # each override: the vehicle's value or 0 (computed)
            for key in OVERRIDE_KEYS:
                val = values.get(key)
                if key in self._vars:
                    reals[key] = float(val or 0.0)
                    continue
                size = self._array_size(key)
                val = tuple(val or ())
                if len(val) > size:
                    raise _input_error(self.path, key, f"the vehicle has {len(val)} entries, more than the FMU's "
                                       f"capacity of {size}")
                for i in range(size):
                    reals[f"{key}[{i + 1}]"] = float(val[i]) if i < len(val) else 0.0
        if ignored:
            self.ignored_parameters = tuple(ignored)
            warnings.warn(f"{self.path}: the FMU has no parameter for {', '.join(ignored)} (not used by its model; "
                          "an FMU built from older sources? rebuild: python build_fmu.py)", stacklevel=4)

    def _error(self, exc):
        """An InputError from a failed FMI call (exception or message) and what the FMU logged."""
        for status, msg in self.log:
            m = _INVALID.match(msg)
            if status >= 3 and m:
                return _input_error(self.path, m.group(1), m.group(2).strip())
        logged = "; ".join(msg for status, msg in self.log if status >= 2)
        return _input_error(self.path, None, f"{exc}{': ' + logged if logged else ''}")

    def _bind(self):
        """The C functions and buffers of the hot path."""
        dll = self._fmu.dll
        self._c = ctypes.c_void_p(self._fmu.component)  # converted once, not at every call
        if self._fmi3:
            self._bind_fmi3(dll)
        else:
            self._c_set = _c_function(dll, "fmi2SetReal", [ctypes.POINTER(ctypes.c_double)])
            self._c_get = _c_function(dll, "fmi2GetReal", [ctypes.POINTER(ctypes.c_double)])
            self._c_get_int = _c_function(dll, "fmi2GetInteger", [ctypes.POINTER(ctypes.c_int)])
            self._c_step = dll["fmi2DoStep"]
            self._c_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
            self._c_step.restype = ctypes.c_int
        self._t = 0.0
        self._vr_all = (ctypes.c_uint * 4)(*(self._vr(n) for n in QUERY_INPUTS))
        self._vr_corner = (ctypes.c_uint * 1)(self._vr("corner_speed_limit_mps"))
        self._vr_accel = (ctypes.c_uint * 1)(self._vr("accel_available_mps2"))
        self._vr_decel = (ctypes.c_uint * 1)(self._vr("decel_available_mps2"))
        self._vr_op = (ctypes.c_uint * len(OP_OUTPUTS))(*(self._vr(n) for n in OP_OUTPUTS))
        self._vr_forces = (ctypes.c_uint * len(FORCE_OUTPUTS))(*(self._vr(n) for n in FORCE_OUTPUTS))
        self._vr_gear = (ctypes.c_uint * 1)(self._vr("op.gear"))
        self._buf_in = (ctypes.c_double * 4)()
        self._buf_vr = (ctypes.c_uint * 4)()
        self._buf_out = (ctypes.c_double * 8)()
        self._buf_int = (ctypes.c_int * 1)()
        # the inputs as last set (None: unknown) - only changed ones are set again
        self._last = [None, None, None, None]
        # the batch interface, where the FMU has it (all of it)
        size = self._array_size("batch.v_mps")
        names = [f"batch.{n}[{size}]" for n in BATCH_INPUTS + BATCH_OP_OUTPUTS + BATCH_FORCE_OUTPUTS
                 + BATCH_ACCEL_OUTPUTS + BATCH_DECEL_OUTPUTS + BATCH_CORNER_OUTPUTS + ("gear",)]
        self._batch_size = size if size and "batch.n" in self._vars and all(n in self._vars for n in names) else 0
        self._batch_n = None
        self._batch_plans: dict = {}
        self._feedthrough = self._declares_feedthrough()
        self.fmi_calls_per_query = 2 if self._feedthrough else 3  #: set, [doStep,] get

    def _bind_fmi3(self, dll):
        """fmi3Get/SetFloat64, fmi3GetInt32, fmi3DoStep behind the FMI 2.0 signatures of the hot path (scalars:
        nValues = nValueReferences)."""
        def c_function(name, value_type):
            f = dll[name]
            f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, value_type, ctypes.c_size_t]
            f.restype = ctypes.c_int
            return f

        set64 = self._c_set64 = c_function("fmi3SetFloat64", ctypes.POINTER(ctypes.c_double))
        get64 = self._c_get64 = c_function("fmi3GetFloat64", ctypes.POINTER(ctypes.c_double))
        get32 = self._c_get32 = c_function("fmi3GetInt32", ctypes.POINTER(ctypes.c_int32))
        self._c_set = lambda c, vrs, n, buf: set64(c, vrs, n, buf, n)
        self._c_get = lambda c, vrs, n, buf: get64(c, vrs, n, buf, n)
        self._c_get_int = lambda c, vrs, n, buf: get32(c, vrs, n, buf, n)
        step = dll["fmi3DoStep"]
        flag = ctypes.POINTER(ctypes.c_bool)
        step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool, flag, flag, flag,
                         ctypes.POINTER(ctypes.c_double)]
        step.restype = ctypes.c_int
        event, terminate, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
        refs = (ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last))
        self._c_step = lambda c, t, h, no_set_state: step(c, t, h, bool(no_set_state), *refs)

    def _declares_feedthrough(self) -> bool:
        """True where the FMU declares every query output dependent on the query inputs it is computed
        from (ModelStructure/Outputs): it answers the inputs as set, no doStep needed."""
        declared = {u.variable.name: u.dependencies for u in self._md.outputs}
        for name, needed in FEEDTHROUGH_OUTPUTS.items():
            deps = declared.get(name)
            if deps is None or not set(needed) <= {d.name for d in deps}:
                return False
        return True

    # ----------------------------------------------------------------------- the hot path

    def _call_failed(self, what, status):
        self._fatal = self._fatal or status >= FMI_FATAL
        label = {2: "discard", 3: "error", 4: "fatal"}.get(status, "illegal status")
        raise self._error(f"{what} failed with status {status} ({label})")

    def _ask(self, k, v, g, out_vr, a=None, n_out=1):
        """Set the query inputs that changed (None = not needed), doStep unless the FMU declares feedthrough,
        read ``n_out`` Reals of ``out_vr``."""
        last, buf, vrs, vr_all = self._last, self._buf_in, self._buf_vr, self._vr_all
        n = 0
        if k is not None and k != last[0]:
            buf[n] = last[0] = k
            vrs[n] = vr_all[0]
            n += 1
        if v is not None and v != last[1]:
            buf[n] = last[1] = v
            vrs[n] = vr_all[1]
            n += 1
        if g is not None and g != last[2]:
            buf[n] = last[2] = g
            vrs[n] = vr_all[2]
            n += 1
        if a is not None and a != last[3]:
            buf[n] = last[3] = a
            vrs[n] = vr_all[3]
            n += 1
        c = self._c
        if n:
            status = self._c_set(c, vrs, n, buf)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi2SetReal", status)
        if not self._feedthrough:
            self._step()
        out = self._buf_out
        status = self._c_get(c, out_vr, n_out, out)
        if status > FMI_OK_OR_WARNING:
            self._call_failed("fmi2GetReal", status)
        return out[0] if n_out == 1 else out[:n_out]

    def _step(self):
        """One doStep (for an FMU that updates its outputs only there)."""
        t = self._t
        self._t = t + STEP_S
        status = self._c_step(self._c, t, STEP_S, 1)
        if status > FMI_OK_OR_WARNING:
            self._call_failed("fmi2DoStep", status)

    # ----------------------------------------------------------------------- arrays

    def operating_points(self, v, kappa, grade, ax):
        """Arrays of the operating point at every node (as ``envelope.operating_point``):
        (gear, engine speed, torque, power, fuel rate, throttle, brake, traction limited, grip used)."""
        v, kappa, grade, ax = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (v, kappa, grade, ax)))
        shape = v.shape
        v, kappa, grade, ax = (x.ravel() for x in (v, kappa, grade, ax))
        if self._batch_size:
            gear, rest = self._batched((kappa, v, grade, ax), BATCH_OP_OUTPUTS, gears=True)
        else:
            gear = np.empty(v.size, dtype=np.int64)
            rest = np.empty((len(OP_OUTPUTS), v.size))
            gi = self._buf_int
            for i, (vi, ki, gr, ai) in enumerate(zip(v, kappa, grade, ax)):
                rest[:, i] = self._ask(ki, vi, gr, self._vr_op, a=ai, n_out=len(OP_OUTPUTS))
                status = self._c_get_int(self._c, self._vr_gear, 1, gi)
                if status > FMI_OK_OR_WARNING:
                    self._call_failed("fmi2GetInteger", status)
                gear[i] = gi[0]
        return (gear.reshape(shape),) + tuple(r.reshape(shape) for r in rest)

    def _forces(self, v, grade):
        """(drag, downforce, normal load, resistance) [N] at ``v`` on ``grade`` (the last two calls are kept)."""
        v, grade = np.broadcast_arrays(np.asarray(v, dtype=float), np.asarray(grade, dtype=float))
        key = (v.shape, v.tobytes(), grade.tobytes())
        for k, out in self._forces_memo:
            if k == key:
                return out
        flat_v, flat_g = v.ravel(), grade.ravel()
        if self._batch_size:
            out = self._batched((None, flat_v, flat_g, None), BATCH_FORCE_OUTPUTS)[1]
        else:
            out = np.empty((len(FORCE_OUTPUTS), v.size))
            for i, (vi, gi) in enumerate(zip(flat_v, flat_g)):
                out[:, i] = self._ask(None, vi, gi, self._vr_forces, n_out=len(FORCE_OUTPUTS))
        out = out.reshape((len(FORCE_OUTPUTS),) + v.shape)
        self._forces_memo = [(key, out)] + self._forces_memo[:1]
        return out

    def _batched(self, inputs, outputs, gears=False):
        """Answer len(v) queries ``batch.n`` at a time: set the given input columns (None = leave),
        doStep (unless feedthrough), read the Real ``outputs`` (names after ``batch.``) and, with ``gears``,
        the gears."""
        if self._fmi3:
            return self._batched_fmi3(inputs, outputs, gears)
        size, vr = self._batch_size, self._vr
        n = next(len(x) for x in inputs if x is not None)
        names = [f"batch.{BATCH_INPUTS[j]}" for j, x in enumerate(inputs) if x is not None]
        columns = [np.asarray(x, dtype=float) for x in inputs if x is not None]
        out = np.empty((len(outputs), n))
        gear = np.empty(n, dtype=np.int64) if gears else None
        for lo in range(0, n, size):
            m = min(size, n - lo)
            plan = self._batch_plans.get((m, tuple(names), outputs, gears))
            if plan is None:
                plan = self._batch_plans[(m, tuple(names), outputs, gears)] = _BatchPlan(
                    m, [vr(f"{name}[{i + 1}]") for name in names for i in range(m)],
                    [vr(f"batch.{name}[{i + 1}]") for name in outputs for i in range(m)],
                    [vr(f"batch.gear[{i + 1}]") for i in range(m)] if gears else None)
            if m != self._batch_n:
                self._fmu.setInteger([vr("batch.n")], [m])
                self._batch_n = m
            for j, col in enumerate(columns):
                plan.inputs[j * m:(j + 1) * m] = col[lo:lo + m]
            status = self._c_set(self._c, plan.in_vr, plan.n_in, plan.in_ptr)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi2SetReal", status)
            if not self._feedthrough:  # QSSVehicle's batch answers follow the batch inputs as set
                self._step()
            status = self._c_get(self._c, plan.out_vr, plan.n_out, plan.out_ptr)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi2GetReal", status)
            out[:, lo:lo + m] = plan.outputs.reshape(len(outputs), m)
            if gears:
                status = self._c_get_int(self._c, plan.gear_vr, m, plan.gear_ptr)
                if status > FMI_OK_OR_WARNING:
                    self._call_failed("fmi2GetInteger", status)
                gear[lo:lo + m] = plan.gears
        return gear, out

    def _batched_fmi3(self, inputs, outputs, gears=False):
        """:meth:`_batched` on an FMI 3.0 FMU: each batch input and answer is one array of ``batch_size``
        entries (one value reference), set and read whole (entries past ``batch.n`` unused)."""
        size, vr = self._batch_size, self._vr
        n = next(len(x) for x in inputs if x is not None)
        names = [f"batch.{BATCH_INPUTS[j]}[1]" for j, x in enumerate(inputs) if x is not None]
        columns = [np.asarray(x, dtype=float) for x in inputs if x is not None]
        out = np.empty((len(outputs), n))
        gear = np.empty(n, dtype=np.int64) if gears else None
        key = ("fmi3", tuple(names), outputs, gears)
        plan = self._batch_plans.get(key)
        if plan is None:
            plan = self._batch_plans[key] = _BatchPlan(
                size, [vr(name) for name in names for _ in range(size)],
                [vr(f"batch.{name}[1]") for name in outputs for _ in range(size)],
                [vr("batch.gear[1]")] * size if gears else None)
            plan.in_vr = (ctypes.c_uint * len(names))(*(vr(name) for name in names))
            plan.out_vr = (ctypes.c_uint * len(outputs))(*(vr(f"batch.{name}[1]") for name in outputs))
            plan.gear_vr = (ctypes.c_uint * 1)(vr("batch.gear[1]"))
        for lo in range(0, n, size):
            m = min(size, n - lo)
            if m != self._batch_n:
                self._fmu.setInt32([vr("batch.n")], [m])
                self._batch_n = m
            for j, col in enumerate(columns):
                plan.inputs[j * size:j * size + m] = col[lo:lo + m]
            status = self._c_set64(self._c, plan.in_vr, len(names), plan.in_ptr, plan.n_in)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi3SetFloat64", status)
            if not self._feedthrough:
                self._step()
            status = self._c_get64(self._c, plan.out_vr, len(outputs), plan.out_ptr, plan.n_out)
            if status > FMI_OK_OR_WARNING:
                self._call_failed("fmi3GetFloat64", status)
            out[:, lo:lo + m] = plan.outputs.reshape(len(outputs), size)[:, :m]
            if gears:
                status = self._c_get32(self._c, plan.gear_vr, 1, plan.gear_ptr, size)
                if status > FMI_OK_OR_WARNING:
                    self._call_failed("fmi3GetInt32", status)
                gear[lo:lo + m] = plan.gears[:m]
        return gear, out

    def corner_many(self, kappa, grade):
        """Corner speed limit [m/s] at every (curvature, grade) (one query per distinct pair)."""
        kappa, grade = np.broadcast_arrays(np.asarray(kappa, dtype=float), np.asarray(grade, dtype=float))
        shape = kappa.shape
        pairs = list(zip(kappa.ravel().tolist(), grade.ravel().tolist()))
        cache = self._corner_cache
        todo = sorted({pair for pair in pairs if pair not in cache})
        if todo:
            k, g = np.array(todo).T
            if self._batch_size:
                got = self._batched((k, None, g, None), BATCH_CORNER_OUTPUTS)[1][0].tolist()
            else:
                got = [self._ask(ki, None, gi, self._vr_corner) for ki, gi in zip(k, g)]
            cache.update(zip(todo, got))
        return np.array([cache[pair] for pair in pairs]).reshape(shape)

    def accel_many(self, v, kappa, grade):
        """Full-throttle acceleration [m/s^2] at every (speed, curvature, grade) (cached answers reused)."""
        return self._many(v, kappa, grade, self._accel_cache, self._vr_accel, BATCH_ACCEL_OUTPUTS)

    def decel_many(self, v, kappa, grade):
        """Full-braking deceleration [m/s^2], positive, at every (speed, curvature, grade)."""
        return self._many(v, kappa, grade, self._decel_cache, self._vr_decel, BATCH_DECEL_OUTPUTS)

    def _many(self, v, kappa, grade, cache, out_vr, batch_outputs):
        v, kappa, grade = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (v, kappa, grade)))
        shape = v.shape
        v, kappa, grade = v.ravel(), kappa.ravel(), grade.ravel()
        out = np.empty(v.size)
        missing = []
        for i, key in enumerate(zip(v.tolist(), kappa.tolist(), grade.tolist())):
            r = cache.get(key)
            if r is None:
                missing.append(i)
            else:
                out[i] = r
        if missing:
            idx = np.array(missing)
            if self._batch_size:
                got = self._batched((kappa[idx], v[idx], grade[idx], None), batch_outputs)[1][0]
            else:
                got = np.array([self._ask(kappa[i], v[i], grade[i], out_vr) for i in idx])
            out[idx] = got
            if len(cache) > CACHE_LIMIT:
                cache.clear()
            cache.update(zip(zip(v[idx].tolist(), kappa[idx].tolist(), grade[idx].tolist()), got.tolist()))
        return out.reshape(shape)

    def forces(self, v, grade):
        """(drag [N], downforce [N], normal load [N]) at speeds ``v`` on grades ``grade``."""
        f = self._forces(v, grade)
        return f[0], f[1], f[2]

    def resistance(self, v, grade):
        """Drag + rolling resistance + grade force [N]."""
        return self._forces(v, grade)[3]

    # ----------------------------------------------------------------------- variables, life cycle

    def get_real(self, name) -> float:
        """A Real variable of the FMU by name (parameters read back as set; the values in effect: effective.*;
        FMI 3.0 array entries as ``key[i]``)."""
        if self._fmi3:
            e = self._vars[name]
            return float(self._fmu.getFloat64([e.valueReference], nValues=e.size)[max(e.index, 0)])
        return float(self._fmu.getReal([self._vr(name)])[0])

    def get_integer(self, name) -> int:
        if self._fmi3:
            e = self._vars[name]
            return int(self._fmu.getInt32([e.valueReference], nValues=e.size)[max(e.index, 0)])
        return int(self._fmu.getInteger([self._vr(name)])[0])

    def close(self):
        """Terminate and free the FMU instance (idempotent; the shared library stays loaded).

        An instance that returned fmi2Fatal is left alone: FMI 2.0 allows no further call for it,
        and freeing a pythonfmu instance after an exception in its slave corrupts the host's
        memory (a segfault at a later garbage collection).
        """
        if getattr(self, "_closed", True):
            return
        self._closed = True
        _live.discard(self)
        if self._fatal:
            return
        if self._fmi3:
            if self._initialised:
                self._fmu.terminate()
            self._fmu.fmi3FreeInstance(self._fmu.component)
            return
        _claim_logger()
        if self._initialised:
            self._fmu.terminate()
        self._fmu.fmi2FreeInstance(self._fmu.component)
        _logs.pop(self._log_key, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - nothing to do at garbage collection
            pass


# ----------------------------------------------------------------------------- logging
# fmpy's logger proxy (fmpy.logging.addLoggerProxy) formats the FMU's printf-style messages and
# forwards them to ONE process-wide Python logger, the one most recently registered.  A logger
# that dies with its FMUVehicle would leave the proxy calling freed memory (a segfault on the
# next message, e.g. at exit), so there is one immortal logger here that routes each message by
# componentEnvironment to the log of the FMUVehicle that owns the instance.

_logs: dict[int, deque] = {}
_log_keys = iter(range(1, 1 << 62))
_logger_thunk = None
_scratch_callbacks = None


def _dispatch(env, instance_name, status, category, message):
    log = _logs.get(env or 0)
    if log is not None:
        log.append((int(status), message.decode("utf-8", "replace") if message else ""))


def _claim_logger():
    """Make this module's logger the one fmpy's proxy calls (other fmpy users may have replaced it)."""
    global _logger_thunk, _scratch_callbacks
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    if _logger_thunk is None:
        _logger_thunk = fmi2CallbackLoggerTYPE(_dispatch)
        _scratch_callbacks = fmi2CallbackFunctions()
    _scratch_callbacks.logger = _logger_thunk
    addLoggerProxy(ctypes.byref(_scratch_callbacks))


def _make_callbacks(log):
    """(key, FMI 2.0 callbacks) whose messages land in ``log`` (through the proxy and :func:`_dispatch`)."""
    from fmpy import calloc, free
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    _claim_logger()
    key = next(_log_keys)
    _logs[key] = log
    cb = fmi2CallbackFunctions()
    cb.logger = _logger_thunk
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb.componentEnvironment = key
    addLoggerProxy(ctypes.byref(cb))  # cb.logger becomes the proxy, which calls _logger_thunk
    return key, cb
