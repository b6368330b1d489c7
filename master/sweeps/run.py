"""Running a sweep: the resumable loop (:func:`run_sweep`) and the whole sweep (:func:`sweep`); what each setup
runs on and the rows of a chunk are :mod:`.evaluate`'s."""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import ArgumentError, ArgumentTypeError, InputError

from .evaluate import Target, _batch, _batch_job, _competition, chunk_rows, evaluate_chunk
from .spec import check_key, check_ranges, check_size, count_setups, parse_param, setup_table
from .store import OutputLock, Sweep, check_meta, store_for

#: tests and debugging: after this many rows are written (and fsync'd) by this run, print
#: :data:`PAUSED` and block until a signal arrives (a test synchronises on it, then signals)
PAUSE_ENV = "QSSLAP_SWEEP_PAUSE_AFTER"
PAUSED = "qsslap: sweep paused"


#: the output table's layout; 2: the ``warnings`` column.  An output written by an older
#: version holds another sweep definition: resuming it is refused (``overwrite`` starts afresh)
TABLE_VERSION = 2


def chunks(pending, size):
    for i in range(0, len(pending), size):
        yield pending[i:i + size]


def _pause_after():
    text = os.environ.get(PAUSE_ENV, "").strip()
    if not text:
        return None
    try:
        n = int(text)
    except ValueError:
        raise InputError(PAUSE_ENV, None, f"must be a whole number of rows, got {text!r}") from None
    return n if n >= 1 else None


def _pause(count):
    """The synchronisation point of :data:`PAUSE_ENV`: say so on stderr, then wait for a signal."""
    print(f"{PAUSED} after {count} rows ({PAUSE_ENV})", file=sys.stderr, flush=True)
    while True:  # SIGINT raises KeyboardInterrupt here; SIGKILL/SIGTERM end the process
        time.sleep(3600)


#: most local Dask workers per CPU this process may use: each worker is a Python process of its own
#: (an interpreter with numpy, numba and the solver loaded) and beyond the cores they only take
#: turns; 4 per core leaves room for workers that wait on files.  ``workers=1000000`` hung, starting
#: processes.
WORKERS_PER_CPU = 4


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def max_workers() -> int:
    """The most local Dask workers a sweep starts: :data:`WORKERS_PER_CPU` x :func:`usable_cpus`."""
    return WORKERS_PER_CPU * usable_cpus()


def max_threads() -> int:
    """The most numba threads of the batched solver: numba's own limit (``NUMBA_NUM_THREADS``, by
    default the CPUs), as numba cannot start more."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def _check_count(argument, value, most, reason):
    """``value`` (None: not given) a whole number from 1 to ``most``, else :class:`ArgumentError`."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ArgumentTypeError(argument, f"must be a whole number >= 1, got {type(value).__name__} {value!r}")
    if value < 1:
        raise ArgumentError(argument, f"must be a whole number >= 1, got {value}")
    if value > most:
        raise ArgumentError(argument, f"{value:,} is more than the limit of {most} ({reason})")


def _check_chunk(chunk):
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1):
        raise ArgumentError("chunk", f"must be a whole number >= 1, got {chunk!r}")


def run_sweep(vehicle, target: Target, keys, table, out, *, chunk=None, progress=None, runner=None,
              threads=None, on_chunk=None, announce=False) -> dict:
    """Evaluate the setups of ``table`` not yet in ``out`` and append their rows: the resumable loop.

    The part of :func:`sweep` after its checks, for a table of one's own (:func:`setup_table`).
    Track targets on the native backend run on the batched solver, the others setup by setup.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The baseline car; each setup is ``vehicle.replace(changes)`` for its row.
    target : Target
        What each setup runs on.
    keys : list of str
        The table's columns: canonical keys (or ``KEY[i]``), in the vehicle file's units.
    table : numpy.ndarray
        The setups, one row each (setups x keys), as :func:`setup_table` returns it.
    out : str or os.PathLike
        The output table, ``.csv`` or ``.parquet``: its rows are kept and only the others run.
    chunk : int, optional
        Setups per write; default 256 on the batched solver, 16 otherwise.
    progress : bool, optional
        Show a progress bar on stderr (None: only on a terminal).
    runner : DaskRunner, optional
        Run the chunks on a Dask cluster (None: in this process).
    threads : int, optional
        Threads of the batched native solver.
    on_chunk : callable, optional
        Called with each chunk's rows (a list of dicts) after they are written.
    announce : bool, default False
        Print the count on stderr before the first chunk and, once the rate after the warm-up is
        measured, the time left at that rate (:class:`Pace`).

    Returns
    -------
    dict
        ``total`` (setups of the table), ``skipped`` (already in ``out``), ``done`` (run now).

    Raises
    ------
    qsslap.InputError
        ``out`` is broken, or holds setups the table does not have.
    """
    out = Path(out)
    store = store_for(out)
    done = store.done()
    n = len(table)
    if any(i >= n or i < 0 for i in done):
        raise InputError(out, "setup", "holds setups this sweep does not have")
    pending = np.array([i for i in range(n) if i not in done], dtype=np.int64)
    _check_chunk(chunk)
    size = chunk or (256 if target.batched else 16)
    if store.columns is None:
        store.columns = table_columns(vehicle, target, keys)
    if announce:  # no time yet: the first setups' time is mostly compiling or loading the solver
        print(f"qsslap: sweep: {n:,} setups, {len(done):,} already in {out.name}, {len(pending):,} to run",
              file=sys.stderr, flush=True)
    bar = _progress(n, len(done), progress)
    pace = Pace(len(pending))
    pause_after = _pause_after()
    count = 0

    def written(rows):
        nonlocal count
        store.write(rows)
        count += len(rows)
        bar.update(len(rows))
        said = pace.update(len(rows))
        if said and announce:
            print(f"qsslap: sweep: {said}", file=sys.stderr, flush=True)
        if on_chunk:
            on_chunk(rows)
        if pause_after is not None and count >= pause_after:
            _pause(count)

    try:
        if runner is None:
            if target.batched:
                _run_batched(vehicle, target, keys, table, chunks(pending, size), threads, written)
            else:
                for idx in chunks(pending, size):
                    written(evaluate_chunk(vehicle, target, keys, idx, table[idx], threads=threads))
        else:
            gen = runner.map_chunks(vehicle, target, keys, table, list(chunks(pending, size)))
            try:
                for rows in gen:
                    written(rows)
            finally:
                gen.close()  # cancels what is still running
        store.finish()
    finally:
        bar.close()
    return {"total": n, "skipped": len(done), "done": count}


def _run_batched(vehicle, target, keys, table, parts, threads, written):
    """The chunks ``parts`` (arrays of setup indices) on the batched solver, in order, each handed to
    ``written`` as its rows.  Each chunk is solved in a worker thread (the compiled loop runs without
    the GIL) while this thread writes the rows of the chunk before it and prepares the one after:
    the Python work of a chunk (records, KPI dicts, the CSV) no longer leaves a core idle.  At most
    one chunk is solved ahead of the rows written.  Where preparing a chunk fails (a setup the
    vehicle's checks refuse, an interrupt), the chunk solved before it is written first; where
    writing fails, the chunk being solved is finished (a fraction of a second) and dropped."""
    from concurrent.futures import ThreadPoolExecutor

    builder = _batch().ParamsBuilder(vehicle)
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="qsslap-sweep")
    ahead = None  # (indices, future of the solved BatchJob) of the chunk being solved

    def finish(item):
        idx, future = item
        written(chunk_rows(vehicle, target, keys, idx, table[idx], future.result().results()))

    try:
        for idx in parts:
            try:
                job = _batch_job(vehicle, target, keys, table[idx], threads, builder)
            except BaseException:  # the chunk solved already is written before the error goes up
                if ahead is not None:
                    finish(ahead)
                raise
            future = pool.submit(job.solve)
            if ahead is not None:
                finish(ahead)
            ahead = (idx, future)
        if ahead is not None:
            finish(ahead)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class Pace:
    """The time a sweep has left, from the rate measured after its warm-up, said once.

    The first chunk written is the warm-up (compiling or loading the solver, starting Dask
    workers, meshing): not a rate.  From then on, once at least ``min_rows`` setups and
    ``min_s`` seconds are measured, :meth:`update` returns the rate and the time left at it
    (``"1,234 setups/s after warm-up: about 3 min left"``) once, where that time is at least
    ``min_left_s`` (a sweep about to end is not worth an estimate); else None.  ``clock``: seconds.
    """

    def __init__(self, total, *, min_rows=1, min_s=2.0, min_left_s=10.0, clock=time.perf_counter):
        self.total, self.min_rows, self.min_s, self.min_left_s, self.clock = total, min_rows, min_s, min_left_s, clock
        self.done = 0
        self.start = None  #: (time, setups done) at the end of the warm-up
        self.said = False

    def update(self, rows):
        """``rows`` more setups written: the estimate to say now, or None."""
        now = self.clock()
        self.done += rows
        if self.start is None:
            self.start = (now, self.done)
            return None
        if self.said:
            return None
        elapsed, measured = now - self.start[0], self.done - self.start[1]
        if measured < self.min_rows or elapsed < self.min_s or elapsed <= 0.0:
            return None
        self.said = True
        rate = measured / elapsed
        left = (self.total - self.done) / rate
        if left < self.min_left_s:
            return None
        return f"{rate:,.0f} setups/s after warm-up: about {_duration(left)} left"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def table_columns(vehicle, target, keys) -> list[str]:
    """The table's columns: setup, parameters, time, points, the KPIs of the baseline run, error."""
    probe = evaluate_chunk(vehicle, target, [], [0], np.empty((1, 0)))[0]
    cols = ["setup", *keys, target.time_key]
    if "points" in probe:
        cols.append("points")
    cols += [c for c in probe if c not in cols and c not in ("warnings", "error")]
    return cols + ["warnings", "error"]


def _progress(total, initial, progress):
    from tqdm import tqdm

    show = sys.stderr.isatty() if progress is None else bool(progress)
    return tqdm(total=total, initial=initial, disable=not show, unit="setup", dynamic_ncols=True, file=sys.stderr)


# ----------------------------------------------------------------------------- the whole sweep

@dataclass(frozen=True)
class SweepCounts:
    """What :func:`sweep` did.

    Attributes
    ----------
    output : pathlib.Path
        The sweep's output table.
    total : int
        Setups of the sweep.
    skipped : int
        Setups the output held already (not run again).
    done : int
        Setups run by this call.
    elapsed_s : float
        Wall time of the sweep [s].
    """

    output: Path
    total: int
    skipped: int
    done: int
    elapsed_s: float

    @property
    def setups_per_s(self) -> float:
        """Setups run per second of wall time [1/s] (NaN where none ran)."""
        return self.done / self.elapsed_s if self.elapsed_s > 0 and self.done else math.nan


def _sha1(path):
    """Digest of a file's bytes: a restart over a changed vehicle or track file is refused."""
    if path is None:
        return None
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def default_fmu(backend, fmu):
    """The FMU a sweep or study names: ``fmu``, else ``dist/QSSVehicle.fmu`` on the FMU backend."""
    if backend != "fmu":
        return fmu
    return fmu or str(Path("dist") / "QSSVehicle.fmu")


_SCHEDULER = r"^(?:(?:tcp|tls|inproc|ucx|ws|wss)://)?\[?[\w.\-:]+\]?:\d{1,5}$"


def _check_scheduler(scheduler):
    """A Dask scheduler address (``tcp://HOST:PORT``), checked before anything runs."""
    import re

    if scheduler is None:
        return
    if not isinstance(scheduler, str) or not re.match(_SCHEDULER, scheduler):
        raise ArgumentError("scheduler", f"expected a scheduler address tcp://HOST:PORT, got {scheduler!r}")


def _path_arg(name, value, optional=False):
    if value is None and optional:
        return None
    if not isinstance(value, (str, os.PathLike)):
        raise ArgumentTypeError(name, f"expected a file path (str or Path), got {type(value).__name__}")
    return value


def sweep(vehicle, target, params, output, *, samples=None, method="random", seed=0, overwrite=False,
          track=None, start_speed_mps=None, competition=None, ds=None, compat=None, backend="native", fmu=None,
          staged_m=0.0, laps=None, start=None, kpis="full", chunk=None, threads=None, workers=None,
          scheduler=None, progress=None) -> SweepCounts:
    """Run a resumable sweep of setups of one vehicle file, one row per setup written to ``output``.

    This is the ``qsslap sweep`` command as a function, its flags as keyword arguments named as in
    the rest of the API. Every argument is checked, and every swept parameter's extreme values
    against the schema, before any setup runs; the count and the setups already in the output are
    printed on stderr, then, once measured after the warm-up, the rate and the time left at it. The
    output is locked for the whole sweep (``OUT.lock``), appended to chunk by chunk (each chunk
    fsync'd) and resumed by the same call (docs/sweeps.md).

    Parameters
    ----------
    vehicle : str or os.PathLike
        The baseline car: a vehicle file, qsslap TOML (``.toml``) or OptimumLap (``.OLVeh``).
    target : str or os.PathLike
        An FSAE event name (``"acceleration"``, ``"skidpad"``, ``"autocross"``, ``"endurance"``:
        each setup is a `qsslap.run_event` on the event's bundled track, or on ``track``) or a track
        file (``.csv`` or ``.OLTra``: each setup is a `qsslap.simulate` of it).
    params : list of str
        Parameter specs over the canonical vehicle keys, in the vehicle file's units:
        ``KEY=START:STOP:STEP`` (a grid, STOP included), ``KEY=a,b,c`` (these values) or
        ``KEY=LOW:HIGH`` (a range, sampled ``samples`` times); one element of an array key is
        ``KEY[i]`` (1-based). Grids and lists are crossed, the last varying fastest; the samples are
        crossed with the grid and vary fastest.
    output : str or os.PathLike
        The table: a ``.csv`` or ``.parquet`` file (its definition is written beside it, as
        ``OUT.sweep.json``). An output of the same sweep is resumed: only the setups it lacks run.
    samples : int, optional
        Number of samples of the ``LOW:HIGH`` ranges (required with a range; refused without one,
        as the whole grid would run).
    method : {"random", "lhs"}, default "random"
        How the ranges are sampled: uniform random, or a Latin hypercube (each of ``samples`` equal
        strata of every range holds one sample).
    seed : int, default 0
        Seed of the sampling (the same seed gives the same setups).
    overwrite : bool, default False
        Start afresh where ``output`` holds another sweep (or is broken); else that is refused.
    track : str or os.PathLike, optional
        The track file of an event target, instead of its bundled track (events only).
    start_speed_mps : float, optional
        Speed [m/s] at which each run of a track target starts (default: the track's natural start,
        standing on an open track, the periodic lap on a closed one); refused for an event target.
    competition : str or os.PathLike, optional
        A competition file (`qsslap.analysis.points.load_competition`): adds each setup's
        ``points`` (and ``efficiency_points`` for endurance) to its row (events only).
    ds : float, optional
        Mesh spacing [m] (default 0.5 m; 0.25 m with ``compat="optimumlap"``).
    compat : {None, "optimumlap"}, optional
        ``"optimumlap"`` reproduces OptimumLap 1.0.5's numerics (run setup by setup).
    backend : {"native", "fmu"}, default "native"
        The vehicle model: compiled native physics (track sweeps run on the batched solver), or the
        vehicle FMU (setup by setup).
    fmu : str or os.PathLike, optional
        The FMU of ``backend="fmu"`` (default ``dist/QSSVehicle.fmu``); checked before any setup runs.
    staged_m : float, default 0.0
        Acceleration event: the car starts this far [m] behind the start line and is timed from it
        (0.30 m is rule D.9's staging).
    laps : int, optional
        Endurance: number of laps (default: as many as make ~22 km).
    start : {None, "standing", "rolling"}, optional
        Overrides the event's start (a rolling start runs a closed track as its periodic lap).
    kpis : {"full", "time"}, default "full"
        ``"full"``: every KPI of each run in its row; ``"time"``: the lap time only (the fastest
        mode: track sweeps on the native backend).
    chunk : int, optional
        Setups per write (and per Dask task); default 256 on the batched solver, 16 otherwise.
    threads : int, optional
        Threads of the batched native solver (numba's; default: all it has).
    workers : int, optional
        Run on a local Dask cluster of this many worker processes (the ``dask`` extra); at most 4 per
        usable CPU. Not with ``scheduler``.
    scheduler : str, optional
        Run on a running Dask cluster at this address (``tcp://HOST:PORT``); not with ``workers``.
        Its workers run pickled work: use your own scheduler.
    progress : bool, optional
        Show a progress bar on stderr (None: only on a terminal).

    Returns
    -------
    SweepCounts
        The output, the number of setups (``total``), those already in the output (``skipped``),
        those run now (``done``) and the wall time [s].

    Raises
    ------
    qsslap.ArgumentError
        A bad argument, naming the parameter (``samples: ...``); ``ParamError`` for a bad spec.
    qsslap.InputError
        A bad vehicle, track, competition or FMU file, or an output that holds another sweep
        (`SweepOutputError`), is also an input, is locked by another sweep or is broken.

    Examples
    --------
    >>> import qsslap
    >>> counts = qsslap.sweep("vehicles/rs8.toml", "skidpad", ["mass_kg=230:270:10"], "sweep.csv")
    >>> counts.total, counts.done
    (5, 5)
    >>> qsslap.sweep("vehicles/rs8.toml", "skidpad", ["mass_kg=230:270:10"], "sweep.csv").skipped
    5
    """
    from qsslap_vehicle.vehicle import load_vehicle

    from ..io.track_files import load_track
    from ..simulation.events import EVENTS, default_track

    vehicle_path = _path_arg("vehicle", vehicle)
    if not isinstance(target, (str, os.PathLike)):
        raise ArgumentTypeError("target", f"expected an event name or a track file path, got {type(target).__name__}")
    target = str(target) if target in EVENTS else target
    track = _path_arg("track", track, optional=True)
    competition = _path_arg("competition", competition, optional=True)
    if isinstance(params, (str, bytes)):
        raise ArgumentTypeError("params", "expected a list of KEY=SPEC texts, got one text")
    params = list(params)
    _check_chunk(chunk)
    _check_count("workers", workers, max_workers(), f"{WORKERS_PER_CPU} per CPU of the {usable_cpus()} this "
                 "process may use: each worker is a process of its own")
    if threads is not None:
        _check_count("threads", threads, max_threads(), "numba's NUMBA_NUM_THREADS: it starts no more")
    if workers is not None and scheduler:
        raise ArgumentError("workers", "a local cluster cannot be combined with a scheduler (give one of the two)")
    _check_scheduler(scheduler)
    car = load_vehicle(vehicle_path)
    fmu = default_fmu(backend, fmu)
    if competition is not None and target in EVENTS:
        _competition(str(competition))  # a missing or bad competition file: refused before any setup
    if backend == "fmu" and fmu is not None:
        from ..fmu.description import check_fmu_file

        check_fmu_file(fmu)
    is_event = target in EVENTS
    if is_event:
        if start_speed_mps is not None:
            raise ArgumentError("start_speed_mps", "applies to a track, not an event (set the event's start instead)")
        track_obj = load_track(track) if track else default_track(target)
        tgt = Target(track=track_obj, event=target, competition=competition, kpis=kpis, ds=ds, compat=compat,
                     backend=backend, fmu=fmu, staged_m=staged_m, laps=laps, start=start)
    else:
        if track:
            raise ArgumentError("track", "applies only to an event target; the target is a track file")
        if competition:
            raise ArgumentError("competition", "points need an event target, not a track file")
        tgt = Target(track=load_track(target), start_speed_mps=start_speed_mps, kpis=kpis, ds=ds, compat=compat,
                     backend=backend, fmu=fmu)
        if start_speed_mps is not None:  # above the baseline's top speed: refused before any setup runs
            from ..simulation.simulate import check_speed, check_start_speed, make_backend

            check_start_speed(check_speed(start_speed_mps, "start_speed_mps"), make_backend(car, compat=compat), car)
    specs = [parse_param(p) for p in params]
    for s in specs:
        check_key(s.key, car)
    check_size(count_setups(specs, samples), len(specs), "samples" if samples else "params")
    keys, table = setup_table(specs, samples, method, seed)
    check_ranges(car, keys, table)
    out = Path(output)
    options = {"ds": ds, "compat": compat, "backend": backend, "fmu": fmu, "kpis": kpis,
               "start_speed": start_speed_mps, "staged": staged_m, "laps": laps, "start": start,
               "track": None if track is None else str(track),
               "competition": None if competition is None else str(competition),
               "table_version": TABLE_VERSION,
               "vehicle_sha1": _sha1(vehicle_path), "track_sha1": _sha1(track or (None if is_event else target))}
    where = target if is_event else str(Path(target).resolve())
    definition = Sweep(str(Path(vehicle_path).resolve()), where, params, samples, method, seed, options)
    from ..io.outputs import same_file

    if any(same_file(out, f) for f in (vehicle_path, track, None if is_event else target, competition, fmu)):
        raise InputError(out, None, "is also an input of this sweep (give another output)")
    if out.exists() and not out.is_file():
        raise InputError(out, None, "is not a regular file (a sweep output is a .csv or .parquet file)")
    with OutputLock(out):  # one sweep per output: a second one is refused naming the holder
        check_meta(out, definition, overwrite=overwrite)
        runner = None
        if workers is not None or scheduler:
            from .dask import DaskRunner

            runner = DaskRunner(workers=workers, scheduler=scheduler)
        t0 = time.perf_counter()
        try:
            counts = run_sweep(car, tgt, keys, table, out, chunk=chunk, progress=progress, runner=runner,
                               threads=threads, announce=True)
        finally:
            if runner is not None:
                runner.close()
    return SweepCounts(out, counts["total"], counts["skipped"], counts["done"], time.perf_counter() - t0)
