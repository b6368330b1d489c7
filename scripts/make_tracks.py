"""Generate the bundled autocross and endurance tracks from the readable designs below.

    python scripts/make_tracks.py            # writes tracks/autocross.csv and tracks/endurance.csv
    python scripts/make_tracks.py --check    # only verifies that the files on disk are up to date
    python scripts/make_tracks.py --plot DIR # also draws both layouts (needs matplotlib)

Each design is a list of *features* (a straight, a hairpin, a constant-radius turn, a slalom, a
chicane); a feature is one or more segments ``(kind, length_m, radius_m)`` of qsslap's track CSV.
The CSV carries one comment line per feature, ``# [tag] description``, so the file says what each
group of rows is (``tests/io/test_bundled_tracks.py`` reads these tags to check every feature
against its rule).  Tags: straight, hairpin, turn, slalom, chicane.

Geometric limits (Formula SAE Rules 2024, D.11 autocross / D.12 endurance; the reference is
``../shared/reference/fsae-rules.md``) and how this script reads them:

=====================  ===========================  ===========================
                       autocross (D.11)             endurance (D.12)
=====================  ===========================  ===========================
straight, hairpin at   <= 60 m                      <= 77 m
both ends
straight, otherwise    <= 45 m                      <= 61 m
constant turn          diameter 23-45 m             diameter 30-54 m
                       (centre-line R 11.5-22.5 m)  (centre-line R 15-27 m)
hairpin                outside diameter >= 9 m      outside diameter >= 9 m
slalom cone spacing    7.62-12.19 m                 9-15 m
=====================  ===========================  ===========================

* Diameters are read as centre-line diameters (the line the car drives in the point-mass model).
* Hairpins: the rule bounds the *outside* diameter (>= 9 m, i.e. outside radius >= 4.5 m), so the
  centre line could be as tight as 4.5 m minus half the track width.  We take the stricter
  reading, centre-line radius >= 4.5 m, and use 5.5-8 m.
* A straight gets the long limit only when both of its neighbours are hairpins; a straight that
  ends at the start or finish line, a slalom, a chicane or a wide turn gets the short one.
* A slalom is modelled as the line a car drives around cones set on a straight line: circular
  arcs of one radius, alternating left and right, each full arc running from one crossing of the
  cone line to the next (so the half period equals the cone spacing ``d``) with its apex ``A``
  metres beside a cone.  Half arcs enter and leave it tangent to the approach and exit straights,
  so the slalom as a whole turns the car by 0.  With half angle ``phi = 2 atan(2A/d)`` the arc
  radius is ``R = d / (2 sin phi)``: A = 1.2 m at d = 10 m gives R = 11.0 m and +-27 deg of
  heading, a line a car plausibly weaves (its tyres ~0.5 m off the cones).
* Track widths (3.5 m autocross, 4.5 m endurance) are not modelled; the layouts keep separate
  parts of the course well apart (the tests require at least 8 m between centre lines).

The endurance lap closes exactly: the generator makes the total turn +360 deg by sizing one turn
(the closing turn) and then solves two straights (linear in their lengths once all headings are
fixed) so the lap ends where it starts.  Lengths are written with ``repr`` (exact round trip), so
the closure survives the CSV.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRACKS = ROOT / "tracks"

# -- building blocks ---------------------------------------------------------------------------


@dataclass
class Feature:
    tag: str  #: straight | hairpin | turn | slalom | chicane
    text: str  #: what it is, for the CSV comment
    segs: list  #: [kind, length_m, radius_m] (radius 0 on a straight); None length = solved later
    solve: str = ""  #: "length" (a straight the closure solves) or "angle" (the closing turn)
    note: str = ""  #: where it is on the site / why (part of ``text``)


def _join(what, note):
    return f"{what}: {note}" if note else what


def straight(length, note="", solve=False):
    """A straight; ``solve`` = its length (``length`` is only a first guess) closes the lap."""
    return Feature("straight", _join(f"straight {length:g} m", note), [["straight", length, 0.0]],
                   "length" if solve else "", note)


def _arc(direction, radius, deg):
    return [direction, radius * math.radians(deg), float(radius)]


def hairpin(direction, radius, deg=180.0, note=""):
    return Feature("hairpin", _join(f"hairpin {direction} {deg:g} deg, R {radius:g} m", note),
                   [_arc(direction, radius, deg)], note=note)


def _turn_text(direction, radius, deg):
    return f"constant turn {direction} {deg:g} deg, R {radius:g} m (diameter {2 * radius:g} m)"


def turn(direction, radius, deg, note="", solve=False):
    """A constant-radius turn; ``solve`` = its angle (``deg`` a first guess) closes the lap's heading."""
    return Feature("turn", _join(_turn_text(direction, radius, deg), note), [_arc(direction, radius, deg)],
                   "angle" if solve else "", note)


def slalom(cones, spacing, apex, first="right", note=""):
    """The line around ``cones`` cones ``spacing`` m apart, passing each ``apex`` m off it.

    Half arc, cones - 2 full arcs, half arc, alternating, starting with a ``first`` turn.
    """
    phi = 2.0 * math.atan(2.0 * apex / spacing)
    radius = spacing / (2.0 * math.sin(phi))
    other = "left" if first == "right" else "right"
    dirs = [first if i % 2 == 0 else other for i in range(cones)]
    segs = [[d, radius * phi * (2.0 if 0 < i < cones - 1 else 1.0), radius] for i, d in enumerate(dirs)]
    what = (f"slalom: {cones} cones {spacing:g} m apart, line {apex:g} m off each cone "
            f"(arcs R {radius:.2f} m, +-{math.degrees(phi):.1f} deg)")
    return Feature("slalom", _join(what, note), segs, note=note)


def chicane(first, radius, deg, middle=0.0, note=""):
    """An S: ``deg`` one way, an optional straight, ``deg`` back (heading unchanged, line offset)."""
    other = "left" if first == "right" else "right"
    segs = [_arc(first, radius, deg)]
    if middle:
        segs.append(["straight", float(middle), 0.0])
    segs.append(_arc(other, radius, deg))
    return Feature("chicane", _join(f"chicane {first}-{other} {deg:g} deg each, R {radius:g} m", note), segs,
                   note=note)


def bump(first, radius, deg, note=""):
    """A three-arc chicane: ``deg`` one way, ``2 deg`` back, ``deg`` again (back on the same line)."""
    other = "left" if first == "right" else "right"
    what = f"chicane {first}-{other}-{first} {deg:g}/{2 * deg:g}/{deg:g} deg, R {radius:g} m"
    return Feature("chicane", _join(what, note), segs=[_arc(first, radius, deg), _arc(other, radius, 2 * deg),
                                                        _arc(first, radius, deg)], note=note)


# -- geometry ----------------------------------------------------------------------------------

SIGN = {"straight": 0, "left": 1, "right": -1}


def advance(pose, kind, length, radius):
    """Pose (x, y, heading) after one segment, integrated exactly (an arc turns length/radius)."""
    x, y, h = pose
    if kind == "straight":
        return x + length * math.cos(h), y + length * math.sin(h), h
    k = SIGN[kind] / radius
    h2 = h + k * length
    return x + (math.sin(h2) - math.sin(h)) / k, y - (math.cos(h2) - math.cos(h)) / k, h2


def integrate(segs, pose=(0.0, 0.0, 0.0)):
    poses = [pose]
    for kind, length, radius in segs:
        poses.append(advance(poses[-1], kind, length, radius))
    return poses


def flat(features):
    return [s for f in features for s in f.segs]


def close_lap(features, turns=1):
    """Size the closing turn (total heading +360 deg x ``turns``) and solve the two straights."""
    angle = [f for f in features if f.solve == "angle"]
    lengths = [f for f in features if f.solve == "length"]
    assert len(angle) == 1 and len(lengths) == 2, "a closed design needs 1 closing turn and 2 solved straights"
    seg = angle[0].segs[0]
    seg[1] = 0.0
    others = sum(SIGN[k] * length / r for k, length, r in flat(features) if k != "straight")
    need = 2.0 * math.pi * turns - others
    seg[1] = need * seg[2] / SIGN[seg[0]]
    assert seg[1] > 0, f"closing turn would be negative ({math.degrees(need):.1f} deg)"
    f = angle[0]
    f.text = _join(_turn_text(seg[0], seg[2], round(math.degrees(seg[1] / seg[2]), 4)) + ", angle sized so the lap "
                   "turns 360 deg", f.note)
    # with every heading fixed, the end position is linear in the two unknown straights
    for f in lengths:
        f.segs[0][1] = 0.0
    x0, y0, _ = integrate(flat(features))[-1]
    heads = []
    for f in lengths:
        f.segs[0][1] = 1.0
        x1, y1, _ = integrate(flat(features))[-1]
        heads.append((x1 - x0, y1 - y0))
        f.segs[0][1] = 0.0
    (a, c), (b, d) = heads
    det = a * d - b * c
    l1 = (-x0 * d + b * y0) / det
    l2 = (-a * y0 + c * x0) / det
    for f, val in zip(lengths, (l1, l2)):
        assert val > 0, f"solved straights {l1:.2f} m, {l2:.2f} m: one is negative, adjust the design"
        f.segs[0][1] = val
        f.text = _join(f"straight {val:.2f} m, length solved so the lap closes", f.note)


# -- the designs -------------------------------------------------------------------------------

AUTOCROSS_HEADER = """\
FSAE autocross (rule D.11), designed for qsslap: an open course of about 0.80 km, run once from
a standing start at the start line; the finish line is elsewhere on the site.
Generated by scripts/make_tracks.py (edit the design there, not this file).
Limits used: straights <= 60 m between hairpins, <= 45 m otherwise; constant turns diameter
23-45 m; hairpins centre-line radius >= 4.5 m (outside diameter >= 9 m); slalom cones 7.62-12.19 m."""


def autocross():
    # start at (0, 0) heading east (x east, y north); the finish is ~220 m north-east of the start
    return [
        straight(45, "start straight, east from the start line (limit 45 m: a wide turn ahead)"),
        turn("left", 16, 90, "north"),
        straight(45, "between two wide turns (limit 45 m)"),
        turn("right", 14, 90, "back east, straight into the slalom"),
        slalom(7, 10.0, 1.2, note="eastwards along the north edge"),
        straight(25),
        hairpin("right", 7, note="turn back west"),
        straight(60, "west, between two hairpins (limit 60 m), 14 m south of the slalom"),
        hairpin("left", 6, note="back east"),
        straight(40),
        chicane("right", 12, 35, note="steps the line ~4 m south"),
        straight(40),
        turn("left", 20, 120, "sweeper, north-west"),
        straight(45, "between two wide turns (limit 45 m)"),
        turn("right", 12, 135, "the tightest constant turn, to east-south-east"),
        straight(30),
        hairpin("left", 5.5, note="tightest hairpin, back west-north-west"),
        straight(35),
        bump("right", 13, 25, note="jink north (right) of the line and back"),
        straight(35),
        turn("right", 18, 90, "north-north-east"),
        straight(35),
        turn("left", 14, 180, "a constant-radius U-turn"),
        straight(30, "finish straight, south-south-west to the finish line"),
    ]


ENDURANCE_HEADER = """\
FSAE endurance (rule D.12), designed for qsslap: one closed lap of about 1.0 km (the event runs
22 of them, ~22 km). The lap starts and ends on the start/finish straight and closes exactly
(end position = start, end heading = start + 360 deg).
Generated by scripts/make_tracks.py (edit the design there, not this file).
Limits used: straights <= 77 m between hairpins, <= 61 m otherwise; constant turns diameter
30-54 m; hairpins centre-line radius >= 4.5 m (outside diameter >= 9 m); slalom cones 9-15 m."""


def endurance():
    # an anticlockwise lap from (0, 0) heading east along the south edge (x east, y north)
    return [
        straight(50, "start/finish straight (the line is at its start), east", solve=True),
        slalom(7, 12.0, 1.5, note="east along the south edge"),
        straight(15),
        turn("left", 16, 90, "south-east corner, north"),
        straight(25),
        # a tongue into the infield from the east side
        turn("left", 16, 90, "into the infield, west"),
        straight(30),
        hairpin("right", 7, note="back east"),
        straight(30),
        turn("left", 16, 90, "north again, up the east side"),
        straight(20),
        chicane("right", 9, 40, note="steps the line ~4 m east"),
        straight(45),
        turn("left", 18, 90, "north-east corner, west"),
        straight(60, "west along the north edge"),
        bump("left", 10, 30, note="jink south of the line and back"),
        straight(60),
        # the switchback: hairpin, the longest straight, hairpin
        hairpin("left", 7, note="north-west, back east"),
        straight(77, "east, between two hairpins (limit 77 m)"),
        hairpin("right", 8, note="back west"),
        straight(60, "west, between a hairpin and a wide turn (limit 61 m)"),
        turn("left", 18, 84, "south, leaning west by 6 deg"),
        straight(40, "down the west side", solve=True),
        # a loop out to the west
        turn("right", 16, 90, "out west"),
        straight(33),
        hairpin("left", 6, note="back east"),
        straight(33),
        turn("right", 16, 90, "south again"),
        straight(40),
        turn("left", 16, 90, "south-west corner onto the start/finish straight", solve=True),
    ]


DESIGNS = {
    "autocross": ("FSAE autocross (qsslap design, ~0.8 km)", False, AUTOCROSS_HEADER, autocross),
    "endurance": ("FSAE endurance lap (qsslap design, ~1.0 km)", True, ENDURANCE_HEADER, endurance),
}


# -- output ------------------------------------------------------------------------------------


def _num(x):
    return repr(float(x)).removesuffix(".0")


def render(event):
    name, closed, header, design = DESIGNS[event]
    features = design()
    if closed:
        close_lap(features)
    segs = flat(features)
    end = integrate(segs)[-1]
    length = math.fsum(s[1] for s in segs)
    out = ["# qsslap track file (format: README, \"Track files\")"]
    out += [f"# {line}" for line in header.splitlines()]
    out.append(f"# Length {length:.2f} m; {len(segs)} segments. End pose x {end[0]:.2f} m, y {end[1]:.2f} m, "
               f"heading {math.degrees(end[2]):.2f} deg (start at 0, 0 heading 0).")
    out += [f"# name: {name}", f"# closed: {'true' if closed else 'false'}", "kind,length_m,radius_m"]
    for f in features:
        out.append(f"# [{f.tag}] {f.text}")
        out += [f"{k},{_num(length)},{_num(r) if k != 'straight' else ''}" for k, length, r in f.segs]
    return "\n".join(out) + "\n", features


def plot(features, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 9))
    pose = (0.0, 0.0, 0.0)
    colours = {"straight": "k", "hairpin": "r", "turn": "b", "slalom": "g", "chicane": "m"}
    for i, f in enumerate(features):
        xs, ys = [pose[0]], [pose[1]]
        for kind, length, radius in f.segs:
            n = max(2, math.ceil(length))
            for j in range(1, n + 1):
                p = advance(pose, kind, length * j / n, radius)
                xs.append(p[0])
                ys.append(p[1])
            pose = advance(pose, kind, length, radius)
        ax.plot(xs, ys, colours[f.tag], lw=2)
        ax.annotate(str(i), (xs[len(xs) // 2], ys[len(ys) // 2]), fontsize=8)
    ax.plot([0], [0], "go")
    ax.set_aspect("equal")
    ax.grid(True)
    ax.set_title(title)
    from qsslap.io.outputs import make_dir, save_figure

    make_dir(Path(path).parent)
    try:
        save_figure(fig, path, dpi=80)
    finally:
        plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="verify the CSVs are up to date; write nothing")
    ap.add_argument("--plot", metavar="DIR", help="also save <event>.png layouts in DIR")
    args = ap.parse_args(argv)
    stale = []
    for event in DESIGNS:
        text, features = render(event)
        path = TRACKS / f"{event}.csv"
        if args.check:
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                stale.append(path)
        else:
            from qsslap.io.outputs import write_text

            write_text(path, text, "the track")
            print(f"wrote {path}")
        if args.plot:
            plot(features, Path(args.plot) / f"{event}.png", DESIGNS[event][0])
    if stale:
        print("out of date (run scripts/make_tracks.py): " + ", ".join(map(str, stale)), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
