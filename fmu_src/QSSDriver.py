"""QSSDriver: a speed-profile tracking driver as an FMI 2.0 co-simulation slave (pythonfmu).

This file is the *template* of the slave script.  ``qsslap.cosim.build`` copies it into the
FMU as ``qssdrv_<digest>_slave`` and replaces the constants below, so that the FMU imports
its own bundled copy of the controller (``qssdrv_<digest>_driver``) and never a
``qsslap_driver`` of the host nor the copy inside another driver FMU (one ``sys.modules`` per
process).  Run unbuilt (tests), it uses the installed ``qsslap_driver``.

Interface:

* inputs ``s_m`` (the car's distance travelled [m]) and ``v_mps`` (its speed [m/s]);
* outputs ``throttle``, ``brake`` [0..1], ``curvature_1pm`` [1/m], ``grade_rad`` [rad] for
  the vehicle FMU's time-domain inputs, and for logging ``v_target_mps`` (the profile at
  the car's position), ``s_lap_m`` and ``speed_error_mps``;
* parameters: ``profile_file`` (the target profile CSV, default the one in the resources),
  the gains ``kp_per_mps`` [1/(m/s)], ``ki_per_m`` [1/m], ``integral_limit`` [1], the
  preview ``lookahead_s`` [s], ``delay_steps`` [communication steps] and the braking reserve
  ``brake_lookahead_s`` [s].

The outputs are computed in doStep from the inputs latched at its start (no direct
feedthrough) and at initialisation from the inputs then set.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status

#: the controller package; the builder writes the bundled copy's unique name here
DRIVER_PACKAGE = "qsslap_driver"
#: the default profile, relative to the FMU's resources; the builder writes it here
PROFILE_FILE = "profile.csv"
#: identifies the build; the builder writes it here
BUILD_ID = "unbuilt"
#: the DefaultExperiment (stop time covers the lap with a margin, step); the builder writes them here
STOP_TIME_S = 100.0
STEP_S = 0.01

controller = importlib.import_module(DRIVER_PACKAGE + ".controller")
profile_mod = importlib.import_module(DRIVER_PACKAGE + ".profile")

UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "1/m": {"m": -1}, "rad": {"rad": 1}, "s": {"s": 1},
         "s/m": {"m": -1, "s": 1}}
PARAMETERS = (
    ("kp_per_mps", "s/m", "proportional gain: pedal per m/s of speed error"),
    ("ki_per_m", "1/m", "integral gain: pedal per metre of integrated speed error"),
    ("integral_limit", None, "largest pedal share of the integral term (anti-windup)"),
    ("lookahead_s", "s", "preview time beyond the communication delay at which the profile is read"),
    ("delay_steps", None, "communication steps between the state a command is computed from and the "
                          "interval it acts on (Jacobi, no feedthrough: 1.5)"),
    ("brake_lookahead_s", "s", "braking reserve: the target speed is the profile's lowest over the next "
                               "v * brake_lookahead_s metres (lifts and brakes that much earlier)"),
)


class QSSDriver(Fmi2Slave):
    """Tracks a target speed profile by distance: feed-forward from the QSS throttle and brake, PI on speed."""

    author = "qsslap"
    description = ("qsslap driver: tracks the QSS target speed profile by distance with feed-forward + PI "
                   "control; outputs throttle, brake, curvature and grade for the QSSVehicle time domain")
    version = "1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._units, self._ranges, self._outputs = {}, {}, []
        self.profile_file = PROFILE_FILE
        self.gains = dict(controller.DEFAULTS)
        self.state = controller.ControllerState()
        self.profile = self._load(PROFILE_FILE)
        v0 = self.profile.v_mps[0]
        self.inp = {"s_m": 0.0, "v_mps": v0}
        self.out = {}
        self._latched = dict(self.inp)
        self._update(self._latched, 0.0, 0.0)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=STOP_TIME_S, step_size=STEP_S)
        self.register_variable(String("profile_file", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed,
                                      description="target profile CSV (s_m, v_mps, curvature_1pm, grade_rad, "
                                      "throttle, brake); relative paths: working directory, then the FMU's "
                                      "resources"), nested=False)
        for name, unit, what in PARAMETERS:
            self._real(name, Fmi2Causality.parameter, Fmi2Variability.tunable, what, unit,
                       lambda n=name: self.gains[n], lambda x, n=name: self.gains.__setitem__(n, float(x)))
        for name, unit, what in (("s_m", "m", "the car's distance travelled since the start line"),
                                 ("v_mps", "m/s", "the car's speed")):
            self._real(name, Fmi2Causality.input, Fmi2Variability.continuous, what, unit,
                       lambda n=name: self.inp[n], lambda x, n=name: self.inp.__setitem__(n, float(x)))
        for name, unit, what, rng in (
                ("throttle", None, "throttle command [0..1]", (0.0, 1.0)),
                ("brake", None, "brake command [0..1]", (0.0, 1.0)),
                ("curvature_1pm", "1/m", "path curvature at the preview point (left positive)", None),
                ("grade_rad", "rad", "road grade at the preview point (uphill positive)", None),
                ("v_target_mps", "m/s", "target (QSS) speed at the car's position", None),
                ("s_lap_m", "m", "the car's distance within the lap", None),
                ("speed_error_mps", "m/s", "target speed at the preview point minus the car's speed", None)):
            vr = self._real(name, Fmi2Causality.output, Fmi2Variability.continuous, what, unit,
                            lambda n=name: self.out[n])
            self._outputs.append(vr)
            if rng:
                self._ranges[name] = rng

    def _real(self, name, causality, variability, description, unit, getter, setter=None):
        var = Real(name, causality=causality, variability=variability, description=description,
                   getter=getter, setter=setter)
        self.register_variable(var, nested=False)
        if unit:
            self._units[name] = unit
        return var.value_reference

    def _find(self, name):
        path = Path(name)
        if not path.is_absolute() and not path.exists() and self.resources is not None:
            if (Path(self.resources) / path).exists():
                return Path(self.resources) / path
        return path

    def _load(self, name):
        return profile_mod.load_profile(self._find(name))

    def _update(self, inputs, step_s, dt_s):
        """Outputs for the car state ``inputs``, the command acting one delay later."""
        g, p = self.gains, self.profile
        s, v = inputs["s_m"], inputs["v_mps"]
        throttle, brake, error, target = controller.drive(p, s, v, self.state, step_s, dt_s, **g)
        self.out.update(throttle=throttle, brake=brake, curvature_1pm=target["curvature_1pm"],
                        grade_rad=target["grade_rad"], v_target_mps=p.at(s)["v_mps"], s_lap_m=p.lap_distance_m(s),
                        speed_error_mps=error)

    def exit_initialization_mode(self):
        try:
            if self.profile_file != PROFILE_FILE:
                self.profile = self._load(self.profile_file)
        except (OSError, ValueError) as exc:
            self.log(f"invalid parameter profile_file: {exc}", Fmi2Status.error)
            raise
        self.state = controller.ControllerState()
        self._update(self.inp, self.default_experiment.step_size or STEP_S, 0.0)

    def do_step(self, current_time, step_size):
        self._latched = dict(self.inp)
        self._update(self._latched, step_size, step_size)
        return True

    def to_xml(self, model_options=None):
        """pythonfmu's description plus units, ranges, exact start values, ModelStructure
        (outputs independent of the inputs: no feedthrough) and a DefaultExperiment."""
        root = super().to_xml(model_options or {})
        defs = Element("UnitDefinitions")
        for unit in sorted(set(self._units.values())):
            SubElement(SubElement(defs, "Unit", name=unit), "BaseUnit", {k: str(e) for k, e in UNITS[unit].items()})
        root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
        by_name = {v.name: v for v in self.vars.values()}
        for sv in root.find("ModelVariables"):
            real = sv.find("Real")
            if real is None:
                continue
            name = sv.get("name")
            if name in self._units:
                real.set("unit", self._units[name])
            if name in self._ranges:
                real.set("min", repr(self._ranges[name][0]))
                real.set("max", repr(self._ranges[name][1]))
            if real.get("start") is not None:
                real.set("start", repr(float(by_name[name].getter())))
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        index = {vr: vr + 1 for vr in self.vars}
        inputs_params = sorted(index[vr] for vr, v in self.vars.items()
                               if v.causality in (Fmi2Causality.input, Fmi2Causality.parameter))
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for vr in self._outputs:
            SubElement(outputs, "Unknown", index=str(index[vr]), dependencies="")
            SubElement(initial, "Unknown", index=str(index[vr]), dependencies=" ".join(map(str, inputs_params)))
        return root
