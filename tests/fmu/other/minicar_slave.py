"""MiniCar: a second, independently written FMU with qsslap's vehicle query interface.

Built at test time (``pythonfmu``, ``FmuBuilder.build_FMU``) to show that the master's FMU
backend works with any FMU that offers the interface of docs/fmu.md, not only with the
QSSVehicle FMU that bundles qsslap's own physics.  Nothing here comes from qsslap: the model
is written from scratch with ``math`` for a deliberately small class of cars:

* one gear (``drivetrain.n_gears`` must be 1), engine torque linear in a table of at most
  8 points and held outside it, engine speed capped at the rev limit, optional power cap;
* drag and downforce ``1/2 rho C A v^2`` (times the aero factor), rolling resistance on the
  normal load, grade;
* constant friction coefficients (times the grip factor), friction ellipse
  ``sqrt(1 - (ay/ay_max)^2)`` for driving and braking, driven-wheel share for traction;
* corner limit ``m v^2 |k| = mu_lat (m g cos(grade) + k_a v^2)`` solved for v, capped at the
  rev-limited top speed.

Parameters exist only for what it models; there is no time-domain mode.  It computes its
outputs in doStep and declares them so (ModelStructure ``dependencies=""``: no direct
feedthrough), so the master queries it set -> doStep -> get; it reports the values in effect
as the calculated parameters ``effective.mass_kg`` ... (docs/fmu.md, "another FMU").
"""

from __future__ import annotations

import math
from xml.etree.ElementTree import SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

GRAVITY = 9.81
N_TABLE = 8
RPM = math.pi / 30.0

START = {
    "mass_kg": 250.0, "aero.drag_coefficient": 0.0, "aero.lift_coefficient": 0.0, "aero.frontal_area_m2": 1.0,
    "aero.air_density_kgpm3": 1.2, "tyre.radius_m": 0.25, "tyre.rolling_resistance_coefficient": 0.0,
    "tyre.mu_long": 1.4, "tyre.mu_lat": 1.5, "drivetrain.driven_weight_fraction": 0.5,
    "drivetrain.efficiency": 0.9, "drivetrain.final_drive_ratio": 4.0, "engine.rev_limit_rpm": 20000.0,
    "engine.thermal_efficiency": 0.3, "engine.fuel_energy_density_Jpkg": 47.2e6, "engine.power_limit_W": 0.0,
    "scaling.power_factor": 1.0, "scaling.aero_factor": 1.0, "scaling.grip_factor": 1.0,
}

#: the values in effect it reports (calculated parameters effective.<name>)
EFFECTIVE = ("mass_kg", "drivetrain.efficiency", "engine.fuel_energy_density_Jpkg", "engine.thermal_efficiency")


class MiniCar(Fmi2Slave):
    author = "qsslap tests"
    description = "minimal one-gear point-mass car answering qsslap's vehicle queries (independent of qsslap)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.par = dict(START)
        self.gear_ratio = [2.0]
        self.rpm = [1000.0, 20000.0] + [0.0] * (N_TABLE - 2)
        self.torque = [50.0, 50.0] + [0.0] * (N_TABLE - 2)
        self.counts = {"drivetrain.n_gears": 1, "engine.n_points": 2}
        self.q = {"k": 0.0, "v": 0.0, "g": 0.0, "a": 0.0}
        self.out = {}
        for name in START:
            self._param(name, lambda n=name: self.par[n], lambda x, n=name: self.par.__setitem__(n, x))
        self._param("drivetrain.gear_ratios[1]", lambda: self.gear_ratio[0],
                    lambda x: self.gear_ratio.__setitem__(0, x))
        for i in range(N_TABLE):
            self._param(f"engine.speed_rpm[{i + 1}]", lambda i=i: self.rpm[i],
                        lambda x, i=i: self.rpm.__setitem__(i, x))
            self._param(f"engine.torque_Nm[{i + 1}]", lambda i=i: self.torque[i],
                        lambda x, i=i: self.torque.__setitem__(i, x))
        for name in self.counts:
            self.register_variable(Integer(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                           description="entries in use", getter=lambda n=name: self.counts[n],
                                           setter=lambda x, n=name: self.counts.__setitem__(n, int(x))),
                                   nested=False)
        for name, key in (("query.curvature_1pm", "k"), ("query.v_mps", "v"), ("query.grade_rad", "g"),
                          ("query.ax_mps2", "a")):
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description="query input", getter=lambda key=key: self.q[key],
                                        setter=lambda x, key=key: self.q.__setitem__(key, x)), nested=False)
        for name in ("corner_speed_limit_mps", "accel_available_mps2", "decel_available_mps2", "op.engine_speed_radps",
                     "op.torque_Nm", "op.power_W", "op.fuel_rate_kgps", "op.throttle", "op.brake",
                     "op.traction_limited", "op.grip_used", "op.drag_N", "op.downforce_N", "op.normal_load_N",
                     "op.resistance_N"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        description="query output", getter=lambda n=name: self.out.get(n, 0.0)),
                                   nested=False)
        self.register_variable(Integer("op.gear", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       description="gear", getter=lambda: 1), nested=False)
        for name in EFFECTIVE:
            self.register_variable(Real("effective." + name, causality=Fmi2Causality.calculatedParameter,
                                        variability=Fmi2Variability.fixed, description="value in effect",
                                        getter=lambda n=name: self.par[n]), nested=False)
        self.register_variable(Integer("effective.drivetrain.n_gears", causality=Fmi2Causality.calculatedParameter,
                                       variability=Fmi2Variability.fixed, description="gears in effect",
                                       getter=lambda: 1), nested=False)

    def to_xml(self, model_options=None):
        """pythonfmu's description with honest dependencies: the outputs change only in doStep
        (``dependencies=""``); InitialUnknowns: the outputs and calculated parameters."""
        root = super().to_xml(model_options or {})
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for i, v in enumerate(self.vars.values()):
            if v.causality == Fmi2Causality.output:
                SubElement(outputs, "Unknown", index=str(i + 1), dependencies="")
            if v.causality in (Fmi2Causality.output, Fmi2Causality.calculatedParameter):
                SubElement(initial, "Unknown", index=str(i + 1))
        return root

    def _param(self, name, getter, setter):
        self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description="vehicle parameter", getter=getter, setter=setter), nested=False)

    def exit_initialization_mode(self):
        if self.counts["drivetrain.n_gears"] != 1:
            self.log("invalid parameter drivetrain.n_gears: MiniCar has one gear", Fmi2Status.error)
            raise ValueError("MiniCar has one gear")
        n = self.counts["engine.n_points"]
        self.table = list(zip([w * RPM for w in self.rpm[:n]], self.torque[:n]))
        self.do_step(0.0, 0.0)

    # the model ---------------------------------------------------------------

    def _torque(self, omega):
        pts = self.table
        if omega <= pts[0][0]:
            return pts[0][1]
        for (w0, t0), (w1, t1) in zip(pts, pts[1:]):
            if omega <= w1:
                return t0 + (t1 - t0) * (omega - w0) / (w1 - w0)
        return pts[-1][1]

    def do_step(self, current_time, step_size):
        P = self.par
        m = P["mass_kg"]
        k, v, g, a = abs(self.q["k"]), self.q["v"], self.q["g"], self.q["a"]
        rho_a = 0.5 * P["aero.air_density_kgpm3"] * P["aero.frontal_area_m2"] * P["scaling.aero_factor"]
        drag = rho_a * P["aero.drag_coefficient"] * v * v
        k_down = rho_a * P["aero.lift_coefficient"]
        down = k_down * v * v
        fz = m * GRAVITY * math.cos(g) + down
        resist = drag + P["tyre.rolling_resistance_coefficient"] * fz + m * GRAVITY * math.sin(g)
        mu_x = P["tyre.mu_long"] * P["scaling.grip_factor"]
        mu_y = P["tyre.mu_lat"] * P["scaling.grip_factor"]
        ay_max = mu_y * fz / m
        ratio_y = min(v * v * k / ay_max, 1.0) if ay_max > 0 else 1.0
        ellipse = math.sqrt(1.0 - ratio_y * ratio_y)
        traction = mu_x * P["drivetrain.driven_weight_fraction"] * fz * ellipse
        braking = mu_x * fz * ellipse
        overall = self.gear_ratio[0] * P["drivetrain.final_drive_ratio"]
        r, eta = P["tyre.radius_m"], P["drivetrain.efficiency"]
        omega_max = P["engine.rev_limit_rpm"] * RPM
        omega = min(v * overall / r, omega_max)
        full_torque = self._torque(omega) * P["scaling.power_factor"]
        engine = full_torque * overall * eta / r
        if P["engine.power_limit_W"] > 0:
            engine = min(engine, P["engine.power_limit_W"] * eta / max(v, 1e-9))
        v_top = omega_max * r / overall
        denominator = m * k - mu_y * k_down
        v_corner = math.sqrt(mu_y * m * GRAVITY * math.cos(g) / denominator) if denominator > 0 else math.inf
        # operating point for the demanded acceleration a
        wheel = m * a + resist
        drive = min(max(wheel, 0.0), engine)
        brake_force = max(-wheel, 0.0)
        fx_max = mu_x * fz * (P["drivetrain.driven_weight_fraction"] if wheel > 0 else 1.0)
        power = drive * v / eta
        self.out = {
            "corner_speed_limit_mps": min(v_corner, v_top),
            "accel_available_mps2": (min(engine, traction) - resist) / m,
            "decel_available_mps2": (braking + resist) / m,
            "op.engine_speed_radps": omega,
            "op.torque_Nm": drive * r / (overall * eta),
            "op.power_W": power,
            "op.fuel_rate_kgps": power / (P["engine.fuel_energy_density_Jpkg"] * P["engine.thermal_efficiency"]),
            "op.throttle": min(drive / max(engine, 1e-300), 1.0),
            "op.brake": min(brake_force / max(braking, 1e-300), 1.0),
            "op.traction_limited": 1.0 if traction < engine and drive > 0 and drive >= traction * (1 - 1e-9) else 0.0,
            "op.grip_used": math.hypot(abs(wheel) / fx_max, v * v * k / ay_max),
            "op.drag_N": drag,
            "op.downforce_N": down,
            "op.normal_load_N": fz,
            "op.resistance_N": resist,
        }
        return True
