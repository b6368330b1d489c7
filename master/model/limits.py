"""The limits qsslap enforces on its inputs, in one place, each with its reason.

Every limit is checked where the input enters the library, before any work starts, and a value
beyond it is refused with one line naming the input and the limit (an
:class:`~qsslap_vehicle.errors.ArgumentError` for an API argument such as ``ds`` or
``smooth_m``, an :class:`~qsslap_vehicle.errors.InputError` naming the file and field for a
value read from a file).  The limits are far beyond anything a real track or car needs; they
exist so that a corrupted number or a typo is refused instead of exhausting memory, hanging or
producing NaN.

The size limits of the files themselves, and those of a vehicle file, live with the readers in
``qsslap_vehicle`` (which the FMU bundles without this package) and are named here too:
:data:`MAX_TEXT_FILE_BYTES`, :data:`MAX_BINARY_FILE_BYTES`, :data:`MAX_TOML_FILE_BYTES`,
:data:`MAX_TOML_KEY_DEPTH`, :data:`MAX_TABLE_POINTS`, :data:`MAX_GEARS`.
"""

from __future__ import annotations

import math
import numbers

from qsslap_vehicle.dotnet import MAX_BINARY_FILE_BYTES
from qsslap_vehicle.errors import (
    MAX_TEXT_FILE_BYTES,
    MAX_TOML_FILE_BYTES,
    MAX_TOML_KEY_DEPTH,
    ArgumentError,
    ArgumentTypeError,
    InputError,
)
from qsslap_vehicle.vehicle import MAX_GEARS, MAX_TABLE_POINTS

__all__ = [
    "BYTES_PER_NODE", "MAX_BINARY_FILE_BYTES", "MAX_CONES_PER_SIDE", "MAX_CONE_MAP_BYTES", "MAX_COORDINATE_M",
    "MAX_CORRELATE_LENGTH_M", "MAX_CURVATURE_1PM", "MAX_DTW_CELLS", "MAX_GEARS", "MAX_GPX_POINTS", "MAX_TABLE_LINES",
    "MAX_TABLE_POINTS", "MAX_TOML_FILE_BYTES", "MAX_TOML_KEY_DEPTH", "MAX_TRACK_FILE_LINES",
    "MAX_LAT_ACCEL_MPS2", "MAX_MESH_NODES", "MAX_RADIUS_M", "MAX_SEGMENT_LENGTH_M", "MAX_SMOOTH_FRACTION",
    "MAX_SMOOTH_M", "MAX_STATIONS", "MAX_TEXT_FILE_BYTES", "MAX_TRACK_LENGTH_M", "MIN_DS_M", "MIN_RADIUS_M",
    "MIN_SEGMENT_LENGTH_M", "check_ds", "check_mesh_size", "check_segment_size", "check_smooth",
    "check_smooth_for_line", "check_stations", "check_track_length",
]

#: Smallest mesh or station spacing [m].  1 mm is far below anything the physics resolves (a
#: tyre's contact patch is ~0.2 m long; OptimumLap's default is 0.25 m); below it the node count
#: of even a short track explodes (a 1 km lap at 1e-6 m would be 1e9 nodes).
MIN_DS_M = 1e-3

#: Largest number of nodes of one mesh (track length / ds).  Measured: a native run holds about
#: :data:`BYTES_PER_NODE` bytes per node at its peak (mesh, passes, channels DataFrame), so 5
#: million nodes is ~2.4 GB and ~30 s per lap; a 1 km FSAE lap at 1 mm is 1 million nodes.
MAX_MESH_NODES = 5_000_000
BYTES_PER_NODE = 480  #: measured peak memory of a native run per mesh node [bytes]

#: Longest single segment [m].  The longest straight of any circuit (Le Mans' Mulsanne) is under
#: 6 km; an FSAE straight is under 100 m.  A segment of 100 km is a corrupted number.
MAX_SEGMENT_LENGTH_M = 100e3
#: Shortest segment [m] (the smallest ds): shorter segments come from corrupted files, and their
#: sub-micrometre steps turn the energy integrals into 0/0 (NaN).  OptimumLap's own tracks have
#: segments of 0.43 m and longer.
MIN_SEGMENT_LENGTH_M = MIN_DS_M
#: Longest track (one lap or one run) [m].  The longest circuit ever raced (Pescara, 25.8 km;
#: the 1920s Targa Florio, 148 km) is well inside 1000 km.
MAX_TRACK_LENGTH_M = 1000e3

#: Tightest corner radius [m].  No car turns tighter (an FSAE car's minimum turning radius is
#: about 3 m; FSAE hairpins are >= 4.5 m); below it the corner is a corrupted number (OptimumLap's
#: tightest is 4.0 m) and radii like 1e-53 m overflow the curvature.
MIN_RADIUS_M = 0.5
#: Largest corner radius [m].  At 1e6 m a corner's curvature (1e-6 1/m) gives under 0.01 m/s^2 of
#: lateral acceleration at 100 m/s: it is a straight (OptimumLap's largest radius is 1951 m).
MAX_RADIUS_M = 1e6
#: Largest |curvature| of a station track [1/m]: the tightest corner, 1 / :data:`MIN_RADIUS_M`.
MAX_CURVATURE_1PM = 1.0 / MIN_RADIUS_M
#: Most stations in a station track (the mesh limit: each station is at least one node).
MAX_STATIONS = MAX_MESH_NODES

#: Widest curvature filter of an importer, absolute [m].  A Gaussian of standard deviation
#: 200 m spreads every corner over ~800 m: nothing of a road circuit's corners is left.
MAX_SMOOTH_M = 200.0
#: Widest curvature filter relative to the line's length: at half the length the kernel's
#: +-2 standard deviations cover the whole line, so every station gets the line's mean curvature.
MAX_SMOOTH_FRACTION = 0.5

#: Largest |x| or |y| of a line's point or a cone [m]: larger than any frame on Earth (UTM
#: northings are below 1e7 m, ECEF coordinates below 6.4e6 m); beyond it squares overflow.
MAX_COORDINATE_M = 1e8

#: Most cones on one side of a cone map.  An FSAE trackdrive has a cone every few metres of a
#: ~1.5 km lap, ~300 a side (fssim's FSG map: 95); ordering 1000 cones (a distance matrix and
#: 2-opt) takes ~1.5 s, and the cost grows with the square.
MAX_CONES_PER_SIDE = 1000
#: Largest pairing of a cone map's two sides (points of the left boundary x points of the right,
#: both resampled every 1 m): 16 million cells is two 4 km sides, ~4 s and ~0.3 GB.
MAX_DTW_CELLS = 16_000_000

#: Most lines of a table file (track data: x/y, GPS, logs; comments and blank lines count), checked
#: before the file is split into cells (first on its bytes as they stream, then on the text with
#: every kind of line end).  A 1 kHz log of a 30-minute endurance run is 1.8 million rows, a 20 Hz
#: one 36,000, a 10 Hz GPS trace of an hour 36,000.  An import costs ~4 us and ~0.5 kB per row
#: (measured, a 3-channel log: 1.8 million rows in 7 s and 0.96 GB, 4 million in 16 s and 2.0 GB);
#: 10 million rows took 2 min 42 s and 5.7 GB before the limit and are refused in 0.7 s (0.1 GB).
MAX_TABLE_LINES = 4_000_000
#: Most points of a GPX file (``trkpt`` or ``rtept``), as for a table's lines; the file is read as
#: a stream (each point dropped once read), so memory is the points' numbers only.
MAX_GPX_POINTS = MAX_TABLE_LINES
#: Largest cone map (YAML) read [bytes].  The largest map allowed (:data:`MAX_CONES_PER_SIDE` a side)
#: is ~0.1 MB in fssim's layout (its FSG map: 8.7 kB); a YAML parse takes ~1 s per MB (measured: 2000
#: cones written as 44 kB, 0.05 s), so a 1 MiB map is read in about a second.
MAX_CONE_MAP_BYTES = 2**20
#: Most lines of a qsslap track CSV: its stations (:data:`MAX_STATIONS`), the header and the comments.
MAX_TRACK_FILE_LINES = 5_001_000

#: Longest logged lap :func:`qsslap.analysis.correlate.correlate` fits [m]: a fit simulates the lap ~100
#: times (measured: a 27 km log, 30 s).  A lap of the longest circuit raced today (the Nordschleife,
#: 20.8 km) or a whole FSAE endurance (22 km) fit inside; a longer log is refused before the fit.
MAX_CORRELATE_LENGTH_M = 50e3

#: Largest logged lateral acceleration (and yaw rate x speed) [m/s^2], about 5 g.  The best
#: downforce cars corner at ~3.5 g (FSAE cars ~2 g); a sample beyond 5 g is a wrong unit (g
#: logged as m/s^2 x 10, deg/s as rad/s) or a sensor fault.
MAX_LAT_ACCEL_MPS2 = 50.0


def _real(value, argument):
    """``value`` as a float, or :class:`ArgumentTypeError` if it is not a real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentTypeError(argument, f"must be a number of metres, got {type(value).__name__} {value!r}")
    return float(value)


def check_ds(ds, argument="ds", source=None, what="mesh spacing") -> float:
    """``ds`` [m] as a float: a finite number >= :data:`MIN_DS_M`, else :class:`ArgumentError`.

    ``argument`` is the API parameter's name (``.argument`` of the error); ``source``, if given,
    is named in front of it (``file: ds: ...``).
    """
    val = _real(ds, argument)
    if not (math.isfinite(val) and val > 0):
        raise ArgumentError(argument, f"{what} must be a positive number of metres, got {ds!r}", source)
    if val < MIN_DS_M:
        raise ArgumentError(argument, f"{what} {val:g} m is below the smallest allowed, {MIN_DS_M:g} m "
                            "(nothing physical is resolved below it; the node count explodes)", source)
    return val


def check_mesh_size(length_m, ds, argument="ds", source=None) -> int:
    """The node count of a ``length_m`` line meshed at ``ds``, refused above :data:`MAX_MESH_NODES`.

    Also refuses ``ds`` below :data:`MIN_DS_M` (:func:`check_ds`).  Returns the node count.
    """
    ds = check_ds(ds, argument, source)
    length = float(length_m)
    nodes = length / ds + 1.0 if math.isfinite(length) else math.inf
    if nodes > MAX_MESH_NODES:
        raise ArgumentError(argument, f"a {length:.6g} m line at {ds:g} m is {nodes:.3g} nodes, more than the "
                            f"limit of {MAX_MESH_NODES:,} (~{MAX_MESH_NODES * BYTES_PER_NODE / 1e9:.1f} GB); "
                            f"use {argument} >= {length / (MAX_MESH_NODES - 1):.3g} m", source)
    return int(math.ceil(nodes))


def check_smooth(smooth_m, argument="smooth_m", source=None) -> float:
    """``smooth_m`` [m] as a float: finite, >= 0 and <= :data:`MAX_SMOOTH_M`."""
    val = _real(smooth_m, argument)
    if not (math.isfinite(val) and val >= 0):
        raise ArgumentError(argument, f"smoothing width must be a number of metres >= 0, got {smooth_m!r}", source)
    if val > MAX_SMOOTH_M:
        raise ArgumentError(argument, f"smoothing width {val:g} m is above the limit of {MAX_SMOOTH_M:g} m "
                            "(it would erase every corner)", source)
    return val


def check_smooth_for_line(smooth_m, length_m, argument="smooth_m", source=None) -> None:
    """Refuse a filter wider than :data:`MAX_SMOOTH_FRACTION` of the line's length ``length_m``."""
    if smooth_m > MAX_SMOOTH_FRACTION * length_m:
        raise ArgumentError(argument, f"smoothing width {smooth_m:g} m is more than {MAX_SMOOTH_FRACTION:g} x the "
                            f"line's length ({length_m:.4g} m): every station would get the mean curvature",
                            source)


def check_segment_size(source, where, length_m, radius_m) -> None:
    """Refuse a segment's length or radius beyond the limits (``where``: e.g. "segment 3", "line 7").

    Raises :class:`InputError` ``source: <where> length|radius: ...``.
    """
    if length_m > MAX_SEGMENT_LENGTH_M:
        raise InputError(source, f"{where} length", f"{length_m:g} m is longer than the limit of "
                         f"{MAX_SEGMENT_LENGTH_M:g} m for one segment (a corrupted number?)")
    if length_m < MIN_SEGMENT_LENGTH_M:
        raise InputError(source, f"{where} length", f"{length_m:g} m is shorter than the limit of "
                         f"{MIN_SEGMENT_LENGTH_M:g} m for one segment (a corrupted number?)")
    if radius_m and radius_m < MIN_RADIUS_M:
        raise InputError(source, f"{where} radius", f"{radius_m:g} m is tighter than the limit of "
                         f"{MIN_RADIUS_M:g} m (no car turns that tight; a corrupted number?)")
    if radius_m > MAX_RADIUS_M:
        raise InputError(source, f"{where} radius", f"{radius_m:g} m is above the limit of {MAX_RADIUS_M:g} m: "
                         "implausible, use a straight")


def check_track_length(source, field, length_m) -> None:
    """Refuse a track longer than :data:`MAX_TRACK_LENGTH_M`."""
    if not length_m <= MAX_TRACK_LENGTH_M:
        raise InputError(source, field, f"the track is {length_m:g} m long, more than the limit of "
                         f"{MAX_TRACK_LENGTH_M:g} m")


def check_stations(source, s_m, curvature_1pm, s_field="station_s_m", k_field="station_curvature_1pm",
                   error=InputError) -> None:
    """Check the arrays of a station track: same length (>= 2, <= :data:`MAX_STATIONS`), finite,
    ``s_m`` strictly increasing from its first value, length <= :data:`MAX_TRACK_LENGTH_M`,
    |curvature| <= :data:`MAX_CURVATURE_1PM`.

    ``error(source, field, problem)`` is raised (``InputError``, or a function making an
    :class:`ArgumentError`) naming ``s_field`` or ``k_field`` and the station (1-based).
    """
    import numpy as np

    try:
        s = np.asarray(s_m, dtype=float)
        k = np.asarray(curvature_1pm, dtype=float)
    except (TypeError, ValueError):
        raise error(source, s_field, "station arrays must be arrays of numbers") from None
    if s.ndim != 1 or k.ndim != 1:
        raise error(source, s_field, f"station arrays must be one-dimensional (shapes {s.shape}, {k.shape})")
    if len(s) != len(k):
        raise error(source, k_field, f"has {len(k)} values for {len(s)} stations ({s_field})")
    if len(s) < 2:
        raise error(source, s_field, "a station track needs at least two stations")
    if len(s) > MAX_STATIONS:
        raise error(source, s_field, f"{len(s):,} stations, more than the limit of {MAX_STATIONS:,}")
    for field, arr in ((s_field, s), (k_field, k)):
        bad = np.nonzero(~np.isfinite(arr))[0]
        if len(bad):
            raise error(source, field, f"station {bad[0] + 1} is not a finite number ({arr[bad[0]]})")
    back = np.nonzero(np.diff(s) <= 0)[0]
    if len(back):
        raise error(source, s_field, f"station {back[0] + 2} ({s[back[0] + 1]:g} m): stations must be strictly "
                    "increasing")
    check_track_length(source, s_field, float(s[-1] - s[0]))
    big = np.nonzero(np.abs(k) > MAX_CURVATURE_1PM)[0]
    if len(big):
        i = big[0]
        raise error(source, k_field, f"station {i + 1} (s = {s[i]:g} m): |curvature| {abs(k[i]):g} 1/m is tighter "
                    f"than the limit of {MAX_CURVATURE_1PM:g} 1/m (radius {MIN_RADIUS_M:g} m)")
