"""qsslap: quasi-steady-state lap-time simulation of Formula SAE / Formula Student cars.

    >>> import qsslap
    >>> car = qsslap.load_vehicle("vehicles/rs8.toml")
    >>> track = qsslap.load_track("tracks/endurance.csv")
    >>> result = qsslap.simulate(car, track)
    >>> result.lap_time, result.kpis["v_avg_mps"], result.channels.columns
"""

from qsslap_vehicle._version import __version__
from qsslap_vehicle.errors import ArgumentError, InputError
from qsslap_vehicle.vehicle import Vehicle, load_vehicle

from .io.importers import import_track
from .io.track_files import load_track, write_track_csv
from .model.track import Mesh, Segment, Track
from .simulation.events import run_all, run_event
from .simulation.results import Result
from .simulation.simulate import simulate
from .sweeps import sweep

__all__ = ["__version__", "ArgumentError", "InputError", "Mesh", "Result", "Segment", "Track", "Vehicle",
           "import_track", "load_track", "load_vehicle", "run_all", "run_event", "simulate", "sweep",
           "write_track_csv"]
