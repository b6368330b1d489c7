"""``qsslap cosim export`` (a closed-loop lap as an SSP archive: vehicle FMU + driver FMU) and
``qsslap cosim run`` (run it in fmpy, libcosim or ecos and report the lap against the QSS profile)."""

from __future__ import annotations

import math

from qsslap_vehicle.errors import InputError

from . import options
from .errors import usage_error
from .format import kpi_table, to_json

ENGINES = ("fmpy", "libcosim", "ecos")


def register(subparsers):
    cosim = subparsers.add_parser("cosim", help="closed-loop co-simulation: the vehicle FMU driven by a driver FMU")
    sub = cosim.add_subparsers(dest="cosim_command", required=True)

    ex = sub.add_parser("export", help="write an SSP archive: vehicle and driver FMUs, connections, parameter set")
    options.add_vehicle(ex)
    ex.add_argument("track", help=options.TRACK_HELP)
    ex.add_argument("-o", "--output", required=True, metavar="SSP", help="SSP archive to write (lap.ssp)")
    options.add_ds(ex)
    ex.add_argument("--step", type=float, default=None, metavar="S",
                    help="communication step [s] of the DefaultExperiment (default 0.01)")
    ex.set_defaults(func=cmd_export)

    run = sub.add_parser("run", help="run an SSP archive and report the closed-loop lap against the QSS profile")
    run.add_argument("ssp", help="SSP archive written by qsslap cosim export")
    run.add_argument("--engine", choices=ENGINES, default="fmpy",
                     help="fmpy: qsslap's own master (default); libcosim; ecos: the ecos command-line host")
    run.add_argument("--allow-outside-sources", action="store_true",
                     help="let components load FMUs (and parameter sets) from outside the archive: an absolute source "
                          "or one with '..' that leaves it (refused by default; such an FMU runs native code)")
    options.add_json(run)
    run.add_argument("--channels", metavar="CSV", help="write the closed-loop channels to this CSV file")
    options.add_plots(run, help="write the figure of speed against the QSS profile (PNG and SVG) here")
    run.set_defaults(func=cmd_run)


def _need_fmu_extra(what: str) -> None:
    """fmpy and pythonfmu importable (the ``fmu`` extra), else InputError naming what to install."""
    import importlib

    for module in ("fmpy", "pythonfmu") if what == "cosim export" else ("fmpy",):
        try:
            importlib.import_module(module)
        except ImportError:
            raise InputError(what, None, f"needs {module}, which is not installed (pip install 'qsslap[fmu]')") \
                from None


def cmd_export(args) -> int:
    from ..cosim import BuildError, export_ssp

    _need_fmu_extra("cosim export")

    options.check_length(args.ds, "--ds")
    if args.step is not None and not (math.isfinite(args.step) and args.step > 0):
        raise usage_error("--step", f"must be > 0 s, got {args.step!r}")
    if not args.output.endswith(".ssp"):
        raise usage_error("--output", f"must end in .ssp, got {args.output!r}")
    from ..io.outputs import check_destination

    check_destination(args.output, (args.vehicle, args.track))
    try:
        info = export_ssp(args.vehicle, args.track, args.output, ds=args.ds, step_s=args.step)
    except BuildError as exc:
        raise InputError(args.output, None, str(exc).splitlines()[0]) from None
    print(f"wrote {info.path}: QSS lap {info.qss_lap_time_s:.3f} s, start speed {info.v_start_mps:.3f} m/s, "
          f"stop time {info.stop_time_s:g} s, step {info.step_s:g} s")
    return 0


def cmd_run(args) -> int:
    from pathlib import Path

    from ..cosim import run_ssp

    # this loads pythonfmu FMUs into the process: with qsslap.fmu.host imported, console_main ends
    # through its safe_exit (pythonfmu's native library can abort in its exit-time destructors)
    from ..fmu import host  # noqa: F401
    from ..io.outputs import atomic_write, check_destination

    if not Path(args.ssp).is_file():
        raise InputError(args.ssp, None, "no such SSP archive")
    _need_fmu_extra("cosim run")
    if args.channels:
        check_destination(args.channels, (args.ssp,))
    if args.plots:
        check_destination(args.plots, (args.ssp,), kind="dir")
    from qsslap_vehicle.errors import ArgumentError

    try:
        res = run_ssp(args.ssp, args.engine, allow_outside_sources=args.allow_outside_sources)
    except ArgumentError as exc:
        if exc.argument == "engine":
            raise usage_error("--engine", exc.problem) from None
        raise
    except InputError as exc:
        if exc.problem.endswith("allow_outside_sources)"):  # the API parameter's flag
            raise InputError(exc.source, exc.field, exc.problem.replace("allow_outside_sources)",
                                                                        "--allow-outside-sources)")) from None
        raise
    if args.channels:
        channels = res.channels
        atomic_write(args.channels, lambda f: channels.to_csv(f, index=False), what="channels", text=True)
    if args.plots:
        from ..cosim.plots import speed_figure

        speed_figure([res], args.plots, overwrite=True)
    if args.json:
        print(to_json(res.kpis))
    else:
        kpis = {k: v for k, v in res.kpis.items() if k != "engine"}
        print(kpi_table(kpis, f"closed-loop lap in {args.engine}"))
    return 0
