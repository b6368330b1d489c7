"""qsslap's own track file: a commented CSV.

Two layouts, told apart by the header row::

    # qsslap track        <- '#' lines are comments ...
    # name: FSAE acceleration
    # closed: false       <- ... except '# key: value' directives before the header
    kind,length_m,radius_m
    straight,75,
    left,20,9.125         <- kind: straight | left | right; radius_m empty or 0 on straights

    # closed: true
    s_m,curvature_1pm     <- stations: distance [m] from 0, increasing, with the signed
    0,0                      curvature [1/m] (left positive); the last s_m is the length
    1.0,0.02                 (for a closed track the last station is the start again)

Directives: ``name`` (text), ``closed`` (true/false, default false).  Extra columns are kept
(e.g. ``x_m,y_m``) but not used by the solver.
"""

from __future__ import annotations

import numpy as np

from qsslap_vehicle.errors import InputError, input_path

from ..model.limits import (
    MAX_CURVATURE_1PM,
    MAX_STATIONS,
    MAX_TRACK_FILE_LINES,
    MIN_RADIUS_M,
    check_stations,
    check_track_length,
)
from ..model.track import KINDS, Track
from .oltra import make_segment
from .tables import parse_float, read_table

TRUE = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}


def load_track(path) -> Track:
    """Read a track file, by its extension: ``.csv`` (qsslap) or ``.OLTra`` (OptimumLap).

    A qsslap CSV holds segments (``kind,length_m,radius_m``) or stations (``s_m,curvature_1pm``),
    with ``# name:`` and ``# closed:`` directives before the header (README, "Track files").

    Parameters
    ----------
    path : str or os.PathLike
        The track file.

    Returns
    -------
    qsslap.Track
        The checked track.

    Raises
    ------
    qsslap.InputError
        An unknown extension or a bad file, naming the file, the line or field and what is wrong;
        `qsslap_vehicle.errors.ArgumentTypeError` (``.argument == "path"``) for a ``path`` that is
        not a path (None, a Track).

    Examples
    --------
    >>> import qsslap
    >>> track = qsslap.load_track("tracks/acceleration.csv")
    >>> track.closed, track.length
    (False, 75.0)
    """
    path = input_path(path)
    ext = path.suffix.lower()
    if ext == ".csv":
        return read_track_csv(path)
    if ext == ".oltra":
        from .oltra import read_oltra

        return read_oltra(path)
    raise InputError(path, None, f"unknown track file type {path.suffix!r} (expected .csv or .OLTra)")


def read_track_csv(path) -> Track:
    """Read qsslap's track CSV (layouts: the module docstring); bad input raises :class:`InputError`."""
    path = input_path(path)
    # comma-separated, the first row is the header (names as written), UTF-8 without a BOM
    table = read_table(path, header="first", delimiter=",", encoding="utf-8", allow_empty=True,
                       max_lines=MAX_TRACK_FILE_LINES)
    meta = {}
    for text in table.comments:                 # '# key: value' directives before the header
        if ":" in text:
            key, _, val = text.partition(":")
            if key.strip() in ("name", "closed"):
                meta[key.strip()] = val.strip()
    if not table.header:
        raise InputError(path, "header", "no header row (expected 'kind,length_m,radius_m' or 's_m,curvature_1pm')")
    closed_text = meta.get("closed", "false").lower()
    if closed_text not in TRUE:
        raise InputError(path, "closed", f"must be true or false, got {meta['closed']!r}")
    closed = TRUE[closed_text]
    name = meta.get("name", path.stem)
    header, data = table.raw_names, table.rows
    if not data:
        raise InputError(path, "rows", "track has no rows after the header")
    if header[:2] == ["kind", "length_m"]:
        segs = []
        for no, row in data:
            if len(row) < 2:
                raise InputError(path, f"line {no}", "expected kind,length_m[,radius_m]")
            kind = row[0].lower()
            if kind not in KINDS:
                raise InputError(path, f"line {no} kind", f"must be straight, left or right, got {row[0]!r}")
            length = parse_float(path, f"line {no} length_m", row[1])
            rtext = row[2] if len(row) > 2 and "radius_m" in header else ""
            radius = parse_float(path, f"line {no} radius_m", rtext) if rtext else 0.0
            if kind == "straight" and radius != 0.0:
                raise InputError(path, f"line {no} radius_m", "a straight has no radius (leave it empty)")
            segs.append(make_segment(path, f"line {no}", length, radius, float(KINDS[kind])))
        check_track_length(path, "length_m", sum(g.length_m for g in segs))
        return Track(name, closed, tuple(segs), source=str(path))
    if header[:2] == ["s_m", "curvature_1pm"]:
        if len(data) > MAX_STATIONS:
            raise InputError(path, "s_m", f"{len(data):,} stations, more than the limit of {MAX_STATIONS:,}")
        s = np.array([parse_float(path, f"line {no} s_m", row[0]) for no, row in data])
        k = np.array([parse_float(path, f"line {no} curvature_1pm", row[1] if len(row) > 1 else "")
                      for no, row in data])
        if len(s) < 2:
            raise InputError(path, "s_m", "a station track needs at least two stations")
        if s[0] != 0.0:
            raise InputError(path, "s_m", f"must start at 0, got {s[0]:g}")
        bad = np.nonzero(np.diff(s) <= 0)[0]
        if len(bad):
            raise InputError(path, f"line {data[bad[0] + 1][0]} s_m", "stations must be strictly increasing")
        big = np.nonzero(np.abs(k) > MAX_CURVATURE_1PM)[0]
        if len(big):
            raise InputError(path, f"line {data[big[0]][0]} curvature_1pm", f"|curvature| {abs(k[big[0]]):g} 1/m "
                             f"is tighter than the limit of {MAX_CURVATURE_1PM:g} 1/m (radius {MIN_RADIUS_M:g} m)")
        check_stations(path, s, k, "s_m", "curvature_1pm")  # the length and count limits
        meta = {}
        if "x_m" in header and "y_m" in header:  # the line's position (plots only)
            for col in ("x_m", "y_m"):
                i = header.index(col)
                meta[col] = np.array([parse_float(path, f"line {no} {col}", row[i] if len(row) > i else "")
                                      for no, row in data])
        return Track(name, closed, (), s, k, source=str(path), meta=meta)
    raise InputError(path, "header", f"unknown columns {','.join(header)!r} "
                     "(expected 'kind,length_m,radius_m' or 's_m,curvature_1pm')")


def write_track_csv(track: Track, path, comment: str = "", *, overwrite: bool = False) -> None:
    """Write a track as a qsslap track CSV (segments, or stations with the line's x/y where known).

    Written by the one writer (`qsslap.io.outputs.atomic_write`): atomically, last, a device or
    FIFO refused. Floats are written in full precision (a track read back is the same track).

    Parameters
    ----------
    track : qsslap.Track
        The track.
    path : str or os.PathLike
        The CSV file.
    comment : str, default ""
        Lines written as ``#`` comments at the top.
    overwrite : bool, default False
        Replace an existing file; else an existing ``path`` is refused.

    Raises
    ------
    qsslap.InputError
        ``path`` exists (without ``overwrite``), is not a regular file, or cannot be written.
    """
    from .outputs import check_new, write_text

    if not overwrite:
        check_new(path)
    write_text(path, track_csv_text(track, comment), "the track", replace=overwrite)


def track_csv_text(track: Track, comment: str = "") -> str:
    """``track`` as the text of a qsslap CSV track file."""
    out = ["# qsslap track file (format: README, 'Track files')"]
    out += [f"# {line}" for line in comment.splitlines()]
    out += [f"# name: {track.name}", f"# closed: {'true' if track.closed else 'false'}"]
    if track.segments:
        out.append("kind,length_m,radius_m")
        out += [f"{s.kind},{s.length_m!r},{repr(s.radius_m) if s.radius_m else ''}" for s in track.segments]
    else:
        s_k = list(zip(track.station_s_m.tolist(), track.station_curvature_1pm.tolist()))
        x, y = track.meta.get("x_m"), track.meta.get("y_m")
        if x is not None and y is not None and len(x) == len(y) == len(s_k):  # the line's position too
            out.append("s_m,curvature_1pm,x_m,y_m")
            out += [f"{s!r},{k!r},{float(xi)!r},{float(yi)!r}" for (s, k), xi, yi in zip(s_k, x, y)]
        else:
            out.append("s_m,curvature_1pm")
            out += [f"{s!r},{k!r}" for s, k in s_k]
    return "\n".join(out) + "\n"
