"""What the track importers share: the defaults, the argument checks, the station track built."""

from __future__ import annotations

import math

import numpy as np

from qsslap_vehicle.errors import InputError

from ...track import Track

DEFAULT_DS_M = 1.0  #: station spacing of an imported track [m]
#: default smoothing width (Gaussian standard deviation along the line) per kind [m]
#: (a log's curvature is already that of the driven line, and a lap time reacts to every metre a
#: tight corner is spread over, so its filter is narrow)
DEFAULT_SMOOTH_M = {"xy": 5.0, "gps": 5.0, "log": 0.5, "cones": 3.0}
DEFAULT_V_MIN_MPS = 3.0  #: below this speed a logged sample gives no curvature [m/s]


def check_width(smooth_m, ds, source):
    """Reject a station spacing ``ds`` [m] that is not > 0 or a filter width ``smooth_m`` [m] < 0."""
    if not (isinstance(ds, (int, float)) and math.isfinite(ds) and ds > 0):
        raise InputError(source, "ds", f"station spacing must be a positive number of metres, got {ds!r}")
    if not (isinstance(smooth_m, (int, float)) and math.isfinite(smooth_m) and smooth_m >= 0):
        raise InputError(source, "smooth", f"smoothing width must be a number of metres >= 0, got {smooth_m!r}")


def station_track(out, *, name, closed, source, kind, smooth_m, meta=None) -> Track:
    """The station :class:`~qsslap.track.Track` of an importer's result ``out``.

    ``out`` holds ``s_m`` [m] and ``curvature_1pm`` [1/m] and, where known, ``x_m``, ``y_m``,
    ``raw_s_m``, ``raw_curvature_1pm``, ``w_right_m``, ``w_left_m``, ``z_m``, which go into
    ``track.meta`` with ``kind``, ``smooth_m`` [m] and ``meta``.
    """
    m = {"kind": kind, "smooth_m": float(smooth_m)}
    for key in ("x_m", "y_m", "raw_s_m", "raw_curvature_1pm", "w_right_m", "w_left_m", "z_m"):
        if key in out:
            m[key] = np.asarray(out[key], dtype=float)
    m.update(meta or {})
    return Track(name, bool(closed), (), np.asarray(out["s_m"], dtype=float),
                 np.asarray(out["curvature_1pm"], dtype=float), source=str(source), meta=m)
