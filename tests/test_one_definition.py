"""One definition per concept: gravity, unit factors, KPI labels, the cache root and the warning rules each live in
one module, and every other module uses it by name.

The guards read the syntax tree of every module of the library (``master/``, ``fmu_src/``) and of ``scripts/``:

* no literal gravity (9.81, 9.80665) or unit factor (3.6 between km/h and m/s, 3.6e6 J per kWh, 30 / pi between
  rad/s and rpm or 9.549..., a multiplication by 1e-3 or a division by 1000 as W -> kW, J -> kJ or m -> km)
  outside the constants, the unit factors and the registry of quantities (:data:`FACTOR_HOMES`);
* no KPI label outside the registry (``qsslap.model.quantities``): no string of ``master/`` (docstrings aside) that
  is one of its KPI labels, that puts a display unit in brackets (``[km/h]``, ``[g]``, ``[rpm]``, ``[kW]``,
  ``[kJ]``, ``[kWh]``) or that is a display unit by itself (``fmu_src/`` is left out: its schema and interface
  table are the definitions of the inputs' and the FMU's own units and descriptions);
* no second cache root: ``XDG_CACHE_HOME``, ``QSSLAP_CACHE_DIR`` and ``.cache`` read only in ``master/io/cache.py``,
  and the FMU folder under it made only in ``master/fmu/cache.py``;
* the warning rules (a battery over capacity, points at the cap) written only in ``master/analysis/warnings.py``.

Each guard is shown to catch a violation planted in a snippet, and to let the named form through.
"""

from __future__ import annotations

import ast
import math
import re

import pytest

from tests.helpers import ROOT

#: where gravity and the unit factors are defined: the constants, the unit factors, the registry of quantities
FACTOR_HOMES = ("fmu_src/qsslap_vehicle/constants.py", "fmu_src/qsslap_vehicle/units.py", "master/model/quantities.py")
#: where KPI labels and display units are written: the registry
LABEL_HOMES = ("master/model/quantities.py",)
#: the one cache root
CACHE_HOMES = ("master/io/cache.py",)
#: the one FMU folder of the cache (the unpacked FMUs and the built ones)
FMU_FOLDER_HOMES = ("master/fmu/cache.py",)
#: the warning rules
RULE_HOMES = ("master/analysis/warnings.py",)

#: a number that is gravity or a unit factor wherever it appears
FACTORS = {9.81: "gravity (qsslap_vehicle.constants.G_MPS2)",
           9.80665: "standard gravity (qsslap_vehicle.constants.STANDARD_GRAVITY_MPS2)",
           3.6: "m/s -> km/h (qsslap_vehicle.units.MPS_TO_KMH)",
           3.6e6: "J per kWh (qsslap_vehicle.units.J_PER_KWH)",
           30.0 / math.pi: "rad/s -> rpm (qsslap_vehicle.units.RADPS_TO_RPM)",
           math.pi / 30.0: "rpm -> rad/s (qsslap_vehicle.units.RPM_TO_RADPS)",
           1.0 / 3.6: "km/h -> m/s (qsslap_vehicle.units.KMH_TO_MPS)"}
#: a number that is a unit factor where it scales a value (x * 1e-3, x / 1000)
SCALES = {1e-3: "* 1e-3", 1e3: "/ 1000"}
DISPLAY_UNITS = ("km/h", "g", "rpm", "kW", "kJ", "kWh")


def _sources(*folders):
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            yield path.relative_to(ROOT).as_posix(), path.read_text(encoding="utf-8")


def library_sources():
    """(path, source) of every module of the library and of scripts/."""
    yield from _sources("master", "fmu_src", "scripts")


def _number(node):
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        x = _number(node.operand)
        return None if x is None else -x
    return None


def _is_pi(node):
    return (isinstance(node, ast.Name) and node.id == "pi") or (isinstance(node, ast.Attribute) and node.attr == "pi")


def _has(tree, predicate) -> bool:
    return any(predicate(n) for n in ast.walk(tree))


def literal_factors(source: str, where: str = "<snippet>") -> list[str]:
    """The literal gravities and unit factors in ``source``: ``"path:line: 3.6 (m/s -> km/h ...)"``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        x = _number(node)
        if x is not None:
            for value, what in FACTORS.items():
                if math.isclose(abs(x), value, rel_tol=1e-9):
                    out.append(f"{where}:{node.lineno}: {x:g} is {what}")
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
            left, right = _number(node.left), _number(node.right)
            if isinstance(node.op, ast.Div) and ((_is_pi(node.right) and _has(node.left, lambda n: _number(n) == 30.0))
                                                 or (right == 30.0 and _has(node.left, _is_pi))):
                out.append(f"{where}:{node.lineno}: 30 / pi or pi / 30 is rad/s <-> rpm (qsslap_vehicle.units)")
            for x in (right,) if isinstance(node.op, ast.Div) else (left, right):
                if x is None:
                    continue
                for value, what in SCALES.items():
                    want_div = value > 1.0
                    if math.isclose(x, value) and isinstance(node.op, ast.Div) == want_div:
                        out.append(f"{where}:{node.lineno}: {what} is a unit factor (qsslap_vehicle.units: W_TO_KW, "
                                   "J_TO_KJ, M_PER_KM ...)")
    return out


def _docstrings(tree) -> set:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def registry_labels() -> set:
    """Every KPI label of the registry of two words or more, in every table's wording (a channel's label, "lateral
    acceleration", is also the plain word of a message; as an axis label it has a bracketed unit)."""
    from qsslap.model.quantities import CHANNEL, COSIM_CHANNEL, CSV, QUANTITIES, label

    texts = set()
    for q in QUANTITIES:
        if set(q.carried_by) <= {CHANNEL, CSV, COSIM_CHANNEL}:
            continue
        for table in (None, *q.wording):
            text = label(q.name, table)
            if " " in text and "<g>" not in text:
                texts.add(text)
    return texts


_BRACKETED = re.compile(r"\[(" + "|".join(re.escape(u) for u in DISPLAY_UNITS) + r")\]")


def label_texts(source: str, where: str = "<snippet>", labels: set | None = None) -> list[str]:
    """Strings of ``source`` (docstrings aside) that are KPI labels or display units written by hand."""
    labels = registry_labels() if labels is None else labels
    tree = ast.parse(source)
    skip = _docstrings(tree)
    out = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Constant) and isinstance(node.value, str)) or id(node) in skip:
            continue
        text = node.value
        if text.strip() in labels:
            out.append(f"{where}:{node.lineno}: {text!r} is a label of qsslap.model.quantities")
        elif _BRACKETED.search(text):
            out.append(f"{where}:{node.lineno}: {text!r} writes a display unit in brackets (a label: the registry's)")
        elif text in DISPLAY_UNITS and text != "g":
            out.append(f"{where}:{node.lineno}: {text!r} is a display unit (the registry's)")
    return out


def cache_roots(source: str, where: str = "<snippet>") -> list[str]:
    """Places of ``source`` that compute a cache root: the XDG variable, qsslap's own, a ``.cache`` folder."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in (
                "XDG_CACHE_HOME", "QSSLAP_CACHE_DIR", ".cache"):
            out.append(f"{where}:{node.lineno}: {node.value!r}: a cache root (qsslap.io.cache.cache_root)")
    return out


def fmu_folders(source: str, where: str = "<snippet>") -> list[str]:
    """Places of ``source`` that make the cache's FMU folder: ``cache_root() / "fmu"``, ``private_dir("fmu")``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and _text(node.func).endswith("private_dir") and node.args and _text(
                node.args[0]) == "'fmu'":
            out.append(f"{where}:{node.lineno}: private_dir('fmu'): the FMU folder (qsslap.fmu.cache.fmu_dir)")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div) and "cache_root()" in _text(node.left) \
                and _text(node.right) == "'fmu'":
            out.append(f"{where}:{node.lineno}: cache_root() / 'fmu': the FMU folder (qsslap.fmu.cache.fmu_dir)")
    return out


def _text(node) -> str:
    return ast.unparse(node)


def rule_copies(source: str, where: str = "<snippet>") -> list[str]:
    """The warning rules written outside their module: a share of the battery compared with 100 (over capacity),
    a time compared with the field's fastest (points at the cap)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        text = " ".join(_text(s) for s in sides)
        if any(_number(s) == 100.0 for s in sides) and ("pct" in text or "battery" in text) and any(
                isinstance(op, (ast.Gt, ast.GtE, ast.Lt, ast.LtE)) for op in node.ops):
            out.append(f"{where}:{node.lineno}: {_text(node)}: the battery-over-capacity rule "
                       "(qsslap.analysis.warnings.over_capacity)")
        if "fastest" in text and "time" in text and any(isinstance(op, (ast.LtE, ast.Lt)) for op in node.ops):
            out.append(f"{where}:{node.lineno}: {_text(node)}: the points-at-the-cap rule "
                       "(qsslap.analysis.warnings.at_points_cap)")
    return out


def _scan(check, homes, sources):
    found = []
    for path, source in sources:
        if path not in homes:
            found += check(source, path)
    return found


# ----------------------------------------------------------------------------- the guards on the tree

def test_no_literal_gravity_or_unit_factor_outside_the_constants_the_units_and_the_registry():
    found = _scan(literal_factors, FACTOR_HOMES, library_sources())
    assert not found, "use the named constant or factor:\n" + "\n".join(found)


def test_no_kpi_label_or_display_unit_outside_the_registry():
    labels = registry_labels()
    found = _scan(lambda s, w: label_texts(s, w, labels), LABEL_HOMES, _sources("master"))
    assert not found, "take the label from qsslap.model.quantities:\n" + "\n".join(found)


def test_one_cache_root():
    found = _scan(cache_roots, CACHE_HOMES, [*_sources("master", "fmu_src", "scripts"),
                                             ("build_fmu.py", (ROOT / "build_fmu.py").read_text(encoding="utf-8"))])
    assert not found, "every cache lives under qsslap.io.cache.cache_root():\n" + "\n".join(found)


def test_one_fmu_folder():
    found = _scan(fmu_folders, FMU_FOLDER_HOMES, _sources("master"))
    assert not found, "the FMU folder is qsslap.fmu.cache.fmu_dir():\n" + "\n".join(found)


def test_the_warning_rules_are_written_once():
    found = _scan(rule_copies, RULE_HOMES, _sources("master"))
    assert not found, "call the rule of qsslap.analysis.warnings:\n" + "\n".join(found)


def test_the_homes_exist_and_define_what_the_guards_send_to_them():
    from qsslap.io import cache
    from qsslap.model import quantities
    from qsslap_vehicle import constants, units

    assert constants.G_MPS2 == 9.81 and constants.STANDARD_GRAVITY_MPS2 == 9.80665
    assert units.MPS_TO_KMH == 3.6 and units.J_PER_KWH == 3.6e6 and units.RADPS_TO_RPM == 30.0 / math.pi
    assert units.MPS2_TO_G == 1.0 / constants.G_MPS2
    assert callable(cache.cache_root) and quantities.QUANTITIES
    for home in (*FACTOR_HOMES, *LABEL_HOMES, *CACHE_HOMES, *RULE_HOMES):
        assert (ROOT / home).is_file(), home


# ----------------------------------------------------------------------------- each guard catches a planted one

@pytest.mark.parametrize("snippet", [
    "v_kmh = v_mps * 3.6",
    "v_mps = v_kmh / 3.6",
    "weight_N = m * 9.81",
    "ay_g = ay / 9.80665",
    "e_kwh = e_J / 3.6e6",
    "rpm = omega * 30.0 / math.pi",
    "rpm = omega * (30 / pi)",
    "p_kw = power_W / 1000.0",
    "e_kj = energy_J * 1e-3",
    "km = length_m / 1e3",
    "KPH = 1 / 3.6",
])
def test_the_factor_guard_catches_a_literal(snippet):
    assert literal_factors(snippet), snippet


@pytest.mark.parametrize("snippet", [
    "v_kmh = v_mps * MPS_TO_KMH",
    "p_kw = power_W * W_TO_KW",
    "MIN_DS_M = 1e-3",  # a limit, not a factor
    "n = rows * 1000",  # a count scaled up is not a conversion of units
    "x = max(h, 1e-3)",
])
def test_the_factor_guard_lets_the_named_form_through(snippet):
    assert not literal_factors(snippet), snippet


@pytest.mark.parametrize("snippet", [
    'ax.set_ylabel("speed [km/h]")',
    'ax.set_xlabel("lateral acceleration [g]")',
    'rows.append(("top speed", "v_max_mps"))',
    'label = f"shift speed {i} [km/h]"',
    'unit = "km/h"',
    'row = ("highest speed", "km/h", 3.6)',
])
def test_the_label_guard_catches_a_hand_written_label(snippet):
    assert label_texts(snippet), snippet


@pytest.mark.parametrize("snippet", [
    'ax.set_ylabel(axis_label("v_mps"))',
    'def f():\n    """Speeds in [km/h], the highest speed."""\n',
    'msg = f"{top:.4g} m/s ({top * MPS_TO_KMH:.4g} km/h)"',  # a sentence, not a label
    'fmt = f"{x:g}"',
])
def test_the_label_guard_lets_the_registry_form_through(snippet):
    assert not label_texts(snippet), snippet


@pytest.mark.parametrize("snippet", [
    'xdg = os.environ.get("XDG_CACHE_HOME")',
    'root = Path.home() / ".cache" / "qsslap"',
    'own = os.environ["QSSLAP_CACHE_DIR"]',
])
def test_the_cache_guard_catches_a_second_root(snippet):
    assert cache_roots(snippet), snippet


def test_the_cache_guard_lets_the_one_root_through():
    assert not cache_roots("from ..io.cache import cache_root\nroot = cache_root() / 'fmu'")


@pytest.mark.parametrize("snippet", ['folder = cache_root() / "fmu"', 'folder = private_dir("fmu")',
                                     'folder = cache.private_dir("fmu")'])
def test_the_fmu_folder_guard_catches_a_second_one(snippet):
    assert fmu_folders(snippet), snippet


def test_the_fmu_folder_guard_lets_the_one_through():
    assert not fmu_folders('folder = fmu_dir(make=False)\nhelpers = private_dir("helpers", "ecos")')


@pytest.mark.parametrize("snippet", [
    "over = kpis['battery_used_pct'] > 100.0",
    "if pct is None or not pct > 100.0:\n    pass",
    "cap = ev['time_s'] <= ev['fastest_s']",
])
def test_the_rule_guard_catches_a_copy(snippet):
    assert rule_copies(snippet), snippet


def test_the_rule_guard_lets_a_call_through():
    assert not rule_copies("if over_capacity(row) is not None:\n    pass\ncap = at_points_cap(ev)\nok = t < 100.0")
