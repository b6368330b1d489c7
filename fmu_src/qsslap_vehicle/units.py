"""Unit factors, once: SI inside, display units (km/h, rpm, kW, g, kWh) only at the edges.

Every conversion in qsslap and in the FMU uses these names; a value in display units is
``si_value * FACTOR`` (e.g. ``v_mps * MPS_TO_KMH``).  Gravity, which makes the "g" and the kilogram-force, is a
constant of :mod:`.constants`.
"""

from __future__ import annotations

import math

from .constants import G_MPS2

KGF_N = G_MPS2  #: one kilogram-force [N], with OptimumLap's gravity
MPS_TO_KMH = 3.6  #: m/s -> km/h
KMH_TO_MPS = 1.0 / MPS_TO_KMH
RADPS_TO_RPM = 30.0 / math.pi  #: rad/s -> rpm
RPM_TO_RADPS = math.pi / 30.0  #: rpm -> rad/s
W_TO_KW = 1e-3  #: W -> kW
J_TO_KJ = 1e-3  #: J -> kJ
J_PER_KWH = 3.6e6  #: J in one kWh
KWH_TO_J = J_PER_KWH
J_TO_KWH = 1.0 / J_PER_KWH  #: J -> kWh
MPS2_TO_G = 1.0 / G_MPS2  #: m/s^2 -> g
L_PER_M3 = 1000.0  #: litres in one cubic metre
M_PER_KM = 1000.0  #: metres in one kilometre
