"""Setup sweeps: parameter grids and samples, one row per setup, written as it goes, resumable.

* :mod:`.spec`: parameter specs (``KEY=START:STOP:STEP``, ``KEY=a,b,c``, ``KEY=LOW:HIGH``) and
  the setup table;
* :mod:`.store`: the resumable outputs (``.csv``, ``.parquet``) and the sweep's definition
  beside them (``OUT.sweep.json``);
* :mod:`.evaluate`: what a setup runs on (:class:`Target`) and the rows of a chunk (:func:`evaluate_chunk`);
* :mod:`.run`: the resumable loop (:func:`run_sweep`) and the whole sweep (:func:`sweep`, also ``qsslap.sweep``);
* :mod:`.dask`: the same loop on a Dask cluster (:class:`DaskRunner`; dask is imported on use).

    >>> import qsslap
    >>> counts = qsslap.sweep("vehicles/rs8.toml", "skidpad", ["mass_kg=230:270:10"], "out.csv")
    >>> qsslap.sweeps.read_table("out.csv")
"""

from .dask import DaskRunner, work_chunk
from .evaluate import Target, add_points, evaluate_chunk, evaluate_setup
from .run import PAUSE_ENV, SweepCounts, run_sweep, sweep
from .spec import ParamError, ParamSpec, changes_for, check_key, check_ranges, parse_param, setup_table
from .store import CSVStore, ParquetStore, Sweep, SweepOutputError, check_meta, read_table, store_for

__all__ = ["CSVStore", "DaskRunner", "PAUSE_ENV", "ParamError", "ParamSpec", "ParquetStore", "Sweep", "SweepCounts",
           "SweepOutputError",
           "Target", "add_points", "changes_for", "check_key", "check_meta", "check_ranges", "evaluate_chunk",
           "evaluate_setup", "parse_param", "read_table", "run_sweep", "setup_table", "store_for", "sweep",
           "work_chunk"]

