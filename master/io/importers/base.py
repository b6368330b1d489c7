"""What the track importers share: the defaults, the argument checks, the station track built."""

from __future__ import annotations

import numpy as np

from qsslap_vehicle.errors import ArgumentTypeError

from ...model.limits import check_ds, check_smooth
from ...model.track import Track

DEFAULT_DS_M = 1.0  #: station spacing of an imported track [m]
#: default smoothing width (Gaussian standard deviation along the line) per kind [m]
#: (a log's curvature is already that of the driven line, and a lap time reacts to every metre a
#: tight corner is spread over, so its filter is narrow)
DEFAULT_SMOOTH_M = {"xy": 5.0, "gps": 5.0, "log": 0.5, "cones": 3.0}
DEFAULT_V_MIN_MPS = 3.0  #: below this speed a logged sample gives no curvature [m/s]


def check_width(smooth_m, ds, source, closed=None):
    """Reject a station spacing ``ds`` [m] that is not a number >= ``limits.MIN_DS_M`` or a filter
    width ``smooth_m`` [m] that is < 0 or above ``limits.MAX_SMOOTH_M``
    (:class:`~qsslap_vehicle.errors.ArgumentError`, ``.argument`` ``ds`` / ``smooth_m``), and a
    ``closed`` that is not None (decided from the data), True or False (:func:`check_closed`)."""
    check_closed(closed, source)
    check_ds(ds, "ds", source, what="station spacing")
    check_smooth(smooth_m, "smooth_m", source)


def check_closed(closed, source=None):
    """``closed`` must be None, True or False (a numpy bool too): ``"no"`` or 0 would read as a
    lap or a run by its truth value (:class:`~qsslap_vehicle.errors.ArgumentTypeError` ``closed``)."""
    if closed is not None and not isinstance(closed, (bool, np.bool_)):
        raise ArgumentTypeError("closed", f"must be True (a lap), False (an open run) or None (from the data), "
                                f"got {type(closed).__name__} {closed!r}", source)


def station_track(out, *, name, closed, source, kind, smooth_m, meta=None) -> Track:
    """The station :class:`~qsslap.model.track.Track` of an importer's result ``out``.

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
