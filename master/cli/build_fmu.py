"""``qsslap build-fmu [--vehicle FILE] [-o OUT.fmu] [--fmi 2|3] [--print-interface]``: the vehicle FMU from the
installed package (:func:`qsslap.fmu.build.build`)."""

from __future__ import annotations

from pathlib import Path

from qsslap_vehicle.errors import InputError


def register(subparsers):
    p = subparsers.add_parser("build-fmu", help="build the vehicle FMU (FMI 2.0 or, with --fmi 3, FMI 3.0 "
                              "co-simulation) from this installation")
    p.add_argument("--vehicle", default=None, metavar="FILE",
                   help="default vehicle shipped in the FMU (.toml or .OLVeh; default: the bundled vehicles/rs8.toml)")
    p.add_argument("-o", "--output", default=None, metavar="OUT.fmu",
                   help="FMU to write (default: the user-cache FMU that --backend fmu uses)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version: 2 (default) or 3 (pythonfmu3: arrays with <Dimension>; needs the fmu3 extra)")
    p.add_argument("--print-interface", action="store_true", help="also print the interface as a Markdown table")
    p.set_defaults(func=cmd_build_fmu)


def cmd_build_fmu(args) -> int:
    from ..fmu import build as fmu_build
    from ..io.outputs import check_destination, make_dir

    if args.output is not None:
        if not args.output.endswith(".fmu"):
            raise InputError(args.output, None, "an FMU file name must end in .fmu")
        make_dir(check_destination(Path(args.output).parent, (), kind="dir"))  # made if missing, as the builder does
        check_destination(args.output, (args.vehicle,))
    try:
        path = fmu_build.build(args.vehicle, args.output, fmi=args.fmi)
    except fmu_build.BuildError as exc:
        raise InputError(args.output or "build-fmu", None, str(exc)) from None
    print(f"built {path} (FMI {args.fmi}.0); fmpy validate: no problems")
    if args.print_interface:
        print(fmu_build.interface_table(path))
    return 0
