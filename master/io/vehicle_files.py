"""Writing vehicle files: commented qsslap TOML (tomlkit) and OptimumLap ``.OLVeh``.

The one comment-preserving TOML writer of qsslap: :func:`vehicle_document` builds a documented
file (every key with its unit and meaning from :mod:`qsslap_vehicle.schema`),
:func:`set_values` changes canonical keys in an existing document keeping its comments and
layout, :func:`update_vehicle_file` does that to a file (the calibrated car of ``qsslap correlate``).

:func:`convert` is ``qsslap vehicle convert``:

* ``.OLVeh`` -> ``.toml``: the inputs qsslap models as canonical keys; OptimumLap's stored shift
  speeds and top speed in the compat-only ``[optimumlap]`` table (the TOML reader takes them as
  the overrides ``drivetrain.shift_speeds_mps`` / ``top_speed_mps``, which only
  ``compat="optimumlap"`` uses, exactly as for the ``.OLVeh``); everything else the file holds
  (header strings, each record's labels, the records qsslap does not model, raw values that do
  not convert exactly, a digest of the inputs) in ``[optimumlap.file]``, so that the way back is
  byte for byte; where the inputs were changed since, OptimumLap's computed records (shift
  points, vehicle KPIs) are computed afresh instead of carried.
* ``.toml`` -> ``.OLVeh``: the records of ``[optimumlap.file]`` where present (values from the
  canonical keys), else OptimumLap 1.0.5's layout with its computed outputs (shift points and
  speeds, top speed, vehicle KPIs) computed by qsslap; the SHA-1 trailer appended.

Outputs are written by the one writer (:func:`qsslap.io.outputs.atomic_write`: a temporary created exclusively
beside the destination, read back as a vehicle before it replaces anything, then renamed); an output that is the
input is refused, an existing one is replaced only with ``overwrite=True``, and errors name the destination.
"""

from __future__ import annotations

import math
import os
import tomllib
import uuid
from datetime import UTC, datetime
from pathlib import Path

import tomlkit

from qsslap_vehicle._version import __version__
from qsslap_vehicle.errors import ArgumentError, InputError, read_text_file
from qsslap_vehicle.schema import BY_NAME, CHOICES, KEYS, OVERRIDE_KEYS
from qsslap_vehicle.units import RPM_TO_RADPS
from qsslap_vehicle.vehicle import ENGINE_KINDS, OLVEH_KEYS, load_vehicle, read_olveh, read_toml

from . import olveh as ol

#: ``[optimumlap]`` key -> the override key it sets (the TOML reader's mapping)
COMPAT_KEYS = {"shift_speeds_mps": "drivetrain.shift_speeds_mps", "top_speed_mps": "top_speed_mps"}
KIND_NAMES = {v: k for k, v in ENGINE_KINDS.items()}


# ----------------------------------------------------------------------------- TOML documents

def _comment(key: str) -> str:
    spec = BY_NAME[key]
    unit = "" if spec.unit == "1" else f"[{spec.unit}] "
    return f"{unit}{spec.description}"


def _clean(x: float, factor: float | None) -> float:
    """``x`` (in the file's unit) as the shortest decimal of at most 12 significant digits that gives the same SI
    value, both as the physics computes it (``x * factor``) and as the ``.OLVeh`` writer does (``x / (1 /
    factor)``), else ``x`` as it is: an rpm read from rad/s as ``7247.000000000001`` is written ``7247.0`` and
    reads back to the very same car (and ``.OLVeh``)."""
    x = float(x)
    if factor is None or not math.isfinite(x):
        return x
    clean = float(f"{x:.12g}")
    same = clean * factor == x * factor and clean / (1.0 / factor) == x / (1.0 / factor)
    return clean if same else x


#: the keys read in rpm and used in rad/s (an .OLVeh stores them in rad/s)
RPM_KEYS = frozenset(key for key, factor in OLVEH_KEYS.values() if factor == 1.0 / RPM_TO_RADPS)


def _value(val, key: str | None = None):
    factor = RPM_TO_RADPS if key in RPM_KEYS else None
    if isinstance(val, (list, tuple)):
        arr = tomlkit.array()
        arr.extend(_clean(x, factor) for x in val)
        return arr
    return _clean(val, factor)


def _split(key: str):
    section, _, leaf = key.rpartition(".")
    return section, leaf


def vehicle_document(vehicle, *, title: str | None = None, notes=(), compat_overrides: bool = False):
    """A commented TOML document of a vehicle: every canonical key, with its unit and meaning.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The car.
    title : str, optional
        The first comment line's title (default: the car's name).
    notes : sequence of str, default ()
        More comment lines at the top.
    compat_overrides : bool, default False
        Put the stored shift speeds and top speed into the compat-only ``[optimumlap]`` table (they
        came from an OptimumLap file) instead of ``drivetrain`` and the top level.

    Returns
    -------
    tomlkit.TOMLDocument
        The document (:func:`write_document` writes it; ``tomlkit.dumps`` gives its text).

    Examples
    --------
    >>> import qsslap
    >>> from qsslap.io.vehicle_files import vehicle_document, write_document
    >>> car = qsslap.load_vehicle("vehicles/rs8.toml").replace({"mass_kg": 265.0})
    >>> write_document(vehicle_document(car, title="RS8, 10 kg heavier"), "rs8_heavy.toml")
    """
    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"qsslap vehicle file: {title or vehicle.name}"))
    doc.add(tomlkit.comment('Format: docs/files.md, "Vehicle files". Keys are the canonical parameter names; '
                            'units in the names.'))
    for line in notes:
        doc.add(tomlkit.comment(line))
    doc.add("name", vehicle.name)
    values = dict(vehicle.values)
    overrides = {k.key: values.pop(k.key) for k in OVERRIDE_KEYS if k.key in values}
    keys = [k.key for k in KEYS] + ([] if compat_overrides else list(overrides))
    values.update({} if compat_overrides else overrides)
    tables = {}
    for key in keys:
        section, leaf = _split(key)
        if key in CHOICES:
            item = tomlkit.item(CHOICES[key][int(values[key])])
            item.comment(_comment(key))
        elif key == "engine.electric":
            item = tomlkit.item(KIND_NAMES[float(values[key])])
            item.comment('"ic" (combustion engine) or "electric" (motor)')
            leaf = "kind"
        else:
            item = tomlkit.item(_value(values[key], key))
            item.comment(_comment(key))
        if not section:
            doc.add(leaf, item)
            continue
        if section not in tables:
            tables[section] = tomlkit.table()
        tables[section].add(leaf, item)
    for section, table in tables.items():
        doc.add(tomlkit.nl())
        doc.add(section, table)
    if compat_overrides and overrides:
        table = tomlkit.table()
        table.add(tomlkit.comment("compat-only: what OptimumLap computed and stored; used by the OptimumLap "
                                  "numerics (compat optimumlap)"))
        table.add(tomlkit.comment("(the default numerics compute the crossover shift speeds and the top speed)"))
        for name, key in COMPAT_KEYS.items():
            if key in overrides:
                item = tomlkit.item(_value(overrides[key], key))
                item.comment(_comment(key).split(" (default")[0])
                table.add(name, item)
        doc.add(tomlkit.nl())
        doc.add("optimumlap", table)
    return doc


def set_values(doc, changes: dict):
    """Set canonical keys in a TOML document, keeping its comments and layout; absent tables and keys are added.

    Parameters
    ----------
    doc : tomlkit.TOMLDocument
        The document (changed in place).
    changes : dict
        Canonical key -> value, in the vehicle file's units.

    Returns
    -------
    tomlkit.TOMLDocument
        ``doc``.

    Raises
    ------
    qsslap.ArgumentError
        An unknown key (``changes``).
    """
    for key, val in changes.items():
        if key not in BY_NAME:
            raise ArgumentError("changes", f"unknown parameter {key!r}")
        section, leaf = _split(key)
        table = doc
        for part in section.split(".") if section else ():
            if part not in table:
                table[part] = tomlkit.table()
            table = table[part]
        if leaf in table:
            old = table[leaf]
            comment = getattr(getattr(old, "trivia", None), "comment", "")
            table[leaf] = _value(val)
            if comment:
                table[leaf].comment(comment.lstrip("# "))
        else:
            table[leaf] = _value(val)
            table[leaf].comment(_comment(key))
    return doc


def check_output(src, out, suffixes, argument="output", *, overwrite=True):
    """``out`` as a Path: its extension one of ``suffixes``, and not the file ``src``; with ``overwrite=False``
    nothing there yet (else an InputError naming it)."""
    from .outputs import check_new

    src, out = Path(src), Path(out)
    if out.suffix.lower() not in suffixes:
        names = {".olveh": ".OLVeh"}
        raise ArgumentError(argument, f"{out}: expected a {' or '.join(names.get(x, x) for x in suffixes)} file")
    if out.exists() and src.exists() and os.path.samefile(src, out):
        raise ArgumentError(argument, f"{out} is the input file; write to another name")
    if not overwrite:
        check_new(out)
    return out


def _write_checked(path: Path, data: bytes, read, overwrite: bool) -> Path:
    """``data`` written to ``path`` by the one writer; ``read(tmp)`` (a vehicle reader) must accept the written
    file before it replaces ``path`` (its errors name ``path``, never the temporary)."""
    from .outputs import atomic_write

    return atomic_write(path, lambda f: f.write(data), "the vehicle file", replace=overwrite,
                        check=None if read is None else read)


def write_document(doc, path, *, check: bool = True, overwrite: bool = False) -> Path:
    """Write a TOML document by the one writer (atomically, last).

    Parameters
    ----------
    doc : tomlkit.TOMLDocument
        The document.
    path : str or os.PathLike
        The ``.toml`` file.
    check : bool, default True
        The written file must read back as a valid vehicle before it replaces anything.
    overwrite : bool, default False
        Replace an existing file; else an existing ``path`` is refused.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    qsslap.InputError
        ``path`` exists (without ``overwrite``), cannot be written, or the document is not a valid
        vehicle (``check``), naming ``path``.
    """
    from .outputs import check_new

    path = Path(path)
    if not overwrite:
        check_new(path)
    return _write_checked(path, tomlkit.dumps(doc).encode("utf-8"), read_toml if check else None, overwrite)


def vehicle_toml_document(path):
    """A comment-preserving document of any vehicle file (a ``.toml`` as it is; an ``.OLVeh`` converted)."""
    path = Path(path)
    if path.suffix.lower() == ".olveh":
        return olveh_document(path)
    text = read_text_file(path)
    try:
        return tomlkit.parse(text)
    except Exception as exc:  # tomlkit's parse errors have no common public base
        raise InputError(path, None, f"not valid TOML ({exc})") from None


def update_vehicle_file(src, out, changes: dict, *, overwrite: bool = False) -> Path:
    """Write a vehicle file with some canonical keys changed, its comments and layout kept.

    The calibrated car ``qsslap correlate`` writes. An ``.OLVeh`` input is converted to TOML first.

    Parameters
    ----------
    src : str or os.PathLike
        The vehicle file (``.toml`` or ``.OLVeh``).
    out : str or os.PathLike
        The ``.toml`` file written; not ``src``.
    changes : dict
        Canonical key -> new value, in the vehicle file's units.
    overwrite : bool, default False
        Replace an existing ``out``; else it is refused before any work.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    qsslap.InputError
        A bad ``src``, an ``out`` that exists or is ``src``, or changes that make no valid vehicle.
    """
    out = check_output(src, out, (".toml",), overwrite=overwrite)
    load_vehicle(src)
    doc = set_values(vehicle_toml_document(src), changes)
    return write_document(doc, out, overwrite=overwrite)


# ----------------------------------------------------------------------------- OLVeh -> TOML

def _to_file_units(values, factor):
    if isinstance(values, (list, tuple)):
        return [x / factor for x in values]
    return values / factor


def olveh_document(path):
    """The commented TOML document of an ``.OLVeh`` (see the module doc), for :func:`write_document`."""
    path = Path(path)
    vehicle = read_olveh(path)
    whole = ol.parse(path)
    doc = vehicle_document(vehicle, compat_overrides=True, notes=(
        f"Converted from the OptimumLap file {path.name} by `qsslap vehicle convert` (qsslap {__version__}).",
        "[optimumlap.file] keeps what the .OLVeh holds that qsslap does not model, so that",
        "`qsslap vehicle convert THIS.toml -o X.OLVeh` writes the file back byte for byte.",
    ))
    n_shift = len(vehicle.values.get("drivetrain.shift_speeds_mps", ()))
    compat = {f"shiftSpeed{i}to{i + 1}" for i in range(1, n_shift + 1)} if n_shift else set()
    if "top_speed_mps" in vehicle.values:
        compat.add("topSpeed")
    carried = tomlkit.table()
    carried.add(tomlkit.comment("the file's header strings and every record's labels (key, display name, unit kind,"))
    carried.add(tomlkit.comment("editable, type code), in file order; qsslap ignores this table when it reads the car"))
    header = tomlkit.array()
    header.extend(whole.header)
    header.multiline(True)
    carried.add("header", header)
    digest = tomlkit.item(inputs_digest(vehicle, si=True))
    digest.comment("of the inputs: where they change, the computed records below are computed afresh")
    carried.add("inputs_sha1", digest)
    for i, sec in enumerate(whole.sections):
        arr = tomlkit.array()
        for r in sec:
            arr.append(r.layout())
        arr.multiline(True)
        carried.add(f"section_{i + 1}", arr)
    others = tomlkit.table()
    others.add(tomlkit.comment("records qsslap does not model (OptimumLap's computed outputs), as stored (SI, rad/s)"))
    exact = tomlkit.table()
    exact.add(tomlkit.comment("modelled records whose stored value is not exactly the qsslap value in file units:"))
    exact.add(tomlkit.comment("raw = as stored, value = what qsslap read it as (raw is written back while the"))
    exact.add(tomlkit.comment("key keeps that value)"))
    for r in whole.records():
        if r.key in OLVEH_KEYS:
            key, factor = OLVEH_KEYS[r.key]
            if key not in vehicle.values:
                continue
            val = vehicle.values[key]
            if not _same(r.value, _to_file_units(val, factor)):
                exact.add(r.key, tomlkit.inline_table())
                exact[r.key].update({"raw": r.value, "value": _value(val, key)})  # as the TOML above has it
        elif r.key not in compat:
            others.add(r.key, r.value)
    carried.add("values", others)
    if len(exact) > 0:
        carried.add("exact", exact)
    if "optimumlap" not in doc:
        doc.add(tomlkit.nl())
        doc.add("optimumlap", tomlkit.table())
    doc["optimumlap"].add(tomlkit.nl())
    doc["optimumlap"].add("file", carried)
    return doc


# ----------------------------------------------------------------------------- TOML -> OLVeh

def _olveh_table(path) -> dict:
    try:
        doc = tomllib.loads(read_text_file(path))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, None, f"not valid TOML ({exc})") from None
    table = doc.get("optimumlap", {}).get("file", {})
    return table if isinstance(table, dict) else {}


def computed_outputs(vehicle) -> dict:
    """OptimumLap's computed records for ``vehicle`` (as qsslap computes them), by record key."""
    from ..model.vehicle_kpis import euler_acceleration, euler_braking

    p = vehicle.params()
    g = list(p.gear_ratios)
    to_w = [p.final_drive_ratio * gi / p.tyre_radius_m for gi in g]
    out = {}
    for i, v in enumerate(p.shift_speeds_mps, start=1):
        out[f"shiftSpeed{i}to{i + 1}"] = float(v)
        out[f"shiftPoint{i}to{i + 1}"] = float(v * to_w[i - 1])
    out["gearshiftpoints"] = [out[f"shiftPoint{i}to{i + 1}"] for i in range(1, len(g))] or [p.rev_limit_radps]
    out["topSpeed"] = float(p.top_speed_mps)
    t_v, t_d = euler_acceleration(vehicle)
    d_b, t_b = euler_braking(vehicle)
    out.update(accelerationtimetospeed=t_v, accelerationtimefordistance=t_d,
               decelerationtimeforspeed=t_b, decelerationdistanceforspeed=d_b)
    cd = vehicle["aero.drag_coefficient"]
    out["aeroefficiency"] = abs(vehicle["aero.lift_coefficient"]) / cd if cd else 0.0
    return out


def _fresh_header(vehicle, description: str) -> list[str]:
    now = datetime.now(UTC)
    stamp = f"{now.month}/{now.day}/{now.year} {now.strftime('%I').lstrip('0')}:{now:%M:%S %p}"
    guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"qsslap:{vehicle.name}"))
    return ["1.0.5", stamp, "1/1/0001 12:00:00 AM", guid, vehicle.name, "-16777216", "FSAE", description,
            "Sequential Gearbox", "0.03", "100", "100", "100"]


def olveh_file(path) -> ol.OLVehFile:
    """The whole ``.OLVeh`` for the qsslap vehicle file ``path`` (see the module doc)."""
    path = Path(path)
    vehicle = load_vehicle(path)
    table = _olveh_table(path)
    values = dict(table.get("values", {}))
    if table.get("inputs_sha1") not in (None, inputs_digest(vehicle), inputs_digest(vehicle, si=True)):
        values = {}  # the car was changed since: OptimumLap's stored outputs no longer hold
    exact = table.get("exact", {})
    if "header" in table:
        header = [str(x) for x in table["header"]]
        if header[4] and header[4] != vehicle.name:
            header[4] = vehicle.name
        layout = [[tuple(rec) for rec in table.get(f"section_{i}", [])] for i in (1, 2)]
    else:
        doc = tomllib.loads(read_text_file(path))
        header = _fresh_header(vehicle, str(doc.get("description", "")))
        layout = default_layout_for(vehicle)
    computed = None
    shifts = vehicle.values.get("drivetrain.shift_speeds_mps")
    sections = []
    for sec in layout:
        recs = []
        for item in sec:
            if len(item) not in (5, 6):
                raise InputError(path, "optimumlap.file", f"record layout {list(item)!r} needs 5 or 6 strings")
            key, display, unit, editable, code = item[:5]
            key2 = item[5] if len(item) == 6 else None
            if key in OLVEH_KEYS:
                canon, factor = OLVEH_KEYS[key]
                val = vehicle.values[canon]
                carried = exact.get(key)
                if carried is not None and _same(carried.get("value"), val):
                    value = carried["raw"]
                else:
                    value = _to_file_units(val, factor)
            elif key.startswith("shiftSpeed") and shifts is not None and _shift_index(key) <= len(shifts):
                value = shifts[_shift_index(key) - 1]
            elif key == "topSpeed" and "top_speed_mps" in vehicle.values:
                value = vehicle.values["top_speed_mps"]
            elif key in values:
                value = values[key]
            else:
                computed = computed_outputs(vehicle) if computed is None else computed
                value = computed.get(key, 0.0)
            if ol.is_array_key(key) != isinstance(value, (list, tuple)):
                value = list(value) if ol.is_array_key(key) and isinstance(value, (list, tuple)) else (
                    [value] if ol.is_array_key(key) else value[0])
            recs.append(ol.Record(key, display, unit, editable, code, value, key2))
        sections.append(recs)
    return ol.OLVehFile(header, sections)


def inputs_digest(vehicle, *, si: bool = False) -> str:
    """SHA-1 of the canonical inputs (the overrides left out): whether a car changed since conversion.

    ``si``: the rpm keys as the rad/s the physics uses (what the converter writes now, so that an rpm written
    as its clean decimal is the same input); without it, as the file's numbers (the converter's digest before).
    """
    import hashlib
    import json

    def value(key, val):
        if not si or key not in RPM_KEYS:
            return val
        return [float(x) * RPM_TO_RADPS for x in val] if isinstance(val, (list, tuple)) else float(val) * RPM_TO_RADPS

    inputs = {k.key: value(k.key, vehicle.values[k.key]) for k in KEYS}
    return hashlib.sha1(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def default_layout_for(vehicle):
    return ol.default_layout(len(vehicle["drivetrain.gear_ratios"]))


def _shift_index(key: str) -> int:
    try:
        return int(key[len("shiftSpeed"):].split("to")[0])
    except ValueError:
        return 10**9


def _same(a, b) -> bool:
    if isinstance(b, (list, tuple)):
        return isinstance(a, (list, tuple)) and [float(x) for x in a] == [float(x) for x in b]
    return a is not None and not isinstance(a, (list, tuple)) and float(a) == float(b)


def not_in_olveh(vehicle, written) -> list[str]:
    """Canonical keys of ``vehicle`` that the written ``.OLVeh`` (read back) does not reproduce."""
    import numpy as np

    def same(a, b):  # rpm keys come back through rad/s: equal to round-off
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-12, atol=0.0))

    return [k for k in vehicle.values if k not in written.values or not same(written.values[k], vehicle.values[k])]


# ----------------------------------------------------------------------------- convert

def convert(src, out, *, overwrite: bool = False) -> dict:
    """``qsslap vehicle convert``: ``.OLVeh`` to ``.toml``, or ``.toml`` to ``.OLVeh``, by extension.

    An ``.OLVeh`` becomes a commented TOML (OptimumLap's stored shift speeds and top speed in the
    compat-only ``[optimumlap]`` table, what qsslap does not model in ``[optimumlap.file]``); a
    TOML becomes an ``.OLVeh`` with its SHA-1 trailer, byte for byte the original where the TOML
    came from one. The output is read back as a vehicle before it replaces anything.

    Parameters
    ----------
    src : str or os.PathLike
        The vehicle file (``.OLVeh`` or ``.toml``).
    out : str or os.PathLike
        The output, of the other kind; not ``src``.
    overwrite : bool, default False
        Replace an existing ``out`` (the command line does); else it is refused before any work.

    Returns
    -------
    dict
        ``output`` (the path), ``vehicle`` (the car written, read back) and ``not_carried`` (the
        canonical keys an ``.OLVeh`` has no record for, left out).

    Raises
    ------
    qsslap.ArgumentError
        An input or output of the wrong extension, or an output that is the input.
    qsslap.InputError
        A bad input file, or an output that exists (without ``overwrite``) or cannot be written.
    """
    src = Path(src)
    kind = src.suffix.lower()
    if kind not in (".olveh", ".toml"):
        raise ArgumentError("src", f"{src}: expected a .OLVeh or .toml vehicle file")
    want = ".toml" if kind == ".olveh" else ".olveh"
    out = check_output(src, out, (want,), overwrite=overwrite)
    if kind == ".olveh":
        write_document(olveh_document(src), out, overwrite=overwrite)
        return {"output": out, "vehicle": load_vehicle(out), "not_carried": []}
    vehicle = load_vehicle(src)
    _write_checked(out, ol.encode(olveh_file(src)), read_olveh, overwrite)
    back = read_olveh(out)
    return {"output": out, "vehicle": back, "not_carried": not_in_olveh(vehicle, back)}
