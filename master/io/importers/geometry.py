"""Plane-curve geometry for tracks built from data: resampling, smoothing, curvature, checks.

Everything here is a pure function of numpy arrays (metres, radians, 1/m).  The pipeline
that turns a polyline into a station track is :func:`centreline`:

1. :func:`check_polyline` rejects malformed input (too few points, NaN, duplicate points, a line
   that doubles back) and, for a closed lap, :func:`close_loop` tidies the seam (a repeated first
   point, a tail that runs past the start) and checks that the line closes;
2. :func:`check_no_crossing` rejects a line that crosses itself (unless allowed);
3. :func:`resample` puts the points at an even spacing along the arc (for a closed lap the
   closing segment is part of the loop, so the grid is periodic and has no seam);
4. the resampled points are smoothed with the local-quadratic Gaussian of standard deviation
   ``smooth_m`` (:func:`smooth_positions`), which keeps the radius of arcs to a relative
   ``(smooth/R)**4 / 8``; the length along the line is measured on them, so noise does not
   lengthen the lap, and the working grid is taken as even along that length;
5. the curvature is the turning of the resampled polyline per grid step
   (:func:`turning_curvature`; its integral is the total turning, exactly: one turn for a lap)
   filtered with a Gaussian of standard deviation ``smooth_m`` along the arc
   (:func:`smooth_gaussian`).  The result is the true curvature convolved with that Gaussian:
   arcs of constant radius keep their radius, transitions and short corners are spread over a
   few ``smooth_m``.  For a closed lap the filter is circular, so the seam is like any other
   point; at the ends of an open line the kernel is renormalised over the line.

Signed curvature is left positive (counter-clockwise turning).  Ordering scattered points (cone
maps) into a polyline, and pairing two of them, is in :mod:`qsslap.io.importers.ordering`.
"""

from __future__ import annotations

import math

import numpy as np

from qsslap_vehicle.errors import InputError

from ...model.limits import (
    MAX_COORDINATE_M,
    MAX_MESH_NODES,
    check_ds,
    check_mesh_size,
    check_smooth,
    check_smooth_for_line,
    check_track_length,
)

MIN_POINTS = 4  #: fewest distinct points a line may have
DUPLICATE_M = 1e-6  #: consecutive points closer than this [m] are duplicates
MAX_TURN_DEG = 160.0  #: a line turning more than this at one point doubles back
CLOSE_GAP_STEPS = 3.0  #: a closed lap's seam gap may be at most this many median steps
_CHUNK = 256
#: above this many multiply-adds (samples x kernel length) an open line is convolved by FFT
#: (O(n log n)) instead of directly; below it the direct sum (bit-identical to before) is used
_DIRECT_MAX_OPS = 20_000_000


# ---------------------------------------------------------------------------------------------
# measuring

def steps(x, y, closed=False):
    """Lengths of the segments of a polyline.

    Parameters
    ----------
    x, y : array_like
        Vertex coordinates [m].
    closed : bool
        Include the closing segment from the last vertex back to the first.

    Returns
    -------
    numpy.ndarray
        Segment lengths [m]: ``n - 1`` values, or ``n`` for a closed polyline.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if closed:
        return np.hypot(np.roll(x, -1) - x, np.roll(y, -1) - y)
    return np.hypot(np.diff(x), np.diff(y))


def arc_length(x, y, closed=False):
    """Distance along a polyline at each vertex [m], starting at 0.

    For ``closed=True`` one more value is returned: the length of the whole loop, i.e. the
    distance at which the first vertex is reached again.
    """
    return np.concatenate([[0.0], np.cumsum(steps(x, y, closed))])


def polyline_length(x, y, closed=False):
    """Length of a polyline [m] (with its closing segment if ``closed``)."""
    return float(np.sum(steps(x, y, closed)))


def signed_area(x, y):
    """Signed area of a closed polygon [m^2]: positive when its vertices run counter-clockwise."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def menger_curvature(x, y, closed=False):
    """Signed curvature of the circle through each vertex and its two neighbours [1/m].

    The raw, unfiltered curvature of a polyline (left positive), used to show what a filter did.
    The end vertices of an open polyline get NaN.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ax, ay = np.roll(x, 1), np.roll(y, 1)
    cx, cy = np.roll(x, -1), np.roll(y, -1)
    cross = (x - ax) * (cy - y) - (y - ay) * (cx - x)
    den = np.hypot(x - ax, y - ay) * np.hypot(cx - x, cy - y) * np.hypot(cx - ax, cy - ay)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(den > 0, 2.0 * cross / np.where(den > 0, den, 1.0), 0.0)
    if not closed:
        k[0] = k[-1] = np.nan
    return k


def points_in_polygon(px, py, x, y):
    """Whether points lie inside a polygon (even-odd rule, vectorised ray casting).

    Parameters
    ----------
    px, py : array_like
        Query points [m].
    x, y : array_like
        Polygon vertices [m] (closed implicitly).

    Returns
    -------
    numpy.ndarray of bool
    """
    px = np.asarray(px, dtype=float)[:, None]
    py = np.asarray(py, dtype=float)[:, None]
    x0 = np.asarray(x, dtype=float)[None, :]
    y0 = np.asarray(y, dtype=float)[None, :]
    x1, y1 = np.roll(x0, -1, axis=1), np.roll(y0, -1, axis=1)
    straddle = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(straddle & (px < xcross), axis=1) % 2 == 1


def fit_circle(x, y, refine=True):
    """Least-squares circle through points: algebraic (Kasa) fit refined by Gauss-Newton.

    Parameters
    ----------
    x, y : array_like
        At least three points [m], not all on one line.
    refine : bool
        Refine the algebraic fit to the geometric least-squares circle (minimum summed squared
        radial residuals).  The algebraic fit alone is exact for points on a circle.

    Returns
    -------
    xc, yc, r, rms : float
        Centre [m], radius [m] and the root-mean-square of the radial residuals [m].
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(x) < 3:
        raise ValueError("a circle fit needs at least three points")
    a = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    sol, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    xc, yc = sol[0], sol[1]
    r = math.sqrt(max(sol[2] + xc * xc + yc * yc, 0.0))
    for _ in range(20 if refine else 0):
        dx, dy = x - xc, y - yc
        d = np.hypot(dx, dy)
        d = np.where(d > 0, d, 1e-12)
        res = d - r
        jac = np.column_stack([-dx / d, -dy / d, -np.ones_like(d)])
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        xc, yc, r = xc + step[0], yc + step[1], r + step[2]
        if np.max(np.abs(step)) < 1e-12 * max(1.0, abs(r)):
            break
    rms = float(np.sqrt(np.mean((np.hypot(x - xc, y - yc) - r) ** 2)))
    return float(xc), float(yc), float(abs(r)), rms


def circle_residuals(x, y, xc, yc, r):
    """Radial distance of points from a circle, ``| |p - c| - r |`` [m].

    All arguments broadcast: one circle for all points, or a circle per point (``xc``, ``yc``,
    ``r`` arrays of the points' length).

    Parameters
    ----------
    x, y : array_like
        Points [m].
    xc, yc, r : float or array_like
        Centre [m] and radius [m].

    Returns
    -------
    numpy.ndarray
        Distances [m], >= 0.
    """
    return np.abs(np.hypot(np.asarray(x, dtype=float) - xc, np.asarray(y, dtype=float) - yc) - r)


# ---------------------------------------------------------------------------------------------
# checking

def check_polyline(x, y, source="<line>", closed=False, min_points=MIN_POINTS):
    """Reject a polyline that cannot be a track; return it as float arrays.

    Raises :class:`InputError` for: fewer than ``min_points`` points, a non-finite coordinate or
    one beyond ``limits.MAX_COORDINATE_M``,
    two consecutive points closer than :data:`DUPLICATE_M`, or a point where the line turns by
    more than :data:`MAX_TURN_DEG` (it doubles back: points out of order).  A closed line is
    first tidied by :func:`close_loop` (a repeated first point at the end is dropped, a tail
    running past the start is cut) and must close.

    Parameters
    ----------
    x, y : array_like
        Vertex coordinates [m].
    source : str
        File (or other origin) named in error messages.
    closed : bool
        The line is a closed lap.
    min_points : int
        Fewest distinct points accepted.

    Returns
    -------
    x, y : numpy.ndarray
        The checked coordinates: the input's first ``len(x)`` points.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise InputError(source, "points", f"x has {len(x)} values but y has {len(y)}")
    bad = np.nonzero(~(np.isfinite(x) & np.isfinite(y)))[0]
    if len(bad):
        raise InputError(source, f"point {bad[0] + 1}", "coordinate is not a finite number (NaN or inf)")
    far = np.nonzero((np.abs(x) > MAX_COORDINATE_M) | (np.abs(y) > MAX_COORDINATE_M))[0]
    if len(far):
        raise InputError(source, f"point {far[0] + 1}", f"coordinate ({x[far[0]]:g}, {y[far[0]]:g}) m is beyond the "
                         f"limit of {MAX_COORDINATE_M:g} m (any frame on Earth is smaller)")
    if closed:
        while len(x) > 1 and math.hypot(x[-1] - x[0], y[-1] - y[0]) < DUPLICATE_M:
            x, y = x[:-1], y[:-1]
    if len(x) < min_points:
        raise InputError(source, "points", f"too few points: {len(x)} (a track needs at least {min_points})")
    d = steps(x, y, closed=False)
    dup = np.nonzero(d < DUPLICATE_M)[0]
    if len(dup):
        i = dup[0]
        raise InputError(source, f"points {i + 1} and {i + 2}",
                         f"duplicate point ({x[i]:.6g}, {y[i]:.6g}); remove repeated points")
    if closed:
        x, y = close_loop(x, y, source)
        if len(x) < min_points:
            raise InputError(source, "points", f"too few points: {len(x)} (a track needs at least {min_points})")
    turn = np.abs(_turn_angles(x, y, closed))
    back = np.nonzero(turn > math.radians(MAX_TURN_DEG))[0]
    if len(back):
        i = back[0]
        raise InputError(source, f"point {i + 1}",
                         f"the line doubles back here (turns {math.degrees(turn[i]):.0f} deg): points out of order?")
    return x, y


def close_loop(x, y, source="<line>", max_gap_steps=CLOSE_GAP_STEPS):
    """Tidy the seam of a closed lap and check that the line does close.

    A repeated first point at the end is dropped; a tail that runs past the start (a logged lap
    that overshoots the line) is cut at its point nearest the start.  The remaining gap between
    the last and the first point must be at most ``max_gap_steps`` median steps.

    Returns
    -------
    x, y : numpy.ndarray
        The lap without a repeated end point; the seam is the segment from the last point to
        the first.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    while len(x) > 1 and math.hypot(x[-1] - x[0], y[-1] - y[0]) < DUPLICATE_M:
        x, y = x[:-1], y[:-1]
    n = len(x)
    if n >= 2 * MIN_POINTS:
        d0 = np.hypot(x - x[0], y - y[0])
        tail = max(MIN_POINTS, n // 10)
        j = n - tail + int(np.argmin(d0[n - tail:]))
        if j < n - 1 and d0[j] < d0[-1]:
            x, y = x[: j + 1], y[: j + 1]
            if d0[j] < DUPLICATE_M:
                x, y = x[:-1], y[:-1]
    if len(x) < MIN_POINTS:
        return x, y
    med = float(np.median(steps(x, y)))
    gap = math.hypot(x[-1] - x[0], y[-1] - y[0])
    if gap > max_gap_steps * med:
        raise InputError(source, "closed", f"the line does not close: its last point is {gap:.3g} m from the first "
                         f"(points are {med:.3g} m apart); import it as an open line")
    return x, y


def closes(x, y, max_gap_steps=CLOSE_GAP_STEPS):
    """True when the last point of a line is within ``max_gap_steps`` median steps of its first."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(x) < MIN_POINTS:
        return False
    med = float(np.median(steps(x, y)))
    return math.hypot(x[-1] - x[0], y[-1] - y[0]) <= max_gap_steps * med


def find_self_crossing(x, y, closed=False):
    """First pair of segments of a polyline that cross or touch, or None.

    Segment ``i`` runs from vertex ``i`` to vertex ``i + 1`` (for a closed polyline segment
    ``n - 1`` is the closing one).  Neighbouring segments (which share a vertex) are not
    compared.  All pairs are tested, vectorised in blocks: O(n^2) work, fine for a few thousand
    points.

    Returns
    -------
    tuple or None
        ``(i, j, (x, y))``: the two segment indices (``i < j``) and the crossing point [m].
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    px, py = x, y
    qx = np.roll(x, -1) if closed else x[1:]
    qy = np.roll(y, -1) if closed else y[1:]
    px, py = px[: len(qx)], py[: len(qy)]
    m = len(qx)
    if m < 3:
        return None
    xmin, xmax = np.minimum(px, qx), np.maximum(px, qx)
    ymin, ymax = np.minimum(py, qy), np.maximum(py, qy)
    j = np.arange(m)
    for start in range(0, m, _CHUNK):
        i = np.arange(start, min(start + _CHUNK, m))[:, None]
        cand = (j[None, :] > i + 1)
        if closed:
            cand &= ~((i == 0) & (j[None, :] == m - 1))
        cand &= (xmin[i] <= xmax[None, :]) & (xmin[None, :] <= xmax[i])
        cand &= (ymin[i] <= ymax[None, :]) & (ymin[None, :] <= ymax[i])
        if not cand.any():
            continue
        ii, jj = np.nonzero(cand)
        ii = ii + start
        ax, ay, bx, by = px[ii], py[ii], qx[ii], qy[ii]
        cx, cy, dx, dy = px[jj], py[jj], qx[jj], qy[jj]
        o1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        o2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
        o3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
        o4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
        hit = np.nonzero((o1 * o2 <= 0) & (o3 * o4 <= 0))[0]
        if len(hit):
            k = hit[0]
            den = o1[k] - o2[k]
            t = o1[k] / den if den != 0 else 0.0
            pt = (float(cx[k] + t * (dx[k] - cx[k])), float(cy[k] + t * (dy[k] - cy[k])))
            return int(ii[k]), int(jj[k]), pt
    return None


def check_no_crossing(x, y, source="<line>", closed=False):
    """Raise :class:`InputError` if the polyline crosses itself (see :func:`find_self_crossing`)."""
    hit = find_self_crossing(x, y, closed)
    if hit is not None:
        i, j, (cx, cy) = hit
        what = "closed lap" if closed else "line"
        raise InputError(source, f"segments {i + 1} and {j + 1}",
                         f"the {what} crosses itself at ({cx:.2f}, {cy:.2f}) m "
                         "(points out of order, or a figure 8: allow it with allow_crossing=True)")


# ---------------------------------------------------------------------------------------------
# resampling and filtering

def resample(x, y, spacing_m, closed=False):
    """Points at an even spacing along a polyline (linear between vertices).

    Parameters
    ----------
    x, y : array_like
        Vertex coordinates [m].
    spacing_m : float
        Wanted spacing [m]; the actual spacing is ``length / ceil(length / spacing_m)``.
    closed : bool
        The polyline is a loop: the closing segment is resampled too and the first point is not
        repeated at the end, so the grid is periodic (every step, the seam included, has the
        same length).

    Returns
    -------
    s, x, y : numpy.ndarray
        Distance along the original polyline [m] and the coordinates [m] of the new points.
    h : float
        The actual spacing [m].
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    s0 = arc_length(x, y, closed)
    if closed:
        x, y = np.append(x, x[0]), np.append(y, y[0])
    length = s0[-1]
    n = max(int(math.ceil(length / spacing_m - 1e-9)), 3)
    h = length / n
    s = np.arange(n) * h if closed else np.linspace(0.0, length, n + 1)
    return s, np.interp(s, s0, x), np.interp(s, s0, y), h


def _turn_angles(x, y, closed):
    """Turning angle at every vertex [rad], left positive; 0 at the ends of an open line."""
    dx = (np.roll(x, -1) - x) if closed else np.diff(x)
    dy = (np.roll(y, -1) - y) if closed else np.diff(y)
    theta = np.arctan2(dy, dx)
    turn = np.angle(np.exp(1j * (theta - np.roll(theta, 1))))
    if closed:
        return turn
    return np.concatenate([[0.0], turn[1:], [0.0]])


def turning_curvature(x, y, closed=False, spacing_m=None):
    """Raw curvature of a polyline at each vertex [1/m]: turning angle over the step.

    The step is ``spacing_m`` when given (an evenly resampled polyline: then the sum of the
    values times the spacing is the total turning, exactly), else the mean of the two adjacent
    segments.  On a resampled polyline the turning is concentrated where the original vertices
    were: it needs :func:`smooth_gaussian` to be read as a curvature.  The end vertices of an
    open polyline get 0.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    turn = _turn_angles(x, y, closed)
    if spacing_m is not None:
        return turn / spacing_m
    d = steps(x, y, closed)
    if closed:
        mean = 0.5 * (d + np.roll(d, 1))
    else:
        mean = np.concatenate([[d[0]], 0.5 * (d[1:] + d[:-1]), [d[-1]]])
    return turn / mean


def gaussian_kernel(h, sigma_m, order=0):
    """Discrete kernel of a Gaussian filter on a grid of spacing ``h`` [m].

    ``order=0``: the Gaussian of standard deviation ``sigma_m`` [m], normalised to sum 1.
    ``order=2``: the local-quadratic (fourth-order) Gaussian ``(a + b u^2) exp(-u^2/2)``, with
    ``a``, ``b`` chosen so the discrete weights have sum 1 and second moment 0: it reproduces
    quadratics exactly.  The kernel reaches 4 standard deviations each side.
    """
    half = max(int(math.ceil(4.0 * sigma_m / h)), 1)
    u = np.arange(-half, half + 1) * (h / sigma_m)
    g = np.exp(-0.5 * u * u)
    if order == 0:
        return g / g.sum()
    m0, m2, m4 = g.sum(), (g * u**2).sum(), (g * u**4).sum()
    a, b = np.linalg.solve([[m0, m2], [m2, m4]], [1.0, 0.0])
    return (a + b * u * u) * g


def _convolve(v, kernel, closed):
    """Convolution with a centred kernel: circular if ``closed``, else with zero padding."""
    n = len(v)
    half = len(kernel) // 2
    if closed:
        folded = np.zeros(n)
        np.add.at(folded, np.arange(-half, half + 1) % n, kernel)
        return np.fft.irfft(np.fft.rfft(v) * np.fft.rfft(folded), n)
    return _linear_convolve(v, kernel)[half: half + n]


def _linear_convolve(v, kernel):
    """``np.convolve(v, kernel, "full")``, by FFT when the direct sum would be long."""
    if len(v) * len(kernel) <= _DIRECT_MAX_OPS:
        return np.convolve(v, kernel, mode="full")
    size = len(v) + len(kernel) - 1
    nfft = 1 << (size - 1).bit_length()
    return np.fft.irfft(np.fft.rfft(v, nfft) * np.fft.rfft(kernel, nfft), nfft)[:size]


def smooth_gaussian(values, h, sigma_m, closed=False, weights=None):
    """Gaussian filter of evenly spaced samples along a line, width in metres.

    Parameters
    ----------
    values : array_like
        Samples at an even spacing ``h`` [m] (any unit).
    h : float
        Sample spacing [m].
    sigma_m : float
        Standard deviation of the Gaussian along the line [m]; 0 returns the values unchanged.
    closed : bool
        The samples go once round a loop: the filter wraps round (no seam).
    weights : array_like, optional
        Weight of each sample (0 = missing).  The result is the weighted local mean, so at the
        ends of an open line and next to missing samples the kernel is renormalised over what
        is there.  Where no weight falls within the kernel the result is NaN.

    Returns
    -------
    numpy.ndarray
        The filtered samples.
    """
    v = np.asarray(values, dtype=float)
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=float)
    v = np.where(w > 0, v, 0.0)
    if sigma_m <= 0:
        return np.where(w > 0, v, np.nan)
    k = gaussian_kernel(h, sigma_m)
    num = _convolve(v * w, k, closed)
    den = _convolve(w, k, closed)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 1e-9, num / np.where(den > 1e-9, den, 1.0), np.nan)


def smooth_positions(x, y, h, sigma_m, closed=False):
    """Smooth evenly spaced points with the local-quadratic Gaussian (:func:`gaussian_kernel`).

    The filter reproduces quadratics, so an arc of radius R keeps its radius to a relative
    ``(sigma/R)**4 / 8``, while noise of wavelengths below ``sigma`` is removed.  An open line is
    extended past its ends by point reflection (which keeps the end points and their
    direction).

    Returns
    -------
    x, y : numpy.ndarray
        Smoothed coordinates [m].
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if sigma_m <= 0:
        return x.copy(), y.copy()
    k = gaussian_kernel(h, sigma_m, order=2)
    if closed:
        return _convolve(x, k, True), _convolve(y, k, True)
    half = len(k) // 2
    out = []
    for v in (x, y):
        pad = np.pad(v, half, mode="reflect", reflect_type="odd")
        out.append(_linear_convolve(pad, k)[len(k) - 1: len(pad)])  # mode="valid"
    return out[0], out[1]


# ---------------------------------------------------------------------------------------------
# the pipeline

def internal_spacing(x, y, ds, smooth_m):
    """Spacing [m] of the working grid: at most ``ds``, half the median step, a quarter of the width."""
    med = float(np.median(steps(x, y)))
    h = min(ds, 0.5 * med)
    if smooth_m > 0:
        h = min(h, 0.25 * smooth_m)
    return max(h, 1e-3)


def centreline(x, y, *, closed, ds=1.0, smooth_m=5.0, source="<line>", allow_crossing=False,
               extra=None):
    """Turn a polyline into stations with a smoothed curvature (the whole pipeline).

    Parameters
    ----------
    x, y : array_like
        The line's points in driving order [m], in a plane with y to the left of x (a
        right-handed frame seen from above: east/north, or any surveyed frame).
    closed : bool
        The line is a lap (the last point joins the first).
    ds : float
        Station spacing of the result [m].
    smooth_m : float
        Standard deviation of the Gaussian curvature filter along the line [m] (0: none).
    source : str
        Named in error messages.
    allow_crossing : bool
        Accept a line that crosses itself (a figure 8, a bridge).
    extra : dict of str to array_like, optional
        Per-point values (e.g. track widths [m]) carried to the stations by linear
        interpolation along the line.

    Returns
    -------
    dict
        ``s_m`` stations [m] from 0 (for a closed lap the last is the length and is the start
        again), ``curvature_1pm`` [1/m] at each, ``x_m``, ``y_m`` the smoothed line at each
        station [m], ``length_m`` [m], ``raw_s_m`` / ``raw_curvature_1pm`` the input points'
        three-point curvature (unfiltered) and where they are, ``spacing_m`` the working grid's
        spacing [m], and each ``extra`` key at the stations.
    """
    check_ds(ds, "ds", source, what="station spacing")
    check_smooth(smooth_m, "smooth_m", source)
    x, y = check_polyline(x, y, source, closed)
    line_m = polyline_length(x, y, closed)
    check_track_length(source, "points", line_m)
    check_smooth_for_line(smooth_m, line_m, "smooth_m", source)
    check_mesh_size(line_m, ds, "ds", source)
    extra = {k: np.asarray(v, dtype=float)[: len(x)] for k, v in (extra or {}).items()}
    h_want = internal_spacing(x, y, ds, smooth_m)
    if line_m / h_want > MAX_MESH_NODES:
        raise InputError(source, "points", f"the line ({line_m:.4g} m) would need a working grid of "
                         f"{line_m / h_want:.3g} points at {h_want:.3g} m (from the point spacing), more than "
                         f"the limit of {MAX_MESH_NODES:,}")
    if not allow_crossing:
        check_no_crossing(x, y, source, closed)
    s0, xr, yr, h0 = resample(x, y, h_want, closed)
    # the length is measured on the smoothed line (noise does not lengthen it); the working grid
    # is even along it, and the curvature is the turning per step of that grid
    xs, ys = smooth_positions(xr, yr, h0, smooth_m, closed)
    length = polyline_length(xs, ys, closed)
    n_grid = len(xr) if closed else len(xr) - 1
    h = length / n_grid
    s_s = np.arange(len(xr) + (1 if closed else 0)) * h   # closed: one more value, the lap length
    kraw = turning_curvature(xr, yr, closed, spacing_m=h)
    w = None
    if not closed:
        w = np.ones_like(kraw)
        w[0] = w[-1] = 0.0
    k = smooth_gaussian(kraw, h, smooth_m, closed, weights=w)
    if not closed and smooth_m <= 0:
        k[0], k[-1] = k[1], k[-2]
    s_in = arc_length(x, y, closed)            # input vertices on the input line
    if closed:
        k = np.append(k, k[0])
        xs, ys = np.append(xs, xs[0]), np.append(ys, ys[0])
        s0 = np.append(s0, s_in[-1])
    n_out = max(int(math.ceil(length / ds - 1e-9)), 2)
    s_out = np.linspace(0.0, length, n_out + 1)
    out = {
        "s_m": s_out,
        "curvature_1pm": np.interp(s_out, s_s, k),
        "x_m": np.interp(s_out, s_s, xs),
        "y_m": np.interp(s_out, s_s, ys),
        "length_m": length,
        "spacing_m": h,
    }
    if closed:
        out["curvature_1pm"][-1] = out["curvature_1pm"][0]
        out["x_m"][-1], out["y_m"][-1] = out["x_m"][0], out["y_m"][0]
    # raw (unfiltered) curvature at the input points, on the smoothed line's distance
    out["raw_s_m"] = np.interp(s_in[: len(x)], s0, s_s)
    out["raw_curvature_1pm"] = menger_curvature(x, y, closed)
    for key, val in extra.items():            # input point -> working grid -> station
        vv = np.append(val, val[0]) if closed else val
        out[key] = np.interp(s_out, s_s, np.interp(s0, s_in[: len(vv)], vv))
    return out


def heading_and_position(s, curvature, heading0=0.0, closed=False):
    """Integrate a curvature profile to a heading [rad] and a line x, y [m] (trapezoids).

    For ``closed=True`` the heading's drift from a whole number of turns and the position's
    gap are spread linearly along the lap, so the drawn line closes (a picture, not a survey).
    """
    s = np.asarray(s, dtype=float)
    k = np.asarray(curvature, dtype=float)
    ds = np.diff(s)
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (k[1:] + k[:-1]) * ds)]) + heading0
    if closed and s[-1] > 0:
        total = theta[-1] - theta[0]
        target = 2 * math.pi * round(total / (2 * math.pi))
        theta = theta - (total - target) * (s - s[0]) / (s[-1] - s[0])
    cx = np.cos(theta)
    cy = np.sin(theta)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (cx[1:] + cx[:-1]) * ds)])
    y = np.concatenate([[0.0], np.cumsum(0.5 * (cy[1:] + cy[:-1]) * ds)])
    if closed and s[-1] > 0:
        f = (s - s[0]) / (s[-1] - s[0])
        x = x - f * x[-1]
        y = y - f * y[-1]
    return theta, x, y
