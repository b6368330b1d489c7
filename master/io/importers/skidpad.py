"""Skid-pad cone maps: two pairs of concentric cone circles (a figure 8) import as the timed circle.

:func:`detect_skidpad` recognises the layout whatever the listing order; :func:`skidpad_track`
makes the closed circle of the fitted centre-line radius (``docs/track-import.md``, "Skid pad").
"""

from __future__ import annotations

import math

import numpy as np

from qsslap_vehicle.errors import InputError

from ...model.track import Track
from . import geometry as geo
from .base import DEFAULT_DS_M, station_track
from .ordering import two_means


def detect_skidpad(left, right, tol=0.05):
    """Recognise a skid-pad cone map: two pairs of concentric cone circles (a figure 8).

    The cones of both sides are split into two groups (:func:`qsslap.io.importers.ordering.two_means`, then
    each cone to the circle of its side it fits best); each group's left and right cones are
    fitted with a least-squares circle (:func:`qsslap.io.importers.geometry.fit_circle`).  It is a skid pad
    when every fit's residual is below ``tol`` times its radius, each group's two circles are
    concentric (centres within 10 % of the radius) with distinct radii (inner and outer ring),
    and the two groups' centres are 1.5 to 2.5 centre-line radii apart.  Listing order plays no part.

    Parameters
    ----------
    left, right : array_like, shape (n, 2)
        Cone positions [m] on the car's left and right, in any order (at least 8 each).
    tol : float
        Largest fit residual, relative to the radius.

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
    lab = two_means(p)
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
        for c in (0, 1):                    # each cone against group c's circle of its own side
            xc = np.array([fits[c, sd][0] for sd in side])
            yc = np.array([fits[c, sd][1] for sd in side])
            rr = np.array([fits[c, sd][2] for sd in side])
            res[:, c] = geo.circle_residuals(p[:, 0], p[:, 1], xc, yc, rr)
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
    name, source : str
        Track name; origin named in error messages.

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
    return station_track(out, name=name, closed=True, source=source, kind="cones", smooth_m=0.0,
                          meta={"skidpad": info})
