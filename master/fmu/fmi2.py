"""The FMI 2.0 paths of the host (:class:`~.host.FMUInstance`): the instance made through fmpy's ``FMU2Slave``
with its log routed to it, and the C functions of the hot path (``fmi2SetReal``/``fmi2GetReal``/
``fmi2GetInteger``/``fmi2DoStep``, fresh ctypes handles, not fmpy's wrappers).

fmpy's logger proxy (fmpy.logging.addLoggerProxy) formats the FMU's printf-style messages and
forwards them to ONE process-wide Python logger, the one most recently registered.  A logger
that dies with its instance would leave the proxy calling freed memory (a segfault on the
next message, e.g. at exit), so there is one immortal logger here that routes each message by
componentEnvironment to the log of the instance that owns it.
"""

from __future__ import annotations

import ctypes
from collections import deque

_logs: dict[int, deque] = {}
_log_keys = iter(range(1, 1 << 62))
_logger_thunk = None
_scratch_callbacks = None


def instantiate(host, md, unzip, instance_name):
    """``host._fmu``: the FMU2Slave of ``md`` unpacked in ``unzip``, instantiated with its messages in
    ``host.log`` (``host._log_key``, ``host._callbacks``: the log's key and the callbacks kept alive)."""
    from fmpy.fmi2 import FMU2Slave

    host._log_key, host._callbacks = make_callbacks(host.log)
    host._fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=instance_name)
    host._fmu.instantiate(callbacks=host._callbacks, loggingOn=True)


def drop_log(key):
    """Forget the log of ``key`` (its instance is freed, or was never made)."""
    _logs.pop(key, None)


def c_function(dll, name, value_type):
    """A fresh ctypes handle (``dll[name]``, not fmpy's) of fmi2Get/SetXXX(c, vr[], n, value[])."""
    f = dll[name]
    f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t] + value_type
    f.restype = ctypes.c_int
    return f


def bind(host, dll):
    """``host._c_set``/``_c_get``/``_c_get_int``/``_c_step``: fmi2SetReal, fmi2GetReal, fmi2GetInteger, fmi2DoStep."""
    host._c_set = c_function(dll, "fmi2SetReal", [ctypes.POINTER(ctypes.c_double)])
    host._c_get = c_function(dll, "fmi2GetReal", [ctypes.POINTER(ctypes.c_double)])
    host._c_get_int = c_function(dll, "fmi2GetInteger", [ctypes.POINTER(ctypes.c_int)])
    host._c_step = dll["fmi2DoStep"]
    host._c_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    host._c_step.restype = ctypes.c_int


def _dispatch(env, instance_name, status, category, message):
    log = _logs.get(env or 0)
    if log is not None:
        log.append((int(status), message.decode("utf-8", "replace") if message else ""))


def claim_logger():
    """Make this module's logger the one fmpy's proxy calls (other fmpy users may have replaced it)."""
    global _logger_thunk, _scratch_callbacks
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    if _logger_thunk is None:
        _logger_thunk = fmi2CallbackLoggerTYPE(_dispatch)
        _scratch_callbacks = fmi2CallbackFunctions()
    _scratch_callbacks.logger = _logger_thunk
    addLoggerProxy(ctypes.byref(_scratch_callbacks))


def make_callbacks(log):
    """(key, FMI 2.0 callbacks) whose messages land in ``log`` (through the proxy and :func:`_dispatch`)."""
    from fmpy import calloc, free
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    claim_logger()
    key = next(_log_keys)
    _logs[key] = log
    cb = fmi2CallbackFunctions()
    cb.logger = _logger_thunk
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb.componentEnvironment = key
    addLoggerProxy(ctypes.byref(cb))  # cb.logger becomes the proxy, which calls _logger_thunk
    return key, cb
