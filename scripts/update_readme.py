"""Regenerate the tables of the documents that come from the code: the vehicle keys (docs/files.md) and the
FMU's interface (docs/fmu.md, "Interface").

    python scripts/update_readme.py          # rewrite them
    python scripts/update_readme.py --check  # exit 1 if one is out of date
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- vehicle-keys:start -->", "<!-- vehicle-keys:end -->"
FMU_START, FMU_END = "<!-- fmu-interface:start -->", "<!-- fmu-interface:end -->"


def keys_table() -> str:
    from qsslap_vehicle.schema import KEYS, OVERRIDE_KEYS

    rows = ["| key | unit | default | meaning |", "|---|---|---|---|"]
    for k in KEYS + OVERRIDE_KEYS:
        if k in OVERRIDE_KEYS:
            default = "computed"
        else:
            default = "required" if k.default is None else f"{k.default:g}"
        kind = " (list)" if k.kind == "array" else ""
        rows.append(f"| `{k.key}`{kind} | {k.unit} | {default} | {k.description.replace('|', '/')} |")
    return "\n".join(rows)


def fmu_table() -> str:
    """The interface of the FMU built from fmu_src/ with the default vehicle (built in a temp dir)."""
    import tempfile

    sys.path.insert(0, str(ROOT))
    import build_fmu

    with tempfile.TemporaryDirectory() as tmp:
        path = build_fmu.build(output=Path(tmp) / "QSSVehicle.fmu")
        return "\n".join(_escaped_row(row) for row in build_fmu.interface_table(path).splitlines())


def _escaped_row(row: str, width: int = 5) -> str:
    """A table row whose last cell (a description) holds a ``|`` of its own, with that ``|`` escaped: a Markdown
    renderer would otherwise split it into one more cell than the header has."""
    parts = row.split("|")
    if not row.startswith("|") or len(parts) <= width + 2:
        return row
    return "|".join(parts[:width]) + "|" + "\\|".join(parts[width:-1]) + "|"


def _replace(text, start, end, body):
    block = f"{start}\n{body}\n{end}"
    return re.sub(re.escape(start) + ".*?" + re.escape(end), lambda _: block, text, flags=re.S)


#: the document of each generated table
KEYS_DOC = ROOT / "docs" / "files.md"
FMU_DOC = ROOT / "docs" / "fmu.md"


def main() -> int:
    from qsslap.io.outputs import write_text

    stale = 0
    for path, start, end, make in ((KEYS_DOC, START, END, keys_table), (FMU_DOC, FMU_START, FMU_END, fmu_table)):
        text = path.read_text(encoding="utf-8")
        if start not in text:
            print(f"{path.relative_to(ROOT)}: no {start} marker", file=sys.stderr)
            return 1
        new = _replace(text, start, end, make())
        if new == text:
            continue
        if "--check" in sys.argv:
            print(f"{path.relative_to(ROOT)} is out of date: run python scripts/update_readme.py", file=sys.stderr)
            stale = 1
        else:
            write_text(path, new, str(path.relative_to(ROOT)))
    return stale


if __name__ == "__main__":
    sys.exit(main())
