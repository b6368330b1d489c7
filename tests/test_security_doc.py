"""docs/security.md's limits table states what the code enforces: each row's value equals its constant."""

import importlib
import re

import pytest

from tests.helpers import ROOT

DOC = ROOT / "docs" / "security.md"
UNITS = {"KiB": 2**10, "MiB": 2**20, "GiB": 2**30, "km": 1e3, "s": 1.0, "days": 1.0, "characters": 1.0}


def rows():
    out = []
    for line in DOC.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[2].startswith("`") and cells[2] != "constant":
            out.append((cells[0], cells[1], cells[2].strip("`")))
    return out


def value_of(text: str) -> float:
    """``256 KiB`` -> 262144, ``2^53`` -> 2**53, ``4 per usable CPU`` -> 4, ``10,000`` -> 10000."""
    text = text.replace(",", "")
    if m := re.fullmatch(r"(\d+)\^(\d+)", text):
        return float(int(m[1]) ** int(m[2]))
    m = re.match(r"([\d.]+)\s*(\S+)?", text)
    assert m, f"no number in {text!r}"
    return float(m[1]) * UNITS.get(m[2] or "", 1.0)


def constant(dotted: str):
    parts = dotted.split(".")
    for i in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:]:
            obj = getattr(obj, name)
        return obj
    raise AssertionError(f"{dotted} does not exist")


def test_the_table_has_rows():
    assert len(rows()) >= 30


@pytest.mark.parametrize("what, value, dotted", rows(), ids=[r[0] for r in rows()])
def test_each_stated_limit_is_the_codes(what, value, dotted):
    pytest.importorskip("starlette") if dotted.startswith("qsslap.app") else None
    assert value_of(value) == pytest.approx(float(constant(dotted))), f"{what}: the doc says {value}, {dotted} is " \
                                                                        f"{constant(dotted)!r}"
