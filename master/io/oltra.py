"""Reader of OptimumLap 1.0.5 track files (``.OLTra``).

Layout (a .NET BinaryWriter stream, SHA-1 trailer): a version byte; eight strings (version,
created, modified, GUID, name, "Open Circuit"/"Closed Circuit", direction, type); a string and
a float64; two strings (country, city); four flag bytes; then three arrays of equal length N
(int32 count + float64s): segment length [m], radius [m] (0 = straight), direction (+1 left,
-1 right, 0 straight); then a fourth array (empty in the
1.0.5 files) and two sections of parameter records (configuration, statistics and
an ``elevation`` array per mesh point, not used: OptimumLap 1.0.5 ignores grade).
"""

from __future__ import annotations

import math
from pathlib import Path

from qsslap_vehicle.dotnet import read_checked, read_records
from qsslap_vehicle.errors import InputError

from ..model.limits import check_segment_size, check_track_length
from ..model.track import Segment, Track

CONFIGS = {"Open Circuit": False, "Closed Circuit": True}


def read_oltra(path) -> Track:
    """Read an OptimumLap track; consecutive corners turning the same way blend their radii
    (``Track.blend_radii``), as OptimumLap meshes them."""
    s = read_checked(path)
    path = Path(path)
    s.byte("version byte")
    names = ("version", "created", "modified", "GUID", "name", "configuration", "direction", "type")
    header = {n: s.string(n) for n in names}
    s.string("description")
    s.float64("header number")
    header["country"] = s.string("country")
    header["city"] = s.string("city")
    for i in range(4):
        s.byte(f"header flag {i + 1}")
    if header["configuration"] not in CONFIGS:
        raise InputError(path, "configuration",
                         f"expected 'Open Circuit' or 'Closed Circuit', got {header['configuration']!r}")
    lengths = s.float64_array("segment length")
    radii = s.float64_array("segment radius")
    dirs = s.float64_array("segment direction")
    if not (len(lengths) == len(radii) == len(dirs)):
        raise InputError(path, "segment radius",
                         f"arrays differ in length ({len(lengths)}, {len(radii)}, {len(dirs)})")
    if not lengths:
        raise InputError(path, "segment length", "track has no segments")
    s.float64_array("fourth array (empty in 1.0.5 files)")
    records = read_records(s, ("elevation",))
    records.update(read_records(s, ("elevation",)))
    if s.pos != len(s.data):
        raise InputError(path, "records", f"{len(s.data) - s.pos} unexpected bytes after the last record")
    segs = []
    for i, (L, R, D) in enumerate(zip(lengths, radii, dirs)):
        segs.append(make_segment(path, f"segment {i + 1}", L, R, D))
    check_track_length(path, "segment length", math.fsum(lengths))
    return Track(header["name"] or path.stem, CONFIGS[header["configuration"]], tuple(segs), source=str(path),
                 meta={"header": header, "records": records}, blend_radii=True)


def make_segment(source, where, length, radius, direction) -> Segment:
    """Validate one segment; ``where`` (e.g. "segment 3", "line 7") starts the field names.

    Besides its form (finite, length > 0, a direction of -1/0/+1 matching the radius), its size
    is checked against :mod:`qsslap.model.limits` (segment length and corner radius).
    """
    for what, val in (("length", length), ("radius", radius), ("direction", direction)):
        if not math.isfinite(val):
            raise InputError(source, f"{where} {what}", f"must be a finite number, got {val}")
    if length <= 0:
        raise InputError(source, f"{where} length", f"must be > 0 m, got {length:g}")
    if direction not in (-1.0, 0.0, 1.0):
        raise InputError(source, f"{where} direction",
                         f"must be +1 (left), -1 (right) or 0 (straight), got {direction:g}")
    if radius < 0:
        raise InputError(source, f"{where} radius", f"must be >= 0 m, got {radius:g}")
    if direction != 0 and radius == 0:
        raise InputError(source, f"{where} radius", "a corner needs a radius > 0 m (radius 0 means straight)")
    if direction == 0 and radius != 0:
        raise InputError(source, f"{where} direction", f"radius {radius:g} m given but direction is 0 (straight)")
    check_segment_size(source, where, length, radius)
    return Segment(float(length), float(radius), int(direction))
