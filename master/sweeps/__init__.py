"""Setup sweeps: parameter grids and samples, one row per setup, written as it goes, resumable.

What users call is here: :func:`sweep` (also ``qsslap.sweep``, the whole ``qsslap sweep``
command), what it returns (:class:`SweepCounts`), :func:`read_table` (an output as a DataFrame),
and the parts of a sweep for those who build their own: :func:`parse_param` (a spec text to a
:class:`ParamSpec`), :func:`setup_table` (specs to the table of setups), :class:`Target` (what a
setup runs on), :func:`run_sweep` (the resumable loop over a table) and :class:`DaskRunner` (the
same loop on a Dask cluster); the errors they raise beside them (:class:`ParamError`,
:class:`SweepOutputError`).

The modules:

* `qsslap.sweeps.spec`: parameter specs (``KEY=START:STOP:STEP``, ``KEY=a,b,c``, ``KEY=LOW:HIGH``)
  and the setup table;
* `qsslap.sweeps.store`: the resumable outputs (``.csv``, ``.parquet``) and the sweep's
  definition beside them (``OUT.sweep.json``);
* `qsslap.sweeps.evaluate`: what a setup runs on and the rows of a chunk;
* `qsslap.sweeps.run`: the resumable loop and the whole sweep;
* `qsslap.sweeps.dask`: the same loop on a Dask cluster (dask is imported on use);
* `qsslap.sweeps.plots`: a sweep's figures and best setup (``qsslap sweep-plot``);
* `qsslap.sweeps.sensitivity`: derivatives of event times and points at the baseline
  (``qsslap sensitivity``).

Examples
--------
>>> import qsslap
>>> counts = qsslap.sweep("vehicles/rs8.toml", "skidpad", ["mass_kg=230:270:10"], "out.csv")
>>> counts.total
5
>>> qsslap.sweeps.read_table("out.csv")["lap_time_s"].size
5
"""

from .dask import DaskRunner
from .evaluate import Target
from .run import SweepCounts, run_sweep, sweep
from .spec import ParamError, ParamSpec, parse_param, setup_table
from .store import SweepOutputError, read_table

__all__ = ["DaskRunner", "ParamError", "ParamSpec", "SweepCounts", "SweepOutputError", "Target", "parse_param",
           "read_table", "run_sweep", "setup_table", "sweep"]
