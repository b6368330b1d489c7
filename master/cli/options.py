"""Options shared by several commands, each declared once with one help text.

Numerics (``--ds``, ``--compat``, ``--backend``, ``--fmu``), ``--json``, ``--plots DIR``,
vehicle files, the event options (``--staged``, ``--laps``, ``--start``), ``--competition``
and the ``EVENT=VALUE`` pairs of ``--track EVENT=PATH`` and ``--start EVENT=standing|rolling``
(:func:`pairs`, one validation for both); the options of the scoring commands (:func:`add_scoring`) and of
the studies (:func:`add_study`), the display names of the cars (:func:`labels`) and the figures of ``--plots``
(:func:`write_plots`).
"""

from __future__ import annotations

import math

from qsslap_vehicle.errors import InputError

from ..simulation.events import EVENTS as EVENT_NAMES
from .errors import usage_error

STARTS = ("standing", "rolling")
VEHICLE_HELP = "vehicle file (.toml or OptimumLap .OLVeh)"
TRACK_HELP = "track file (.csv or OptimumLap .OLTra)"


def add_vehicle(p):
    p.add_argument("vehicle", help=VEHICLE_HELP)
    add_label(p, "the vehicle's name in figures and tables (default: its file's name key)")


def add_vehicles(p):
    p.add_argument("vehicles", nargs="+", metavar="VEHICLE", help="vehicle files (.toml or OptimumLap .OLVeh)")
    add_label(p, "a car's name in figures, tables and the report, once per VEHICLE in order "
                 "(default: the file's name key; equal names get their folder appended)")


def add_label(p, help):
    p.add_argument("--label", action="append", default=[], metavar="TEXT", help=help)


def labels(paths, given=None, vehicles=None) -> list[str]:
    """The display names of vehicle files (:func:`qsslap.analysis.labels.vehicle_labels`), ``--label`` first.

    ``vehicles``: the loaded Vehicle objects of ``paths`` (same order), to avoid loading twice.
    """
    from ..analysis.labels import vehicle_labels

    paths = list(paths)
    if given and len(given) != len(paths):
        raise usage_error("--label", f"give one --label per vehicle ({len(given)} for {len(paths)})")
    return vehicle_labels(vehicles if vehicles is not None else paths, list(given or []) or None)


def write_plots(results, directory, vehicle, args, prefix="", vehicle_figures=True):
    """``--plots DIR`` of ``run`` and ``event``: the figures of ``results`` of ``vehicle`` (named by ``--label``)."""
    from ..present import plots

    names = labels([args.vehicle], args.label, [vehicle])
    plots.write_plots(results, directory, vehicles=[vehicle], labels=names, prefix=prefix,
                      vehicle_figures=vehicle_figures, overwrite=True)  # --plots DIR: a re-run replaces its figures


def add_ds(p):
    p.add_argument("--ds", type=float, default=None, metavar="M",
                   help="mesh spacing [m] (default 0.5; OptimumLap's numerics 0.25)")


def add_compat(p):
    p.add_argument("--compat", choices=["optimumlap"], default=None,
                   help="reproduce OptimumLap 1.0.5's numerics (and use the shift speeds an .OLVeh stores)")


def add_backend(p):
    p.add_argument("--backend", choices=["native", "fmu"], default="native", help="vehicle backend (default native)")
    p.add_argument("--fmu", default=None, metavar="PATH",
                   help="FMU for --backend fmu (default: the user-cache FMU, built on first use; see build-fmu)")


def add_numerics(p):
    """``--ds``, ``--compat``, ``--backend``, ``--fmu``."""
    add_ds(p)
    add_compat(p)
    add_backend(p)


def add_json(p):
    p.add_argument("--json", action="store_true", help="print the results as one JSON object (SI units)")


def add_plots(p, help="write the figures (PNG and SVG) to this directory"):
    p.add_argument("--plots", metavar="DIR", default=None, help=help)


def add_event_options(p):
    """``--staged``, ``--laps``, ``--start`` of a single event."""
    p.add_argument("--staged", type=float, default=0.0, metavar="M",
                   help="acceleration: start from rest this far behind the line [m] (rule D.9: 0.30)")
    p.add_argument("--laps", type=int, default=None, metavar="N", help="endurance: number of laps (default ~22 km)")
    p.add_argument("--start", choices=STARTS, default=None,
                   help="override the event's start (rolling = periodic flying lap of a closed track)")


def add_competition(p, default="no points"):
    p.add_argument("--competition", default=None, metavar="FILE",
                   help="competition data (competition.toml: fastest times, CO2, laps-score table, EF_max); "
                        f"default: {default}")


def add_event_pairs(p):
    """``--track EVENT=PATH`` and ``--start EVENT=standing|rolling``, repeatable; read with :func:`pairs`."""
    p.add_argument("--track", action="append", default=[], metavar="EVENT=PATH", help="track file for an event")
    p.add_argument("--start", action="append", default=[], metavar="EVENT=standing|rolling",
                   help="start of an event (rolling = periodic flying lap of a closed track)")


def pairs(items, flag, choices=None) -> dict:
    """``EVENT=VALUE`` texts as a dict; EVENT must be an event, VALUE one of ``choices`` (if given)."""
    out = {}
    for item in items or ():
        event, sep, value = item.partition("=")
        if not sep or event not in EVENT_NAMES or not value:
            raise usage_error(flag, f"expected EVENT=VALUE with EVENT one of {', '.join(EVENT_NAMES)}, got {item!r}")
        if choices and value not in choices:
            raise usage_error(flag, f"{event}: expected one of {', '.join(choices)}, got {value!r}")
        out[event] = value
    return out


def track_pairs(args) -> dict:
    return pairs(args.track, "--track")


def start_pairs(args) -> dict:
    return pairs(args.start, "--start", STARTS)


def check_length(value, flag, allow_zero=False):
    """A length option [m] (None: not given) is finite and > 0 (or >= 0), before any work is done."""
    if value is None:
        return
    if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
        raise InputError(flag, flag.lstrip("-"), f"must be {'>= 0' if allow_zero else '> 0'} m, got {value!r}")


def add_scoring(p):
    """The options of ``points`` and ``report``: the cars, the competition, the rules, the event pairs, ``--ds``."""
    add_vehicles(p)
    add_competition(p, default="the best of the cars given")
    p.add_argument("--rules", choices=["fsae", "fsg"], default=None,
                   help="scoring rules (default: the competition file's, else fsae)")
    add_event_pairs(p)
    add_ds(p)


def competition(args):
    """The competition of ``--competition`` (default: the best of the cars given, :class:`Competition`)."""
    from ..analysis.points import Competition, load_competition

    return load_competition(args.competition) if args.competition else Competition()


def add_study(p):
    """The options of ``sweep`` and ``sensitivity``: the numerics, the competition, the event options."""
    add_numerics(p)
    add_competition(p, default="no points (events only)")
    add_event_options(p)
