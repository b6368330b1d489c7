"""KPI values in display units (km/h, g, rpm, kJ, kW) and numbers of a few significant digits, for people to read:
the command line, the report and the app.

SI inside; a KPI's unit suffix (``_mps``, ``_mps2``, ``_radps``, ...) says how it is shown.
The factors are :mod:`qsslap_vehicle.units`'.
"""

from __future__ import annotations

import math

from qsslap_vehicle.units import J_TO_KJ, MPS2_TO_G, MPS_TO_KMH, RADPS_TO_RPM, W_TO_KW

#: KPI suffix -> (display unit, factor); the first matching suffix wins
DISPLAY = (
    ("_mps2", "g", MPS2_TO_G),
    ("_mps", "km/h", MPS_TO_KMH),
    ("_radps", "rpm", RADPS_TO_RPM),
    ("_J", "kJ", J_TO_KJ),
    ("_W", "kW", W_TO_KW),
    ("_kg", "kg", 1.0),
    ("_s", "s", 1.0),
    ("_m", "m", 1.0),
    ("_pct", "%", 1.0),
    ("_g", "g", 1.0),
    ("_l", "l", 1.0),
)


def display(key, value):
    """(label, text) of one KPI in display units: ``("v_max [km/h]", "104.2560")``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return key, str(value)
    for suffix, unit, factor in DISPLAY:
        if key.endswith(suffix):
            return f"{key[: -len(suffix)]} [{unit}]", f"{value * factor:.4f}"
    return key, f"{value:g}" if isinstance(value, float) else str(value)


def digits(x, sig=4) -> int:
    """Decimals that show ``x`` with ``sig`` significant digits (none below the units for |x| >= 10^sig)."""
    if not isinstance(x, (int, float)) or not math.isfinite(x) or x == 0:
        return 0
    return max(0, sig - 1 - math.floor(math.log10(abs(x))))


def number(x, sig=4) -> str:
    """``x`` with ``sig`` significant digits, fixed point, never ``-0``; ``-`` for None / NaN."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    d = digits(x, sig)
    text = f"{x:.{d}f}"
    if text.startswith("-") and text.strip("-0.") == "":
        text = text[1:]
    return text
