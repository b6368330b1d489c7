"""Resumable sweep outputs and the sweep's definition beside them.

Outputs (by extension): ``.csv`` is append-only, every chunk of rows written, flushed and
fsync'd before the next is computed (a row cut short by a kill is dropped on restart);
``.parquet`` writes one part file per chunk into ``OUT.parts/`` (atomically renamed) and merges
them into ``OUT`` at the end.  Beside it, ``OUT.sweep.json`` holds the sweep's definition
(:class:`Sweep`): a restart with a different one is refused.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import InputError


def _fsync_dir(path: Path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str):
    """Write ``text`` to a temporary name, fsync, rename over ``path`` (nothing half-written)."""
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
            atomic_write_text(self.path, buf.getvalue())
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


@dataclass
class Sweep:
    """A sweep's definition: what ``OUT.sweep.json`` holds, compared on restart."""

    vehicle: str
    target: str
    params: list = field(default_factory=list)  #: the parameter spec texts
    samples: int | None = None
    method: str = "random"
    seed: int = 0
    options: dict = field(default_factory=dict)

    def to_json(self):
        return json.dumps(asdict(self), indent=1, sort_keys=True)


class SweepOutputError(InputError):
    """An output that holds another sweep (or rows of no sweep); ``remedy``: the argument that starts afresh."""

    remedy = "overwrite"

    def __init__(self, out, field, problem):
        self.short_problem = problem
        super().__init__(out, field, f"{problem} (overwrite=True starts afresh)")


def meta_path(out) -> Path:
    """``OUT.sweep.json``, the definition beside an output."""
    out = Path(out)
    return out.with_name(out.name + ".sweep.json")


def check_meta(out: Path, sweep: Sweep, overwrite=False):
    """Create or compare ``OUT.sweep.json``; with ``overwrite`` start afresh."""
    out = Path(out)
    meta = meta_path(out)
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
        new = json.loads(sweep.to_json())
        if old != new:
            diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise SweepOutputError(out, diff[0] if diff else None,
                                   "holds a different sweep (run the same sweep again to resume it)")
    else:
        has_rows = out.exists() or (isinstance(store, ParquetStore) and store.parts.exists())
        if has_rows:
            raise SweepOutputError(out, None, "exists and is not the output of a sweep")
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(meta, sweep.to_json())
