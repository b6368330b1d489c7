"""Regenerate the tables of README.md that come from the code (the vehicle keys, the FMU's interface).

    python scripts/update_readme.py          # rewrite README.md
    python scripts/update_readme.py --check  # exit 1 if README.md is out of date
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
        return build_fmu.interface_table(path)


def _replace(text, start, end, body):
    block = f"{start}\n{body}\n{end}"
    return re.sub(re.escape(start) + ".*?" + re.escape(end), lambda _: block, text, flags=re.S)


def render(text: str) -> str:
    text = _replace(text, START, END, keys_table())
    return _replace(text, FMU_START, FMU_END, fmu_table())


def main() -> int:
    path = ROOT / "README.md"
    text = path.read_text(encoding="utf-8")
    new = render(text)
    if "--check" in sys.argv:
        if new != text:
            print("README.md is out of date: run python scripts/update_readme.py", file=sys.stderr)
            return 1
        return 0
    from qsslap.io.outputs import write_text

    write_text(path, new, "README.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
