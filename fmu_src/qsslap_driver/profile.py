"""The target profile by distance: what the driver tracks.

A profile CSV (its text made by :func:`profile_text`, read by :func:`load_profile`) has the
comment directives ``# length_m: L`` and ``# closed: true|false`` and the columns

    s_m, v_mps, curvature_1pm, grade_rad, throttle, brake

one row per node of qsslap's three-pass (QSS) solution: distance from the start line [m],
target speed [m/s], signed path curvature (left positive) [1/m], road grade (uphill
positive) [rad], and the QSS operating point's throttle and brake [0..1] (the feed-forward).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

COLUMNS = ("s_m", "v_mps", "curvature_1pm", "grade_rad", "throttle", "brake")


@dataclass(frozen=True)
class Profile:
    """Node values of the target profile (tuples, increasing ``s_m`` from 0 to ``length_m``)."""

    s_m: tuple
    v_mps: tuple
    curvature_1pm: tuple
    grade_rad: tuple
    throttle: tuple
    brake: tuple
    length_m: float
    closed: bool

    def lap_distance_m(self, s_m: float) -> float:
        """Distance within the lap [m]: ``s_m`` modulo the length on a closed track, clipped on an open one."""
        if self.closed:
            return s_m % self.length_m
        return min(max(s_m, 0.0), self.length_m)

    def at(self, s_m: float) -> dict:
        """The columns at distance ``s_m`` [m] (wrapped or clipped first): the speed linearly interpolated,
        curvature, grade, throttle and brake held from the node at or before ``s_m`` (a mesh step of the QSS
        passes keeps its first node's geometry and pedal: the braking into a corner ends at its first node)."""
        x = self.lap_distance_m(s_m)
        s = self.s_m
        i = min(max(bisect.bisect_right(s, x) - 1, 0), len(s) - 2)
        w = (x - s[i]) / (s[i + 1] - s[i]) if s[i + 1] > s[i] else 0.0
        j = i + 1 if x >= s[i + 1] else i
        return {"s_m": x, "v_mps": (1.0 - w) * self.v_mps[i] + w * self.v_mps[i + 1],
                "curvature_1pm": self.curvature_1pm[j], "grade_rad": self.grade_rad[j], "throttle": self.throttle[j],
                "brake": self.brake[j]}

    def spans(self, s0_m: float, s1_m: float) -> list:
        """[s0_m, s1_m] [m] as intervals of lap distance: wrapped past the line on a closed track (at most
        one lap), clipped to the track on an open one; none when ``s1_m <= s0_m``."""
        if not s1_m > s0_m:
            return []
        a = self.lap_distance_m(s0_m)
        if not self.closed:
            return [(a, self.lap_distance_m(s1_m))]
        length = self.length_m
        b = a + min(s1_m - s0_m, length)
        return [(a, min(b, length))] + ([(0.0, b - length)] if b > length else [])

    def mean_pedal(self, s0_m: float, s1_m: float) -> float:
        """Distance-weighted mean of the QSS pedal ``throttle - brake`` over [s0_m, s1_m] [m] (:meth:`spans`),
        each node's pedal held to the next node as in :meth:`at`; the pedal at ``s0_m`` when the interval
        is empty."""
        s, n = self.s_m, len(self.s_m)
        spans = self.spans(s0_m, s1_m)
        width = sum(x1 - x0 for x0, x1 in spans)
        if not width > 0.0:
            here = self.at(s0_m)
            return here["throttle"] - here["brake"]
        total = 0.0
        for x0, x1 in spans:
            i = max(bisect.bisect_right(s, x0) - 1, 0)
            x = x0
            while x < x1:
                end = min(s[i + 1], x1) if i + 1 < n else x1
                total += (self.throttle[i] - self.brake[i]) * (end - x)
                x, i = end, i + 1
        return total / width

    def min_speed_mps(self, s0_m: float, s1_m: float) -> float:
        """The lowest target speed over [s0_m, s1_m] [m] (:meth:`spans`: the interpolated ends and the nodes
        between)."""
        lo = min(self.at(s0_m)["v_mps"], self.at(s1_m)["v_mps"])
        s, n = self.s_m, len(self.s_m)
        for x0, x1 in self.spans(s0_m, s1_m):
            for i in range(bisect.bisect_left(s, x0), min(bisect.bisect_right(s, x1), n)):
                lo = min(lo, self.v_mps[i])
        return lo


def read_profile_text(text: str, source: str = "profile") -> Profile:
    """A :class:`Profile` from the CSV text (``source`` names it in errors)."""
    meta, rows, header = {}, [], None
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep:
                meta[key.strip()] = value.strip()
            continue
        if header is None:
            header = [h.strip() for h in line.split(",")]
            missing = [c for c in COLUMNS if c not in header]
            if missing:
                raise ValueError(f"{source}: missing column(s) {', '.join(missing)}")
            continue
        cells = line.split(",")
        try:
            rows.append([float(cells[header.index(c)]) for c in COLUMNS])
        except (ValueError, IndexError):
            raise ValueError(f"{source}: line {n}: expected numbers in {', '.join(COLUMNS)}") from None
    if len(rows) < 2:
        raise ValueError(f"{source}: needs at least two rows")
    cols = list(zip(*rows))
    s = cols[0]
    if any(b < a for a, b in zip(s, s[1:])) or s[0] != 0.0:
        raise ValueError(f"{source}: s_m must start at 0 and not decrease")
    if not all(math.isfinite(x) for col in cols for x in col):
        raise ValueError(f"{source}: values must be finite")
    length = float(meta.get("length_m", s[-1]))
    closed = meta.get("closed", "true").lower() == "true"
    return Profile(*cols, length_m=length, closed=closed)


def load_profile(path) -> Profile:
    """A :class:`Profile` from a profile CSV file."""
    with open(path, encoding="utf-8") as f:
        return read_profile_text(f.read(), str(path))


def profile_text(columns: dict, length_m: float, closed: bool, comment: str = "") -> str:
    """The text of a profile CSV: ``columns`` maps each of :data:`COLUMNS` to a sequence of node values.

    The caller writes it (qsslap through its one writer, ``qsslap.io.outputs``): this package needs nothing
    from its host."""
    n = len(columns["s_m"])
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"# length_m: {float(length_m)!r}", f"# closed: {'true' if closed else 'false'}", ",".join(COLUMNS)]
    for i in range(n):
        lines.append(",".join(repr(float(columns[c][i])) for c in COLUMNS))
    return "\n".join(lines) + "\n"
