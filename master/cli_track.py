"""``qsslap track import|show``: tracks from real data, and pictures of any track.

    qsslap track import FILE -o track.csv [--kind xy|gps|log|cones] [--smooth M] [--closed|--open]
                         [--ds M] [--name NAME] [--allow-crossing] [--circle right|left]
                         [--v-min MPS] [--plots DIR]
    qsslap track show TRACK [--plots DIR]

``import`` reads a centre line / raceline (x/y CSV), a GPS trace (lat/lon CSV or GPX), a logged
lap (speed with lateral acceleration or yaw rate) or a cone map (YAML) and writes qsslap's own
track CSV (stations with curvature, plus the line's x/y).  ``show`` prints a summary of a track
file and, with ``--plots``, writes its map coloured by curvature and its curvature against
distance (PNG and SVG, named after the track file: ``DIR/<stem>_map.png``,
``DIR/<stem>_curvature.svg``, ...).  File layouts: ``docs/track-import.md``.

:func:`register` adds the command to the ``qsslap`` parser; :func:`main_track` runs it alone
(``python -m qsslap.cli_track ...``).  Bad input raises :class:`InputError` (one line; exit 2).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import InputError

EXIT_INPUT = 2


def register(subparsers):
    """Add the ``track`` command (with ``import`` and ``show``) to the ``qsslap`` sub-parsers."""
    from .io.importers import DEFAULT_DS_M, DEFAULT_SMOOTH_M, DEFAULT_V_MIN_MPS, KINDS

    p = subparsers.add_parser("track", help="import a track from data (centre line, GPS, log, cones); show a track")
    sub = p.add_subparsers(dest="track_command", required=True)
    imp = sub.add_parser("import", help="turn a data file into a qsslap track CSV",
                         description="Import a centre line / raceline, GPS trace, logged lap or cone map.")
    imp.add_argument("file", metavar="FILE", help="data file (.csv, .gpx, .yaml)")
    imp.add_argument("-o", "--output", required=True, metavar="TRACK.csv", help="track CSV to write")
    imp.add_argument("--kind", choices=KINDS, default=None,
                     help="what FILE holds (default: from its extension and column names)")
    defaults = ", ".join(f"{k} {v:g}" for k, v in DEFAULT_SMOOTH_M.items())
    imp.add_argument("--smooth", type=float, default=None, metavar="M",
                     help=f"curvature filter width: Gaussian standard deviation along the line [m] ({defaults})")
    closed = imp.add_mutually_exclusive_group()
    closed.add_argument("--closed", dest="closed", action="store_const", const=True, default=None,
                        help="a closed lap (default: xy/gps when the line closes, cones when the sides nest, log)")
    closed.add_argument("--open", dest="closed", action="store_const", const=False, help="an open run")
    imp.add_argument("--ds", type=float, default=DEFAULT_DS_M, metavar="M",
                     help=f"station spacing [m] (default {DEFAULT_DS_M:g})")
    imp.add_argument("--name", default=None, help="track name (default: the file's stem)")
    imp.add_argument("--allow-crossing", action="store_true",
                     help="accept a line that crosses itself (figure 8, bridge)")
    imp.add_argument("--circle", choices=("right", "left"), default=None,
                     help="skid-pad cone map: which circle to import (default right)")
    imp.add_argument("--v-min", type=float, default=None, metavar="MPS",
                     help=f"log: slower samples carry no curvature [m/s] (default {DEFAULT_V_MIN_MPS:g})")
    imp.add_argument("--plots", default=None, metavar="DIR", help="also write the track's plots into DIR")
    imp.set_defaults(func=cmd_import)
    show = sub.add_parser("show", help="summarise a track file and write its plots")
    show.add_argument("track", metavar="TRACK", help="track file (.csv or OptimumLap .OLTra)")
    show.add_argument("--plots", default=None, metavar="DIR", help="write the map and curvature plots into DIR")
    show.set_defaults(func=cmd_show)
    return p


def _positive(value, flag, allow_zero=False):
    if value is None:
        return
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise InputError(flag, flag.lstrip("-"), f"must be {'>= 0' if allow_zero else '> 0'} m, got {value!r}")


def summary(track) -> str:
    """A few lines describing a track: length, closure, stations, tightest radius."""
    from .trackplots import track_line

    s, k, _, _ = track_line(track)
    kmax = float(np.nanmax(np.abs(k))) if len(k) else 0.0
    lines = [f"{track.name}: {'closed lap' if track.closed else 'open run'}, length {track.length:.3f} m"]
    if track.segments:
        lines.append(f"  {len(track.segments)} segments")
    else:
        lines.append(f"  {len(track.station_s_m)} stations, spacing {np.median(np.diff(track.station_s_m)):.3g} m")
    lines.append(f"  tightest radius {1 / kmax:.2f} m" if kmax > 0 else "  straight")
    if len(k) > 1:
        turning = float(np.sum(0.5 * (k[1:] + k[:-1]) * np.diff(s)))
        lines.append(f"  total turning {math.degrees(turning):.1f} deg")
    meta = track.meta
    if "kind" in meta:
        lines.append(f"  imported from {meta['kind']} data, filter {meta.get('smooth_m', 0):g} m")
    sk = meta.get("skidpad")
    if sk:
        lines.append(f"  skid pad: {sk['circle']} circle, fitted centre-line radius {sk['radius_m']:.3f} m")
    return "\n".join(lines)


def cmd_import(args) -> int:
    from .io.importers import import_track
    from .io.track_files import write_track_csv

    _positive(args.ds, "--ds")
    _positive(args.smooth, "--smooth", allow_zero=True)
    _positive(args.v_min, "--v-min", allow_zero=True)
    track = import_track(args.file, args.kind, closed=args.closed, smooth_m=args.smooth, ds=args.ds,
                         name=args.name, allow_crossing=args.allow_crossing or None, circle=args.circle,
                         v_min_mps=args.v_min)
    comment = f"imported by 'qsslap track import' from {args.file} ({track.meta.get('kind')} data, " \
              f"filter {track.meta.get('smooth_m', 0):g} m)"
    try:
        write_track_csv(track, args.output, comment=comment)
    except OSError as exc:
        raise InputError(args.output, None, f"cannot write track ({exc.strerror})") from None
    print(summary(track))
    print(f"  wrote {args.output}")
    if args.plots:
        _plots(track, args.plots, Path(args.output).stem)
    return 0


def _plots(track, directory, stem):
    from .trackplots import write_track_plots

    try:
        for path in write_track_plots(track, directory, stem=stem):
            print(f"  wrote {path}")
    except OSError as exc:
        raise InputError(directory, None, f"cannot write plots ({exc.strerror})") from None


def cmd_show(args) -> int:
    from .io.track_files import load_track

    track = load_track(args.track)
    print(summary(track))
    if args.plots:
        _plots(track, args.plots, Path(args.track).stem)
    return 0


def main_track(argv=None) -> int:
    """Run ``track ...`` alone (as ``qsslap track ...`` would); returns the exit status.

    Bad input prints one line to stderr and returns 2.
    """
    ap = argparse.ArgumentParser(prog="qsslap")
    sub = ap.add_subparsers(dest="command", required=True)
    register(sub)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"qsslap: {exc}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main_track())
