"""The FMI 3.0 paths of the host (:class:`~.host.FMUInstance`): the instance made through fmpy's ``FMU3Slave``,
the FMI 2.0-style scalar names of its arrays (``key[i]``, :class:`Element`), parameters set an array at a
time, and ``fmi3GetFloat64``/``fmi3SetFloat64``/``fmi3GetInt32``/``fmi3DoStep`` behind the FMI 2.0
signatures of the hot path."""

from __future__ import annotations

import ctypes

#: the FMI 3.0 type of each FMI 2.0 type name
NAMES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


class Element:
    """One FMI 2.0-style scalar name of an FMI 3.0 FMU: an array entry ``key[i]`` (value reference of the
    array, 0-based ``index``, ``size`` entries) or a scalar (index -1, size 1), with the FMI 2.0 type name."""

    __slots__ = ("name", "valueReference", "type", "index", "size")
    TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}

    def __init__(self, name, vr, type_, index=-1, size=1):
        self.name, self.valueReference, self.type, self.index, self.size = name, vr, type_, index, size


def elements(md) -> dict:
    """name -> :class:`Element` of an FMI 3.0 model description (arrays of fixed ``<Dimension start>``,
    or sized by a structural parameter's start value, expand to ``key[1]`` ... ``key[n]``)."""
    by_vr = {v.valueReference: v for v in md.modelVariables}
    out = {}
    for v in md.modelVariables:
        kind = Element.TYPES.get(v.type, v.type)
        dims = getattr(v, "dimensions", None) or []
        if not dims:
            out[v.name] = Element(v.name, v.valueReference, kind)
            continue
        size = 1
        for d in dims:
            n = d.start if d.start is not None else by_vr[d.valueReference].start
            size *= int(n)
        for i in range(size):
            out[f"{v.name}[{i + 1}]"] = Element(v.name, v.valueReference, kind, i, size)
    return out


def instantiate(host, md, unzip, instance_name):
    """``host._fmu``: the FMU3Slave of ``md`` unpacked in ``unzip``, instantiated with its messages in ``host.log``."""
    from fmpy.fmi3 import FMU3Slave

    log = host.log

    def on_message(env, status, category, message):
        log.append((int(status), message.decode("utf-8", "replace") if message else ""))

    host._fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=instance_name)
    host._fmu.instantiate(loggingOn=True, logMessage=on_message)


def set_values(host, kind, table):
    """Set ``table`` (FMI 2.0-style names -> values) of one type in one FMI 3.0 call: an array whole, the
    entries not in ``table`` as the FMU has them."""
    fmi3 = NAMES[kind]
    arrays: dict = {}
    for name, x in table.items():
        e = host._vars[name]
        if e.index < 0:
            arrays[e.valueReference] = [x]
            continue
        if e.valueReference not in arrays:
            arrays[e.valueReference] = list(getattr(host._fmu, f"get{fmi3}")([e.valueReference], nValues=e.size))
        arrays[e.valueReference][e.index] = x
    values = [x for vals in arrays.values() for x in vals]
    getattr(host._fmu, f"set{fmi3}")(list(arrays), values)


def bind(host, dll):
    """fmi3Get/SetFloat64, fmi3GetInt32, fmi3DoStep behind the FMI 2.0 signatures of the hot path (scalars:
    nValues = nValueReferences): ``host._c_set``/``_c_get``/``_c_get_int``/``_c_step``, and the FMI 3.0
    functions themselves as ``host._c_set64``/``_c_get64``/``_c_get32``."""
    def c_function(name, value_type):
        f = dll[name]
        f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, value_type, ctypes.c_size_t]
        f.restype = ctypes.c_int
        return f

    set64 = host._c_set64 = c_function("fmi3SetFloat64", ctypes.POINTER(ctypes.c_double))
    get64 = host._c_get64 = c_function("fmi3GetFloat64", ctypes.POINTER(ctypes.c_double))
    get32 = host._c_get32 = c_function("fmi3GetInt32", ctypes.POINTER(ctypes.c_int32))
    host._c_set = lambda c, vrs, n, buf: set64(c, vrs, n, buf, n)
    host._c_get = lambda c, vrs, n, buf: get64(c, vrs, n, buf, n)
    host._c_get_int = lambda c, vrs, n, buf: get32(c, vrs, n, buf, n)
    step = dll["fmi3DoStep"]
    flag = ctypes.POINTER(ctypes.c_bool)
    step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool, flag, flag, flag,
                     ctypes.POINTER(ctypes.c_double)]
    step.restype = ctypes.c_int
    event, terminate, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
    refs = (ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last))
    host._c_step = lambda c, t, h, no_set_state: step(c, t, h, bool(no_set_state), *refs)
