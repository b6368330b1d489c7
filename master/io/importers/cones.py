"""Cone maps (YAML, AMZ fssim layout): the centre line between the left and the right cones.

``docs/track-import.md``, "cones".  Each side is ordered as the shortest tour through its cones
and the two sides are paired by dynamic time warping (:mod:`qsslap.io.importers.ordering`); a skid pad is
recognised first and imports as its timed circle (:mod:`.skidpad`).
"""

from __future__ import annotations

import numpy as np

from qsslap_vehicle.errors import InputError, input_path, regular_file_size

from ...model.limits import MAX_CONE_MAP_BYTES, MAX_CONES_PER_SIDE, MAX_COORDINATE_M, MAX_DTW_CELLS
from ...model.track import Track
from . import geometry as geo
from .base import DEFAULT_DS_M, DEFAULT_SMOOTH_M, check_width
from .ordering import dtw_pairs, shortest_tour
from .skidpad import detect_skidpad, skidpad_track
from .xy import track_from_xy

CONE_RESAMPLE_M = 1.0  #: spacing of the cone boundaries when they are paired [m]
#: the order of one side's cones along the track (public name of the importers' API)
order_cones = shortest_tour


def _inside(points, poly):
    return geo.points_in_polygon(points[:, 0], points[:, 1], poly[:, 0], poly[:, 1])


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
    far = np.nonzero(np.any(np.abs(p) > MAX_COORDINATE_M, axis=1))[0]
    if len(far):
        raise InputError(source, f"{label}[{far[0]}]", f"cone position ({p[far[0], 0]:g}, {p[far[0], 1]:g}) m is "
                         f"beyond the limit of {MAX_COORDINATE_M:g} m (any frame on Earth is smaller)")
    return p


def track_from_cones(left, right, *, closed=None, start=None, smooth_m=DEFAULT_SMOOTH_M["cones"],
                     ds=DEFAULT_DS_M, name="track", source="<cones>", circle="right",
                     allow_crossing=False) -> Track:
    """A station track from a cone map: the centre line between the left and the right cones.

    Steps: a skid pad is recognised first (:func:`detect_skidpad` then :func:`skidpad_track`);
    otherwise each side is ordered along the track (:func:`qsslap.io.importers.ordering.shortest_tour`),
    both are put in the driving direction (left cones on the left; for a closed lap the left
    side is the inner one when the lap runs counter-clockwise), resampled every
    :data:`CONE_RESAMPLE_M`, started at the points nearest ``start`` and paired monotonically
    (:func:`qsslap.io.importers.ordering.dtw_pairs`: dynamic time warping, least summed squared distance).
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

    Returns
    -------
    Track
        As :func:`track_from_xy` (``meta`` with the half-widths ``w_right_m``, ``w_left_m`` [m]), or
        the timed circle of a skid pad (:func:`skidpad_track`).
    """
    left = _dedupe(_cone_array(left, source, "cones_left"))
    right = _dedupe(_cone_array(right, source, "cones_right"))
    for label, p in (("cones_left", left), ("cones_right", right)):
        if len(p) == 0:
            raise InputError(source, label, "no cones on this side: a centre line needs cones on both sides")
        if len(p) < 3:
            raise InputError(source, label, f"only {len(p)} cone(s) on this side: need at least 3")
        if len(p) > MAX_CONES_PER_SIDE:
            raise InputError(source, label, f"{len(p):,} cones on this side, more than the limit of "
                             f"{MAX_CONES_PER_SIDE:,}")
    check_width(smooth_m, ds, source, closed)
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
        pl, pr = left[shortest_tour(left, True, start)], right[shortest_tour(right, True, start)]
    if closed is None:
        nested = max(np.mean(_inside(pl, pr)), np.mean(_inside(pr, pl))) >= 0.8
        even = all(geo.steps(*q.T, closed=True).max() <= 4.0 * np.median(geo.steps(*q.T, closed=True))
                   for q in (pl, pr))
        closed = bool(nested and even)
    if not closed:
        pl, pr = left[shortest_tour(left, False, start)], right[shortest_tour(right, False, start)]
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
    side_m = [geo.polyline_length(q[:, 0], q[:, 1], closed) for q in (pl, pr)]
    cells = (side_m[0] / CONE_RESAMPLE_M + 1) * (side_m[1] / CONE_RESAMPLE_M + 1)
    if not cells <= MAX_DTW_CELLS:
        raise InputError(source, "cones", f"the sides are {side_m[0]:.4g} m and {side_m[1]:.4g} m long: pairing them "
                         f"needs {cells:.3g} cells, more than the limit of {MAX_DTW_CELLS:,} (two 4 km sides)")
    _, lx, ly, _ = geo.resample(pl[:, 0], pl[:, 1], CONE_RESAMPLE_M, closed)
    _, rx, ry, _ = geo.resample(pr[:, 0], pr[:, 1], CONE_RESAMPLE_M, closed)
    a, b = np.column_stack([lx, ly]), np.column_stack([rx, ry])
    if closed:
        a = np.roll(a, -int(np.argmin(np.hypot(*(a - start).T))), axis=0)
        b = np.roll(b, -int(np.argmin(np.hypot(*(b - start).T))), axis=0)
    pairs = dtw_pairs(a, b)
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
    path = input_path(path)
    check_width(DEFAULT_SMOOTH_M["cones"] if smooth_m is None else smooth_m, ds, path, closed)  # before reading
    try:
        import yaml
    except ImportError:  # pragma: no cover - pyyaml is a dependency
        raise InputError(path, None, "reading a cone map needs PyYAML (pip install pyyaml)") from None
    try:
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        regular_file_size(path, MAX_CONE_MAP_BYTES)  # a FIFO or a device is refused unopened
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
