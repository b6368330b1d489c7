"""Ordering, pairing and grouping point sets in a plane (cone maps): pure functions over arrays.

Companion of :mod:`qsslap.io.importers.geometry` (which works on polylines whose points are already in
order).  Points are ``(n, 2)`` arrays of x, y [m]; results are index arrays into them.

* :func:`shortest_tour`: the order of scattered points along a line or a loop, as the shortest
  tour through them (:func:`nearest_neighbour_tour`, improved by :func:`two_opt`);
* :func:`dtw_pairs`: the monotone pairing of two ordered point sequences (dynamic time warping),
  e.g. the left and right boundaries of a track;
* :func:`two_means`: a split of points into two groups (2-means), e.g. the two circles of a
  skid pad.
"""

from __future__ import annotations

import numpy as np


def distance_matrix(points):
    """Euclidean distances between all pairs of points.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        x, y [m].

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``d[i, j]`` = distance from point ``i`` to point ``j`` [m].
    """
    p = np.asarray(points, dtype=float)
    return np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])


def nearest_neighbour_tour(dist, start=0):
    """A tour by the nearest-neighbour rule: from ``start``, always to the closest unvisited point.

    Parameters
    ----------
    dist : array_like, shape (n, n)
        Distance matrix [m] (:func:`distance_matrix`).
    start : int
        Index of the first point.

    Returns
    -------
    numpy.ndarray of int
        All ``n`` indices, in tour order.
    """
    n = len(dist)
    seen = np.zeros(n, bool)
    tour = [start]
    seen[start] = True
    for _ in range(n - 1):
        d = np.where(seen, np.inf, dist[tour[-1]])
        nxt = int(np.argmin(d))
        tour.append(nxt)
        seen[nxt] = True
    return np.array(tour)


def two_opt(dist, tour):
    """Shorten a closed tour by 2-opt moves (reverse a stretch where that shortens the tour).

    Parameters
    ----------
    dist : array_like, shape (n, n)
        Distance matrix [m].
    tour : array_like of int
        Indices into ``dist``, the tour closing from its last index back to its first.  The
        first index stays first.

    Returns
    -------
    numpy.ndarray of int
        The improved tour (stops when no move shortens it by more than 1e-9 m, or after
        ``10 n`` sweeps).
    """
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
            delta = dist[a, c] + dist[b, d] - dist[a, b] - dist[c, d]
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


def shortest_tour(points, closed, start=None):
    """Order scattered points along a loop or a line: the shortest tour found through them.

    Two candidate tours (the listed order and the nearest-neighbour tour from the point nearest
    ``start``) are each improved by 2-opt; the shorter wins, the listed order on a tie.  An open
    line is solved as a closed tour through one extra point at zero distance from all others,
    which is then cut out.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Positions [m], in any order.
    closed : bool
        The points lie on a loop (else on an open line, ordered from the end nearest ``start``).
    start : array_like, shape (2,), optional
        A point near the start [m].

    Returns
    -------
    numpy.ndarray of int
        The indices of ``points`` in order along the loop or line (the listed order is kept when
        it is already as short as the found tour).
    """
    p = np.asarray(points, dtype=float)
    n = len(p)
    dm = distance_matrix(p)
    if not closed:
        # a dummy node at zero distance from all turns the open path into a closed tour
        dm = np.pad(dm, ((0, 1), (0, 1)))
    first = 0 if start is None else int(np.argmin(np.hypot(*(p - np.asarray(start, float)).T)))
    candidates = []
    listed = np.arange(n)
    nn = nearest_neighbour_tour(dm[:n, :n], first)
    for tour in (listed, nn):
        if not closed:
            tour = np.append(tour, n)
        candidates.append(two_opt(dm, tour))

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


def dtw_pairs(a, b):
    """Monotone pairing of two point sequences minimising the summed squared distance (DTW).

    Parameters
    ----------
    a, b : array_like, shape (n, 2) and (m, 2)
        Two ordered sequences of points [m] (e.g. a track's left and right boundaries, both in
        the driving direction, resampled evenly).

    Returns
    -------
    numpy.ndarray of int, shape (k, 2)
        Index pairs ``(i, j)`` from ``(0, 0)`` to ``(n - 1, m - 1)``, each step advancing ``i``,
        ``j`` or both: every point is paired at least once and the pairs never cross.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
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


def two_means(points, iters=50):
    """Split points into two groups by 2-means (Lloyd's iteration).

    The two centres start at the two points farthest apart; each point goes to the nearer
    centre, each centre to its group's mean, until the groups no longer change (at most
    ``iters`` rounds).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Positions [m].
    iters : int
        Most rounds.

    Returns
    -------
    numpy.ndarray of int
        The group of each point: 0 (the group of the first of the two farthest points) or 1.
    """
    p = np.asarray(points, dtype=float)
    dm = distance_matrix(p)
    i, j = np.unravel_index(int(np.argmax(dm)), dm.shape)
    centres = p[[i, j]].copy()
    lab = np.zeros(len(p), int)
    for it in range(iters):
        new = np.argmin(np.hypot(p[:, None, 0] - centres[None, :, 0], p[:, None, 1] - centres[None, :, 1]), axis=1)
        if np.all(new == lab) and it > 0:
            break
        lab = new
        for c in (0, 1):
            if np.any(lab == c):
                centres[c] = p[lab == c].mean(axis=0)
    return lab
