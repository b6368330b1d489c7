"""Aerodynamic forces.  Scalars or numpy arrays of speed alike."""

from __future__ import annotations

from ._jit import kernel


@kernel
def drag_force_N(p, v_mps):
    """Aerodynamic drag Fd = 1/2 rho CD A v^2 [N] at speed ``v_mps`` [m/s]."""
    return 0.5 * p.air_density_kgpm3 * p.drag_coefficient * p.frontal_area_m2 * v_mps * v_mps


@kernel
def downforce_N(p, v_mps):
    """Downforce Fl = 1/2 rho CL A v^2 [N] (CL > 0 presses the car down) at ``v_mps`` [m/s]."""
    return 0.5 * p.air_density_kgpm3 * p.lift_coefficient * p.frontal_area_m2 * v_mps * v_mps


@kernel
def downforce_per_speed2_kgpm(p):
    """k = Fl / v^2 = 1/2 rho CL A [kg/m]: downforce grows as k v^2."""
    return 0.5 * p.air_density_kgpm3 * p.lift_coefficient * p.frontal_area_m2
