"""Resumable sweep outputs and the sweep's definition beside them.

Outputs (by extension): ``.csv`` is append-only, every chunk of rows written, flushed and
fsync'd before the next is computed (a row cut short by a kill is dropped on restart);
``.parquet`` writes one part file per chunk into ``OUT.parts/`` (created exclusively, atomically
renamed) and merges them into ``OUT`` at the end.  Beside it, ``OUT.sweep.json`` holds the sweep's
definition (:class:`Sweep`): a restart with a different one is refused.  Every file goes through the one
writer (:mod:`qsslap.io.outputs`: ``atomic_write``, ``open_append``, ``open_rw``, ``truncate``).
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import InputError

from ..io.outputs import (
    WriteError,
    atomic_write,
    is_temporary,
    make_dir,
    open_append,
    open_rw,
    remove_stale,
    truncate,
    write_text,
)


def atomic_write_text(path: Path, text: str, what: str = "the sweep output", *, replace=True):
    """``text`` written to ``path`` through :func:`qsslap.io.outputs.atomic_write` (a temporary name,
    fsync, rename; nothing half-written, the temporary removed on any error, which names ``path``);
    ``replace=False``: a file already there is refused."""
    write_text(path, text, what, replace=replace)


class StoppedError(InputError):
    """Rows could not be written (a full disk): every complete row is kept; resuming continues."""


def _broken(path, problem):
    return SweepOutputError(path, None, f"{problem}; not a sweep table this sweep can resume")


def _cell(x):
    # the csv writer writes a float as str(x), which is repr(x) (round-trips exactly), and anything else as str(x)
    if isinstance(x, (bool, np.bool_)):
        return int(x)
    return "None" if x is None else x


class CSVStore:
    """Append-only CSV: header at creation, then whole rows, each chunk fsync'd."""

    def __init__(self, path: Path):
        self.path = path
        self.columns = None
        self.created = False
        self.retry = set()  #: setups whose row holds an environment error: run again

    def done(self) -> set[int]:
        if not self.path.exists():
            return set()
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):  # a row cut short by a kill: drop it
            cut = data.rfind(b"\n") + 1
            truncate(self.path, cut, "the sweep table")
            data = data[:cut]
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = data[:exc.start].count(b"\n") + 1
            raise _broken(self.path, f"line {line} is not UTF-8 text (byte {exc.start})") from None
        lines = text.split("\n")[:-1] if text else []
        if not lines:
            self.path.unlink()
            return set()
        header = next(csv.reader([lines[0]]))
        if not header or header[0] != "setup" or len(set(header)) != len(header):
            raise _broken(self.path, "line 1 is not the header of a sweep table (setup,...)")
        self.columns = header
        self.created = True
        done = set()
        for n, row in enumerate(csv.reader(lines[1:]), start=2):
            if not row:
                raise _broken(self.path, f"line {n} is blank")
            if len(row) != len(header):
                raise _broken(self.path, f"line {n} has {len(row)} fields, the header {len(header)}")
            try:
                i = int(row[0])
            except ValueError:
                raise _broken(self.path, f"line {n}: setup {row[0]!r} is not a whole number") from None
            _add(done, self.retry, i, self.retry_row(header, row), self.path, f"line {n}: ")
        return done - self.retry

    def retry_row(self, header, row) -> bool:
        """A row whose error is an environment error (:data:`ENVIRONMENT`): run again on resume."""
        if "error" not in header:
            return False
        return row[header.index("error")].startswith(ENVIRONMENT)

    def write(self, rows: list[dict]):
        if self.columns is None:
            self.columns = columns_of(rows)
        if not self.created:
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerow(self.columns)
            atomic_write_text(self.path, buf.getvalue(), "the sweep table's header", replace=False)
            self.created = True
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for r in rows:
            w.writerow([_cell(r.get(c, "")) for c in self.columns])
        size = self.path.stat().st_size
        f = open_append(self.path, "the sweep table")  # before the try: a refusal (a link) is not a full disk
        try:
            with f:
                _write(f, buf.getvalue().encode("utf-8"))
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:  # a full disk: cut back to the last complete row, say where it stopped
            try:
                truncate(self.path, size, "the sweep table")
            except InputError:  # a partial last row is dropped on resume all the same
                pass
            raise StoppedError(self.path, None, f"cannot write rows ({exc.strerror or exc}); every complete row "
                                                f"is kept, stopped before setup {rows[0].get('setup')} (run the "
                                                f"same sweep again to resume)") from None

    def finish(self):
        pass


class ParquetStore:
    """Part files (one per chunk, atomically renamed) in ``OUT.parts/``, merged into OUT at the end."""

    def __init__(self, path: Path):
        self.path = path
        self.parts = path.with_name(path.name + ".parts")
        self.columns = None
        self.retry = set()  #: setups whose row holds an environment error: run again

    def done(self) -> set[int]:
        if not self.parts.exists():
            if self.path.exists():
                t = _read_parquet(self.path)
                self.columns = t.column_names
                return self._setups(self.path, t) - self.retry
            return set()
        if not self.parts.is_dir():
            raise _broken(self.parts, "is not a folder of part files")
        remove_stale(self.parts, every=True)  # the writer's temporaries of a killed run
        done = set()
        for f in sorted(self.parts.iterdir()):
            if is_temporary(f.name):  # a live process's (the lock keeps other sweeps out): not a part
                continue
            if not (f.name.startswith("part-") and f.name.endswith(".parquet")):
                raise _broken(f, "is not a part file of a sweep (part-*.parquet)")
            t = _read_parquet(f, columns=("setup", "error"))  # a part's other columns are not read here
            names = _column_names(f)
            if self.columns is None:
                self.columns = names
            elif names != self.columns:
                raise _broken(f, "columns differ from the other part files'")
            self._setups(f, t, done)
        return done - self.retry

    def _setups(self, f, t, done=None) -> set:
        done = set() if done is None else done
        if "setup" not in t.column_names:
            raise _broken(f, "has no setup column")
        setups = t.column("setup").to_pylist()
        if any(not isinstance(x, int) for x in setups):
            raise _broken(f, "setup column is not whole numbers")
        errors = t.column("error").to_pylist() if "error" in t.column_names else [None] * len(setups)
        for i, e in zip(setups, errors):
            _add(done, self.retry, i, isinstance(e, str) and e.startswith(ENVIRONMENT), f, "")
        return done

    def write(self, rows: list[dict]):
        import pandas as pd

        if self.columns is None:
            self.columns = columns_of(rows)
        self.parts.mkdir(exist_ok=True)
        df = pd.DataFrame([{c: r.get(c) for c in self.columns} for r in rows], columns=self.columns)
        df = _typed(df)
        name = f"part-{int(df['setup'].min()):010d}-{len(df)}.parquet"
        if self.retry & set(df["setup"].tolist()):  # retried setups: a part file of another name
            name = f"part-{int(df['setup'].min()):010d}-{len(df)}.r{time.time_ns()}.parquet"
        try:  # created exclusively: a part file is never replaced
            atomic_write(self.parts / name, lambda f: df.to_parquet(f, index=False), "the part file", replace=False)
        except WriteError as exc:
            raise StoppedError(self.parts, None, f"cannot write rows ({exc.reason}); every complete "
                                                 f"part is kept, stopped before setup {rows[0].get('setup')} (run "
                                                 f"the same sweep again to resume)") from None

    def finish(self):
        """Merge the part files into OUT, in setup order, one setup once (:func:`_latest`), a window of
        :data:`MERGE_WINDOW` setups at a time: memory stays bounded however many setups the sweep has
        (each window a row group of OUT; a part is read once per window its setups reach)."""
        if not self.parts.exists():
            return
        import pandas as pd

        files = sorted(self.parts.glob("part-*.parquet"))
        try:
            if files:
                atomic_write(self.path, lambda f: _merge_parts(files, f), "the sweep table")
            else:
                atomic_write(self.path, lambda f: pd.DataFrame().to_parquet(f, index=False), "the sweep table")
        except WriteError as exc:
            raise StoppedError(self.path, None, f"cannot merge the part files ({exc.reason}); they are "
                                                f"kept in {self.parts} (run the same sweep again)") from None
        for f in self.parts.iterdir():
            f.unlink()
        self.parts.rmdir()


def _read_parquet(path, columns=None):
    """The Parquet file ``path`` as a pyarrow Table (``columns``: only those of them it has), or the
    "not a readable Parquet file" refusal naming it."""
    import pyarrow.parquet as pq

    try:
        if columns is not None:
            names = pq.read_schema(path).names
            return pq.read_table(path, columns=[c for c in columns if c in names])
        return pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - ArrowInvalid, OSError, ...: the file is not Parquet
        raise _broken(path, f"is not a readable Parquet file ({' '.join(str(exc).split())[:120]})") from None


def _column_names(path) -> list:
    import pyarrow.parquet as pq

    try:
        return pq.read_schema(path).names
    except Exception as exc:  # noqa: BLE001 - as _read_parquet
        raise _broken(path, f"is not a readable Parquet file ({' '.join(str(exc).split())[:120]})") from None


#: setups per window of the merge of a Parquet sweep's part files (:meth:`ParquetStore.finish`): about
#: 50 MB of rows in memory at a time
MERGE_WINDOW = 65_536


def _merged_schema(files):
    """One schema for the part files' columns (the same names, checked by ``done``): a column whose
    types differ between parts (whole numbers in one, floats or nulls in another) becomes float64,
    or text where it is not numbers in every part, as ``pandas.concat`` made them."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schemas = [pq.read_schema(f) for f in files]
    fields = []
    for name in schemas[0].names:
        types = {s.field(name).type for s in schemas} - {pa.null()}
        if len(types) == 1:
            t = types.pop()
        elif not types:
            t = pa.null()
        elif all(pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_boolean(t) for t in types):
            t = pa.float64()
        else:
            t = pa.string()
        fields.append(pa.field(name, t))
    return pa.schema(fields)


def _merge_parts(files, f):
    """Write the rows of the part files ``files`` to the open binary file ``f`` as one Parquet table,
    in setup order, a setup once (its latest row that is not an environment error: :func:`_latest`),
    :data:`MERGE_WINDOW` setups at a time."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    spans = []
    for path in files:
        setups = _read_parquet(path, columns=("setup",)).column("setup")
        if len(setups):
            spans.append((pc.min(setups).as_py(), pc.max(setups).as_py(), path))
    schema = _merged_schema(files)
    writer = pq.ParquetWriter(f, schema)
    try:
        top = max((hi for _, hi, _ in spans), default=-1)
        for lo in range(0, top + 1, MERGE_WINDOW):
            hi = lo + MERGE_WINDOW
            pieces = []
            for first, last, path in spans:
                if last < lo or first >= hi:
                    continue
                t = _read_parquet(path)
                s = t.column("setup")
                pieces.append(t.filter(pc.and_(pc.greater_equal(s, lo), pc.less(s, hi))).to_pandas())
            if pieces:
                df = _latest(pd.concat(pieces, ignore_index=True))
                writer.write_table(pa.Table.from_pandas(df, schema=schema, preserve_index=False, safe=False))
        if not spans:  # parts without rows: an empty table of the parts' columns
            writer.write_table(schema.empty_table())
    finally:
        writer.close()


def _add(done: set, retry: set, i: int, env: bool, path, where: str):
    """Count a row of setup ``i``: done; ``retry`` holds the setups with only environment-error rows;
    two rows of a setup that are not environment errors are refused (naming ``path``, ``where``)."""
    if env:
        if i not in done:
            retry.add(i)
            done.add(i)
        return
    if i in done and i not in retry:
        raise _broken(path, f"{where}setup {i} is there twice (were two sweeps writing it?)")
    retry.discard(i)
    done.add(i)


def _latest(df):
    """Rows in setup order, one per setup: a retried setup's row that is not an environment error."""
    if "setup" not in df.columns:
        return df
    df = df.reset_index(drop=True)
    if "error" in df.columns:
        env = df["error"].astype(str).str.startswith(ENVIRONMENT)
        df = df.assign(_ok=~env).sort_values(["setup", "_ok"], kind="stable").drop(columns="_ok")
    df = df[~df["setup"].duplicated(keep="last")]
    return df.sort_values("setup", kind="stable").reset_index(drop=True)


def _write(f, data: bytes):
    """Write all of ``data`` to the binary file ``f`` (the one place chunks reach the disk; tests
    inject a full disk here)."""
    f.write(data)


#: the start of a row's ``error`` text when the failure is of the environment (a missing
#: competition or FMU file), not of the setup: such rows are run again on resume
ENVIRONMENT = "environment: "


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
    """A sweep's output table, rows in setup order.

    Reads a complete or a partial output (a ``.parquet`` sweep that is still running or was
    interrupted: its part files in ``OUT.parts/``); a setup run again (an environment error
    retried) appears once, with its latest row.

    Parameters
    ----------
    path : str or os.PathLike
        The output, ``.csv`` or ``.parquet``.

    Returns
    -------
    pandas.DataFrame
        One row per setup: ``setup``, the swept parameters (columns named by their keys), the time
        (``lap_time_s`` or ``time_s``), the points where a competition was given, the KPIs,
        ``warnings`` and ``error`` (docs/sweeps.md, "The table").

    Raises
    ------
    qsslap.InputError
        An unknown file type.
    """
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
    return _latest(df)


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
    """An output that holds another sweep (or rows of no sweep), or a broken one: refused, never appended to.

    Parameters
    ----------
    out : str or os.PathLike
        The output (or its ``OUT.sweep.json``).
    field : str or None
        What in it is wrong.
    problem : str
        What is wrong; the message adds that ``overwrite=True`` starts afresh.
    """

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
        old = read_meta(meta)
        new = json.loads(sweep.to_json())
        if old != new:
            diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise SweepOutputError(out, diff[0] if diff else None,
                                   "holds a different sweep (run the same sweep again to resume it)")
    else:
        has_rows = out.exists() or (isinstance(store, ParquetStore) and store.parts.exists())
        if has_rows:
            raise SweepOutputError(out, None, "exists and is not the output of a sweep")
        make_dir(out.parent)
        atomic_write_text(meta, sweep.to_json(), "the sweep definition", replace=False)


def read_meta(meta: Path) -> dict:
    """The sweep definition of ``OUT.sweep.json``, or :class:`SweepOutputError` naming what is wrong."""
    import stat

    try:
        if not stat.S_ISREG(os.stat(meta).st_mode):
            raise SweepOutputError(meta, None, "is not a regular file")
        data = meta.read_bytes()
    except OSError as exc:
        raise InputError(meta, None, f"cannot read ({exc.strerror})") from None
    if not data.strip():
        raise SweepOutputError(meta, None, "is empty (not a sweep definition)")
    try:
        doc = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise SweepOutputError(meta, None, "is not UTF-8 text (not a sweep definition)") from None
    except json.JSONDecodeError as exc:
        raise SweepOutputError(meta, None, f"is not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        raise SweepOutputError(meta, None, f"holds a JSON {type(doc).__name__}, not a sweep definition (an object)")
    return doc


# ----------------------------------------------------------------------------- the lock

def lock_path(out) -> Path:
    """``OUT.lock``: held (``fcntl.flock``) by the one sweep writing ``OUT``."""
    out = Path(out)
    return out.with_name(out.name + ".lock")


class OutputLock:
    """An exclusive ``fcntl.flock`` on ``OUT.lock`` for the whole sweep; a second sweep on the same
    output is refused naming the holder (its pid and host are written inside).  The kernel
    drops the lock when its process ends, kill -9 included, so no stale lock can block a resume;
    the file is removed on a normal end."""

    def __init__(self, out):
        self.out = Path(out)
        self.path = lock_path(out)
        self.fd = None

    def __enter__(self):
        import fcntl
        import socket

        for _ in range(10):  # the file may be removed by its holder between open and flock
            try:
                self.out.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise InputError(self.path, None, f"cannot make the lock file ({exc.strerror})") from None
            fd = open_rw(self.path, "the lock file")  # no link followed, nothing but a regular file
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.read(fd, 200).decode("utf-8", "replace").strip() or "another process"
                os.close(fd)
                raise InputError(self.out, None, f"another sweep is writing this output ({holder}; lock "
                                                 f"{self.path.name}); wait for it or give another output") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        else:  # pragma: no cover
            raise InputError(self.path, None, "cannot take the lock (it keeps being replaced)")
        self.fd = fd
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode())
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            try:
                os.unlink(self.path)
            except OSError:
                pass
            os.close(self.fd)  # releases the flock
            self.fd = None
        return False
