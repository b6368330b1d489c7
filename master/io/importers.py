"""Tracks from real data: centre lines, GPS traces, logged laps and cone maps.

Each importer reads one documented file layout (``docs/track-import.md``) and returns the same
station :class:`~qsslap.track.Track` the solver uses, with the line's x/y and the unfiltered
curvature in ``track.meta``.  The file readers are thin: the work is done by the ``track_from_*``
functions, which take numpy arrays and are pure.

=========  ======================================================  ==========================
kind       file                                                     array function
=========  ======================================================  ==========================
``xy``     CSV ``x_m,y_m[,w_tr_right_m,w_tr_left_m]`` (TUMFTM)     :func:`track_from_xy`
``gps``    CSV ``lat_deg,lon_deg[,alt_m]`` or a GPX track           :func:`track_from_latlon`
``log``    CSV ``s_m`` or ``t_s``, ``v_mps``, ``ay_mps2`` or        :func:`track_from_log`
           ``yaw_rate_radps``
``cones``  YAML ``cones_left`` / ``cones_right`` (AMZ fssim)        :func:`track_from_cones`
=========  ======================================================  ==========================

A skid-pad cone map (two pairs of concentric cone circles, a figure 8) is recognised by
:func:`detect_skidpad` and imports as one timed circle with the fitted centre-line radius.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import InputError, read_text_file

from .. import geometry as geo
from ..track import Track

KINDS = ("xy", "gps", "log", "cones")
DEFAULT_DS_M = 1.0  #: station spacing of an imported track [m]
#: default smoothing width (Gaussian standard deviation along the line) per kind [m]
#: (a log's curvature is already that of the driven line, and a lap time reacts to every metre a
#: tight corner is spread over, so its filter is narrow)
DEFAULT_SMOOTH_M = {"xy": 5.0, "gps": 5.0, "log": 0.5, "cones": 3.0}
DEFAULT_V_MIN_MPS = 3.0  #: below this speed a logged sample gives no curvature [m/s]
CONE_RESAMPLE_M = 1.0  #: spacing of the cone boundaries when they are paired [m]
G0_MPS2 = 9.80665

# WGS-84
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563

# ---------------------------------------------------------------------------------------------
# reading tables

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_ ./%\[\]()-]*$")


@dataclass
class Table:
    """A CSV table: column names (lower case) and its rows as text, with their line numbers."""

    source: str
    names: list
    rows: list  #: list of (line number, list of cells)
    header: bool

    def find(self, aliases):
        """Index of the first column whose name is one of ``aliases`` (lower case), or None."""
        for a in aliases:
            if a in self.names:
                return self.names.index(a)
        return None

    def column(self, index, label):
        """Column ``index`` as floats; a missing or non-numeric cell raises :class:`InputError`."""
        out = np.empty(len(self.rows))
        for k, (no, cells) in enumerate(self.rows):
            text = cells[index].strip() if index < len(cells) else ""
            try:
                out[k] = float(text)
            except ValueError:
                raise InputError(self.source, f"line {no} {label}",
                                 f"not a number: {text!r}" if text else "missing value") from None
            if not math.isfinite(out[k]):
                raise InputError(self.source, f"line {no} {label}", f"must be a finite number, got {text!r}")
        return out


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def _delimiter(line):
    for d in (",", ";", "\t"):
        if d in line:
            return d
    return None


def read_table(path) -> Table:
    """Read a CSV table with ``#`` comments and an optional header row.

    The header is the first non-comment row if it is not all numbers, else the last comment row
    before the data that lists two or more column names (as in TUMFTM's ``# x_m,y_m,...``).
    Delimiter: comma, semicolon, tab or spaces (from the first data row).  Names are compared in
    lower case without surrounding spaces.
    """
    path = Path(path)
    text = read_text_file(path, encoding="utf-8-sig")
    comments, body = [], []
    for no, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            if not body:
                comments.append(stripped.lstrip("#").strip())
            continue
        body.append((no, stripped))
    if not body:
        raise InputError(path, "rows", "no data rows")
    delim = _delimiter(body[0][1])

    def split(line):
        if delim is None:
            return line.split()
        return next(csv.reader(io.StringIO(line), delimiter=delim))

    first = [c.strip() for c in split(body[0][1])]
    names, header = None, False
    if not all(_is_number(c) for c in first if c):
        names, header = [c.lower() for c in first], True
        body = body[1:]
    else:
        for c in reversed(comments):
            cells = [t.strip() for t in (split(c) if delim else c.split())]
            if len(cells) >= 2 and all(_NAME.match(t) for t in cells):
                names, header = [t.lower() for t in cells], True
                break
    if not body:
        raise InputError(path, "rows", "no data rows after the header")
    rows = [(no, split(line)) for no, line in body]
    if names is None:
        names = [f"column {i + 1}" for i in range(len(rows[0][1]))]
    return Table(str(path), names, rows, header)


def _require(table, aliases, label, position=None):
    idx = table.find(aliases)
    if idx is None and not table.header and position is not None and position < len(table.names):
        idx = position
    if idx is None:
        raise InputError(table.source, "header", f"no {label} column (expected one of: {', '.join(aliases)})")
    return idx


# ---------------------------------------------------------------------------------------------
# building the track

def _check_width(smooth_m, ds, source):
    if not (isinstance(ds, (int, float)) and math.isfinite(ds) and ds > 0):
        raise InputError(source, "ds", f"station spacing must be a positive number of metres, got {ds!r}")
    if not (isinstance(smooth_m, (int, float)) and math.isfinite(smooth_m) and smooth_m >= 0):
        raise InputError(source, "smooth", f"smoothing width must be a number of metres >= 0, got {smooth_m!r}")


def _station_track(out, *, name, closed, source, kind, smooth_m, meta=None) -> Track:
    m = {"kind": kind, "smooth_m": float(smooth_m)}
    for key in ("x_m", "y_m", "raw_s_m", "raw_curvature_1pm", "w_right_m", "w_left_m", "z_m"):
        if key in out:
            m[key] = np.asarray(out[key], dtype=float)
    m.update(meta or {})
    return Track(name, bool(closed), (), np.asarray(out["s_m"], dtype=float),
                 np.asarray(out["curvature_1pm"], dtype=float), source=str(source), meta=m)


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

    Returns
    -------
    Track
        Stations every ``ds`` with the filtered curvature [1/m]; ``meta`` holds ``x_m``,
        ``y_m`` (smoothed line at the stations), ``raw_s_m`` / ``raw_curvature_1pm`` (three-point
        curvature of the input points), ``smooth_m`` and the carried values.
    """
    _check_width(smooth_m, ds, source)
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
    return _station_track(out, name=name, closed=closed, source=source, kind=kind, smooth_m=smooth_m, meta=meta)


def import_xy(path, *, closed=None, smooth_m=None, ds=DEFAULT_DS_M, name=None, allow_crossing=False) -> Track:
    """Read an x/y centre line or raceline CSV (layout: ``docs/track-import.md``, "xy").

    Columns by name: ``x_m``, ``y_m`` and optionally ``w_tr_right_m``, ``w_tr_left_m`` (track
    half-widths, TUMFTM) and ``z_m``; without a header the columns are taken in TUMFTM's order
    ``x, y, w_right, w_left``.
    """
    table = read_table(path)
    src = table.source
    ix = _require(table, ("x_m", "x"), "x", 0)
    iy = _require(table, ("y_m", "y"), "y", 1)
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


# ---------------------------------------------------------------------------------------------
# GPS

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

    The points are projected to the local tangent plane (:func:`geodetic_to_enu`, east = x,
    north = y) and then treated as an x/y line (:func:`track_from_xy`).  The elevation, if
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
    """
    lat = np.asarray(lat_deg, dtype=float).ravel()
    lon = np.asarray(lon_deg, dtype=float).ravel()
    if lat.shape != lon.shape:
        raise InputError(source, "points", f"{len(lat)} latitudes but {len(lon)} longitudes")
    bad = np.nonzero(~(np.isfinite(lat) & np.isfinite(lon)))[0]
    if len(bad):
        raise InputError(source, f"point {bad[0] + 1}", "latitude/longitude is not a finite number (NaN or inf)")
    if np.any(np.abs(lat) > 90.0) or np.any(np.abs(lon) > 360.0):
        raise InputError(source, "lat/lon", "latitude must be within +-90 deg and longitude within +-360 deg")
    if len(lat) < geo.MIN_POINTS:
        raise InputError(source, "points", f"too few points: {len(lat)} (a track needs at least {geo.MIN_POINTS})")
    if np.ptp(lat) > 1.0 or np.ptp(np.degrees(np.unwrap(np.radians(lon)))) > 1.0:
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
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(path, None, f"cannot read GPX ({exc})") from None
    pts = root.findall(".//{*}trkpt") or root.findall(".//{*}rtept")
    if not pts:
        raise InputError(path, "trkpt", "no track points (trkpt) in the GPX file")
    lat, lon, ele = [], [], []
    for k, p in enumerate(pts, 1):
        try:
            lat.append(float(p.get("lat")))
            lon.append(float(p.get("lon")))
        except (TypeError, ValueError):
            raise InputError(path, f"trkpt {k}", "lat/lon attribute missing or not a number") from None
        e = p.find("{*}ele")
        ele.append(float(e.text) if e is not None and e.text and _is_number(e.text.strip()) else math.nan)
    ele = np.array(ele)
    return np.array(lat), np.array(lon), (ele if np.all(np.isfinite(ele)) else None)


def import_gps(path, *, closed=None, smooth_m=None, ds=DEFAULT_DS_M, name=None, allow_crossing=False) -> Track:
    """Read a GPS trace: a CSV with ``lat_deg,lon_deg[,alt_m]`` columns, or a ``.gpx`` track.

    Column names accepted: latitude ``lat_deg``, ``lat``, ``latitude``; longitude ``lon_deg``,
    ``lon``, ``lng``, ``longitude``; elevation ``alt_m``, ``ele_m``, ``elevation_m``,
    ``height_m``, ``alt``, ``ele``, ``elevation``.  Without a header: ``lat, lon[, alt]``.
    Other columns (time, speed, ...) are ignored.
    """
    path = Path(path)
    smooth_m = DEFAULT_SMOOTH_M["gps"] if smooth_m is None else smooth_m
    if path.suffix.lower() == ".gpx":
        lat, lon, alt = _read_gpx(path)
    else:
        table = read_table(path)
        ila = _require(table, ("lat_deg", "latitude_deg", "lat", "latitude"), "latitude", 0)
        ilo = _require(table, ("lon_deg", "lng_deg", "longitude_deg", "lon", "lng", "long", "longitude"),
                       "longitude", 1)
        ial = table.find(("alt_m", "altitude_m", "elevation_m", "ele_m", "height_m", "h_m", "alt", "altitude",
                          "elevation", "ele", "height"))
        if ial is None and not table.header and len(table.names) >= 3:
            ial = 2
        lat, lon = table.column(ila, table.names[ila]), table.column(ilo, table.names[ilo])
        alt = table.column(ial, table.names[ial]) if ial is not None else None
    return track_from_latlon(lat, lon, alt, closed=closed, smooth_m=smooth_m, ds=ds, name=name or path.stem,
                             source=str(path), allow_crossing=allow_crossing)


# ---------------------------------------------------------------------------------------------
# logged lap

def distance_from_time(t_s, v_mps):
    """Distance travelled [m] at each sample: the trapezoidal integral of speed over time."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(v_mps, dtype=float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])


def log_curvature(v_mps, ay_mps2=None, yaw_rate_radps=None, v_min_mps=DEFAULT_V_MIN_MPS):
    """Path curvature from logged channels: ``ay / v**2`` or ``r / v`` (left positive).

    Parameters
    ----------
    v_mps : array_like
        Speed [m/s].
    ay_mps2 : array_like, optional
        Lateral acceleration [m/s^2], positive to the left.
    yaw_rate_radps : array_like, optional
        Yaw rate [rad/s], positive counter-clockwise (used when ``ay_mps2`` is None).
    v_min_mps : float
        Below this speed the quotient is noise: those samples get no curvature.

    Returns
    -------
    curvature_1pm : numpy.ndarray
        Curvature [1/m]; NaN where ``v < v_min_mps``.
    """
    v = np.asarray(v_mps, dtype=float)
    ok = v >= v_min_mps
    vs = np.where(ok, v, 1.0)
    if ay_mps2 is not None:
        k = np.asarray(ay_mps2, dtype=float) / vs**2
    elif yaw_rate_radps is not None:
        k = np.asarray(yaw_rate_radps, dtype=float) / vs
    else:
        raise ValueError("need ay_mps2 or yaw_rate_radps")
    return np.where(ok, k, np.nan)


def _fill_gaps(values, closed):
    """Fill NaN by linear interpolation (periodic if ``closed``)."""
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    if ok.all():
        return v
    idx = np.arange(len(v))
    if closed:
        return np.interp(idx, idx[ok], v[ok], period=len(v))
    return np.interp(idx, idx[ok], v[ok])


def track_from_log(v_mps, *, s_m=None, t_s=None, ay_mps2=None, yaw_rate_radps=None, closed=True,
                   smooth_m=DEFAULT_SMOOTH_M["log"], ds=DEFAULT_DS_M, v_min_mps=DEFAULT_V_MIN_MPS,
                   name="track", source="<log>") -> Track:
    """A station track from a logged lap: curvature ``ay/v^2`` (or ``r/v``) against distance.

    Parameters
    ----------
    v_mps : array_like
        Speed [m/s] at each sample (>= 0; small negative values from sensor noise are read as 0).
    s_m : array_like, optional
        Distance along the lap [m] (non-decreasing).  If None, the distance is integrated from
        ``t_s`` and the speed.
    t_s : array_like, optional
        Time [s] (strictly increasing); used when ``s_m`` is None.
    ay_mps2 : array_like, optional
        Lateral acceleration [m/s^2], left positive (preferred when both are given).
    yaw_rate_radps : array_like, optional
        Yaw rate [rad/s], counter-clockwise positive.
    closed : bool
        The log is one lap (its end is its start): the filter wraps round.
    smooth_m : float
        Standard deviation of the Gaussian filter along the distance [m].
    ds : float
        Station spacing [m].
    v_min_mps : float
        Samples slower than this carry no curvature; the gap is bridged by the filter or by
        linear interpolation.  At most half the lap may be that slow.

    Returns
    -------
    Track
        Stations with the filtered curvature; ``meta`` holds ``raw_s_m`` /
        ``raw_curvature_1pm`` (per sample) and ``x_m``, ``y_m`` integrated from the curvature
        (a picture of the line: closed laps are closed by spreading the drift).
    """
    _check_width(smooth_m, ds, source)
    v = np.asarray(v_mps, dtype=float).ravel()
    n = len(v)
    if n < geo.MIN_POINTS:
        raise InputError(source, "samples", f"too few samples: {n} (a lap needs at least {geo.MIN_POINTS})")

    def arr(a, label):
        a = np.asarray(a, dtype=float).ravel()
        if len(a) != n:
            raise InputError(source, label, f"has {len(a)} values for {n} speed samples")
        bad = np.nonzero(~np.isfinite(a))[0]
        if len(bad):
            raise InputError(source, f"sample {bad[0] + 1} {label}", "not a finite number (NaN or inf)")
        return a

    v = arr(v, "speed")
    if np.any(v < -v_min_mps):
        raise InputError(source, f"sample {int(np.argmax(v < -v_min_mps)) + 1} speed",
                         "speed must not be negative (the car reverses?)")
    v = np.maximum(v, 0.0)            # sensor noise round a standstill
    if s_m is not None:
        s = arr(s_m, "distance")
        back = np.nonzero(np.diff(s) < 0)[0]
        if len(back):
            raise InputError(source, f"sample {back[0] + 2} distance", "distance must not decrease")
    elif t_s is not None:
        t = arr(t_s, "time")
        back = np.nonzero(np.diff(t) <= 0)[0]
        if len(back):
            raise InputError(source, f"sample {back[0] + 2} time",
                             "time must increase strictly (duplicate or out-of-order sample)")
        s = distance_from_time(t, v)
    else:
        raise InputError(source, "distance", "a log needs a distance or a time channel")
    if ay_mps2 is not None:
        kap = log_curvature(v, ay_mps2=arr(ay_mps2, "lateral acceleration"), v_min_mps=v_min_mps)
    elif yaw_rate_radps is not None:
        kap = log_curvature(v, yaw_rate_radps=arr(yaw_rate_radps, "yaw rate"), v_min_mps=v_min_mps)
    else:
        raise InputError(source, "lateral acceleration", "a log needs a lateral acceleration or a yaw rate channel")
    s = s - s[0]
    length = float(s[-1])
    if not length > 0:
        raise InputError(source, "distance", "the log covers no distance")
    ok = np.isfinite(kap)
    if ok.mean() < 0.5:
        raise InputError(source, "speed", f"below {v_min_mps:g} m/s over {100 * (1 - ok.mean()):.0f} % of the "
                         "samples: too slow to read a curvature from")
    # bin the samples onto an even working grid, then the (masked) Gaussian filter
    step = np.diff(s)
    h = min(ds, 0.25 * smooth_m) if smooth_m > 0 else min(ds, float(np.median(step[step > 0])))
    n_grid = max(int(math.ceil(length / h - 1e-9)), 3)
    h = length / n_grid
    idx = np.rint(s / h).astype(int)
    if closed:
        idx %= n_grid
        size = n_grid
    else:
        size = n_grid + 1
    wsum = np.bincount(idx[ok], minlength=size).astype(float)
    ksum = np.bincount(idx[ok], weights=kap[ok], minlength=size)
    with np.errstate(invalid="ignore", divide="ignore"):
        cell = np.where(wsum > 0, ksum / np.where(wsum > 0, wsum, 1.0), 0.0)
    k = geo.smooth_gaussian(cell, h, smooth_m, closed, weights=wsum)
    k = _fill_gaps(k, closed)
    s_grid = np.arange(size) * h
    if closed:
        s_grid = np.append(s_grid, length)
        k = np.append(k, k[0])
    n_out = max(int(math.ceil(length / ds - 1e-9)), 2)
    s_out = np.linspace(0.0, length, n_out + 1)
    k_out = np.interp(s_out, s_grid, k)
    if closed:
        k_out[-1] = k_out[0]
    _, x, y = geo.heading_and_position(s_out, k_out, closed=closed)
    out = {"s_m": s_out, "curvature_1pm": k_out, "x_m": x, "y_m": y, "raw_s_m": s, "raw_curvature_1pm": kap}
    return _station_track(out, name=name, closed=closed, source=source, kind="log", smooth_m=smooth_m,
                          meta={"xy_from": "integrated curvature", "v_min_mps": float(v_min_mps)})


_LOG_DIST = ("s_m", "distance_m", "dist_m", "s", "distance", "dist")
_LOG_TIME = ("t_s", "time_s", "t", "time")
_LOG_SPEED = {"v_mps": 1.0, "speed_mps": 1.0, "v": 1.0, "speed": 1.0, "v_kph": 1 / 3.6, "v_kmh": 1 / 3.6,
              "speed_kph": 1 / 3.6, "speed_kmh": 1 / 3.6}
_LOG_AY = {"ay_mps2": 1.0, "ay": 1.0, "lat_acc_mps2": 1.0, "acc_lat_mps2": 1.0, "a_lat_mps2": 1.0,
           "ay_g": G0_MPS2, "lat_acc_g": G0_MPS2, "acc_lat_g": G0_MPS2}
_LOG_YAW = {"yaw_rate_radps": 1.0, "r_radps": 1.0, "yawrate_radps": 1.0, "yaw_rate": 1.0,
            "yaw_rate_degps": math.pi / 180, "r_degps": math.pi / 180, "yawrate_degps": math.pi / 180}


def _find_scaled(table, table_aliases):
    for name, factor in table_aliases.items():
        if name in table.names:
            return table.names.index(name), factor
    return None, None


def import_log(path, *, closed=True, smooth_m=None, ds=DEFAULT_DS_M, name=None,
               v_min_mps=DEFAULT_V_MIN_MPS) -> Track:
    """Read a logged lap CSV: distance or time, speed, and lateral acceleration or yaw rate.

    A header row is required.  Columns (first match wins): distance ``s_m``, ``distance_m``;
    time ``t_s``, ``time_s``; speed ``v_mps``, ``speed_mps`` or ``v_kph``, ``speed_kph``;
    lateral acceleration ``ay_mps2`` or ``ay_g`` (left positive); yaw rate ``yaw_rate_radps`` or
    ``yaw_rate_degps`` (counter-clockwise positive).  See :func:`track_from_log`.
    """
    table = read_table(path)
    src = table.source
    if not table.header:
        raise InputError(src, "header", "a log needs a header row naming its channels (e.g. t_s,v_mps,ay_mps2)")
    iv, fv = _find_scaled(table, _LOG_SPEED)
    if iv is None:
        raise InputError(src, "header", f"no speed column (expected one of: {', '.join(_LOG_SPEED)})")
    v = table.column(iv, table.names[iv]) * fv
    isd, it = table.find(_LOG_DIST), table.find(_LOG_TIME)
    if isd is None and it is None:
        raise InputError(src, "header", f"no distance or time column (expected one of: "
                         f"{', '.join(_LOG_DIST + _LOG_TIME)})")
    s = table.column(isd, table.names[isd]) if isd is not None else None
    t = table.column(it, table.names[it]) if s is None else None
    iay, fay = _find_scaled(table, _LOG_AY)
    iyr, fyr = _find_scaled(table, _LOG_YAW)
    if iay is None and iyr is None:
        raise InputError(src, "header", f"no lateral acceleration or yaw rate column (expected one of: "
                         f"{', '.join(list(_LOG_AY) + list(_LOG_YAW))})")
    ay = table.column(iay, table.names[iay]) * fay if iay is not None else None
    yr = table.column(iyr, table.names[iyr]) * fyr if ay is None else None
    return track_from_log(v, s_m=s, t_s=t, ay_mps2=ay, yaw_rate_radps=yr, closed=closed,
                          smooth_m=DEFAULT_SMOOTH_M["log"] if smooth_m is None else smooth_m, ds=ds,
                          v_min_mps=v_min_mps, name=name or Path(path).stem, source=src)


# ---------------------------------------------------------------------------------------------
# cone maps

def _dist_matrix(p):
    return np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])


def _two_opt(dm, tour):
    """Improve a closed tour (indices into the distance matrix ``dm``) by 2-opt moves."""
    tour = np.array(tour)
    n = len(tour)
    if n < 4:
        return tour
    for _ in range(10 * n):
        improved = False
        for i in range(n - 2):
            a, b = tour[i], tour[i + 1]
            c = tour[i + 2:]
            d = np.roll(tour, -1)[i + 2:]
            delta = dm[a, c] + dm[b, d] - dm[a, b] - dm[c, d]
            if i == 0:
                delta = delta[:-1] if len(delta) > 1 else delta[:0]
            if len(delta) == 0:
                continue
            j = int(np.argmin(delta))
            if delta[j] < -1e-9:
                jj = i + 2 + j
                tour[i + 1: jj + 1] = tour[i + 1: jj + 1][::-1]
                improved = True
        if not improved:
            break
    return tour


def _nearest_neighbour(dm, start):
    n = len(dm)
    seen = np.zeros(n, bool)
    tour = [start]
    seen[start] = True
    for _ in range(n - 1):
        d = np.where(seen, np.inf, dm[tour[-1]])
        nxt = int(np.argmin(d))
        tour.append(nxt)
        seen[nxt] = True
    return np.array(tour)


def order_cones(points, closed, start=None):
    """Order cones of one side along the track (shortest tour: nearest neighbour + 2-opt).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Cone positions [m], in any order.
    closed : bool
        The side is a loop (else an open path, ordered from the end nearest ``start``).
    start : array_like, shape (2,), optional
        A point near the start of the track [m].

    Returns
    -------
    numpy.ndarray
        The indices of ``points`` in order along the side (the listed order is kept when it is
        already as short as the found tour).
    """
    p = np.asarray(points, dtype=float)
    n = len(p)
    dm = _dist_matrix(p)
    if not closed:
        # a dummy node at zero distance from all turns the open path into a closed tour
        dm = np.pad(dm, ((0, 1), (0, 1)))
    first = 0 if start is None else int(np.argmin(np.hypot(*(p - np.asarray(start, float)).T)))
    candidates = []
    listed = np.arange(n)
    nn = _nearest_neighbour(dm[:n, :n], first)
    for tour in (listed, nn):
        if not closed:
            tour = np.append(tour, n)
        candidates.append(_two_opt(dm, tour))

    def length(t):
        return float(np.sum(dm[t, np.roll(t, -1)]))

    best = min(candidates, key=length)
    if abs(length(candidates[0]) - length(best)) < 1e-9:
        best = candidates[0]
    if not closed:
        k = int(np.nonzero(best == n)[0][0])
        best = np.concatenate([best[k + 1:], best[:k]])
        if start is not None:
            s = np.asarray(start, float)
            if np.hypot(*(p[best[-1]] - s)) < np.hypot(*(p[best[0]] - s)):
                best = best[::-1]
    return best


def _inside(points, poly):
    return geo.points_in_polygon(points[:, 0], points[:, 1], poly[:, 0], poly[:, 1])


def _two_means(p, iters=50):
    dm = _dist_matrix(p)
    i, j = np.unravel_index(int(np.argmax(dm)), dm.shape)
    centres = p[[i, j]].copy()
    lab = np.zeros(len(p), int)
    for _ in range(iters):
        new = np.argmin(np.hypot(p[:, None, 0] - centres[None, :, 0], p[:, None, 1] - centres[None, :, 1]), axis=1)
        if np.all(new == lab) and _ > 0:
            break
        lab = new
        for c in (0, 1):
            if np.any(lab == c):
                centres[c] = p[lab == c].mean(axis=0)
    return lab


def detect_skidpad(left, right, tol=0.05):
    """Recognise a skid-pad cone map: two pairs of concentric cone circles (a figure 8).

    The cones of both sides are split into two groups (2-means, then each cone to the circle of
    its side it fits best); each group's left and right cones are fitted with a least-squares
    circle (:func:`~qsslap.geometry.fit_circle`).  It is a skid pad when every fit's residual is
    below ``tol`` times its radius, each group's two circles are concentric (centres within 10 %
    of the radius) with distinct radii (inner and outer ring), and the two groups' centres are
    1.5 to 2.5 centre-line radii apart.  Listing order plays no part.

    Returns
    -------
    list of dict or None
        None when it is not a skid pad; else one dict per circle with ``centre`` (x, y) [m],
        ``r_inner_m``, ``r_outer_m``, ``r_centre_m`` (their mean: the centre-line radius),
        ``rms_m`` (largest fit residual), ``direction`` (+1: the car turns left round it, i.e.
        the left cones are the inner ring; -1: right) and ``n_cones``.
    """
    left = np.asarray(left, dtype=float)
    right = np.asarray(right, dtype=float)
    if len(left) < 8 or len(right) < 8:
        return None
    p = np.vstack([left, right])
    side = np.r_[np.zeros(len(left), int), np.ones(len(right), int)]
    lab = _two_means(p)
    fits = {}
    for _ in range(10):
        fits = {}
        for c in (0, 1):
            for sd in (0, 1):
                sel = (lab == c) & (side == sd)
                if sel.sum() < 4:
                    return None
                fits[c, sd] = geo.fit_circle(p[sel, 0], p[sel, 1], refine=False)
        res = np.empty((len(p), 2))
        for c in (0, 1):
            xc = np.array([fits[c, sd][0] for sd in side])
            yc = np.array([fits[c, sd][1] for sd in side])
            rr = np.array([fits[c, sd][2] for sd in side])
            res[:, c] = np.abs(np.hypot(p[:, 0] - xc, p[:, 1] - yc) - rr)
        new = np.argmin(res, axis=1)
        if np.all(new == lab):
            break
        lab = new
    if max(fits[key][3] / fits[key][2] for key in fits) > 2 * tol:
        return None
    fits = {(c, sd): geo.fit_circle(p[(lab == c) & (side == sd), 0], p[(lab == c) & (side == sd), 1])
            for c in (0, 1) for sd in (0, 1)}
    circles = []
    for c in (0, 1):
        (xl, yl, rl, el), (xr, yr, rr, er) = fits[c, 0], fits[c, 1]
        rm = 0.5 * (rl + rr)
        if max(el / rl, er / rr) > tol:
            return None
        if math.hypot(xl - xr, yl - yr) > 0.1 * rm or abs(rl - rr) < 0.05 * rm:
            return None
        circles.append({"centre": (0.5 * (xl + xr), 0.5 * (yl + yr)), "r_inner_m": min(rl, rr),
                        "r_outer_m": max(rl, rr), "r_centre_m": rm, "rms_m": max(el, er),
                        "direction": 1 if rl < rr else -1, "n_cones": int(np.sum(lab == c))})
    (x0, y0), (x1, y1) = circles[0]["centre"], circles[1]["centre"]
    rc = 0.5 * (circles[0]["r_centre_m"] + circles[1]["r_centre_m"])
    if not 1.5 * rc <= math.hypot(x1 - x0, y1 - y0) <= 2.5 * rc:
        return None
    return circles


def skidpad_track(circles, *, circle="right", ds=DEFAULT_DS_M, name="skidpad", source="<cones>") -> Track:
    """The timed skid-pad circle as a closed station track of constant curvature.

    Parameters
    ----------
    circles : list of dict
        From :func:`detect_skidpad`.
    circle : {"right", "left"}
        Which circle: the one the car turns right round (driven first and timed on lap 2 under
        FSAE D.10) or left round (lap 4).  Both give the same time for a symmetric car.
    ds : float
        Station spacing [m].

    Returns
    -------
    Track
        One lap of the circle (length ``2 pi r``, curvature ``+-1/r`` with ``r`` the fitted
        centre-line radius), starting where the two circles meet; ``meta["skidpad"]`` holds
        both circles' fits.
    """
    if circle not in ("right", "left"):
        raise InputError(source, "circle", f"must be right or left, got {circle!r}")
    want = -1 if circle == "right" else 1
    pick = [c for c in circles if c["direction"] == want] or [circles[0 if want == -1 else 1]]
    c = pick[0]
    other = circles[1] if c is circles[0] else circles[0]
    r = c["r_centre_m"]
    xc, yc = c["centre"]
    a0 = math.atan2(other["centre"][1] - yc, other["centre"][0] - xc)  # towards the crossing point
    length = 2 * math.pi * r
    n = max(int(math.ceil(length / ds - 1e-9)), 8)
    s = np.linspace(0.0, length, n + 1)
    d = c["direction"]
    ang = a0 + d * s / r
    x, y = xc + r * np.cos(ang), yc + r * np.sin(ang)
    x[-1], y[-1] = x[0], y[0]
    k = np.full(n + 1, d / r)
    out = {"s_m": s, "curvature_1pm": k, "x_m": x, "y_m": y,
           "w_left_m": np.full(n + 1, (r - c["r_inner_m"]) if d > 0 else (c["r_outer_m"] - r)),
           "w_right_m": np.full(n + 1, (c["r_outer_m"] - r) if d > 0 else (r - c["r_inner_m"]))}
    info = {"circle": "left" if d > 0 else "right", "radius_m": r, "circles": circles}
    return _station_track(out, name=name, closed=True, source=source, kind="cones", smooth_m=0.0,
                          meta={"skidpad": info})


def _dtw_pairs(a, b):
    """Monotone pairing of two point sequences minimising the summed squared distance (DTW)."""
    n, m = len(a), len(b)
    cost = (a[:, None, 0] - b[None, :, 0]) ** 2 + (a[:, None, 1] - b[None, :, 1]) ** 2
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for dsum in range(2, n + m + 1):
        i = np.arange(max(1, dsum - m), min(n, dsum - 1) + 1)
        j = dsum - i
        best = np.minimum(np.minimum(acc[i - 1, j - 1], acc[i - 1, j]), acc[i, j - 1])
        acc[i, j] = cost[i - 1, j - 1] + best
    i, j = n, m
    path = []
    while i > 0 and j > 0:
        path.append((i - 1, j - 1))
        opts = (acc[i - 1, j - 1], acc[i - 1, j], acc[i, j - 1])
        k = int(np.argmin(opts))
        if k == 0:
            i, j = i - 1, j - 1
        elif k == 1:
            i -= 1
        else:
            j -= 1
    path.reverse()
    return np.array(path)


def _dedupe(p):
    """Drop exact repeats of a point (keeping the first), in order."""
    _, first = np.unique(np.round(p, 9), axis=0, return_index=True)
    return p[np.sort(first)]


def _cone_array(points, source, label):
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError(source, label, "cones must be a list of [x, y] pairs of numbers") from None
    if p.size == 0:
        return np.zeros((0, 2))
    if p.ndim != 2 or p.shape[1] < 2:
        raise InputError(source, label, "cones must be a list of [x, y] pairs of numbers")
    p = p[:, :2]
    bad = np.nonzero(~np.all(np.isfinite(p), axis=1))[0]
    if len(bad):
        raise InputError(source, f"{label}[{bad[0]}]", "cone position is not a finite number")
    return p


def track_from_cones(left, right, *, closed=None, start=None, smooth_m=DEFAULT_SMOOTH_M["cones"],
                     ds=DEFAULT_DS_M, name="track", source="<cones>", circle="right",
                     allow_crossing=False) -> Track:
    """A station track from a cone map: the centre line between the left and the right cones.

    Steps: a skid pad is recognised first (:func:`detect_skidpad` then :func:`skidpad_track`);
    otherwise each side is ordered along the track (:func:`order_cones`), both are put in the
    driving direction (left cones on the left; for a closed lap the left side is the inner one
    when the lap runs counter-clockwise), resampled every :data:`CONE_RESAMPLE_M`, started at the points nearest
    ``start`` and paired monotonically (dynamic time warping, least summed squared distance).
    The midpoints of the pairs are the centre line (and half the pair distances its widths),
    which then goes through :func:`track_from_xy`.

    Parameters
    ----------
    left, right : array_like, shape (n, 2)
        Cone positions [m] on the car's left and right, in any order.
    closed : bool or None
        A closed lap (trackdrive) or an open run (acceleration).  None: closed when the two
        sides nest (one inside the other) and form loops without a jump.
    start : array_like, shape (2,), optional
        A point at the start line [m] (default: the first left cone).
    smooth_m, ds, name, source, allow_crossing
        As for :func:`track_from_xy`.
    circle : {"right", "left"}
        For a skid pad, which circle to import.
    """
    left = _dedupe(_cone_array(left, source, "cones_left"))
    right = _dedupe(_cone_array(right, source, "cones_right"))
    for label, p in (("cones_left", left), ("cones_right", right)):
        if len(p) == 0:
            raise InputError(source, label, "no cones on this side: a centre line needs cones on both sides")
        if len(p) < 3:
            raise InputError(source, label, f"only {len(p)} cone(s) on this side: need at least 3")
    _check_width(smooth_m, ds, source)
    if circle not in ("right", "left"):
        raise InputError(source, "circle", f"must be right or left, got {circle!r}")
    circles = detect_skidpad(left, right)
    if circles is not None:
        track = skidpad_track(circles, circle=circle, ds=ds, name=name, source=source)
        track.meta.update(cones_left=left, cones_right=right)
        return track
    start = left[0] if start is None else np.asarray(start, dtype=float)
    pl = pr = None
    if closed is None or closed:
        pl, pr = left[order_cones(left, True, start)], right[order_cones(right, True, start)]
    if closed is None:
        nested = max(np.mean(_inside(pl, pr)), np.mean(_inside(pr, pl))) >= 0.8
        even = all(geo.steps(*q.T, closed=True).max() <= 4.0 * np.median(geo.steps(*q.T, closed=True))
                   for q in (pl, pr))
        closed = bool(nested and even)
    if not closed:
        pl, pr = left[order_cones(left, False, start)], right[order_cones(right, False, start)]
    if closed:
        if geo.signed_area(*pl.T) < 0:
            pl = pl[::-1]
        if geo.signed_area(*pr.T) < 0:
            pr = pr[::-1]
        left_inner = np.mean(_inside(pl, pr)) > np.mean(_inside(pr, pl))
        if not left_inner:                      # the lap runs clockwise
            pl, pr = pl[::-1], pr[::-1]
    else:
        if np.hypot(*(pr[0] - pl[0])) > np.hypot(*(pr[-1] - pl[0])):
            pr = pr[::-1]
    geo.check_polyline(pl[:, 0], pl[:, 1], source, closed, min_points=3)
    geo.check_polyline(pr[:, 0], pr[:, 1], source, closed, min_points=3)
    _, lx, ly, _ = geo.resample(pl[:, 0], pl[:, 1], CONE_RESAMPLE_M, closed)
    _, rx, ry, _ = geo.resample(pr[:, 0], pr[:, 1], CONE_RESAMPLE_M, closed)
    a, b = np.column_stack([lx, ly]), np.column_stack([rx, ry])
    if closed:
        a = np.roll(a, -int(np.argmin(np.hypot(*(a - start).T))), axis=0)
        b = np.roll(b, -int(np.argmin(np.hypot(*(b - start).T))), axis=0)
    pairs = _dtw_pairs(a, b)
    pa, pb = a[pairs[:, 0]], b[pairs[:, 1]]
    mid = 0.5 * (pa + pb)
    half = 0.5 * np.hypot(*(pa - pb).T)
    keep = [0]
    for k in range(1, len(mid)):                  # thin to >= 0.25 m steps
        if np.hypot(*(mid[k] - mid[keep[-1]])) >= 0.25:
            keep.append(k)
    keep = np.array(keep)
    if closed and np.hypot(*(mid[keep[-1]] - mid[0])) < 0.25:
        keep = keep[:-1]
    mid, half = mid[keep], half[keep]
    return track_from_xy(mid[:, 0], mid[:, 1], closed=closed, smooth_m=smooth_m, ds=ds, name=name, source=source,
                         w_left_m=half, w_right_m=half, allow_crossing=allow_crossing, kind="cones",
                         meta={"cones_left": left, "cones_right": right})


def import_cones(path, *, closed=None, smooth_m=None, ds=DEFAULT_DS_M, name=None, circle="right",
                 allow_crossing=False) -> Track:
    """Read a cone map (YAML, AMZ fssim layout) and build its centre line.

    Keys: ``cones_left`` and ``cones_right`` (lists of ``[x, y]`` [m]); optional
    ``cones_orange_big`` (the start/finish gate: its centre is the start) or
    ``starting_pose_front_wing`` (``[x, y, yaw]``, used as the start when there is no gate);
    other keys are ignored.  See :func:`track_from_cones`.
    """
    path = Path(path)
    try:
        import yaml
    except ImportError:  # pragma: no cover - pyyaml is a dependency
        raise InputError(path, None, "reading a cone map needs PyYAML (pip install pyyaml)") from None
    try:
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=loader)
    except OSError as exc:
        raise InputError(path, None, f"cannot read file ({exc.strerror})") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(path, None, f"not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise InputError(path, None, "expected a mapping with cones_left and cones_right")
    for key in ("cones_left", "cones_right"):
        if not data.get(key):
            raise InputError(path, key, "no cones on this side: a centre line needs cones on both sides")
    start = None
    gate = data.get("cones_orange_big")
    if gate:
        g = _cone_array(gate, path, "cones_orange_big")
        start = g.mean(axis=0)
    elif data.get("starting_pose_front_wing"):
        pose = _cone_array([data["starting_pose_front_wing"]], path, "starting_pose_front_wing")
        start = pose[0]
    return track_from_cones(data["cones_left"], data["cones_right"], closed=closed, start=start,
                            smooth_m=DEFAULT_SMOOTH_M["cones"] if smooth_m is None else smooth_m, ds=ds,
                            name=name or path.stem, source=str(path), circle=circle,
                            allow_crossing=allow_crossing)


# ---------------------------------------------------------------------------------------------
# dispatch

def detect_kind(path) -> str:
    """Guess the kind of a track data file from its extension and column names."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext in (".yaml", ".yml"):
        return "cones"
    if ext == ".gpx":
        return "gps"
    table = read_table(path)
    names = set(table.names)
    if names & {"lat_deg", "lat", "latitude", "latitude_deg"}:
        return "gps"
    if names & (set(_LOG_SPEED)) and names & (set(_LOG_AY) | set(_LOG_YAW)):
        return "log"
    if names & {"x_m", "x"} or not table.header:
        return "xy"
    raise InputError(path, "header", f"cannot tell what kind of track data this is (columns: {', '.join(table.names)});"
                     " give --kind xy|gps|log|cones")


def import_track(path, kind=None, **options) -> Track:
    """Import a track data file of ``kind`` (``xy``, ``gps``, ``log``, ``cones``; None: guess).

    ``options`` are passed to the importer (``closed``, ``smooth_m``, ``ds``, ``name``, and
    per kind ``allow_crossing``, ``v_min_mps``, ``circle``); None values are dropped.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(path, None, "no such file")
    kind = detect_kind(path) if kind is None else kind
    funcs = {"xy": import_xy, "gps": import_gps, "log": import_log, "cones": import_cones}
    if kind not in funcs:
        raise InputError(path, "kind", f"unknown kind {kind!r} (expected one of: {', '.join(KINDS)})")
    options = {k: v for k, v in options.items() if v is not None}
    if kind == "log":
        options.pop("allow_crossing", None)
    if kind != "cones":
        options.pop("circle", None)
    if kind != "log":
        options.pop("v_min_mps", None)
    return funcs[kind](path, **options)
