"""Logged laps (CSV: distance or time, speed, lateral acceleration or yaw rate):
``docs/track-import.md``, "log".

The curvature is ``ay / v**2`` (or ``r / v``) per sample, binned along the distance and filtered;
the line's x/y are integrated from it (a picture, not a survey).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from qsslap_vehicle.constants import STANDARD_GRAVITY_MPS2 as G0_MPS2  # an accelerometer's g, for logs in g
from qsslap_vehicle.errors import InputError
from qsslap_vehicle.units import KMH_TO_MPS

from ...model.limits import (
    MAX_LAT_ACCEL_MPS2,
    MAX_MESH_NODES,
    check_mesh_size,
    check_smooth_for_line,
    check_track_length,
)
from ...model.track import Track
from ..tables import read_table
from . import geometry as geo
from .base import DEFAULT_DS_M, DEFAULT_SMOOTH_M, DEFAULT_V_MIN_MPS, check_width, station_track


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


def check_lateral(v_mps, ay_mps2=None, yaw_rate_radps=None, source="<log>", label=None):
    """Refuse a logged lateral acceleration (or yaw rate x speed) above ``limits.MAX_LAT_ACCEL_MPS2``.

    ``label(i)`` names sample i in the message (default ``sample <i + 1> ...``; a file reader
    passes ``line <n> <column>``).  Raises :class:`InputError` with the sample, its value and the limit.
    """
    v = np.abs(np.asarray(v_mps, dtype=float))
    if ay_mps2 is not None:
        a = np.abs(np.asarray(ay_mps2, dtype=float))
        what, channel = "lateral acceleration", "lateral acceleration"
    elif yaw_rate_radps is not None:
        a = np.abs(np.asarray(yaw_rate_radps, dtype=float)) * v
        what, channel = "yaw rate x speed", "yaw rate"
    else:
        return
    bad = np.nonzero(~(a <= MAX_LAT_ACCEL_MPS2))[0]
    if not len(bad):
        return
    i = int(bad[0])
    where = label(i) if label is not None else f"sample {i + 1} {channel}"
    value = (f"{a[i]:g} m/s^2" if ay_mps2 is not None else
             f"{a[i]:g} m/s^2 ({abs(float(np.asarray(yaw_rate_radps, dtype=float)[i])):g} rad/s at {v[i]:g} m/s)")
    raise InputError(source, where, f"{what} {value} is above the limit of {MAX_LAT_ACCEL_MPS2:g} m/s^2 (about 5 g): "
                     "a wrong unit or a sensor fault")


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
    name, source : str
        Track name; origin named in error messages.

    Returns
    -------
    Track
        Stations with the filtered curvature; ``meta`` holds ``raw_s_m`` /
        ``raw_curvature_1pm`` (per sample) and ``x_m``, ``y_m`` integrated from the curvature
        (a picture of the line: closed laps are closed by spreading the drift).
    """
    check_width(smooth_m, ds, source, closed)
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
        ay = arr(ay_mps2, "lateral acceleration")
        check_lateral(v, ay_mps2=ay, source=source)
        kap = log_curvature(v, ay_mps2=ay, v_min_mps=v_min_mps)
    elif yaw_rate_radps is not None:
        yr = arr(yaw_rate_radps, "yaw rate")
        check_lateral(v, yaw_rate_radps=yr, source=source)
        kap = log_curvature(v, yaw_rate_radps=yr, v_min_mps=v_min_mps)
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
    check_track_length(source, "distance", length)
    check_smooth_for_line(smooth_m, length, "smooth_m", source)
    check_mesh_size(length, ds, "ds", source)
    # bin the samples onto an even working grid, then the (masked) Gaussian filter
    step = np.diff(s)
    h = min(ds, 0.25 * smooth_m) if smooth_m > 0 else min(ds, float(np.median(step[step > 0])))
    if length / h > MAX_MESH_NODES:
        raise InputError(source, "distance", f"the log ({length:.4g} m) would need a working grid of "
                         f"{length / h:.3g} points at {h:.3g} m, more than the limit of {MAX_MESH_NODES:,}")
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
    return station_track(out, name=name, closed=closed, source=source, kind="log", smooth_m=smooth_m,
                          meta={"xy_from": "integrated curvature", "v_min_mps": float(v_min_mps)})


LOG_DIST = ("s_m", "distance_m", "dist_m", "s", "distance", "dist")
LOG_TIME = ("t_s", "time_s", "t", "time")
LOG_SPEED = {"v_mps": 1.0, "speed_mps": 1.0, "v": 1.0, "speed": 1.0, "v_kph": KMH_TO_MPS, "v_kmh": KMH_TO_MPS,
              "speed_kph": KMH_TO_MPS, "speed_kmh": KMH_TO_MPS}
LOG_AY = {"ay_mps2": 1.0, "ay": 1.0, "lat_acc_mps2": 1.0, "acc_lat_mps2": 1.0, "a_lat_mps2": 1.0,
           "ay_g": G0_MPS2, "lat_acc_g": G0_MPS2, "acc_lat_g": G0_MPS2}
LOG_YAW = {"yaw_rate_radps": 1.0, "r_radps": 1.0, "yawrate_radps": 1.0, "yaw_rate": 1.0,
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
    check_width(DEFAULT_SMOOTH_M["log"] if smooth_m is None else smooth_m, ds, path, closed)  # before reading
    table = read_table(path)
    src = table.source
    if not table.header:
        raise InputError(src, "header", "a log needs a header row naming its channels (e.g. t_s,v_mps,ay_mps2)")
    iv, fv = _find_scaled(table, LOG_SPEED)
    if iv is None:
        raise InputError(src, "header", f"no speed column (expected one of: {', '.join(LOG_SPEED)})")
    v = table.column(iv, table.names[iv]) * fv
    isd, it = table.find(LOG_DIST), table.find(LOG_TIME)
    if isd is None and it is None:
        raise InputError(src, "header", f"no distance or time column (expected one of: "
                         f"{', '.join(LOG_DIST + LOG_TIME)})")
    s = table.column(isd, table.names[isd]) if isd is not None else None
    t = table.column(it, table.names[it]) if s is None else None
    iay, fay = _find_scaled(table, LOG_AY)
    iyr, fyr = _find_scaled(table, LOG_YAW)
    if iay is None and iyr is None:
        raise InputError(src, "header", f"no lateral acceleration or yaw rate column (expected one of: "
                         f"{', '.join(list(LOG_AY) + list(LOG_YAW))})")
    ay = table.column(iay, table.names[iay]) * fay if iay is not None else None
    yr = table.column(iyr, table.names[iyr]) * fyr if ay is None else None
    col = iay if ay is not None else iyr
    check_lateral(v, ay_mps2=ay, yaw_rate_radps=yr, source=src,
                  label=lambda i: f"line {table.rows[i][0]} {table.names[col]}")
    return track_from_log(v, s_m=s, t_s=t, ay_mps2=ay, yaw_rate_radps=yr, closed=closed,
                          smooth_m=DEFAULT_SMOOTH_M["log"] if smooth_m is None else smooth_m, ds=ds,
                          v_min_mps=v_min_mps, name=name or Path(path).stem, source=src)
