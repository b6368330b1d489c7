#!/usr/bin/env python3
"""Build the vehicle FMU (FMI 2.0 co-simulation, pythonfmu) from ``fmu_src/``.

    python build_fmu.py [--vehicle vehicles/rs8.toml] [-o dist/QSSVehicle.fmu]

What goes into the FMU:

* ``fmu_src/qsslap_vehicle`` (the physics the native backend runs too), copied under the
  module name ``qssfmu_<digest>_vehicle`` with a ``_bundled.py`` marker (plain Python, no
  numba), where ``<digest>`` hashes the physics sources, the slave template and the default
  vehicle file: a host that has ``qsslap_vehicle`` imported, or another QSSVehicle FMU built
  from other sources or with another default vehicle, cannot shadow it (one ``sys.modules``
  per process);
* the slave script, generated from the template ``fmu_src/QSSVehicle.py`` as
  ``qssfmu_<digest>_slave.py`` (unique for the same reason), class and model identifier
  ``QSSVehicle``;
* the default vehicle file (``--vehicle``; default ``vehicles/rs8.toml``) under
  ``resources/vehicles/``: the parameters' start values and the sizes of the array
  parameters come from it.

The result is checked with ``fmpy.validate_fmu``; any problem is printed and the build exits
with status 1 (the invalid file is kept as ``<output>.invalid``).  ``--print-interface``
prints the interface as a Markdown table (for docs/fmu.md).
"""

from __future__ import annotations

import argparse
import hashlib
import re
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "fmu_src"
PACKAGE = SRC / "qsslap_vehicle"
TEMPLATE = SRC / "QSSVehicle.py"
DEFAULT_VEHICLE = ROOT / "vehicles" / "rs8.toml"
DEFAULT_OUTPUT = ROOT / "dist" / "QSSVehicle.fmu"
MODEL_IDENTIFIER = "QSSVehicle"

MARKER = '''"""Marks this copy of qsslap_vehicle as bundled in an FMU: the physics runs as plain Python
(``_jit.ENABLED`` is False), the FMU's host need not have numba."""
'''


class BuildError(Exception):
    """The FMU cannot be built (bad arguments, or it does not validate)."""


def package_sources() -> list[Path]:
    """The physics sources that go into the FMU (no caches, no marker of an earlier copy)."""
    return sorted(f for f in PACKAGE.glob("*.py") if f.name != "_bundled.py")


def build_digest(vehicle_path: Path) -> str:
    """12 hex digits over the template, the physics sources and the default vehicle (name and bytes)."""
    h = hashlib.sha256()
    for f in [TEMPLATE, *package_sources()]:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(vehicle_path.name.encode() + b"\0" + vehicle_path.read_bytes())
    return h.hexdigest()[:12]


def render_slave(package_name: str, vehicle_resource: str, build_id: str) -> str:
    """The slave script: the template with its three build constants replaced."""
    text = TEMPLATE.read_text(encoding="utf-8")
    for const, value in (("VEHICLE_PACKAGE", package_name), ("DEFAULT_VEHICLE_FILE", vehicle_resource),
                         ("BUILD_ID", build_id)):
        text, n = re.subn(rf'^{const} = "[^"\n]*"$', f"{const} = {value!r}", text, count=1, flags=re.M)
        if n != 1:
            raise BuildError(f"{TEMPLATE}: constant {const} not found (the template and build_fmu.py disagree)")
    return text


def check_vehicle(vehicle_path: Path) -> None:
    """Read the default vehicle with the physics sources being bundled (clear error if it is bad)."""
    sys.path.insert(0, str(SRC))
    try:
        from qsslap_vehicle.errors import InputError
        from qsslap_vehicle.vehicle import load_vehicle

        try:
            load_vehicle(vehicle_path)
        except InputError as exc:
            raise BuildError(f"default vehicle: {exc}") from None
    finally:
        sys.path.remove(str(SRC))


def build(vehicle_path=DEFAULT_VEHICLE, output=DEFAULT_OUTPUT, validate=True) -> Path:
    """Build the FMU at ``output`` with default vehicle ``vehicle_path``; returns the path."""
    from pythonfmu import FmuBuilder

    vehicle_path = Path(vehicle_path).resolve()
    output = Path(output).resolve()
    if not vehicle_path.is_file():
        hint = " (pass --vehicle PATH)" if vehicle_path == DEFAULT_VEHICLE else ""
        raise BuildError(f"default vehicle file {vehicle_path} not found{hint}")
    if output.suffix != ".fmu":
        raise BuildError(f"output {output} must end in .fmu")
    check_vehicle(vehicle_path)
    digest = build_digest(vehicle_path)
    package_name = f"qssfmu_{digest}_vehicle"
    slave_name = f"qssfmu_{digest}_slave"
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="qssfmu_build_") as tmp:
        stage = Path(tmp)
        pkg = stage / package_name
        pkg.mkdir()
        for f in package_sources():
            shutil.copy2(f, pkg / f.name)
        (pkg / "_bundled.py").write_text(MARKER, encoding="utf-8")
        vehicles = stage / "vehicles"
        vehicles.mkdir()
        shutil.copy2(vehicle_path, vehicles / vehicle_path.name)
        script = stage / f"{slave_name}.py"
        script.write_text(render_slave(package_name, f"vehicles/{vehicle_path.name}", digest), encoding="utf-8")
        try:
            built = FmuBuilder.build_FMU(script, dest=output, project_files=[pkg, vehicles])
        finally:
            # the build imported the slave and its package: forget them (and the staging path)
            for name in [m for m in sys.modules if m == slave_name or m.split(".")[0] == package_name]:
                del sys.modules[name]
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
    built = Path(built)
    if built != output:
        shutil.move(built, output)
    if validate:
        problems = validate_fmu(output)
        if problems:
            bad = output.with_name(output.name + ".invalid")
            shutil.move(output, bad)
            raise BuildError(f"{bad}: fmpy validate reports {len(problems)} problem(s):\n  " + "\n  ".join(problems))
    return output


def validate_fmu(path: Path) -> list[str]:
    """fmpy's validation of ``path`` (an empty list when it has nothing to say)."""
    from fmpy.validation import validate_fmu as fmpy_validate

    return [str(p) for p in fmpy_validate(str(path))]


def interface_table(path: Path) -> str:
    """The FMU's variables as a Markdown table (arrays folded into one row ``key[1..n]``)."""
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
        rows.append([f"`{v.name}`", v.type, v.causality, unit, v.description or ""])
    lines = ["| name | type | causality | unit (display) | meaning |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicle", type=Path, default=DEFAULT_VEHICLE,
                    help="default vehicle shipped in the FMU (.toml or .OLVeh; default: vehicles/rs8.toml)")
    ap.add_argument("-o", "--output", type=Path, default=DEFAULT_OUTPUT,
                    help="FMU to write (default: dist/QSSVehicle.fmu)")
    ap.add_argument("--print-interface", action="store_true",
                    help="after building, print the interface as a Markdown table")
    args = ap.parse_args(argv)
    try:
        path = build(args.vehicle, args.output)
    except BuildError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 1
    print(f"built {path} (default vehicle {args.vehicle}); fmpy validate: no problems")
    if args.print_interface:
        print(interface_table(path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
