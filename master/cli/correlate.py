"""``qsslap correlate VEHICLE LOG``: the model set against a logged lap.

Imports the log as ``track import --kind log`` does, simulates the car on it, fits the chosen
scaling factors to the logged speed over distance (robust least squares) and prints them with
their standard errors and the lap-time error before and after; ``--plots`` writes the overlay
(speed, running time difference), ``--write`` the calibrated car (comments of a TOML kept).
"""

from __future__ import annotations

from pathlib import Path

from . import options
from .format import to_json


def register(subparsers):
    """Add the ``correlate`` command to the ``qsslap`` sub-parsers."""
    from ..analysis.correlate import FACTORS, SMOOTH_M

    p = subparsers.add_parser("correlate", help="fit grip/power/aero factors so the model matches a logged lap",
                              description="Set the model against a logged lap (t_s,v_mps,ay_mps2 or yaw rate).")
    options.add_vehicle(p)
    p.add_argument("log", metavar="LOG", help="logged lap CSV (distance or time, speed, lateral acceleration "
                                              "or yaw rate; docs/track-import.md)")
    p.add_argument("--kind", choices=["log"], default="log", help="what LOG holds (a logged lap)")
    p.add_argument("--fit", default="grip,power", metavar="NAMES",
                   help=f"scaling factors to fit, comma-separated, of {','.join(FACTORS)} (default grip,power)")
    p.add_argument("--smooth", type=float, default=SMOOTH_M, metavar="M",
                   help=f"curvature filter of the log import [m] (default {SMOOTH_M:g})")
    options.add_ds(p)
    p.add_argument("--write", default=None, metavar="OUT.toml",
                   help="write the calibrated car (a TOML's comments kept)")
    options.add_plots(p, help="write the overlay (simulated and logged speed, running time difference) into DIR")
    options.add_json(p)
    p.set_defaults(func=cmd_correlate)
    return p


def format_result(res) -> str:
    """The lines ``qsslap correlate`` prints."""
    from qsslap_vehicle.units import MPS_TO_KMH

    lines = [f"{res.baseline.name} against {res.track.name}: {res.track.length:.1f} m, "
             f"{len(res.overlay['s_log_m'])} samples, {res.iterations} iterations"]
    for name in res.fit:
        key = f"scaling.{name}_factor"
        lines.append(f"  {name:<6} x{res.multipliers[name]:.4f} +- {res.std_errors[name]:.4f}   "
                     f"({key} = {res.factors[key]:.4f})")
    lines.append(f"  lap time: logged {res.lap_time_log_s:.3f} s, simulated {res.lap_time_before_s:.3f} s "
                 f"({res.lap_time_error_before_s:+.3f} s) -> fitted {res.lap_time_after_s:.3f} s "
                 f"({res.lap_time_error_after_s:+.3f} s)")
    lines.append(f"  speed RMS error: {res.rms_before_mps * MPS_TO_KMH:.2f} km/h -> "
                 f"{res.rms_after_mps * MPS_TO_KMH:.2f} km/h")
    return "\n".join(lines)


def cmd_correlate(args) -> int:
    from ..analysis.correlate import correlate, parse_fit, plot_correlation

    options.check_length(args.ds, "--ds")
    options.check_length(args.smooth, "--smooth", allow_zero=True)
    from qsslap_vehicle.errors import ArgumentError

    from .errors import usage_error

    try:
        fit = parse_fit(args.fit)
        if args.write:  # refuse a bad output before the work
            from ..io.vehicle_files import check_output

            check_output(args.vehicle, args.write, (".toml",))
    except ArgumentError as exc:
        raise usage_error("--fit" if exc.argument == "fit" else "--write", exc.problem) from None
    res = correlate(args.vehicle, args.log, kind=args.kind, fit=fit, ds=args.ds, smooth_m=args.smooth)
    written = []
    if args.write:
        from ..io.vehicle_files import update_vehicle_file

        written.append(update_vehicle_file(args.vehicle, args.write, res.factors, overwrite=True))
    if args.plots:
        written += plot_correlation(res, args.plots, stem=f"correlate_{Path(args.log).stem}", overwrite=True)
    if args.json:
        print(to_json({**res.summary(), "written": [str(p) for p in written]}))
        return 0
    print(format_result(res))
    for path in written:
        print(f"  wrote {path}")
    return 0
