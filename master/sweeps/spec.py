"""Parameter specs and setup tables: what a sweep varies, one row per setup.

Parameters are the vehicle file's canonical keys (:mod:`qsslap_vehicle.schema`); an array key
takes an element as ``key[i]`` (1-based, as the FMU names it), e.g. ``drivetrain.gear_ratios[1]``.

==========================  ==========================================================
``KEY=START:STOP:STEP``     a grid, STOP included: n = (STOP - START) / STEP + 1, a whole number
``KEY=a,b,c``               a list of values (``KEY=a``: one value)
``KEY=LOW:HIGH``            a range, sampled ``samples`` times (``method`` random|lhs,
                            ``seed``); grids and lists are crossed with the samples
==========================  ==========================================================

Setups are numbered 0..N-1 in a fixed order (grids: the last parameter varies fastest), so a
sweep restarted with the same definition evaluates only the setups its output does not hold yet.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass

import numpy as np

from qsslap_vehicle.errors import ArgumentError, InputError
from qsslap_vehicle.schema import BY_NAME

_ELEMENT = re.compile(r"^(?P<key>[A-Za-z_][\w.]*)\[(?P<i>\d+)\]$")
MAX_GRID_VALUES = 1_000_000  #: values of one grid spec
MAX_SETUPS = 10_000_000  #: setups of one sweep (its table: setups x params float64, in memory)
MAX_CELLS = 50_000_000  #: setups x params of one sweep's table (400 MB of float64)


class ParamError(ArgumentError):
    """A bad entry of a sweep's ``params`` (an :class:`qsslap.ArgumentError` of ``params``).

    Parameters
    ----------
    key : str or None
        The key (or the text) the entry names; kept as ``field``.
    problem : str
        What is wrong; the message is ``"params: KEY: PROBLEM"``.
    """

    def __init__(self, key, problem):
        super().__init__("params", f"{key}: {problem}" if key else problem)
        self.field = key


@dataclass(frozen=True)
class ParamSpec:
    """One parameter spec, as :func:`parse_param` reads it.

    Attributes
    ----------
    key : str
        The canonical key, or ``KEY[i]`` for one element (1-based) of an array key.
    kind : {"grid", "list", "range"}
        ``KEY=START:STOP:STEP``, ``KEY=a,b,c`` or ``KEY=LOW:HIGH``.
    values : tuple of float
        The values of a grid or a list, in the vehicle file's unit of ``key`` (empty for a range).
    low, high : float
        The ends of a range, in the same unit (NaN for a grid or a list).
    """

    key: str
    kind: str
    values: tuple = ()  #: grid and list
    low: float = math.nan  #: range
    high: float = math.nan


def _float(text, key, what):
    try:
        x = float(text)
    except ValueError:
        raise ParamError(key, f"{what} {text!r} is not a number") from None
    if not math.isfinite(x):
        raise ParamError(key, f"{what} must be finite, got {text!r}")
    return x


def check_key(key, vehicle=None):
    """Validate a sweep key: a scalar canonical key or ``array_key[i]`` (1-based)."""
    m = _ELEMENT.match(key)
    base = m.group("key") if m else key
    spec = BY_NAME.get(base)
    if spec is None:
        raise ParamError(key, "unknown parameter (the vehicle file's canonical keys, see README)")
    if m:
        if spec.kind != "array":
            raise ParamError(key, f"{base} is not an array key; drop the [index]")
        i = int(m.group("i"))
        if i < 1:
            raise ParamError(key, "array indices start at 1")
        if vehicle is not None:
            arr = vehicle.values.get(base)
            if arr is None or i > len(arr):
                raise ParamError(key, f"{base} has {0 if arr is None else len(arr)} values, no [{i}]")
    elif spec.kind == "array":
        raise ParamError(key, f"{key} is an array: sweep one element as {key}[i]")
    return key


def parse_param(text: str) -> ParamSpec:
    """Read one parameter spec.

    Parameters
    ----------
    text : str
        ``KEY=START:STOP:STEP`` (a grid, STOP included: (STOP - START) / STEP must be a whole
        number), ``KEY=a,b,c`` (a list; ``KEY=a``: one value) or ``KEY=LOW:HIGH`` (a range to
        sample), in the vehicle file's unit of ``KEY`` (``mass_kg`` in kg, ``engine.rev_limit_rpm``
        in rpm, ...).

    Returns
    -------
    ParamSpec
        The spec.

    Raises
    ------
    ParamError
        Not one of the three forms, an unknown key, a value that is not a finite number, a STEP
        that does not lead from START to STOP in whole steps, LOW not below HIGH, or a grid of
        more than 1,000,000 values.

    Examples
    --------
    >>> from qsslap.sweeps import parse_param
    >>> parse_param("mass_kg=230:250:10").values
    (230.0, 240.0, 250.0)
    >>> parse_param("tyre.mu_lat=1.5:1.9").kind
    'range'
    """
    if "=" not in text:
        raise ParamError(text, "expected KEY=START:STOP:STEP, KEY=a,b,c or KEY=LOW:HIGH")
    key, _, rhs = text.partition("=")
    key, rhs = key.strip(), rhs.strip()
    check_key(key)
    if not rhs:
        raise ParamError(key, "no values after '='")
    if ":" in rhs:
        parts = rhs.split(":")
        if len(parts) == 2:
            low, high = (_float(x, key, w) for x, w in zip(parts, ("LOW", "HIGH")))
            if not high > low:
                raise ParamError(key, f"range needs LOW < HIGH, got {low:g}:{high:g}")
            return ParamSpec(key, "range", low=low, high=high)
        if len(parts) != 3:
            raise ParamError(key, f"expected START:STOP:STEP or LOW:HIGH, got {rhs!r}")
        start, stop, step = (_float(x, key, w) for x, w in zip(parts, ("START", "STOP", "STEP")))
        if step == 0 or (stop - start) / step < 0:
            raise ParamError(key, f"STEP {step:g} does not lead from {start:g} to {stop:g}")
        steps = (stop - start) / step
        n = int(round(steps)) + 1
        if abs(steps - (n - 1)) > 1e-6 * max(1.0, abs(steps)):  # STOP is a value of the grid, not passed or missed
            below, above = start + math.floor(steps) * step, start + math.ceil(steps) * step
            raise ParamError(key, f"STEP {step:g} does not lead from {start:g} to {stop:g} in whole steps (the grid "
                                  f"would end at {below:g} or {above:g}; give one of them as STOP, or another STEP)")
        if n > MAX_GRID_VALUES:
            raise ParamError(key, f"grid of {n:,} values is too large (at most {MAX_GRID_VALUES:,} values)")
        return ParamSpec(key, "grid", tuple(float(start + i * step) for i in range(n)))
    vals = tuple(_float(x.strip(), key, "value") for x in rhs.split(","))
    return ParamSpec(key, "list", vals)


def setup_table(specs, samples=None, method="random", seed=0) -> tuple[list[str], np.ndarray]:
    """The table of setups of some specs, in setup order.

    Grids and lists are crossed (the last varies fastest); ranges are sampled ``samples`` times
    and crossed with the grid, the samples varying fastest. Setups are numbered 0 .. N-1 in this
    order, so a sweep restarted with the same definition finds the same setups.

    Parameters
    ----------
    specs : list of ParamSpec
        The parameters (:func:`parse_param`), each key once.
    samples : int, optional
        Number of samples of the ranges: required with a range, refused without one (the grids
        and lists would run in full, not ``samples`` setups of them).
    method : {"random", "lhs"}, default "random"
        Uniform random samples, or a Latin hypercube (one sample in each of ``samples`` equal strata
        of every range).
    seed : int, default 0
        Seed of the sampling (numpy's ``default_rng``).

    Returns
    -------
    keys : list of str
        The parameters' keys, the table's columns.
    table : numpy.ndarray
        Setups x keys, float64, in the vehicle file's units.

    Raises
    ------
    ParamError
        No spec, or a key given twice.
    qsslap.ArgumentError
        A bad ``samples`` or ``method``, or a table larger than 10,000,000 setups or 50,000,000
        values.

    Examples
    --------
    >>> from qsslap.sweeps import parse_param, setup_table
    >>> keys, table = setup_table([parse_param("mass_kg=230,250"), parse_param("tyre.mu_lat=1.6,1.8")])
    >>> keys, table.tolist()
    (['mass_kg', 'tyre.mu_lat'], [[230.0, 1.6], [230.0, 1.8], [250.0, 1.6], [250.0, 1.8]])
    """
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ParamError(dup, "given twice")
    if not specs:
        raise ParamError(None, "give at least one parameter")
    fixed = [s for s in specs if s.kind != "range"]
    ranged = [s for s in specs if s.kind == "range"]
    n_fixed = math.prod(len(s.values) for s in fixed)
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, (int, np.integer))):
        raise ArgumentError("samples", f"must be a whole number, got {samples!r}")
    if ranged and not samples:
        raise ArgumentError("samples", f"a LOW:HIGH range ({ranged[0].key}) needs a number of samples")
    if samples is not None and samples < 1:
        raise ArgumentError("samples", f"must be >= 1, got {samples}")
    if samples is not None and not ranged:
        raise ArgumentError("samples", f"applies to LOW:HIGH ranges, and no parameter is one: the grids and lists "
                                       f"give {n_fixed} setups, all of which would run (give a range, or no "
                                       f"number of samples)")
    if method not in ("random", "lhs"):
        raise ArgumentError("method", f"must be random or lhs, got {method!r}")
    check_size(n_fixed * (samples or 1), len(specs), "samples" if ranged else "params")
    if ranged:
        rng = np.random.default_rng(seed)
        d = len(ranged)
        if method == "random":
            u = rng.random((samples, d))
        else:
            u = np.empty((samples, d))
            for j in range(d):
                u[:, j] = (rng.permutation(samples) + rng.random(samples)) / samples
        lo = np.array([s.low for s in ranged])
        hi = np.array([s.high for s in ranged])
        sampled = lo + u * (hi - lo)
    else:
        samples = 1
        sampled = np.empty((1, 0))
    total = n_fixed * samples
    grid = np.array(list(itertools.product(*[s.values for s in fixed])), dtype=float).reshape(n_fixed, len(fixed))
    fixed_part = np.repeat(grid, samples, axis=0)
    sampled_part = np.tile(sampled, (n_fixed, 1))
    table = np.empty((total, len(specs)))
    for j, s in enumerate(specs):
        if s.kind == "range":
            table[:, j] = sampled_part[:, ranged.index(s)]
        else:
            table[:, j] = fixed_part[:, fixed.index(s)]
    return keys, table


def check_size(total: int, n_params: int, argument="params"):
    """Refuse a sweep too large to hold, before its setup table exists (the count from the specs)."""
    if total > MAX_SETUPS:
        raise ArgumentError(argument, f"{total:,} setups is too many for one sweep (at most {MAX_SETUPS:,}; "
                                      f"split it into several outputs)")
    if total * max(n_params, 1) > MAX_CELLS:
        raise ArgumentError(argument, f"{total:,} setups x {n_params} parameters is too large a table (at most "
                                      f"{MAX_CELLS:,} values; sweep fewer parameters or setups)")


def count_setups(specs, samples=None) -> int:
    """The number of setups :func:`setup_table` would make (without making it)."""
    n_fixed = math.prod(len(s.values) for s in specs if s.kind != "range")
    return n_fixed * (samples or 1) if any(s.kind == "range" for s in specs) else n_fixed


def changes_for(vehicle, keys, row) -> dict:
    """The ``Vehicle.replace`` changes of one setup (``key[i]`` sets one element of an array)."""
    out = {}
    for key, val in zip(keys, row):
        m = _ELEMENT.match(key)
        if m:
            base, i = m.group("key"), int(m.group("i")) - 1
            arr = list(out.get(base, vehicle.values[base]))
            arr[i] = float(val)
            out[base] = tuple(arr)
        else:
            out[key] = float(val)
    return out


def check_ranges(vehicle, keys, table):
    """Validate the extreme values of each parameter against the schema (fail before any run)."""
    if not len(table):
        return
    for j, key in enumerate(keys):
        for val in (table[:, j].min(), table[:, j].max()):
            changes = changes_for(vehicle, [key], [val])
            try:
                vehicle.replace(changes)
            except InputError as exc:
                raise ParamError(key, exc.problem) from None
