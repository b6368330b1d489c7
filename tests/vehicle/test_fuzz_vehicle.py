"""The fuzz tests of the vehicle TOML reader: random files built from the RS8's with keys dropped,
added and given random values (huge, tiny, NaN, negative, strings, lists, nested tables) and random
text.  Each case is a Vehicle whose parameter record is finite, or an InputError on one line naming
the file, and finishes within the deadline."""

from __future__ import annotations

import json
import math
import tomllib

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import qsslap  # noqa: E402
from qsslap import InputError  # noqa: E402
from qsslap_vehicle import schema  # noqa: E402
from tests.helpers import ROOT, examples  # noqa: E402

BASE = tomllib.loads((ROOT / "vehicles" / "rs8.toml").read_text())
KEYS = [k.key for k in schema.KEYS + schema.OVERRIDE_KEYS] + ["engine.kind", "name", "description"]

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e5),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e300, 1e30, 10.0 ** 308]),
    st.integers(),
    st.integers(min_value=10**300, max_value=10**500),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=30), st.sampled_from(["ic", "electric", "nan", ""]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=6),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                      max_leaves=12)


def _toml_value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x) else repr(x)
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in x) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in x.items()) + "}"


def _toml(doc: dict) -> str:
    """``doc`` (nested dicts) as TOML: top-level keys first, then one table per section."""
    top = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [f"[{json.dumps(k)}]\n" + "\n".join(f"{json.dumps(kk)} = {_toml_value(vv)}" for kk, vv in v.items())
              for k, v in doc.items() if isinstance(v, dict)]
    return "\n".join(top + tables) + "\n"


def _put(doc, key, value):
    *sections, last = key.split(".")
    for s in sections:
        if not isinstance(doc.get(s), dict):
            doc[s] = {}
        doc = doc[s]
    doc[last] = value


def _drop(doc, key):
    *sections, last = key.split(".")
    for s in sections:
        doc = doc.get(s)
        if not isinstance(doc, dict):
            return
    doc.pop(last, None)


@st.composite
def vehicle_files(draw):
    if draw(st.integers(0, 9)) == 0:  # any text at all
        return draw(st.text(max_size=200))
    doc = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(0, 4))):
        key = draw(st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=12)))
        action = draw(st.sampled_from(["set", "set", "drop"]))
        if action == "drop":
            _drop(doc, key)
        else:
            _put(doc, key, draw(values))
    return _toml(doc)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz_vehicle")


def _check(path):
    try:
        car = qsslap.load_vehicle(path)
    except InputError as exc:
        msg = str(exc)
        assert "\n" not in msg and "\r" not in msg and len(msg) < 400, msg
        assert msg.startswith(str(path)), msg
        return
    p = car.params()
    for field in ("mass_kg", "top_speed_mps", "rev_limit_radps", "tyre_radius_m", "mu_long", "mu_lat"):
        assert math.isfinite(getattr(p, field)), field
    assert all(math.isfinite(x) for x in p.shift_speeds_mps)


@settings(max_examples=examples(300), deadline=2000)
@given(text=vehicle_files())
def test_random_vehicle_files_are_a_vehicle_or_one_clean_refusal(folder, text):
    path = folder / "car.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _check(path)


@settings(max_examples=examples(200), deadline=2000)
@given(key=st.sampled_from([k.key for k in schema.KEYS if k.kind == "scalar"]), value=numbers)
def test_random_magnitudes_of_each_key(folder, key, value):
    doc = json.loads(json.dumps(BASE))
    if key == "engine.electric":
        _drop(doc, "engine.kind")
    _put(doc, key, value)
    path = folder / "magnitude.toml"
    path.write_text(_toml(doc))
    _check(path)


@pytest.mark.parametrize("key", ["a\nb", "x" * 5000, "engine.\r"])
def test_an_unknown_key_is_named_on_one_line(folder, key):
    doc = json.loads(json.dumps(BASE))
    _put(doc, key, 1.0)
    path = folder / "unknown.toml"
    path.write_text(_toml(doc))
    _check(path)


def test_the_serialiser_round_trips_the_rs8():
    assert tomllib.loads(_toml(BASE)) == BASE


# ----------------------------------------------------------------------------- structure: depth and size

def _nested(kind, depth) -> str:
    """A TOML line whose value or key is nested ``depth`` levels deep."""
    if kind == "array":
        return "a = " + "[" * depth + "]" * depth
    if kind == "inline":
        return "a = " + "{b = " * depth + "1" + "}" * depth
    if kind == "dotted":
        return "a" + ".a" * depth + " = 1"
    return "[" + "a." * depth + "a]\nx = 1"


@settings(max_examples=examples(60), deadline=5000)
@given(kind=st.sampled_from(["array", "inline", "dotted", "header"]),
       depth=st.one_of(st.integers(1, 40), st.sampled_from([999, 1000, 5000, 100_000])))
def test_random_nesting_is_a_vehicle_or_one_clean_refusal(folder, kind, depth):
    """Deep arrays were a RecursionError, deep dotted keys a memory blow-up quadratic in the depth."""
    path = folder / "nested.toml"
    path.write_text((ROOT / "vehicles" / "rs8.toml").read_text() + _nested(kind, depth) + "\n")
    _check(path)


@settings(max_examples=examples(40), deadline=5000)
@given(key=st.sampled_from(schema.ARRAY_KEYS),
       n=st.one_of(st.integers(0, 30), st.sampled_from([10_000, 10_001, 100_000, 2_000_000])))
def test_random_array_lengths_are_a_vehicle_or_one_clean_refusal(folder, key, n):
    """A 2e6-value table was refused only after ~45 s of work; now by the file size or the array's length."""
    doc = json.loads(json.dumps(BASE))
    _put(doc, key, [1.0 + i for i in range(n)] if n <= 100_000 else [])
    text = _toml(doc)
    if n > 100_000:  # written out directly: building the list would cost more than the check
        text = text.replace(f"{json.dumps(key.split('.')[-1])} = []",
                            f"{json.dumps(key.split('.')[-1])} = [" + "1.0, " * n + "]")
    path = folder / "arrays.toml"
    path.write_text(text)
    _check(path)
