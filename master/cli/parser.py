"""The one parser of ``qsslap`` and the one dispatch: each command module's ``register(subparsers)``
adds its commands and sets ``func``; :func:`dispatch` calls it through the one error path."""

from __future__ import annotations

import argparse

from .. import __version__
from . import (
    app,
    build_fmu,
    compare,
    correlate,
    cosim,
    event,
    points,
    report,
    run,
    sensitivity,
    sweep,
    sweep_plot,
    track,
    vehicle,
)
from .errors import run_command

#: the command modules, one per command (``track``, ``vehicle``, ``cosim``: a command with sub-commands), in
#: the order ``qsslap --help`` lists them
COMMAND_MODULES = (
    run,  # run
    event,  # event
    compare,  # compare
    points,  # points
    report,  # report
    track,  # track import|show
    sweep,  # sweep
    sensitivity,  # sensitivity
    sweep_plot,  # sweep-plot
    vehicle,  # vehicle convert|show
    correlate,  # correlate
    build_fmu,  # build-fmu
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
