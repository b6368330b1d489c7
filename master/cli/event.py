"""``qsslap event``: an FSAE event (or all four) on the bundled or a given track."""

from __future__ import annotations

from ..io.outputs import check_destination, make_dir
from . import options
from .errors import usage_error
from .format import detail_skip, event_table, kpi_table, to_json


def register(subparsers):
    ev = subparsers.add_parser("event", help="run an FSAE event (or all) on the bundled or a given track")
    ev.add_argument("event", choices=[*options.EVENT_NAMES, "all"])
    options.add_vehicle(ev)
    ev.add_argument("--track", default=None, help="track file instead of the bundled one")
    options.add_numerics(ev)
    options.add_json(ev)
    options.add_plots(ev)
    options.add_event_options(ev)
    options.add_competition(ev, default="no points")
    ev.add_argument("--details", action="store_true", help="print every KPI of every event (one table per event)")
    ev.add_argument("--channels", metavar="CSV|DIR", default=None,
                    help="write the channels at every node of the timed run: one event: this CSV file; "
                         "all: this folder, one <event>.csv per event")
    ev.set_defaults(func=cmd_event)


def _channel_files(target, names, inputs) -> dict:
    """event -> channels CSV path of ``--channels`` (a file for one event, a folder for all), checked first."""
    from pathlib import Path

    if target is None:
        return {}
    if len(names) == 1:
        check_destination(target, inputs)
        return {names[0]: Path(target)}
    check_destination(target, inputs, kind="dir")
    folder = make_dir(target)
    files = {name: folder / f"{name}.csv" for name in names}
    for path in files.values():
        check_destination(path, inputs)
    return files


def _not_finished(results) -> dict:
    """event -> laps covered, for the events the car does not finish (its battery runs out)."""
    from ..analysis.points import battery_laps
    from ..analysis.warnings import over_capacity

    out = {}
    for name, r in results.items():
        if over_capacity(r.kpis) is not None:
            covered = battery_laps(r) if "laps" in r.kpis else None
            out[name] = 0 if covered is None else covered
    return out


def cmd_event(args) -> int:
    import qsslap
    from qsslap.simulation.events import EVENTS, run_event

    from ..analysis.points import load_competition, score_car
    from ..analysis.warnings import as_dicts, car_caveats, format_block

    inputs = (args.vehicle, args.track, args.fmu, args.competition)
    if args.plots:
        check_destination(args.plots, inputs, kind="dir")
    names = EVENTS if args.event == "all" else (args.event,)
    channels = _channel_files(args.channels, names, inputs)
    vehicle = qsslap.load_vehicle(args.vehicle)
    if args.track and len(names) > 1:
        raise usage_error("--track", "give --track with a single event, not 'all'")
    comp = load_competition(args.competition) if args.competition else None
    results = {}
    for name in names:
        r = run_event(name, vehicle, args.track, ds=args.ds, compat=args.compat, backend=args.backend,
                      fmu=args.fmu, staged_m=args.staged, laps=args.laps, start=args.start)
        results[name] = r
    electric = bool(vehicle["engine.electric"])
    score = score_car(results, comp, electric=electric) if comp is not None else None
    for name, path in channels.items():  # after every event ran and was scored
        results[name].result.to_csv(path, overwrite=True)
    if args.plots:  # after every event ran and was scored; the vehicle figures once, not once per event
        for i, (name, r) in enumerate(results.items()):
            options.write_plots([r.result], args.plots, vehicle, args, prefix=f"{name}_", vehicle_figures=i == 0)
    warnings = car_caveats(vehicle, results, score, comp, {e: args.track for e in names})
    out = {name: r.kpis for name, r in results.items()}
    if args.json:
        doc = dict(out if args.event == "all" else out[args.event])
        if score is not None:
            doc["points"] = score
        doc["warnings"] = as_dicts(warnings)
        print(to_json(doc))
        return 0
    numerics = "OptimumLap" if args.compat else "default"
    title = f"{vehicle.name} ({'electric' if electric else 'combustion'}; {numerics} numerics)"
    if args.details:
        for name, kpis in out.items():
            print(kpi_table(kpis, f"{name}: {vehicle.name}", skip=detail_skip(kpis, electric)))
            print()
    else:
        print(event_table(out, electric, score, title, dnf=_not_finished(results)))
    block = format_block(warnings)
    if block:
        print(block)
    return 0
