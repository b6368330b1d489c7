"""The ``qsslap`` command line: a thin layer over the Python API.

    qsslap run VEHICLE TRACK [--ds M] [--compat optimumlap] [--json] [--channels out.csv]
    qsslap event {acceleration,skidpad,autocross,endurance,all} VEHICLE [--track PATH] [--json]

Bad input prints one line naming the file, the field and the problem, and exits with 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from qsslap_vehicle.errors import InputError

EXIT_INPUT = 2

#: KPI suffix -> (display unit, factor)
DISPLAY = (
    ("_mps2", "g", 1 / 9.81),
    ("_mps", "km/h", 3.6),
    ("_radps", "rpm", 30 / math.pi),
    ("_J", "kJ", 1e-3),
    ("_W", "kW", 1e-3),
    ("_kg", "kg", 1.0),
    ("_s", "s", 1.0),
    ("_m", "m", 1.0),
    ("_pct", "%", 1.0),
    ("_g", "g", 1.0),
    ("_l", "l", 1.0),
)


def display(key, value):
    """(label, text) of one KPI in display units."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return key, str(value)
    for suffix, unit, factor in DISPLAY:
        if key.endswith(suffix):
            return f"{key[: -len(suffix)]} [{unit}]", f"{value * factor:.4f}"
    return key, f"{value:g}" if isinstance(value, float) else str(value)


def kpi_table(kpis: dict, title: str = "") -> str:
    rows, seen = [], set()
    for k, v in kpis.items():
        label, text = display(k, v)
        if label not in seen:  # e.g. ay_max_mps2 and ay_max_g both show as "ay_max [g]"
            seen.add(label)
            rows.append((label, text))
    width = max(len(r[0]) for r in rows)
    lines = [title] if title else []
    lines += [f"  {label:<{width}}  {text:>14}" for label, text in rows]
    return "\n".join(lines)


def _add_numerics(p):
    p.add_argument("--ds", type=float, default=None, help="mesh spacing [m] (default 0.5; OptimumLap 0.25)")
    p.add_argument("--compat", choices=["optimumlap"], default=None,
                   help="reproduce OptimumLap 1.0.5's numerics (and use the shift speeds an .OLVeh stores)")
    p.add_argument("--backend", choices=["native", "fmu"], default="native", help="vehicle backend")
    p.add_argument("--fmu", default=None, help="FMU for --backend fmu (default dist/QSSVehicle.fmu)")
    p.add_argument("--json", action="store_true", help="print the KPIs as one JSON object")
    p.add_argument("--plots", metavar="DIR", default=None, help="write the figures (PNG and SVG) to this directory")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="qsslap", description="Quasi-steady-state lap-time simulation for FSAE cars.")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate one lap (closed track) or run (open track)")
    run.add_argument("vehicle", help="vehicle file (.toml or OptimumLap .OLVeh)")
    run.add_argument("track", help="track file (.csv or OptimumLap .OLTra)")
    _add_numerics(run)
    run.add_argument("--channels", metavar="CSV", help="write the channels at every node to this CSV file")
    run.add_argument("--start-speed", type=float, default=None, metavar="MPS",
                     help="enter the track at this speed [m/s] (open: default 0; closed: one lap from it)")
    ev = sub.add_parser("event", help="run an FSAE event (or all) on the bundled or a given track")
    ev.add_argument("event", choices=["acceleration", "skidpad", "autocross", "endurance", "all"])
    ev.add_argument("vehicle", help="vehicle file (.toml or OptimumLap .OLVeh)")
    ev.add_argument("--track", default=None, help="track file instead of the bundled one")
    _add_numerics(ev)
    ev.add_argument("--staged", type=float, default=0.0, metavar="M",
                    help="acceleration: start from rest this far behind the line (rule D.9: 0.30)")
    ev.add_argument("--laps", type=int, default=None, help="endurance: number of laps (default ~22 km)")
    ev.add_argument("--start", choices=["standing", "rolling"], default=None,
                    help="override the event's start (rolling = periodic flying lap of a closed track)")
    for register in _plugins():
        register(sub)
    return ap


def _plugins():
    """Commands contributed by other modules: each has ``register(subparsers)``."""
    import importlib

    out = []
    for name in PLUGINS:
        try:
            mod = importlib.import_module(name)
        except ImportError:  # pragma: no cover - optional part not installed
            continue
        out.append(mod.register)
    return out


PLUGINS: tuple[str, ...] = ("qsslap.cli_compare", "qsslap.cli_track", "qsslap.cli_results", "qsslap.cli_sweep")


def cmd_run(args) -> int:
    import qsslap

    vehicle = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(args.track)
    res = qsslap.simulate(vehicle, track, ds=args.ds, compat=args.compat, backend=args.backend, fmu=args.fmu,
                          start_speed_mps=args.start_speed)
    if args.channels:
        try:
            res.to_csv(args.channels)
        except OSError as exc:
            raise InputError(args.channels, None, f"cannot write channels ({exc.strerror})") from None
    if args.plots:
        from qsslap.plots import write_plots

        write_plots([res], args.plots, vehicles=[vehicle], labels=[Path(args.vehicle).name])
    if args.json:
        print(json.dumps(res.kpis))
    else:
        print(kpi_table(res.kpis, f"{vehicle.name} on {track.name} ({'OptimumLap' if args.compat else 'default'} "
                                  f"numerics, {args.backend})"))
    return 0


def cmd_event(args) -> int:
    import qsslap
    from qsslap.events import EVENTS, run_event

    vehicle = qsslap.load_vehicle(args.vehicle)
    names = EVENTS if args.event == "all" else (args.event,)
    if args.track and len(names) > 1:
        raise InputError("--track", "track", "give --track with a single event, not 'all'")
    out = {}
    for name in names:
        r = run_event(name, vehicle, args.track, ds=args.ds, compat=args.compat, backend=args.backend,
                      fmu=args.fmu, staged_m=args.staged, laps=args.laps, start=args.start)
        out[name] = r.kpis
        if args.plots:
            from qsslap.plots import write_plots

            write_plots([r.result], args.plots, vehicles=[vehicle], labels=[Path(args.vehicle).name],
                        prefix=f"{name}_")
    if args.json:
        print(json.dumps(out if args.event == "all" else out[args.event]))
    else:
        for name, kpis in out.items():
            print(kpi_table(kpis, f"{name}: {vehicle.name}"))
            print()
    return 0


COMMANDS = {"run": cmd_run, "event": cmd_event}


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    func = COMMANDS.get(args.command) or getattr(args, "func", None)
    try:
        code = func(args)
    except InputError as exc:
        print(f"qsslap: error: {exc}", file=sys.stderr)
        code = EXIT_INPUT
    except KeyboardInterrupt:
        print("qsslap: interrupted", file=sys.stderr)
        code = 130
    sys.stdout.flush()
    return code


def console_main() -> None:
    """The ``qsslap`` executable: :func:`main`, then exit without the FMU's exit-time abort.

    pythonfmu's native library can abort at interpreter exit after all output is written;
    when the FMU backend was used the process ends through ``os._exit`` after flushing.
    """
    code = main()
    if "qsslap.solver.fmu" in sys.modules:
        from .solver.fmu import safe_exit

        safe_exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    console_main()
