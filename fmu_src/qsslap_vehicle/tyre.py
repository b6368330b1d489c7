"""Tyres: normal load, rolling resistance, load-sensitive friction and the friction ellipse.

OptimumLap's load sensitivity: mu(Fz) = mu_ref - s * (Fz / (4 g) - M_ref / 4), with s the drop
of mu per kgf of load per wheel and M_ref the reference mass [kg]; s = 0 switches it off.  The
grip factor is already folded into mu_ref and s (``Vehicle.params()``).
"""

from __future__ import annotations

import numpy as np

from . import loadtransfer
from ._jit import cos, kernel
from .aero import downforce_N
from .params import G_MPS2


@kernel
def normal_load_N(p, v_mps, grade_rad):
    """Total normal load Fz = m g cos(grade) + downforce [N] on the four tyres."""
    return p.mass_kg * G_MPS2 * cos(grade_rad) + downforce_N(p, v_mps)


@kernel
def rolling_resistance_N(p, fz_N):
    """Rolling resistance Frr = Crr * Fz [N] for the normal load ``fz_N`` [N]."""
    return p.rolling_resistance_coefficient * fz_N


@kernel
def mu_long(p, fz_N):
    """Longitudinal friction coefficient [-] at total normal load ``fz_N`` [N]."""
    return p.mu_long - p.load_sensitivity_long_per_kgf * (
        fz_N / (4.0 * G_MPS2) - 0.25 * p.reference_mass_long_kg)


@kernel
def mu_lat(p, fz_N):
    """Lateral friction coefficient [-] at total normal load ``fz_N`` [N]."""
    return p.mu_lat - p.load_sensitivity_lat_per_kgf * (
        fz_N / (4.0 * G_MPS2) - 0.25 * p.reference_mass_lat_kg)


@kernel
def lateral_limit_mps2(p, v_mps, grade_rad):
    """Largest lateral acceleration ay_max = mu_lat(Fz) Fz / m [m/s^2] at speed ``v_mps``."""
    fz = normal_load_N(p, v_mps, grade_rad)
    return np.maximum(mu_lat(p, fz), 0.0) * fz / p.mass_kg


@kernel
def friction_ellipse(p, v_mps, curvature_1pm, grade_rad):
    """Share of longitudinal grip left while cornering: sqrt(1 - (ay/ay_max)^2) in [0, 1].

    ``ay = v^2 |curvature|``; 1 on a straight, 0 at (or beyond) the cornering limit.
    """
    ay = v_mps * v_mps * np.abs(curvature_1pm)
    ay_max = lateral_limit_mps2(p, v_mps, grade_rad)
    ratio = np.minimum(ay / np.maximum(ay_max, 1e-300), 1.0)
    return np.sqrt(1.0 - ratio * ratio)


@kernel
def traction_limit_N(p, v_mps, curvature_1pm, grade_rad):
    """Largest driving force the driven tyres transmit: mu_long Fz w_driven f [N].

    The load-transfer model: its driven axles' (:func:`.loadtransfer.traction_limit_N`)."""
    if p.load_transfer:
        return loadtransfer.traction_limit_N(p, v_mps, curvature_1pm, grade_rad)
    fz = normal_load_N(p, v_mps, grade_rad)
    f = friction_ellipse(p, v_mps, curvature_1pm, grade_rad)
    return np.maximum(mu_long(p, fz), 0.0) * p.driven_weight_fraction * fz * f


@kernel
def braking_limit_N(p, v_mps, curvature_1pm, grade_rad):
    """Largest braking force of the four tyres: mu_long Fz f [N].

    The load-transfer model: both axles' by the brake bias (:func:`.loadtransfer.braking_limit_N`)."""
    if p.load_transfer:
        return loadtransfer.braking_limit_N(p, v_mps, curvature_1pm, grade_rad)
    fz = normal_load_N(p, v_mps, grade_rad)
    f = friction_ellipse(p, v_mps, curvature_1pm, grade_rad)
    return np.maximum(mu_long(p, fz), 0.0) * fz * f
