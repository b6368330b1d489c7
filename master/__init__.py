"""qsslap: quasi-steady-state lap-time simulation of Formula SAE / Formula Student cars.

After SAE paper 2016-36-0164 (the OptimumLap method): a point-mass vehicle over a meshed track,
three passes (corner speed limits, forward acceleration, backward braking), for the FSAE events.
Everything is SI inside, and every name of a quantity carries its unit (``lap_time_s``,
``v_mps``, ``ay_mps2``, ``mass_kg``; vehicle keys in the vehicle file's units, e.g.
``engine.rev_limit_rpm``).

What is here, the package face:

* cars: `load_vehicle` (qsslap TOML or OptimumLap ``.OLVeh``) gives a `Vehicle`;
* tracks: `load_track` (qsslap CSV or OptimumLap ``.OLTra``), `import_track` (from data:
  centre lines, GPS traces, logged laps, cone maps), `write_track_csv`; a `Track` of `Segment`
  or stations, meshed into a `Mesh`;
* runs: `simulate` (one lap or run, a `Result`), `run_event` and `run_all` (the FSAE events,
  an `EventResult` each), `sweep` (setups over the vehicle keys, written as they go);
* errors: `InputError` (a bad file, naming the file, the field and what is wrong) and
  `ArgumentError` (a bad argument, naming the parameter).

Further modules: `qsslap.sweeps` (the parts of a sweep), `qsslap.sweeps.sensitivity` and
`qsslap.sweeps.plots`, `qsslap.analysis.compare` (the paper's tables), `qsslap.analysis.points`
(FSAE and FSG points), `qsslap.analysis.correlate` (the model fitted to a logged lap),
`qsslap.present.plots`, `qsslap.present.track_plots` and `qsslap.present.report` (figures and the
design-review report), `qsslap.io.importers` and `qsslap.io.vehicle_files` (track data and
vehicle files), `qsslap.fmu.build` (the vehicle FMU) and `qsslap.cosim` (the closed-loop
co-simulation).

Examples
--------
>>> import qsslap
>>> car = qsslap.load_vehicle("vehicles/rs8.toml")
>>> track = qsslap.load_track("tracks/endurance.csv")
>>> result = qsslap.simulate(car, track)
>>> result.lap_time, result.kpis["v_avg_mps"], result.channels.columns
>>> qsslap.run_event("endurance", car).kpis["time_s"]
"""

from qsslap_vehicle._version import __version__
from qsslap_vehicle.errors import ArgumentError, InputError

# The rest of the face is imported on first use (PEP 562): ``import qsslap`` (and the command line's start,
# which decides which solver a run uses before the physics is imported) stays light.


def __getattr__(name):
    if name == "Vehicle":
        from qsslap_vehicle.vehicle import Vehicle as value
    elif name == "load_vehicle":
        from qsslap_vehicle.vehicle import load_vehicle as value
    elif name == "import_track":
        from .io.importers import import_track as value
    elif name == "load_track":
        from .io.track_files import load_track as value
    elif name == "write_track_csv":
        from .io.track_files import write_track_csv as value
    elif name == "Mesh":
        from .model.track import Mesh as value
    elif name == "Segment":
        from .model.track import Segment as value
    elif name == "Track":
        from .model.track import Track as value
    elif name == "EventResult":
        from .simulation.events import EventResult as value
    elif name == "run_all":
        from .simulation.events import run_all as value
    elif name == "run_event":
        from .simulation.events import run_event as value
    elif name == "Result":
        from .simulation.results import Result as value
    elif name == "simulate":
        from .simulation.simulate import simulate as value
    elif name == "sweep":
        from .sweeps import sweep as value
    elif name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


#: the packages of the face, importable as attributes (``qsslap.sweeps.read_table`` after ``import qsslap``)
_SUBPACKAGES = ("model", "io", "solver", "fmu", "simulation", "analysis", "sweeps", "present", "cosim", "app", "cli")


def __dir__():
    return sorted(set(globals()) | set(__all__))


__all__ = ["__version__", "ArgumentError", "EventResult", "InputError", "Mesh", "Result", "Segment", "Track", "Vehicle",
           "import_track", "load_track", "load_vehicle", "run_all", "run_event", "simulate", "sweep",
           "write_track_csv"]
