"""``qsslap track import|show``: tracks from real data, and pictures of any track.

``import`` reads a centre line / raceline (x/y CSV), a GPS trace (lat/lon CSV or GPX), a logged
lap (speed with lateral acceleration or yaw rate) or a cone map (YAML) and writes qsslap's own
track CSV (stations with curvature, plus the line's x/y).  ``show`` prints a summary of a track
file and, with ``--plots``, writes its map coloured by curvature and its curvature against
distance (PNG and SVG, named after the track file: ``DIR/<stem>_map.png``, ...).  File layouts:
``docs/track-import.md``.
"""

from __future__ import annotations

from pathlib import Path

from qsslap_vehicle.errors import InputError

from ..io.outputs import check_destination
from . import options
from .format import track_summary


def register(subparsers):
    """Add the ``track`` command (with ``import`` and ``show``) to the ``qsslap`` sub-parsers."""
    from ..io.importers import DEFAULT_DS_M, DEFAULT_SMOOTH_M, DEFAULT_V_MIN_MPS, KINDS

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
    imp.add_argument("--ds", type=float, default=None, metavar="M",
                     help=f"station spacing [m] (default {DEFAULT_DS_M:g})")
    imp.add_argument("--name", default=None, help="track name (default: the file's stem)")
    imp.add_argument("--allow-crossing", action="store_true", default=None,
                     help="accept a line that crosses itself (figure 8, bridge)")
    imp.add_argument("--circle", choices=("right", "left"), default=None,
                     help="skid-pad cone map: which circle to import (default right)")
    imp.add_argument("--v-min", type=float, default=None, metavar="MPS",
                     help=f"log: slower samples carry no curvature [m/s] (default {DEFAULT_V_MIN_MPS:g})")
    options.add_plots(imp, help="also write the track's plots into DIR")
    imp.set_defaults(func=cmd_import)
    show = sub.add_parser("show", help="summarise a track file and write its plots")
    show.add_argument("track", metavar="TRACK", help=options.TRACK_HELP)
    options.add_plots(show, help="write the map and curvature plots into DIR")
    show.set_defaults(func=cmd_show)
    return p


#: import_track's options and the attributes of the parsed arguments that set them
IMPORT_OPTIONS = {"closed": "closed", "smooth_m": "smooth", "ds": "ds", "name": "name",
                  "allow_crossing": "allow_crossing", "circle": "circle", "v_min_mps": "v_min"}


def import_options(args) -> dict:
    """The options of ``import_track`` the user gave (those left unset are not passed at all)."""
    return {opt: getattr(args, attr) for opt, attr in IMPORT_OPTIONS.items() if getattr(args, attr) is not None}


def cmd_import(args) -> int:
    from ..io.importers import import_track
    from ..io.track_files import write_track_csv

    options.check_length(args.ds, "--ds")
    options.check_length(args.smooth, "--smooth", allow_zero=True)
    options.check_length(args.v_min, "--v-min", allow_zero=True)
    check_destination(args.output, (args.file,))
    if args.plots:
        check_destination(args.plots, (args.file, args.output), kind="dir")
    track = import_track(args.file, args.kind, **import_options(args))
    comment = f"imported by 'qsslap track import' from {args.file} ({track.meta.get('kind')} data, " \
              f"filter {track.meta.get('smooth_m', 0):g} m)"
    if args.plots:
        _plots(track, args.plots, Path(args.output).stem)
    write_track_csv(track, args.output, comment=comment, overwrite=True)  # -o names the file to write
    print(track_summary(track))
    print(f"  wrote {args.output}")
    return 0


def _plots(track, directory, stem):
    from ..present.track_plots import write_track_plots

    try:
        for path in write_track_plots(track, directory, stem=stem, overwrite=True):  # a re-run replaces them
            print(f"  wrote {path}")
    except OSError as exc:
        raise InputError(directory, None, f"cannot write plots ({exc.strerror})") from None


def cmd_show(args) -> int:
    from ..io.track_files import load_track

    if args.plots:
        check_destination(args.plots, (args.track,), kind="dir")
    track = load_track(args.track)
    print(track_summary(track))
    if args.plots:
        _plots(track, args.plots, Path(args.track).stem)
    return 0
