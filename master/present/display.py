"""Numbers of a few significant digits for people to read (the command line, the report, the app), and
:func:`display`: a KPI in display units (km/h, g, rpm, kJ, kW), as the registry of quantities
(:mod:`qsslap.model.quantities`) defines them.
"""

from __future__ import annotations

import math

from ..model.quantities import display  # noqa: F401 (the detail tables' row: the registry's)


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
