"""What the FMU tests walk: the synthetic tracks, the bundled tracks, the two numerics, and the tolerances of a
walk on an FMU against the native solver."""

from __future__ import annotations

import math

import qsslap
from tests.helpers import ROOT

S = qsslap.Segment
RS8 = ROOT / "vehicles" / "rs8.toml"
BUNDLED_TRACKS = sorted((ROOT / "tracks").glob("*.csv"))
NUMERICS = (None, "optimumlap")
NUMERICS_IDS = ["default", "optimumlap"]
REL_TOL = 1e-9  #: lap time of a walk on the FMU against the native solver, relative
V_TOL_MPS = 1e-9  #: speed channel of a walk on the FMU against the native solver, absolute

SYNTHETIC_TRACKS = {
    "open straight 75 m": qsslap.Track("open straight", False, (S(75.0),)),
    "closed circle R 30 m": qsslap.Track("closed circle", True, (S(2 * math.pi * 30.0, 30.0, 1),)),
    "mixed closed": qsslap.Track("mixed", True, (
        S(80.0), S(40.0, 20.0, 1), S(60.0), S(30.0, 12.0, -1), S(120.0), S(math.pi * 25.0, 25.0, 1), S(50.0),
        S(25.0, 9.0, -1), S(35.0, 18.0, 1), S(40.0))),
}
