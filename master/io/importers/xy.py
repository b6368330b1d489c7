"""x/y centre lines and racelines (CSV, TUMFTM layout): ``docs/track-import.md``, "xy"."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import InputError

from ...model.track import Track
from ..tables import read_table
from . import geometry as geo
from .base import DEFAULT_DS_M, DEFAULT_SMOOTH_M, check_width, station_track


def track_from_xy(x_m, y_m, *, closed=None, smooth_m=DEFAULT_SMOOTH_M["xy"], ds=DEFAULT_DS_M, name="track",
                  source="<xy>", w_right_m=None, w_left_m=None, z_m=None, allow_crossing=False,
                  kind="xy", meta=None) -> Track:
    """A station track from a centre line or raceline in a plane.

    Parameters
    ----------
    x_m, y_m : array_like
        Points in driving order [m]; y is to the left of x (seen from above).
    closed : bool or None
        The line is a lap.  None: closed when the last point is within three median steps of
        the first.
    smooth_m : float
        Standard deviation of the Gaussian curvature filter along the line [m].
    ds : float
        Station spacing [m].
    name, source : str
        Track name; origin named in error messages.
    w_right_m, w_left_m, z_m : array_like, optional
        Track half-widths to the right and left [m] and elevation [m] at each point, carried
        to the stations (``track.meta``).
    allow_crossing : bool
        Accept a line that crosses itself.
    kind : str, default "xy"
        The kind of data the line came from, kept as ``meta["kind"]`` (the GPS and cone importers
        pass theirs).
    meta : dict, optional
        More entries for ``track.meta``.

    Returns
    -------
    Track
        Stations every ``ds`` with the filtered curvature [1/m]; ``meta`` holds ``x_m``,
        ``y_m`` (smoothed line at the stations), ``raw_s_m`` / ``raw_curvature_1pm`` (three-point
        curvature of the input points), ``smooth_m`` and the carried values.
    """
    check_width(smooth_m, ds, source, closed)
    x = np.asarray(x_m, dtype=float).ravel()
    y = np.asarray(y_m, dtype=float).ravel()
    if closed is None:
        closed = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and len(x) == len(y) and geo.closes(x, y))
    extra = {}
    for key, val in (("w_right_m", w_right_m), ("w_left_m", w_left_m), ("z_m", z_m)):
        if val is not None:
            v = np.asarray(val, dtype=float).ravel()
            if len(v) != len(x):
                raise InputError(source, key, f"has {len(v)} values for {len(x)} points")
            if not np.all(np.isfinite(v)):
                raise InputError(source, key, "contains a value that is not a finite number")
            extra[key] = v
    out = geo.centreline(x, y, closed=closed, ds=ds, smooth_m=smooth_m, source=source,
                         allow_crossing=allow_crossing, extra=extra)
    return station_track(out, name=name, closed=closed, source=source, kind=kind, smooth_m=smooth_m, meta=meta)


def import_xy(path, *, closed=None, smooth_m=None, ds=DEFAULT_DS_M, name=None, allow_crossing=False) -> Track:
    """Read an x/y centre line or raceline CSV (layout: ``docs/track-import.md``, "xy").

    Columns by name: ``x_m``, ``y_m`` and optionally ``w_tr_right_m``, ``w_tr_left_m`` (track
    half-widths, TUMFTM) and ``z_m``; without a header the columns are taken in TUMFTM's order
    ``x, y, w_right, w_left``.
    """
    check_width(DEFAULT_SMOOTH_M["xy"] if smooth_m is None else smooth_m, ds, path, closed)   # before reading
    table = read_table(path)
    src = table.source
    ix = table.require(("x_m", "x"), "x", 0)
    iy = table.require(("y_m", "y"), "y", 1)
    iwr = table.find(("w_tr_right_m", "w_right_m", "w_right"))
    iwl = table.find(("w_tr_left_m", "w_left_m", "w_left"))
    if not table.header and len(table.names) >= 4:
        iwr, iwl = 2, 3
    iz = table.find(("z_m", "z", "elevation_m"))
    x, y = table.column(ix, table.names[ix]), table.column(iy, table.names[iy])
    col = {k: (table.column(i, table.names[i]) if i is not None else None)
           for k, i in (("w_right_m", iwr), ("w_left_m", iwl), ("z_m", iz))}
    return track_from_xy(x, y, closed=closed, smooth_m=DEFAULT_SMOOTH_M["xy"] if smooth_m is None else smooth_m,
                         ds=ds, name=name or Path(path).stem, source=src, allow_crossing=allow_crossing, **col)
