"""``qsslap vehicle convert|show``: OptimumLap <-> qsslap vehicle files, and a car's inputs and KPIs.

``convert IN.OLVeh -o OUT.toml`` writes a commented qsslap TOML (OptimumLap's stored shift
speeds and top speed in the compat-only ``[optimumlap]`` table, what qsslap does not model in
``[optimumlap.file]``); ``convert IN.toml -o OUT.OLVeh`` writes an OptimumLap file with its SHA-1
trailer (byte for byte the original where the TOML came from one).  ``show`` prints the inputs
with their units and the vehicle KPIs (0-100 km/h, shift speeds, top speed, ...).
"""

from __future__ import annotations

from . import options
from .format import kpi_table, to_json


def register(subparsers):
    """Add the ``vehicle`` command (``convert``, ``show``) to the ``qsslap`` sub-parsers."""
    p = subparsers.add_parser("vehicle", help="convert vehicle files (.OLVeh <-> .toml); show a car's inputs and KPIs")
    sub = p.add_subparsers(dest="vehicle_command", required=True)
    conv = sub.add_parser("convert", help="OptimumLap .OLVeh -> commented qsslap .toml, or .toml -> .OLVeh",
                          description="Convert a vehicle file; the output's extension says which way.")
    conv.add_argument("input", metavar="IN", help="vehicle file (.OLVeh or .toml)")
    conv.add_argument("-o", "--output", required=True, metavar="OUT",
                      help="file to write: .toml for an .OLVeh input, .OLVeh for a .toml input")
    conv.set_defaults(func=cmd_convert)
    show = sub.add_parser("show", help="print a vehicle's inputs (with units) and its vehicle KPIs")
    options.add_vehicle(show)
    options.add_json(show)
    show.set_defaults(func=cmd_show)
    return p


def cmd_convert(args) -> int:
    from ..io.vehicle_files import convert

    res = convert(args.input, args.output, overwrite=True)  # -o names the file to write: a re-run replaces it
    print(f"{args.input} -> {res['output']} ({res['vehicle'].name})")
    if res["not_carried"]:
        from qsslap_vehicle.vehicle import load_vehicle

        print(dropped_warning(load_vehicle(args.input), res["not_carried"]))
    return 0


def dropped_warning(vehicle, keys) -> str:
    """The one warning line for the keys a conversion to ``.OLVeh`` drops: each with its value and what a car read
    back from the file gets instead (the schema's default), e.g. an E100 fuel density read back as gasoline's."""
    from qsslap_vehicle.schema import BY_NAME, CHOICES

    def number(key, x):  # a choice by its name (model = "load_transfer"), as a file writes it
        return repr(CHOICES[key][int(x)]).replace("'", '"') if key in CHOICES else f"{x:g}"

    parts = []
    for key in keys:
        spec, value = BY_NAME[key], vehicle.values.get(key)
        shown = ("[" + ", ".join(f"{x:g}" for x in value) + "]" if isinstance(value, (list, tuple))
                 else number(key, value))
        if key == "engine.electric":  # an .OLVeh reader decides it from the fuel energy density (docs/energy.md)
            back = "electric only where the fuel energy density is below 5 MJ/kg"
        else:
            back = "computed" if spec.default is None else number(key, spec.default)
        parts.append(f"{key} = {shown} (read back as {back})")
    return ("  warning: conversion_drops: an .OLVeh has no field for " + "; ".join(parts)
            + ": left out of the file")


def _input_rows(vehicle):
    from qsslap_vehicle.schema import BY_NAME, CHOICES, MODELS

    rows = []
    model = MODELS[int(vehicle.values.get("model", 0.0))]
    for key, val in vehicle.values.items():
        unit = BY_NAME[key].unit
        if BY_NAME[key].model and BY_NAME[key].model != model:
            continue  # a key of the other vehicle model (refused unless at its default): not shown
        if key in CHOICES:
            text = CHOICES[key][int(val)]
        elif isinstance(val, tuple):
            text = "[" + ", ".join(f"{x:g}" for x in val) + "]"
        elif key == "engine.electric":
            key, text, unit = "engine.kind", "electric" if val else "ic", "1"
        else:
            text = f"{val:g}"
        rows.append((key, text, "" if unit == "1" else unit))
    return rows


def cmd_show(args) -> int:
    from qsslap_vehicle.vehicle import load_vehicle

    from ..model.quantities import quantity
    from ..model.vehicle_kpis import vehicle_kpis

    vehicle = load_vehicle(args.vehicle)
    kpis = vehicle_kpis(vehicle)
    if args.json:
        print(to_json({"name": vehicle.name, "file": args.vehicle, "inputs": dict(vehicle.values), "kpis": kpis}))
        return 0
    rows = _input_rows(vehicle)
    width = max(len(r[0]) for r in rows)
    print(f"{vehicle.name} ({args.vehicle})")
    print("inputs")
    for key, text, unit in rows:
        print(f"  {key:<{width}}  {text} {unit}".rstrip())
    scalars = {k: v for k, v in kpis.items() if not isinstance(v, (list, tuple)) and v is not None}
    print(kpi_table(scalars, "vehicle KPIs"))
    for key in ("shift_speeds_crossover_mps", "shift_speeds_stored_mps"):
        if kpis.get(key) is not None:
            q = quantity(key)  # a list of speeds: the detail tables' row name and display unit
            text = ", ".join(f"{v * q.factor:.2f}" for v in kpis[key]) or "none (one gear)"
            print(f"  {q.short} [{q.display_unit}]  {text}")
    return 0
