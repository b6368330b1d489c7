"""Tracks from real data: centre lines, GPS traces, logged laps and cone maps.

Each importer reads one documented file layout (``docs/track-import.md``) and returns the same
station :class:`qsslap.Track` the solver uses, with the line's x/y and the unfiltered
curvature in ``track.meta``.  The file readers are thin: the work is done by the ``track_from_*``
functions, which take numpy arrays and are pure.

* ``xy``: a CSV ``x_m,y_m[,w_tr_right_m,w_tr_left_m]`` (TUMFTM); :func:`track_from_xy`;
* ``gps``: a CSV ``lat_deg,lon_deg[,alt_m]`` or a GPX track; :func:`track_from_latlon`;
* ``log``: a CSV ``s_m`` or ``t_s``, ``v_mps``, ``ay_mps2`` or ``yaw_rate_radps``; :func:`track_from_log`;
* ``cones``: a YAML ``cones_left`` / ``cones_right`` (AMZ fssim); :func:`track_from_cones`.

A skid-pad cone map (two pairs of concentric cone circles, a figure 8) is recognised by
:func:`detect_skidpad` and imports as one timed circle with the fitted centre-line radius.

One module per kind (:mod:`.xy`, :mod:`.gps`, :mod:`.log`, :mod:`.cones` with :mod:`.skidpad`),
the shared defaults in :mod:`.base`; tables are read by :mod:`qsslap.io.tables`, the geometry
is :mod:`qsslap.io.importers.geometry` and :mod:`qsslap.io.importers.ordering`.  This module guesses the kind
(:func:`detect_kind`), names the options each kind takes (:data:`OPTIONS`) and dispatches
(:func:`import_track`).
"""

from __future__ import annotations

from qsslap_vehicle.errors import ArgumentError, ArgumentTypeError, InputError, input_path

from ...model.track import Track
from ..tables import Table, read_table
from .base import DEFAULT_DS_M, DEFAULT_SMOOTH_M, DEFAULT_V_MIN_MPS, check_closed
from .cones import CONE_RESAMPLE_M, import_cones, order_cones, track_from_cones
from .gps import (
    LAT_NAMES,
    LATLON_ORDERS,
    LON_NAMES,
    WGS84_A_M,
    WGS84_F,
    check_latlon,
    geodetic_to_enu,
    import_gps,
    track_from_latlon,
    unwrap_longitude,
)
from .log import (
    G0_MPS2,
    LOG_AY,
    LOG_SPEED,
    LOG_YAW,
    check_lateral,
    distance_from_time,
    import_log,
    log_curvature,
    track_from_log,
)
from .skidpad import detect_skidpad, skidpad_track
from .xy import import_xy, track_from_xy

__all__ = [
    "CONE_RESAMPLE_M", "DEFAULT_DS_M", "DEFAULT_SMOOTH_M", "DEFAULT_V_MIN_MPS", "G0_MPS2", "IMPORTERS", "KINDS",
    "LATLON_ORDERS", "LAT_NAMES", "LON_NAMES", "OPTIONS", "WGS84_A_M", "WGS84_F", "Table", "check_lateral",
    "check_latlon", "check_options", "detect_kind", "detect_skidpad",
    "distance_from_time", "geodetic_to_enu", "import_cones", "import_gps", "import_log", "import_track",
    "import_xy", "log_curvature", "order_cones", "read_table", "skidpad_track", "track_from_cones",
    "track_from_latlon", "track_from_log", "track_from_xy", "unwrap_longitude",
]

#: the kinds of track data
KINDS = ("xy", "gps", "log", "cones")
#: the file reader of each kind
IMPORTERS = {"xy": import_xy, "gps": import_gps, "log": import_log, "cones": import_cones}
_COMMON = ("closed", "smooth_m", "ds", "name")
#: the options (keyword arguments of :data:`IMPORTERS`) each kind takes
OPTIONS = {
    "xy": _COMMON + ("allow_crossing",),
    "gps": _COMMON + ("allow_crossing", "latlon_order"),
    "log": _COMMON + ("v_min_mps",),
    "cones": _COMMON + ("circle", "allow_crossing"),
}
_ALL_OPTIONS = tuple(dict.fromkeys(o for kind in KINDS for o in OPTIONS[kind]))


def check_options(kind, options):
    """The options given for ``kind``: those not None; refuse the ones ``kind`` does not take.

    Raises :class:`~qsslap_vehicle.errors.ArgumentTypeError` for a name no importer takes and
    :class:`~qsslap_vehicle.errors.ArgumentError` (``.argument`` = the option) for an option of
    another kind (``allow_crossing`` for a log, ``circle`` for an x/y line, ...).  None means
    "not given" and is accepted for every option.
    """
    given = {k: v for k, v in options.items() if v is not None}
    for key in given:
        if key not in _ALL_OPTIONS:
            raise ArgumentTypeError(key, f"is not an option of import_track (options: {', '.join(_ALL_OPTIONS)})")
    check_closed(given.get("closed"))
    if kind not in OPTIONS:
        return given
    for key in given:
        if key not in OPTIONS[kind]:
            takers = [k for k in KINDS if key in OPTIONS[k]]
            raise ArgumentError(key, f"does not apply to {kind} data (only to {', '.join(takers)} data; "
                                f"{kind} takes {', '.join(OPTIONS[kind])})")
    return given


def detect_kind(path) -> str:
    """Guess the kind of a track data file from its extension and column names.

    ``.yaml``/``.yml``: ``cones``; ``.gpx``: ``gps``; a CSV with a latitude column: ``gps``; with
    a speed and a lateral acceleration or yaw-rate column: ``log``; with an ``x_m`` (``x``) column
    or no header: ``xy``.

    Parameters
    ----------
    path : str or os.PathLike
        The data file.

    Returns
    -------
    str
        ``"xy"``, ``"gps"``, ``"log"`` or ``"cones"``.

    Raises
    ------
    qsslap.InputError
        Columns that match no kind, naming them.
    """
    path = input_path(path)
    ext = path.suffix.lower()
    if ext in (".yaml", ".yml"):
        return "cones"
    if ext == ".gpx":
        return "gps"
    table = read_table(path)
    names = set(table.names)
    if names & set(LAT_NAMES):
        return "gps"
    if names & (set(LOG_SPEED)) and names & (set(LOG_AY) | set(LOG_YAW)):
        return "log"
    if names & {"x_m", "x"} or not table.header:
        return "xy"
    raise InputError(path, "header", f"cannot tell what kind of track data this is (columns: {', '.join(table.names)});"
                     " give kind='xy', 'gps', 'log' or 'cones'")


def import_track(path, kind=None, **options) -> Track:
    """Import a track from a data file: a centre line, a GPS trace, a logged lap or a cone map.

    The line is resampled at even stations and its curvature smoothed (docs/track-import.md); the
    result is a station track, closed or open, with the line's x/y and the unfiltered curvature
    in ``track.meta``. Write it with `qsslap.write_track_csv`.

    Parameters
    ----------
    path : str or os.PathLike
        The data file: a CSV (``xy``, ``gps``, ``log``), a ``.gpx`` track (``gps``) or a YAML cone
        map (``cones``); layouts in docs/track-import.md.
    kind : {None, "xy", "gps", "log", "cones"}, optional
        What the file holds; None: guessed from its extension and column names (:func:`detect_kind`).
    **options
        Passed to the importer of the kind (:data:`OPTIONS` lists what each takes); None means "not
        given" (the importer's default).

        * ``closed`` (bool; every kind): the line is a lap; default: decided from the data (a log: True);
        * ``smooth_m`` (float [m]; every kind): standard deviation of the Gaussian curvature filter
          along the line (defaults :data:`DEFAULT_SMOOTH_M`: 5 m for xy and gps, 0.5 m for a log,
          3 m for cones);
        * ``ds`` (float [m]; every kind): station spacing (default 1 m);
        * ``name`` (str; every kind): the track's name (default: the file's stem);
        * ``allow_crossing`` (bool; xy, gps, cones): accept a line that crosses itself;
        * ``latlon_order`` ("latlon" or "lonlat"; gps): the order of unnamed columns;
        * ``circle`` ("right" or "left"; cones): which circle of a skid-pad cone map to import;
        * ``v_min_mps`` (float [m/s]; log): samples slower than this carry no curvature (default 3 m/s).

    Returns
    -------
    qsslap.Track
        A station track.

    Raises
    ------
    qsslap.ArgumentError
        An option the kind does not take (before the file is read; for ``kind=None`` after the
        kind is detected), or a bad option value; `qsslap_vehicle.errors.ArgumentTypeError` for a
        name no importer takes.
    qsslap.InputError
        A missing file, an unknown kind, or data that does not make a track, naming the file, the
        line or column and what is wrong.

    Examples
    --------
    An x/y centre line (columns ``x_m,y_m``) as a lap, written as a station track:

    >>> import qsslap
    >>> track = qsslap.import_track("centre_line.csv", kind="xy", closed=True, smooth_m=5.0)
    >>> qsslap.write_track_csv(track, "track.csv")
    """
    path = input_path(path)
    check_options(kind, options)                # unknown names, and options of another kind
    if not path.exists():
        raise InputError(path, None, "no such file")
    kind = detect_kind(path) if kind is None else kind
    if kind not in IMPORTERS:
        raise InputError(path, "kind", f"unknown kind {kind!r} (expected one of: {', '.join(KINDS)})")
    return IMPORTERS[kind](path, **check_options(kind, options))
