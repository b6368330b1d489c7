"""GPS traces (CSV of latitude/longitude, or GPX): ``docs/track-import.md``, "gps".

WGS-84 latitude/longitude are projected exactly (via ECEF) to the local east/north tangent plane
(:func:`geodetic_to_enu`), then imported as an x/y line (:func:`~.xy.track_from_xy`).
"""

from __future__ import annotations

import math

import numpy as np

from qsslap_vehicle.errors import MAX_TEXT_FILE_BYTES, ArgumentError, InputError, input_path, regular_file_size

from ...model.limits import MAX_GPX_POINTS
from ...model.track import Track
from ..tables import is_number, read_table
from . import geometry as geo
from .base import DEFAULT_DS_M, DEFAULT_SMOOTH_M, check_width
from .xy import track_from_xy

# WGS-84
WGS84_A_M = 6378137.0  #: semi-major axis [m]
WGS84_F = 1.0 / 298.257223563  #: flattening
LATLON_ORDERS = ("latlon", "lonlat")  #: column orders of a GPS file whose columns are not named
LAT_NAMES = ("lat_deg", "latitude_deg", "lat", "latitude")  #: latitude column names [deg]
LON_NAMES = ("lon_deg", "lng_deg", "longitude_deg", "lon", "lng", "long", "longitude")  #: longitude columns [deg]


def check_latlon(lat_deg, lon_deg, source="<gps>", label=None):
    """Refuse a latitude outside +-90 deg or a longitude outside +-180 deg, naming the sample.

    ``label(i, what)`` names sample i (default ``point <i + 1> latitude``).  A latitude beyond 90
    whose longitude is within 90 hints that the columns are swapped.
    """
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    name = label or (lambda i, what: f"point {i + 1} {what}")
    bad = np.nonzero(np.abs(lat) > 90.0)[0]
    if len(bad):
        i = int(bad[0])
        hint = (" (latitude and longitude swapped? the columns are taken from their names, else in "
                "latlon_order)" if abs(lon[i]) <= 90.0 else "")
        raise InputError(source, name(i, "latitude"), f"{lat[i]:g} deg is outside -90..90 deg{hint}")
    bad = np.nonzero(np.abs(lon) > 180.0)[0]
    if len(bad):
        i = int(bad[0])
        raise InputError(source, name(i, "longitude"), f"{lon[i]:g} deg is outside -180..180 deg")


def unwrap_longitude(lon_deg):
    """Longitudes [deg] made continuous across the date line (jumps of more than 180 deg between
    consecutive samples are taken as +-360 deg wraps): a trace across 180 deg stays one line."""
    return np.unwrap(np.asarray(lon_deg, dtype=float), period=360.0)


def geodetic_to_enu(lat_deg, lon_deg, h_m=None, lat0_deg=None, lon0_deg=None, h0_m=0.0):
    """Project WGS-84 latitude/longitude to a local east/north/up frame (exact, via ECEF).

    The frame is the tangent plane at the reference point (default: the middle of the points'
    latitude and longitude range).  Over a few kilometres the plane distorts distances by
    less than 1e-6 relative (the tangent plane's foreshortening is ``(d/R)**2 / 2``).

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Geodetic latitude and longitude [deg].
    h_m : array_like, optional
        Height above the ellipsoid [m] (default 0).
    lat0_deg, lon0_deg, h0_m : float, optional
        Reference point [deg, deg, m].

    Returns
    -------
    east_m, north_m, up_m : numpy.ndarray
        Local coordinates [m].
    """
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.zeros_like(lat) if h_m is None else np.asarray(h_m, dtype=float)
    if lat0_deg is None:
        lat0_deg = 0.5 * (np.degrees(lat.min()) + np.degrees(lat.max()))
    if lon0_deg is None:
        lon0_deg = 0.5 * (np.degrees(lon.min()) + np.degrees(lon.max()))
    lat0, lon0 = math.radians(lat0_deg), math.radians(lon0_deg)
    e2 = WGS84_F * (2.0 - WGS84_F)

    def ecef(phi, lam, hh):
        n = WGS84_A_M / np.sqrt(1.0 - e2 * np.sin(phi) ** 2)
        return ((n + hh) * np.cos(phi) * np.cos(lam), (n + hh) * np.cos(phi) * np.sin(lam),
                (n * (1.0 - e2) + hh) * np.sin(phi))

    X, Y, Z = ecef(lat, lon, h)
    X0, Y0, Z0 = ecef(np.array(lat0), np.array(lon0), np.array(h0_m))
    dx, dy, dz = X - X0, Y - Y0, Z - Z0
    sl, cl = math.sin(lon0), math.cos(lon0)
    sp, cp = math.sin(lat0), math.cos(lat0)
    east = -sl * dx + cl * dy
    north = -sp * cl * dx - sp * sl * dy + cp * dz
    up = cp * cl * dx + cp * sl * dy + sp * dz
    return east, north, up


def track_from_latlon(lat_deg, lon_deg, alt_m=None, *, closed=None, smooth_m=DEFAULT_SMOOTH_M["gps"],
                      ds=DEFAULT_DS_M, name="track", source="<gps>", allow_crossing=False) -> Track:
    """A station track from a GPS trace (WGS-84 latitude/longitude, optional elevation).

    Latitudes beyond +-90 deg and longitudes beyond +-180 deg are refused naming the point
    (:func:`check_latlon`); longitudes are unwrapped across the date line
    (:func:`unwrap_longitude`).  The points are projected to the local tangent plane
    (:func:`geodetic_to_enu`, east = x, north = y) and then treated as an x/y line
    (:func:`track_from_xy`).  The elevation, if
    given, is kept as ``meta["z_m"]`` at the stations (relative to its lowest point); the
    solver does not use it yet.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Latitude and longitude [deg] in driving order.
    alt_m : array_like, optional
        Elevation [m].
    closed, smooth_m, ds, name, source, allow_crossing
        As for :func:`track_from_xy`.

    Returns
    -------
    Track
        As :func:`track_from_xy`, the line in the local east/north plane [m]; with ``alt_m``,
        ``meta["z_m"]`` [m] at the stations.
    """
    lat = np.asarray(lat_deg, dtype=float).ravel()
    lon = np.asarray(lon_deg, dtype=float).ravel()
    if lat.shape != lon.shape:
        raise InputError(source, "points", f"{len(lat)} latitudes but {len(lon)} longitudes")
    bad = np.nonzero(~(np.isfinite(lat) & np.isfinite(lon)))[0]
    if len(bad):
        raise InputError(source, f"point {bad[0] + 1}", "latitude/longitude is not a finite number (NaN or inf)")
    check_latlon(lat, lon, source)
    lon = unwrap_longitude(lon)  # a trace across the date line (179.99 -> -179.99) stays one line
    if len(lat) < geo.MIN_POINTS:
        raise InputError(source, "points", f"too few points: {len(lat)} (a track needs at least {geo.MIN_POINTS})")
    if np.ptp(lat) > 1.0 or np.ptp(lon) > 1.0:
        raise InputError(source, "lat/lon", "the trace spans more than 1 deg: not one track")
    east, north, _ = geodetic_to_enu(lat, lon)
    z = None
    if alt_m is not None:
        z = np.asarray(alt_m, dtype=float).ravel()
        if np.all(np.isfinite(z)):
            z = z - z.min()
    return track_from_xy(east, north, closed=closed, smooth_m=smooth_m, ds=ds, name=name, source=source,
                         z_m=z, allow_crossing=allow_crossing, kind="gps")


def _read_gpx(path):
    """(lat, lon, ele or None) of a GPX file's ``trkpt`` elements (else its ``rtept``), read as a
    stream: each point is dropped from the tree once read, so memory holds only the numbers; more
    than :data:`~qsslap.model.limits.MAX_GPX_POINTS` points are refused while reading."""
    import xml.etree.ElementTree as ET

    regular_file_size(path, MAX_TEXT_FILE_BYTES)  # a FIFO or a device is refused unopened
    found = {"trkpt": ([], [], []), "rtept": ([], [], [])}
    bad = {}  # tag -> the first point without a numeric lat/lon (refused if that tag's points are used)
    stack = []  # [element, children of it ended] of the open elements: the ended ones are dropped in batches
    try:
        for event, el in ET.iterparse(path, events=("start", "end")):
            if event == "start":
                stack.append([el, 0])
                continue
            stack.pop()
            if stack:  # the events come in document order: the children ended are the first ones
                parent = stack[-1]
                parent[1] += 1
                if parent[1] >= 4096:
                    del parent[0][:parent[1]]
                    parent[1] = 0
            tag = el.tag.rpartition("}")[2]
            if tag not in found:
                continue
            lat, lon, ele = found[tag]
            k = len(lat) + 1
            if k > MAX_GPX_POINTS:
                raise InputError(path, tag, f"more than the limit of {MAX_GPX_POINTS:,} points")
            try:
                la, lo = float(el.get("lat")), float(el.get("lon"))
            except (TypeError, ValueError):
                bad.setdefault(tag, k)
                la = lo = math.nan
            lat.append(la)
            lon.append(lo)
            e = el.find("{*}ele")
            ele.append(float(e.text) if e is not None and e.text and is_number(e.text.strip()) else math.nan)
    except (OSError, ET.ParseError) as exc:
        raise InputError(path, None, f"cannot read GPX ({exc})") from None
    tag = "trkpt" if found["trkpt"][0] else "rtept"
    lat, lon, ele = found[tag]
    if not lat:
        raise InputError(path, "trkpt", "no track points (trkpt) in the GPX file")
    if tag in bad:
        raise InputError(path, f"{tag} {bad[tag]}", "lat/lon attribute missing or not a number")
    ele = np.array(ele)
    return np.array(lat), np.array(lon), (ele if np.all(np.isfinite(ele)) else None)


def import_gps(path, *, closed=None, smooth_m=None, ds=DEFAULT_DS_M, name=None, allow_crossing=False,
               latlon_order=None) -> Track:
    """Read a GPS trace: a CSV with ``lat_deg,lon_deg[,alt_m]`` columns, or a ``.gpx`` track.

    Column names accepted: latitude ``lat_deg``, ``lat``, ``latitude``; longitude ``lon_deg``,
    ``lon``, ``lng``, ``longitude``; elevation ``alt_m``, ``ele_m``, ``elevation_m``,
    ``height_m``, ``alt``, ``ele``, ``elevation``.  Other columns (time, speed, ...) are ignored.
    Columns that are not named are taken by position in ``latlon_order``: ``"latlon"`` (the
    default: ``lat, lon[, alt]``) or ``"lonlat"`` (``lon, lat[, alt]``), since swapped values
    below 90 deg cannot be told apart.  A ``latlon_order`` that contradicts the column names, or
    one given for a GPX file (named attributes), raises
    :class:`~qsslap_vehicle.errors.ArgumentError`.  Values out of range are refused naming the
    line (:func:`check_latlon`).
    """
    path = input_path(path)
    if latlon_order is not None and latlon_order not in LATLON_ORDERS:
        raise ArgumentError("latlon_order", f"must be one of {', '.join(LATLON_ORDERS)}, got {latlon_order!r}")
    smooth_m = DEFAULT_SMOOTH_M["gps"] if smooth_m is None else smooth_m
    check_width(smooth_m, ds, path, closed)                                # before reading the file
    if path.suffix.lower() == ".gpx":
        if latlon_order is not None:
            raise ArgumentError("latlon_order", "does not apply to a GPX file (its lat/lon attributes are named)")
        lat, lon, alt = _read_gpx(path)
        check_latlon(lat, lon, path, lambda i, what: f"trkpt {i + 1} {what}")
    else:
        table = read_table(path)
        pos_lat, pos_lon = (1, 0) if latlon_order == "lonlat" else (0, 1)
        named_lat = table.find(LAT_NAMES)
        named_lon = table.find(LON_NAMES)
        if latlon_order is not None and named_lat is not None and named_lon is not None \
                and (named_lat < named_lon) != (pos_lat < pos_lon):
            raise ArgumentError("latlon_order", f"{latlon_order!r} contradicts the column names "
                                f"({table.raw_names[named_lat]!r} is column {named_lat + 1}, "
                                f"{table.raw_names[named_lon]!r} column {named_lon + 1})", path)
        ila = table.require(LAT_NAMES, "latitude", pos_lat)
        ilo = table.require(LON_NAMES, "longitude", pos_lon)
        ial = table.find(("alt_m", "altitude_m", "elevation_m", "ele_m", "height_m", "h_m", "alt", "altitude",
                          "elevation", "ele", "height"))
        if ial is None and not table.header and len(table.names) >= 3:
            ial = 2
        lat, lon = table.column(ila, table.names[ila]), table.column(ilo, table.names[ilo])
        alt = table.column(ial, table.names[ial]) if ial is not None else None
        check_latlon(lat, lon, path,
                     lambda i, what: f"line {table.rows[i][0]} {table.names[ila if what == 'latitude' else ilo]}")
    return track_from_latlon(lat, lon, alt, closed=closed, smooth_m=smooth_m, ds=ds, name=name or path.stem,
                             source=str(path), allow_crossing=allow_crossing)
