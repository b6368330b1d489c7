#!/usr/bin/env python3
"""Build the vehicle FMU (FMI 2.0 co-simulation; ``--fmi 3``: FMI 3.0) from ``fmu_src/``: a thin wrapper of
:func:`qsslap.fmu.build.build` (docs/fmu.md, "Building" and "FMI 3.0 build").

    python build_fmu.py [--vehicle vehicles/rs8.toml] [-o dist/QSSVehicle.fmu] [--print-interface]
    python build_fmu.py --fmi 3 [-o dist/QSSVehicle3.fmu]

The result is checked with ``fmpy.validate_fmu``; any problem is printed and the build exits
with status 1 (the invalid file is kept as ``<output>.invalid``).  ``--print-interface``
prints the interface as a Markdown table (for docs/fmu.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
try:
    from qsslap.fmu import build as fmu_build
except ImportError:  # a checkout without `pip install -e .`: master/ is the package qsslap (its face not loaded)
    import importlib
    import types

    sys.path.insert(0, str(ROOT / "fmu_src"))  # qsslap_vehicle
    _package = types.ModuleType("qsslap")
    _package.__path__ = [str(ROOT / "master")]
    sys.modules["qsslap"] = _package
    fmu_build = importlib.import_module("qsslap.fmu.build")

BuildError = fmu_build.BuildError
DEFAULT_VEHICLE = ROOT / "vehicles" / "rs8.toml"
DEFAULT_OUTPUT = ROOT / "dist" / "QSSVehicle.fmu"
DEFAULT_OUTPUT3 = ROOT / "dist" / "QSSVehicle3.fmu"
validate_fmu = fmu_build.validate_fmu
interface_table = fmu_build.interface_table


def build(vehicle_path=DEFAULT_VEHICLE, output=None, validate=True, fmi=2) -> Path:
    """:func:`qsslap.fmu.build.build` with this script's defaults (and its ``validate_fmu``); ``output`` None:
    dist/QSSVehicle.fmu (``fmi=3``: dist/QSSVehicle3.fmu)."""
    if output is None:
        output = DEFAULT_OUTPUT3 if fmi == 3 else DEFAULT_OUTPUT
    return fmu_build.build(vehicle_path, output, validate=(lambda p: validate_fmu(p)) if validate is True else validate,
                           fmi=fmi)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicle", type=Path, default=DEFAULT_VEHICLE,
                    help="default vehicle shipped in the FMU (.toml or .OLVeh; default: vehicles/rs8.toml)")
    ap.add_argument("-o", "--output", type=Path, default=None,
                    help="FMU to write (default: dist/QSSVehicle.fmu; --fmi 3: dist/QSSVehicle3.fmu)")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                    help="FMI version: 2 (default; pythonfmu and the native layer) or 3 (pythonfmu3, arrays)")
    ap.add_argument("--print-interface", action="store_true",
                    help="after building, print the interface as a Markdown table")
    args = ap.parse_args(argv)
    try:
        path = build(args.vehicle, args.output, fmi=args.fmi)
    except BuildError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 1
    print(f"built {path} (FMI {args.fmi}.0, default vehicle {args.vehicle}); fmpy validate: no problems")
    if args.print_interface:
        print(interface_table(path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
