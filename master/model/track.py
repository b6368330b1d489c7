"""Tracks and their meshes.

A :class:`Track` is either a list of :class:`Segment` (straights and arcs) or a list of
stations (distance along the line with a curvature each, for tracks built from data).  A
:class:`Mesh` is what the solver walks: node positions along the line and the signed
curvature (left positive) [1/m] at every node.

Two meshes exist, one per numerics:

* :func:`mesh_segments` (default numerics): every segment is cut into equal steps no longer
  than ``ds``; nodes sit on every segment boundary, so no step straddles two segments; a
  boundary node takes the tighter of its two curvatures (the car is at corner speed where the
  corner begins).
* :func:`mesh_optimumlap` reproduces OptimumLap 1.0.5 exactly (see its docstring).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from qsslap_vehicle.errors import ArgumentError, ArgumentTypeError, InputError

from .limits import check_mesh_size, check_stations

KINDS = {"straight": 0, "left": 1, "right": -1}

#: segments shorter than this [m] are merged by the default mesh into the boundary between their
#: neighbours (their curvature still limits the speed at that node): a sliver's own step would be
#: as short as round-off at the track's distances (a 1e-15 m segment at s = 75 m is a step of 0 m,
#: a 0/0 acceleration and NaN energy).  No real track has one (the shortest segment of the bundled
#: and OptimumLap tracks is 0.43 m), so the meshes of normal tracks are unchanged.
MIN_SEGMENT_M = 1e-6
#: most steps the mesh arithmetic takes: a spacing that would cut the track into more is refused
#: (``ceil(L / ds)`` overflowed int64 for ds = 1e-300 and fell back to one step per segment)
MAX_MESH_STEPS = 10**9


@dataclass(frozen=True)
class Segment:
    """A straight (``radius_m == 0``, ``direction == 0``) or an arc of ``radius_m`` > 0 turning ``direction``.

    Checked when made: ``length_m`` a finite number > 0, ``radius_m`` 0 or a finite number > 0,
    ``direction`` -1, 0 or +1 (an int, or a float of those values), an arc with a radius and a
    straight without one; else an `qsslap.ArgumentError` naming the field (``radius_m: ...``).
    A :class:`Track` names the segment too (``segments[3].radius_m``).

    Parameters
    ----------
    length_m : float
        Length along the line [m].
    radius_m : float, default 0.0
        Radius of an arc [m]; 0 for a straight.
    direction : {0, 1, -1}, default 0
        +1 left, -1 right, 0 straight.

    Examples
    --------
    >>> from qsslap import Segment
    >>> Segment(20.0, 9.125, 1).curvature_1pm
    0.1095890410958904
    """

    length_m: float
    radius_m: float = 0.0
    direction: int = 0

    def __post_init__(self):
        problem = segment_problem(self.length_m, self.radius_m, self.direction)
        if problem:
            raise ArgumentError(*problem)

    @property
    def curvature_1pm(self) -> float:
        """Signed curvature [1/m], left positive; 0 on a straight."""
        return 0.0 if self.radius_m == 0.0 else self.direction / self.radius_m

    @property
    def kind(self) -> str:
        """``"straight"``, ``"left"`` or ``"right"``: the ``kind`` column of a track CSV."""
        return {0: "straight", 1: "left", -1: "right"}[self.direction]


DIRECTIONS = (-1, 0, 1)  #: right, straight, left


def _number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def segment_problem(length_m, radius_m, direction):
    """``(field, problem)`` for a segment that is not a straight or an arc (see :class:`Segment`), or None."""
    if not _number(length_m):
        return "length_m", f"must be a number of metres, got {type(length_m).__name__} {length_m!r}"
    if not (math.isfinite(length_m) and length_m > 0):
        return "length_m", f"must be a finite number of metres > 0, got {length_m!r}"
    if not _number(radius_m):
        return "radius_m", f"must be a number of metres, got {type(radius_m).__name__} {radius_m!r}"
    if not (math.isfinite(radius_m) and radius_m >= 0):
        return "radius_m", f"must be 0 (a straight) or a finite number of metres > 0, got {radius_m!r}"
    if not _number(direction) or direction not in DIRECTIONS:
        return "direction", f"must be +1 (left), -1 (right) or 0 (straight), got {direction!r}"
    if direction != 0 and radius_m == 0:
        return "radius_m", "an arc (direction +1 or -1) needs a radius > 0 m (radius 0 is a straight)"
    if direction == 0 and radius_m != 0:
        return "direction", f"is 0 (a straight) but radius_m is {radius_m!r}: give +1 (left) or -1 (right)"
    return None


@dataclass(frozen=True)
class Track:
    """A track: a list of segments (straights and arcs), or stations (distances with a curvature each).

    Tracks are read from files (`qsslap.load_track`), imported from data (`qsslap.import_track`)
    or made directly; a track of segments is checked and immutable, and keeps its last meshes.

    Parameters
    ----------
    name : str
        The track's name.
    closed : bool
        True for a lap (the finish line is the start line), False for an open run.
    segments : tuple of Segment, default ()
        The segments in order (a track of segments).
    station_s_m : numpy.ndarray, optional
        Station distances along the line [m], increasing from 0 (a track of stations; the last is
        the length).
    station_curvature_1pm : numpy.ndarray, optional
        Signed curvature [1/m] at each station (left positive); at most 10 1/m.
    source : str, default "<track>"
        Where the track came from (its file), named by errors.
    meta : dict, optional
        What else is known (``x_m``, ``y_m`` [m] of the line for plots; an importer's raw curvature).
    blend_radii : bool, default False
        OptimumLap's reading of its segment lists: where a corner is followed by one turning the
        same way, its radius blends linearly into the next one along the segment.

    Raises
    ------
    qsslap.ArgumentError
        A field that does not hold (``closed`` not a bool, ``segments[3].radius_m``, stations
        not increasing, ...); `qsslap.InputError` for a track without segments or stations.

    Examples
    --------
    >>> from qsslap import Segment, Track
    >>> t = Track("oval", True, (Segment(100.0), Segment(31.4159, 10.0, 1), Segment(100.0), Segment(31.4159, 10.0, 1)))
    >>> round(t.length, 1), t.mesh(0.5).n
    (262.8, 527)
    """

    name: str
    closed: bool
    segments: tuple[Segment, ...] = ()
    station_s_m: np.ndarray | None = None
    station_curvature_1pm: np.ndarray | None = None
    source: str = "<track>"
    meta: dict = field(default_factory=dict)
    #: OptimumLap's reading of its segment lists: where a corner is followed by one turning the
    #: same way, its radius blends linearly into the next one along the segment
    blend_radii: bool = False

    def __post_init__(self):
        if not isinstance(self.closed, (bool, np.bool_)):
            raise ArgumentTypeError("closed", f"must be True (a lap) or False (an open run), got "
                                    f"{type(self.closed).__name__} {self.closed!r}", self.source)
        if isinstance(self.closed, np.bool_):
            object.__setattr__(self, "closed", bool(self.closed))
        if not self.segments and self.station_s_m is None:
            raise InputError(self.source, "segments", "track has no segments")
        if self.segments:
            _check_segments(self.source, self.segments)
        if not self.segments:  # a station track: arrays of numbers, equal lengths, increasing (qsslap.model.limits)
            check_stations(self.source, self.station_s_m, self.station_curvature_1pm, error=_argument_error)

    @property
    def length(self) -> float:
        """Length of the line [m] (one lap for a closed track)."""
        if self.segments:
            return float(math.fsum(s.length_m for s in self.segments))
        return float(self.station_s_m[-1] - self.station_s_m[0])

    length_m = length

    def mesh(self, ds: float = 0.5) -> Mesh:
        """The default-numerics mesh at spacing ``ds``.

        Each segment is cut into equal steps no longer than ``ds``, with nodes on every segment
        boundary (a boundary node takes the tighter of its two curvatures); a track of stations has its
        curvature interpolated linearly at an even spacing no longer than ``ds``. A track of segments
        (immutable) keeps the meshes of the last 4 spacings asked (at most 2,000,000 nodes in all), their
        arrays read-only, so that runs of many setups on one track mesh it once; a track of stations
        (arrays its caller may still change) is meshed on every call.

        Parameters
        ----------
        ds : float, default 0.5
            The longest step [m], a finite number > 0.

        Returns
        -------
        Mesh
            The nodes the solver walks.

        Raises
        ------
        qsslap.ArgumentError
            A bad ``ds``, or one that would cut the track into more than 1e9 steps.
        """
        if not self.segments:
            return mesh_stations(self, ds)
        ds = check_ds(ds)
        kept = self._meshes
        mesh = kept.pop(ds, None)
        if mesh is None:
            mesh = _read_only(mesh_segments(self, ds))
        if mesh.n <= MESH_NODES_KEPT:
            while kept and (len(kept) >= MESHES_KEPT or sum(m.n for m in kept.values()) + mesh.n > MESH_NODES_KEPT):
                kept.pop(next(iter(kept)))  # the least recently asked first
            kept[ds] = mesh  # the most recently asked last
        return mesh

    @functools.cached_property
    def _meshes(self) -> dict:
        return {}

    @functools.cached_property
    def _segment_table(self):
        """The segments as arrays, once per track (it is immutable): :func:`segment_table`."""
        return segment_table(self)

    def __getstate__(self):  # a pickled track (a Dask task's) travels without the meshes it keeps
        state = dict(self.__dict__)
        state.pop("_meshes", None)
        state.pop("_segment_table", None)
        return state


@dataclass(frozen=True)
class Mesh:
    """The nodes the solver walks (:meth:`Track.mesh`).

    For a closed track the last node is the finish line, which is the start line again.

    Attributes
    ----------
    s_m : numpy.ndarray
        Node positions along the line [m], increasing (``s_m[0] == 0`` for the default mesh).
    curvature_1pm : numpy.ndarray
        Signed curvature at each node [1/m], left positive.
    straight : numpy.ndarray
        True where the node is on a straight (bool per node).
    grade_rad : numpy.ndarray
        Road grade at each node [rad] (0 on the bundled tracks).
    closed : bool
        True for a lap.
    cell_curvature_1pm : numpy.ndarray
        Curvature of each step [1/m] (n - 1 values; the default numerics integrate each step on it).
    """

    s_m: np.ndarray
    curvature_1pm: np.ndarray
    straight: np.ndarray
    grade_rad: np.ndarray
    closed: bool
    cell_curvature_1pm: np.ndarray  #: curvature of each step (n - 1 values)

    @property
    def n(self) -> int:
        """Number of nodes."""
        return len(self.s_m)

    @property
    def ds_m(self) -> np.ndarray:
        """Step lengths [m] between consecutive nodes (n - 1 values)."""
        return np.diff(self.s_m)


#: meshes (spacings) a track of segments keeps (:meth:`Track.mesh`), and their nodes in all (~70 MB)
MESHES_KEPT = 4
MESH_NODES_KEPT = 2_000_000


def _read_only(mesh: Mesh) -> Mesh:
    """``mesh`` with its arrays made read-only (a mesh kept and shared by :meth:`Track.mesh`)."""
    for f in dataclasses.fields(mesh):
        a = getattr(mesh, f.name)
        if isinstance(a, np.ndarray):
            a.setflags(write=False)
    return mesh


def _check_segments(source, segments):
    """Each of ``segments`` a :class:`Segment` whose fields hold (a segment changed or unpickled
    past its own check), else an :class:`ArgumentError` naming it: ``segments[3].radius_m``."""
    if isinstance(segments, (str, bytes)) or not hasattr(segments, "__len__"):
        raise ArgumentTypeError("segments", f"must be a sequence of Segment, got {type(segments).__name__}", source)
    for i, g in enumerate(segments):
        if not isinstance(g, Segment):
            raise ArgumentTypeError(f"segments[{i}]", f"must be a Segment, got {type(g).__name__}", source)
        problem = segment_problem(g.length_m, g.radius_m, g.direction)
        if problem:
            raise ArgumentError(f"segments[{i}].{problem[0]}", problem[1], source)


def _argument_error(source, field, problem):
    """The error of a bad Track field: ``.argument`` is the field, the message names the source."""
    return ArgumentError(field, problem, source)


def check_ds(ds, argument="ds") -> float:
    """``ds`` [m] as a float if it is a valid mesh spacing (a finite number > 0), else an
    :class:`ArgumentError` naming ``argument``.  The one check of a spacing: every mesh uses it."""
    if isinstance(ds, bool) or not (isinstance(ds, (int, float, np.integer, np.floating)) and math.isfinite(ds)
                                    and ds > 0):
        raise ArgumentError(argument, f"mesh spacing must be a positive number of metres, got {ds!r}")
    return float(ds)


@dataclass(frozen=True)
class SegmentTable:
    """A track's segments as arrays (slivers merged: :func:`_merge_slivers`), what
    :func:`mesh_segments` cuts: lengths [m], signed curvatures [1/m] (each ``Segment.curvature_1pm``),
    radii [m], directions, the tightest curvature of the slivers merged at each boundary, and the
    track's length [m] (``math.fsum`` of the original lengths, as :attr:`Track.length`)."""

    length_m: np.ndarray
    curvature_1pm: np.ndarray
    radius_m: np.ndarray
    direction: np.ndarray
    slivers: dict
    total_m: float


def segment_table(track: Track) -> SegmentTable:
    """:class:`SegmentTable` of ``track``'s segments: one pass over them in Python, the rest in numpy
    (the curvature ``direction / radius``, 0 on a straight, as ``Segment.curvature_1pm`` computes it:
    the same IEEE division)."""
    from operator import attrgetter

    raw = track.segments
    n = len(raw)
    lengths = np.fromiter(map(attrgetter("length_m"), raw), float, n)
    total = math.fsum(lengths.tolist())
    if np.all(lengths >= MIN_SEGMENT_M):  # the usual case: no sliver to merge
        segs, slivers = raw, {}
    else:
        segs, slivers = _merge_slivers(track)
        n = len(segs)
        lengths = np.fromiter(map(attrgetter("length_m"), segs), float, n)
    radius = np.fromiter(map(attrgetter("radius_m"), segs), float, n)
    direction = np.fromiter(map(attrgetter("direction"), segs), float, n)
    arc = radius != 0.0
    kap = np.zeros(n)
    np.divide(direction, radius, out=kap, where=arc)
    return SegmentTable(lengths, kap, radius, direction, slivers, total)


def mesh_segments(track: Track, ds: float) -> Mesh:
    """Default mesh: each segment in ceil(L/ds) equal steps, nodes on every boundary.

    A boundary node takes the tighter of its two segments' curvatures.  With
    ``track.blend_radii`` a corner followed by one turning the same way has its radius blend
    linearly into the next (node and step curvatures follow the blended radius).
    """
    ds = check_ds(ds)
    table = track._segment_table
    check_mesh_size(table.total_m, ds)
    lengths, kap, slivers = table.length_m, table.curvature_1pm, table.slivers
    n_segs = len(lengths)
    counts = np.maximum(1, _step_counts(lengths, ds))
    starts = np.concatenate(([0.0], np.cumsum(lengths)))
    bounds = np.concatenate(([0], np.cumsum(counts)))
    seg_of_cell = np.repeat(np.arange(n_segs), counts)
    j = np.arange(bounds[-1]) - bounds[seg_of_cell]  # step index within its segment
    h = lengths / counts
    s = np.empty(bounds[-1] + 1)
    s[0] = 0.0
    s[1:] = starts[seg_of_cell] + (j + 1) * h[seg_of_cell]
    s[bounds[1:]] = starts[1:]  # segment ends exactly
    cell_k = kap[seg_of_cell]
    node_k = np.empty(len(s))
    node_k[:-1] = cell_k
    node_k[-1] = kap[-1]
    if track.blend_radii:
        radius = table.radius_m
        direction = table.direction
        nxt_r = np.append(radius[1:], 0.0)
        blend = (direction != 0) & (np.append(direction[1:], 0) == direction)
        cells = blend[seg_of_cell]
        k = seg_of_cell[cells]
        x_node = j[cells] * h[k]
        r_node = radius[k] + (nxt_r[k] - radius[k]) * x_node / lengths[k]
        r_mid = radius[k] + (nxt_r[k] - radius[k]) * (x_node + 0.5 * h[k]) / lengths[k]
        node_k[:-1][cells] = direction[k] / r_node
        cell_k[cells] = direction[k] / r_mid
    # boundary nodes: the tighter neighbour (the car is at corner speed where a corner begins)
    left = np.concatenate(([kap[-1] if track.closed else 0.0], cell_k[bounds[1:] - 1]))
    right = np.concatenate((cell_k[bounds[:-1]], [kap[0] if track.closed else 0.0]))
    if not track.closed:
        left[0], right[-1] = right[0], left[-1]
    node_k[bounds] = np.where(np.abs(left) >= np.abs(right), left, right)
    for b, k_sliver in slivers.items():  # a merged sliver: its curvature where it was, if tighter
        at = (0, len(s) - 1) if track.closed and b in (0, n_segs) else (bounds[b],)
        for i in at:
            if abs(k_sliver) > abs(node_k[i]):
                node_k[i] = k_sliver
    return Mesh(s, node_k, node_k == 0.0, np.zeros(len(s)), track.closed, cell_k)


def _merge_slivers(track: Track):
    """(segments, {boundary index: curvature}): the segments with those shorter than
    :data:`MIN_SEGMENT_M` merged into the one before (the first kept one, at the start), and the
    tightest curvature of the slivers merged at each boundary (index into the kept segments'
    boundaries).  The segments themselves where there is none (the usual case)."""
    segs = track.segments
    if all(g.length_m >= MIN_SEGMENT_M for g in segs):
        return segs, {}
    kept, slivers, carry = [], {}, 0.0
    for g in segs:
        if g.length_m >= MIN_SEGMENT_M:
            kept.append(dataclasses.replace(g, length_m=g.length_m + carry) if carry else g)
            carry = 0.0
            continue
        if kept:
            kept[-1] = dataclasses.replace(kept[-1], length_m=kept[-1].length_m + g.length_m)
        else:
            carry += g.length_m
        b = len(kept)
        if abs(g.curvature_1pm) > abs(slivers.get(b, 0.0)):
            slivers[b] = g.curvature_1pm
        else:
            slivers.setdefault(b, 0.0)
    if not kept:
        raise InputError(track.source, "segments", f"the track is shorter than {MIN_SEGMENT_M:g} m")
    return tuple(kept), slivers


def _step_counts(lengths, ds):
    """ceil(L / ds) steps for each length (int64), or an :class:`ArgumentError` naming ``ds`` where
    the mesh would have more than :data:`MAX_MESH_STEPS` (or the count is not even finite)."""
    with np.errstate(over="ignore"):  # inf: refused below
        n = np.ceil(np.asarray(lengths, dtype=float) / ds - 1e-9)
    total = float(np.sum(n))
    if not total <= MAX_MESH_STEPS:
        raise ArgumentError("ds", f"mesh spacing {ds:g} m would cut the track into {total:.3g} steps "
                                  f"(at most {MAX_MESH_STEPS:.0e})")
    return n.astype(np.int64)


def mesh_stations(track: Track, ds: float) -> Mesh:
    """Mesh of a station track: curvature interpolated linearly at an even spacing <= ds."""
    ds = check_ds(ds)
    check_mesh_size(track.length, ds)
    s0 = np.asarray(track.station_s_m, dtype=float)
    k0 = np.asarray(track.station_curvature_1pm, dtype=float)
    length = s0[-1] - s0[0]
    n = max(1, int(_step_counts([length], ds)[0]))
    s = np.linspace(0.0, length, n + 1)
    k = np.interp(s, s0 - s0[0], k0)
    return Mesh(s, k, k == 0.0, np.zeros(n + 1), track.closed, 0.5 * (k[1:] + k[:-1]))


def mesh_optimumlap(track: Track, ds: float) -> Mesh:
    """OptimumLap 1.0.5's mesh, node for node (MODEL.md, "Solver" 1).

    Walk the segments with a carried remainder ``c`` (0 at the start): segment k gets
    ``n_k = floor((L_k + c)/ds)`` nodes on the global grid s = ds, 2 ds, ... (the first node is
    at s = ds, not 0) and ``c = L_k + c - n_k ds``.  A node's radius is R_k, except where the
    next segment turns the same way: then it ramps linearly towards the next radius,
    ``r_j = R_k + (R_{k+1} - R_k) j ds / L_k`` (not clipped).  A last, shorter step ends at the
    total length, with the last segment's radius.
    """
    ds = check_ds(ds)
    check_mesh_size(track.length, ds)
    if not track.segments:
        raise InputError(track.source, "segments", "compat='optimumlap' needs a track of segments")
    segs = track.segments
    _step_counts([track.length], ds)  # the node loop below is Python: refuse an absurd count before it
    c = 0.0
    radii, dirs = [], []
    for k, seg in enumerate(segs):
        n_k = math.floor((seg.length_m + c) / ds)
        c = seg.length_m + c - n_k * ds
        nxt = segs[k + 1] if k + 1 < len(segs) else None
        ramp = (nxt is not None and seg.direction != 0 and nxt.direction == seg.direction
                and seg.radius_m != 0.0 and nxt.radius_m != 0.0)
        for j in range(1, n_k + 1):
            r = seg.radius_m + (nxt.radius_m - seg.radius_m) * j * ds / seg.length_m if ramp else seg.radius_m
            radii.append(r)
            dirs.append(seg.direction)
    n = len(radii)
    s = np.arange(1, n + 1) * ds
    total = track.length
    if n == 0 or (n == 1 and total - s[-1] <= 1e-9 * max(total, 1.0)):
        raise ArgumentError("ds", f"mesh spacing {ds:g} m is not shorter than the track ({total:g} m): "
                                  "OptimumLap's mesh would have no step")
    if total - s[-1] > 1e-9 * max(total, 1.0):
        s = np.append(s, total)
        radii.append(segs[-1].radius_m)
        dirs.append(segs[-1].direction)
    r = np.array(radii)
    d = np.array(dirs, dtype=float)
    k = np.where(r != 0.0, d / np.where(r != 0.0, r, 1.0), 0.0)
    return Mesh(s, k, r == 0.0, np.zeros(len(s)), track.closed, k[:-1].copy())
