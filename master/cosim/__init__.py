"""Closed-loop co-simulation of a lap: the vehicle FMU driven by a driver FMU that tracks the
QSS speed profile, exported as an SSP 1.0 archive and run in ecos, libcosim or qsslap's own
fmpy master (docs/cosim.md)."""

from .build import BuildError, build_driver, build_vehicle
from .run import ENGINES, CosimResult, run_ssp
from .ssp import ExportInfo, export_ssp

__all__ = ["ENGINES", "BuildError", "CosimResult", "ExportInfo", "build_driver", "build_vehicle", "export_ssp",
           "run_ssp"]
