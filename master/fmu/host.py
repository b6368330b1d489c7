"""One instance of an FMI 2.0 or 3.0 co-simulation FMU through fmpy, and the instances alive in this process.

:class:`FMUInstance` reads the FMU's checked modelDescription (:mod:`.description`), takes it unpacked from the
extraction cache (:mod:`.cache`), instantiates it with its log, sets its parameters in initialization mode,
binds the C functions of the hot path (the FMI 2.0 and 3.0 paths: :mod:`.fmi2`, :mod:`.fmi3`) and frees it
once.  Every instance alive is freed at exit.

At process exit a pythonfmu FMU's native library can abort after all work is done (see
docs/fmu.md); a command line that used an FMU ends with :func:`safe_exit`.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import re
import sys
import weakref
from collections import deque

from . import cache, fmi2, fmi3
from .description import model_description
from .errors import input_error

FMI_OK_OR_WARNING = 1
FMI_FATAL = 4
STEP_S = 1e-3  #: communication step of a doStep the host makes (a query's: any positive value, nothing integrates)
_INVALID = re.compile(r"invalid parameter (\S+): (.*)", re.S)
_live: weakref.WeakSet = weakref.WeakSet()


def _cleanup():
    """Free every live FMU instance and remove this process's temporary extractions."""
    for fv in list(_live):
        fv.close()
    cache.cleanup()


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


class FMUInstance:
    """One instance of the FMU file ``path`` (an FMI 2.0 or 3.0 co-simulation FMU), named ``instance_name``.

    ``check()`` runs once the model description is read (``self._vars``: name -> variable, an FMI 3.0
    array's entries as ``key[i]``) and before anything is extracted: a refused FMU leaves nothing in the
    cache.  ``setup()`` runs in initialization mode; it sets the parameters (:meth:`set_parameters`).  A
    failed FMI call raises :class:`InputError` with what the FMU logged (a logged ``invalid parameter KEY:
    ...`` names the field).  The C functions of the hot path are bound afterwards (FMI 2.0 signatures:
    ``_c_set``, ``_c_get``, ``_c_get_int``, ``_c_step`` on the component ``_c``).
    """

    def __init__(self, path, *, instance_name="qsslap", check=None, setup=None):
        try:
            from fmpy.fmi1 import FMICallException  # fmpy >= 0.3.20
        except ImportError:  # pragma: no cover - older fmpy raises plain exceptions
            FMICallException = Exception

        self.path = path
        md = model_description(self.path)
        self.fmi_version = 3 if md.fmiVersion.startswith("3.") else 2  #: the FMU's FMI major version
        if (md.fmiVersion != "2.0" and self.fmi_version != 3) or md.coSimulation is None:
            raise input_error(self.path, None, "not an FMI 2.0 or 3.0 co-simulation FMU")
        self._md = md
        self._fmi3 = self.fmi_version == 3
        self._vars = fmi3.elements(md) if self._fmi3 else {v.name: v for v in md.modelVariables}
        if check is not None:
            check()  # before anything is extracted: a refused FMU leaves nothing in the cache
        unzip = cache.unzipped(self.path)
        self.log = deque(maxlen=200)  #: (status, message) the FMU logged
        self._log_key = None
        cwd = os.getcwd()
        try:
            (fmi3 if self._fmi3 else fmi2).instantiate(self, md, unzip, instance_name)
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions (and OSError for a bad library)
            os.chdir(cwd)  # fmpy leaves the process in the library's folder when loading it fails
            fmi2.drop_log(self._log_key)
            logged = "; ".join(msg for _, msg in self.log if msg)
            raise input_error(self.path, None, f"the FMU cannot be loaded or instantiated ({exc}"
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
            if setup is not None:
                setup()
            if not self._fmi3:
                fmi2.claim_logger()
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
        self._bind_calls()

    # ----------------------------------------------------------------------- variables

    def _vr(self, name):
        return self._vars[name].valueReference

    def _array_size(self, key):
        n = 0
        while f"{key}[{n + 1}]" in self._vars:
            n += 1
        return n

    def set_parameters(self, reals, ints, bools, strings):
        """Set the parameters of each type (name -> value; FMI 3.0: an array in one call)."""
        for kind, table in (("Real", reals), ("Integer", ints), ("Boolean", bools), ("String", strings)):
            if not table:
                continue
            if self._fmi3:
                fmi3.set_values(self, kind, table)
            else:
                vrs = [self._vr(n) for n in table]
                getattr(self._fmu, f"set{kind}")(vrs, list(table.values()))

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

    # ----------------------------------------------------------------------- calls

    def _error(self, exc):
        """An InputError from a failed FMI call (exception or message) and what the FMU logged."""
        for status, msg in self.log:
            m = _INVALID.match(msg)
            if status >= 3 and m:
                return input_error(self.path, m.group(1), m.group(2).strip())
        logged = "; ".join(msg for status, msg in self.log if status >= 2)
        return input_error(self.path, None, f"{exc}{': ' + logged if logged else ''}")

    def _bind_calls(self):
        """The C functions of the hot path, behind FMI 2.0 signatures (:func:`.fmi2.bind`, :func:`.fmi3.bind`)."""
        dll = self._fmu.dll
        self._c = ctypes.c_void_p(self._fmu.component)  # converted once, not at every call
        (fmi3 if self._fmi3 else fmi2).bind(self, dll)
        self._t = 0.0

    def _call_failed(self, what, status):
        self._fatal = self._fatal or status >= FMI_FATAL
        label = {2: "discard", 3: "error", 4: "fatal"}.get(status, "illegal status")
        raise self._error(f"{what} failed with status {status} ({label})")

    def _step(self):
        """One doStep (for an FMU that updates its outputs only there)."""
        t = self._t
        self._t = t + STEP_S
        status = self._c_step(self._c, t, STEP_S, 1)
        if status > FMI_OK_OR_WARNING:
            self._call_failed("fmi2DoStep", status)

    # ----------------------------------------------------------------------- life cycle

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
        fmi2.claim_logger()
        if self._initialised:
            self._fmu.terminate()
        self._fmu.fmi2FreeInstance(self._fmu.component)
        fmi2.drop_log(self._log_key)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - nothing to do at garbage collection
            pass
