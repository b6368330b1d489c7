"""The one parser of ``qsslap`` and the one dispatch: each command module's ``register(subparsers)``
adds its commands and sets ``func``; :func:`dispatch` calls it through the one error path."""

from __future__ import annotations

import argparse

from .. import __version__
from . import app, compare, correlate, cosim, fmu, results, run, sweep, sweepplot, track, vehicle
from .errors import run_command

#: the command modules, in the order ``qsslap --help`` lists them
COMMAND_MODULES = (
    run,  # run, event
    compare,  # compare
    results,  # points, report
    track,  # track import|show
    sweep,  # sweep, sensitivity
    sweepplot,  # sweep-plot
    vehicle,  # vehicle convert|show
    correlate,  # correlate
    fmu,  # build-fmu
    cosim,  # cosim export|run
    app,  # app
)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="qsslap", description="Quasi-steady-state lap-time simulation for FSAE cars.")
    ap.add_argument("--version", action="version", version=f"qsslap {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        module.register(sub)
    return ap


def dispatch(args) -> int:
    """Run the command ``args`` was parsed for; its exit status."""
    return run_command(args.func, args)
