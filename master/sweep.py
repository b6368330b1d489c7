"""Setup sweeps: parameter grids and samples, one row per setup, written as it goes, resumable.

Parameters are the vehicle file's canonical keys (:mod:`qsslap_vehicle.schema`); an array key
takes an element as ``key[i]`` (1-based, as the FMU names it), e.g. ``drivetrain.gear_ratios[1]``.

==========================  ==========================================================
``KEY=START:STOP:STEP``     a grid, STOP included: n = round((STOP - START) / STEP) + 1
``KEY=a,b,c``               a list of values (``KEY=a``: one value)
``KEY=LOW:HIGH``            a range, sampled ``--samples N`` times (``--method random|lhs``,
                            ``--seed S``); grids and lists are crossed with the samples
==========================  ==========================================================

Setups are numbered 0..N-1 in a fixed order (grids: the last ``--param`` varies fastest), so a
sweep restarted with the same command evaluates only the setups its output does not hold yet.

Outputs (by extension): ``.csv`` is append-only, every chunk of rows written, flushed and
fsync'd before the next is computed (a row cut short by a kill is dropped on restart);
``.parquet`` writes one part file per chunk into ``OUT.parts/`` (atomically renamed) and merges
them into ``OUT`` at the end.  Beside it, ``OUT.sweep.json`` holds the sweep's definition: a
restart with a different one is refused.
"""

from __future__ import annotations

import csv
import functools
import io
import itertools
import json
import math
import os
import re
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import InputError
from qsslap_vehicle.schema import BY_NAME

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_ELEMENT = re.compile(r"^(?P<key>[A-Za-z_][\w.]*)\[(?P<i>\d+)\]$")


# ----------------------------------------------------------------------------- parameter specs

@dataclass(frozen=True)
class ParamSpec:
    """One ``--param``: ``key`` (canonical, or ``key[i]``), ``kind`` grid|list|range and values."""

    key: str
    kind: str
    values: tuple = ()  #: grid and list
    low: float = math.nan  #: range
    high: float = math.nan


def _float(text, spec, what):
    try:
        x = float(text)
    except ValueError:
        raise InputError("--param", spec, f"{what} {text!r} is not a number") from None
    if not math.isfinite(x):
        raise InputError("--param", spec, f"{what} must be finite, got {text!r}")
    return x


def check_key(key, vehicle=None):
    """Validate a sweep key: a scalar canonical key or ``array_key[i]`` (1-based)."""
    m = _ELEMENT.match(key)
    base = m.group("key") if m else key
    spec = BY_NAME.get(base)
    if spec is None:
        raise InputError("--param", key, "unknown parameter (the vehicle file's canonical keys, see README)")
    if m:
        if spec.kind != "array":
            raise InputError("--param", key, f"{base} is not an array key; drop the [index]")
        i = int(m.group("i"))
        if i < 1:
            raise InputError("--param", key, "array indices start at 1")
        if vehicle is not None:
            arr = vehicle.values.get(base)
            if arr is None or i > len(arr):
                raise InputError("--param", key, f"{base} has {0 if arr is None else len(arr)} values, no [{i}]")
    elif spec.kind == "array":
        raise InputError("--param", key, f"{key} is an array: sweep one element as {key}[i]")
    return key


def parse_param(text: str) -> ParamSpec:
    """Parse ``KEY=START:STOP:STEP``, ``KEY=a,b,c`` or ``KEY=LOW:HIGH``."""
    if "=" not in text:
        raise InputError("--param", text, "expected KEY=START:STOP:STEP, KEY=a,b,c or KEY=LOW:HIGH")
    key, _, rhs = text.partition("=")
    key, rhs = key.strip(), rhs.strip()
    check_key(key)
    if not rhs:
        raise InputError("--param", key, "no values after '='")
    if ":" in rhs:
        parts = rhs.split(":")
        if len(parts) == 2:
            low, high = (_float(x, key, w) for x, w in zip(parts, ("LOW", "HIGH")))
            if not high > low:
                raise InputError("--param", key, f"range needs LOW < HIGH, got {low:g}:{high:g}")
            return ParamSpec(key, "range", low=low, high=high)
        if len(parts) != 3:
            raise InputError("--param", key, f"expected START:STOP:STEP or LOW:HIGH, got {rhs!r}")
        start, stop, step = (_float(x, key, w) for x, w in zip(parts, ("START", "STOP", "STEP")))
        if step == 0 or (stop - start) / step < 0:
            raise InputError("--param", key, f"STEP {step:g} does not lead from {start:g} to {stop:g}")
        n = int(round((stop - start) / step)) + 1
        if n > 10_000_000:
            raise InputError("--param", key, f"grid of {n} values is too large")
        return ParamSpec(key, "grid", tuple(float(start + i * step) for i in range(n)))
    vals = tuple(_float(x.strip(), key, "value") for x in rhs.split(","))
    return ParamSpec(key, "list", vals)


def setup_table(specs, samples=None, method="random", seed=0) -> tuple[list[str], np.ndarray]:
    """(column names, values array setups x params) in setup order.

    Grids and lists are crossed (the last varies fastest); ranges are sampled ``samples`` times
    (``random``: uniform; ``lhs``: Latin hypercube, one sample in each of ``samples`` equal
    strata per parameter) and crossed with the grid, the samples varying fastest.
    """
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise InputError("--param", dup, "given twice")
    if not specs:
        raise InputError("--param", None, "give at least one --param")
    fixed = [s for s in specs if s.kind != "range"]
    ranged = [s for s in specs if s.kind == "range"]
    if ranged and not samples:
        raise InputError("--samples", ranged[0].key, "a LOW:HIGH range needs --samples N")
    if samples is not None and samples < 1:
        raise InputError("--samples", "samples", f"must be >= 1, got {samples}")
    if method not in ("random", "lhs"):
        raise InputError("--method", "method", f"must be random or lhs, got {method!r}")
    n_fixed = math.prod(len(s.values) for s in fixed)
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
    if total > 100_000_000:
        raise InputError("--param", None, f"{total} setups is too many for one sweep")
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


# ----------------------------------------------------------------------------- what a setup is run on

@dataclass
class Target:
    """What each setup runs: a track (``simulate``) or an FSAE event (``run_event``)."""

    track: object = None  #: a Track (None: the event's bundled track)
    event: str | None = None
    ds: float | None = None
    compat: str | None = None
    backend: str = "native"
    fmu: str | None = None
    start_speed_mps: float | None = None  #: track runs
    staged_m: float = 0.0  #: events
    laps: int | None = None
    start: str | None = None
    kpis: str = "full"  #: full | time (track runs on the batched native solver only)
    competition: str | None = None  #: competition data for points (needs qsslap.points)

    @property
    def time_key(self):
        return "time_s" if self.event else "lap_time_s"

    @property
    def batched(self):
        return self.event is None and self.backend == "native" and self.compat is None


def evaluate_setup(vehicle, target: Target) -> dict:
    """KPIs of one setup, one at a time (any backend, numerics or event); ``error`` on failure."""
    from .events import run_event
    from .simulate import simulate

    try:
        if target.event:
            r = run_event(target.event, vehicle, target.track, ds=target.ds, compat=target.compat,
                          backend=target.backend, fmu=target.fmu, staged_m=target.staged_m, laps=target.laps,
                          start=target.start)
            k = dict(r.kpis)
            if target.competition:
                add_points(target, r, k)
        else:
            res = simulate(vehicle, target.track, ds=target.ds, compat=target.compat, backend=target.backend,
                           fmu=target.fmu, start_speed_mps=target.start_speed_mps)
            k = dict(res.kpis)
            k["lap_time_s"] = res.lap_time
            if target.kpis == "time":
                k = {"lap_time_s": res.lap_time, "sweeps": k["sweeps"]}
    except InputError as exc:
        return {target.time_key: math.nan, "error": str(exc).replace("\n", " ")}
    k["error"] = ""
    return k


def evaluate_chunk(vehicle, target: Target, keys, indices, rows, threads=None, builder=None) -> list[dict]:
    """Rows (dicts) of the setups ``indices`` with parameter values ``rows``."""
    from .solver.batch import ParamsBuilder, simulate_batch

    changes = [changes_for(vehicle, keys, r) for r in rows]
    if target.batched:
        builder = builder or ParamsBuilder(vehicle)
        kp = simulate_batch(vehicle, target.track, changes, ds=target.ds, start_speed_mps=target.start_speed_mps,
                            kpis=target.kpis, threads=threads, builder=builder)
    else:
        kp = [evaluate_setup(vehicle.replace(c), target) for c in changes]
    out = []
    for i, r, k in zip(indices, rows, kp):
        row = {"setup": int(i)}
        row.update({key: float(x) for key, x in zip(keys, r)})
        row.update(k)
        out.append(row)
    return out


@functools.lru_cache(maxsize=8)
def _competition(path):
    from . import points  # optional: scoring is a separate part

    return points.load_competition(path)


def add_points(target: Target, result, kpis: dict):
    """``points`` (and ``efficiency_points`` for endurance) of an event result, with competition data."""
    try:
        from . import points
    except ImportError:
        raise InputError("--competition", "competition", "points scoring (qsslap.points) is not available") from None
    score = points.score_car({target.event: result}, _competition(str(target.competition)))
    kpis["points"] = float(score[target.event]["points"])
    if "efficiency" in score:
        kpis["efficiency_points"] = float(score["efficiency"]["points"])


# ----------------------------------------------------------------------------- resumable outputs

def _fsync_dir(path: Path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write_text(path: Path, text: str):
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _cell(x):
    if isinstance(x, float):
        return repr(x)  # round-trips exactly
    if isinstance(x, (bool, np.bool_)):
        return str(int(x))
    return str(x)


class CSVStore:
    """Append-only CSV: header at creation, then whole rows, each chunk fsync'd."""

    def __init__(self, path: Path):
        self.path = path
        self.columns = None
        self.created = False

    def done(self) -> set[int]:
        if not self.path.exists():
            return set()
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):  # a row cut short by a kill: drop it
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(cut)
                f.flush()
                os.fsync(f.fileno())
            data = data[:cut]
        lines = data.decode("utf-8").splitlines()
        if not lines:
            self.path.unlink()
            return set()
        self.columns = next(csv.reader([lines[0]]))
        self.created = True
        done = set()
        for line in lines[1:]:
            head = line.split(",", 1)[0]
            done.add(int(head))
        return done

    def write(self, rows: list[dict]):
        if self.columns is None:
            self.columns = columns_of(rows)
        if not self.created:
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerow(self.columns)
            _atomic_write_text(self.path, buf.getvalue())
            self.created = True
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for r in rows:
            w.writerow([_cell(r.get(c, "")) for c in self.columns])
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(buf.getvalue())
            f.flush()
            os.fsync(f.fileno())

    def finish(self):
        pass


class ParquetStore:
    """Part files (one per chunk, atomically renamed) in ``OUT.parts/``, merged into OUT at the end."""

    def __init__(self, path: Path):
        self.path = path
        self.parts = path.with_name(path.name + ".parts")
        self.columns = None

    def done(self) -> set[int]:
        import pyarrow.parquet as pq

        if not self.parts.exists():
            if self.path.exists():
                return set(int(x) for x in pq.read_table(self.path, columns=["setup"]).column("setup").to_pylist())
            return set()
        done = set()
        for f in sorted(self.parts.glob("part-*.parquet")):
            t = pq.read_table(f)
            if self.columns is None:
                self.columns = t.column_names
            done.update(int(x) for x in t.column("setup").to_pylist())
        for f in self.parts.glob("*.tmp"):
            f.unlink()
        return done

    def write(self, rows: list[dict]):
        import pandas as pd

        if self.columns is None:
            self.columns = columns_of(rows)
        self.parts.mkdir(exist_ok=True)
        df = pd.DataFrame([{c: r.get(c) for c in self.columns} for r in rows], columns=self.columns)
        df = _typed(df)
        name = f"part-{int(df['setup'].min()):010d}-{len(df)}.parquet"
        tmp = self.parts / (name + ".tmp")
        df.to_parquet(tmp, index=False)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, self.parts / name)
        _fsync_dir(self.parts)

    def finish(self):
        import pandas as pd

        if not self.parts.exists():
            return
        files = sorted(self.parts.glob("part-*.parquet"))
        df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True) if files else pd.DataFrame()
        if len(df):
            df = df.sort_values("setup", kind="stable").reset_index(drop=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        df.to_parquet(tmp, index=False)
        os.replace(tmp, self.path)
        _fsync_dir(self.path.parent)
        for f in self.parts.iterdir():
            f.unlink()
        self.parts.rmdir()


def _typed(df):
    """Columns as numbers where they are numbers (``error`` and other text stay strings)."""
    import pandas as pd

    for c in df.columns:
        if c == "error":
            df[c] = df[c].fillna("").astype(str)
        elif df[c].dtype == object:
            conv = pd.to_numeric(df[c], errors="coerce")
            if conv.notna().sum() == df[c].notna().sum():
                df[c] = conv
    return df


def columns_of(rows: list[dict]) -> list[str]:
    cols = []
    for r in rows:
        for c in r:
            if c not in cols:
                cols.append(c)
    if "error" in cols:
        cols.remove("error")
        cols.append("error")
    return cols


def store_for(path) -> CSVStore | ParquetStore:
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".csv":
        return CSVStore(path)
    if ext in (".parquet", ".pq"):
        return ParquetStore(path)
    raise InputError(path, None, f"unknown output type {path.suffix!r} (expected .csv or .parquet)")


def read_table(path):
    """The sweep's table (pandas), rows in setup order."""
    import pandas as pd

    path = Path(path)
    store = store_for(path)
    if isinstance(store, CSVStore):
        df = pd.read_csv(path, keep_default_na=False, na_values=["nan", "NaN"])
    elif store.parts.exists():
        files = sorted(store.parts.glob("part-*.parquet"))
        df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    else:
        df = pd.read_parquet(path)
    df = _typed(df)
    return df.sort_values("setup", kind="stable").reset_index(drop=True)


# ----------------------------------------------------------------------------- the sweep

@dataclass
class Sweep:
    """A sweep's definition: what ``OUT.sweep.json`` holds, compared on restart."""

    vehicle: str
    target: str
    params: list = field(default_factory=list)  #: the --param texts
    samples: int | None = None
    method: str = "random"
    seed: int = 0
    options: dict = field(default_factory=dict)

    def to_json(self):
        return json.dumps(asdict(self), indent=1, sort_keys=True)


def check_meta(out: Path, sweep: Sweep, overwrite=False):
    """Create or compare ``OUT.sweep.json``; with ``overwrite`` start afresh."""
    meta = out.with_name(out.name + ".sweep.json")
    store = store_for(out)
    if overwrite:
        for p in (out, meta):
            if p.exists():
                p.unlink()
        if isinstance(store, ParquetStore) and store.parts.exists():
            for f in store.parts.iterdir():
                f.unlink()
            store.parts.rmdir()
    if meta.exists():
        old = json.loads(meta.read_text(encoding="utf-8"))
        if old != json.loads(sweep.to_json()):
            diff = sorted(k for k in set(old) | set(asdict(sweep)) if old.get(k) != json.loads(sweep.to_json()).get(k))
            raise InputError(out, diff[0] if diff else None,
                             "holds a different sweep (restart with the same command, or give --overwrite)")
    else:
        has_rows = out.exists() or (isinstance(store, ParquetStore) and store.parts.exists())
        if has_rows:
            raise InputError(out, None, "exists and is not a sweep output of this command (give --overwrite)")
        out.parent.mkdir(parents=True, exist_ok=True)
        _atomic_write_text(meta, sweep.to_json())


def chunks(pending, size):
    for i in range(0, len(pending), size):
        yield pending[i:i + size]


def run_sweep(vehicle, target: Target, keys, table, out, *, chunk=None, progress=None, runner=None,
              threads=None, on_chunk=None) -> dict:
    """Evaluate the setups of ``table`` not yet in ``out`` and append their rows.

    ``runner``: None (this process) or a :class:`qsslap.distributed.DaskRunner`.
    ``on_chunk(rows)`` is called after each chunk is written (tests use it).
    Returns counts: ``total``, ``skipped`` (already there), ``done`` (this run).
    """
    from .solver.batch import ParamsBuilder

    out = Path(out)
    store = store_for(out)
    done = store.done()
    n = len(table)
    if any(i >= n or i < 0 for i in done):
        raise InputError(out, "setup", "holds setups this sweep does not have")
    pending = np.array([i for i in range(n) if i not in done], dtype=np.int64)
    size = chunk or (256 if target.batched else 16)
    if size < 1:
        raise InputError("--chunk", "chunk", f"must be >= 1, got {size}")
    if store.columns is None:
        store.columns = table_columns(vehicle, target, keys)
    bar = _progress(n, len(done), progress)
    count = 0
    delay = float(os.environ.get("QSSLAP_SWEEP_DELAY_S", "0") or 0)  # debugging/tests: pause after each chunk
    try:
        if runner is None:
            builder = ParamsBuilder(vehicle) if target.batched else None
            for idx in chunks(pending, size):
                rows = evaluate_chunk(vehicle, target, keys, idx, table[idx], threads=threads, builder=builder)
                store.write(rows)
                count += len(rows)
                bar.update(len(rows))
                if on_chunk:
                    on_chunk(rows)
                if delay:
                    time.sleep(delay)
        else:
            gen = runner.map_chunks(vehicle, target, keys, table, list(chunks(pending, size)))
            try:
                for rows in gen:
                    store.write(rows)
                    count += len(rows)
                    bar.update(len(rows))
                    if on_chunk:
                        on_chunk(rows)
            finally:
                gen.close()  # cancels what is still running
        store.finish()
    finally:
        bar.close()
    return {"total": n, "skipped": len(done), "done": count}


def table_columns(vehicle, target, keys) -> list[str]:
    """The table's columns: setup, parameters, time, points, the KPIs of the baseline run, error."""
    probe = evaluate_chunk(vehicle, target, [], [0], np.empty((1, 0)))[0]
    cols = ["setup", *keys, target.time_key]
    if "points" in probe:
        cols.append("points")
    cols += [c for c in probe if c not in cols and c != "error"]
    return cols + ["error"]


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total, initial, progress):
    show = sys.stderr.isatty() if progress is None else bool(progress)
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is optional
        return _NoBar()
    return tqdm(total=total, initial=initial, disable=not show, unit="setup", dynamic_ncols=True, file=sys.stderr)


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
                raise InputError("--param", key, exc.problem) from None
