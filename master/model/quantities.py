"""Every quantity qsslap reports, once: the KPIs of a run, an event, a car and a co-simulated lap, the channels,
the sweep table's own columns.

One :class:`Quantity` per name: the name (with its SI unit suffix, as the results carry it), the SI unit, the
display unit and its factor, the label tables and figures print, a description, which results carry it
(:data:`CARRIERS`), and for the detail tables the row name.  Everything that prints a KPI or labels an axis with
one reads it here: the command line's tables (:mod:`qsslap.cli.format`), compare, the report, the app, the
sweeps' figures, the plots, and ``docs/results.md`` (generated from this table by ``scripts/make_results_doc.py``).

Display units follow the unit suffix (:data:`SUFFIXES`: ``_mps`` in km/h, ``_mps2`` in g of
:data:`qsslap_vehicle.constants.G_MPS2`, ``_radps`` in rpm, ``_J`` in kJ, ``_W`` in kW).  A table that words a
label its own way says so in :attr:`Quantity.wording`, one that shows it in another unit in
:attr:`Quantity.table_units` (:data:`FIRST_SCREEN`: the first screen of ``qsslap event``, 4 significant digits,
the battery's energy in kWh like ``battery.energy_kWh``; :data:`PAPER`: compare's tables, which follow the seed
paper's rows).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from types import MappingProxyType

from qsslap_vehicle.units import J_TO_KJ, J_TO_KWH, MPS2_TO_G, MPS_TO_KMH, RADPS_TO_RPM, W_TO_KW

# ----------------------------------------------------------------------------- what carries a quantity

RUN = "run"  #: ``Result.kpis`` of ``simulate`` (``qsslap run``)
EVENT = "event"  #: ``EventResult.kpis`` of ``run_event`` (``qsslap event``)
SWEEP = "sweep"  #: a column of a sweep's table (``qsslap sweep``)
VEHICLE = "vehicle"  #: ``vehicle_kpis`` (``qsslap vehicle show``, compare's vehicle tables)
COSIM = "cosim"  #: ``CosimResult.kpis`` of a closed-loop lap (``qsslap cosim run``)
CHANNEL = "channel"  #: a column of ``Result.channels`` (and of a channels CSV)
CSV = "channels CSV"  #: a column of a channels CSV only (``run --channels``, ``event --channels``)
COSIM_CHANNEL = "cosim channel"  #: a column of ``CosimResult.channels``
LT_RUN = "load-transfer run"  #: ``Result.kpis`` / ``EventResult.kpis`` of a car with model = "load_transfer" only
LT_CHANNEL = "load-transfer channel"  #: a column of ``Result.channels`` of a car with model = "load_transfer" only
CARRIERS = {
    RUN: "`Result.kpis` (`qsslap.simulate`, `qsslap run`)",
    EVENT: "`EventResult.kpis` (`qsslap.run_event`, `qsslap event`)",
    SWEEP: "the columns of a sweep's table (`qsslap sweep`): a setup's run or event KPIs and these",
    VEHICLE: "`qsslap.model.vehicle_kpis.vehicle_kpis` (`qsslap vehicle show`, compare's vehicle tables)",
    COSIM: "`CosimResult.kpis` (`qsslap cosim run`)",
    CHANNEL: "`Result.channels`, one row per node (and a channels CSV)",
    CSV: "a channels CSV only (`Result.to_csv`, the command line's channels files)",
    COSIM_CHANNEL: "`CosimResult.channels`, one row per communication step",
    LT_RUN: "`Result.kpis` and `EventResult.kpis` of a car with `model = \"load_transfer\"` (and a sweep's table)",
    LT_CHANNEL: "`Result.channels` of a car with `model = \"load_transfer\"`, after the others",
}
_RUN_EVENT = (RUN, EVENT, SWEEP)
_EVENT = (EVENT, SWEEP)

# ----------------------------------------------------------------------------- tables with their own wording

FIRST_SCREEN = "first screen"  #: the first screen of ``qsslap event`` (a few rows, events as columns)
PAPER = "paper"  #: compare's tables: the seed paper's Tables 2, 3 and 5-8, in its words

# ----------------------------------------------------------------------------- units

#: unit suffix -> (SI unit, display unit, factor SI -> display, shown as "<name without suffix> [unit]" in the
#: detail tables); the first matching suffix wins.  The others are shown under their whole name, in SI.
SUFFIXES = (
    ("_mps2", "m/s^2", "g", MPS2_TO_G, True),
    ("_mps", "m/s", "km/h", MPS_TO_KMH, True),
    ("_radps", "rad/s", "rpm", RADPS_TO_RPM, True),
    ("_J", "J", "kJ", J_TO_KJ, True),
    ("_W", "W", "kW", W_TO_KW, True),
    ("_kg", "kg", "kg", 1.0, True),
    ("_s", "s", "s", 1.0, True),
    ("_m", "m", "m", 1.0, True),
    ("_pct", "%", "%", 1.0, True),
    ("_g", "g", "g", 1.0, True),
    ("_l", "l", "l", 1.0, True),
    ("_kgps", "kg/s", "kg/s", 1.0, False),
    ("_Nm", "N.m", "N.m", 1.0, False),
    ("_N", "N", "N", 1.0, False),
    ("_1pm", "1/m", "1/m", 1.0, False),
    ("_rad", "rad", "rad", 1.0, False),
    ("_rpm", "rpm", "rpm", 1.0, False),
    ("_m2", "m2", "m2", 1.0, False),
)
#: display units other than the suffix's: unit -> factor SI -> it
DISPLAY_FACTORS = {"kWh": J_TO_KWH}


def _suffix(name: str):
    for suffix, si, shown, factor, stem in SUFFIXES:
        if name.endswith(suffix):
            return suffix, si, shown, factor, stem
    return "", "1", "", 1.0, False


@dataclass(frozen=True)
class Quantity:
    """One quantity: what it is, its units, how tables and figures show it and which results carry it."""

    name: str  #: as the results carry it, with its SI unit suffix (``v_max_mps``); ``<g>``: a gear number
    label: str  #: what tables and figures print before the unit (``highest speed``)
    description: str  #: what it is (docs/results.md)
    carried_by: tuple[str, ...]  #: :data:`CARRIERS` keys
    unit: str  #: SI unit ("1": a pure number or count, "%": a share, "": text)
    display_unit: str  #: what people read ("" for a pure number)
    factor: float  #: display value = SI value x factor
    short: str | None  #: the detail tables' row name (None: the whole name, the value in SI)
    wording: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))  #: table -> its own label
    table_units: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))  #: table -> its own unit
    symbol: str = ""  #: a compact axis name (``ax``) where a figure has little room
    at: str = ""  #: channels: "node" (a value at the node) or "step" (of the step that starts at the node)
    group: str = ""  #: the section of docs/results.md
    additive: bool = False  #: adds up over the runs of an event (endurance: first lap + (n - 1) flying laps)
    scope: str = ""  #: "electric" / "combustion": means something for that kind of car only; "internal"

    def label_for(self, table: str | None = None, gear: int | None = None) -> str:
        text = self.wording.get(table, self.label) if table else self.label
        return text.replace("<g>", str(gear)) if gear is not None else text

    def unit_for(self, table: str | None = None) -> tuple[str, float]:
        """(display unit, factor SI -> it) in ``table`` (None: any)."""
        unit = self.table_units.get(table) if table else None
        return (unit, DISPLAY_FACTORS[unit]) if unit else (self.display_unit, self.factor)


def _q(name, label, description, carried, *, group, short="", wording=None, table_units=None, symbol="", at="",
       additive=False, scope="", unit=None):
    suffix, si, shown, factor, stem = _suffix(name)
    if unit is not None:
        si = unit
        shown = "" if unit in ("1", "") else unit
    if short == "":
        short = name[: -len(suffix)] if stem else None
    return Quantity(name, label, description, tuple(carried), si, shown, factor, short,
                    MappingProxyType(dict(wording or {})), MappingProxyType(dict(table_units or {})), symbol, at,
                    group, additive, scope)


_G_KPIS, _G_SPEED, _G_SHARES, _G_BESIDE, _G_OL = ("times and distances", "speeds and accelerations",
                                                  "time shares: the partition", "time shares: beside it",
                                                  "time shares: OptimumLap's own")
_G_GEARS, _G_ENERGY, _G_SOURCE = "gears", "energy at the wheels", "energy at the source, fuel, battery and CO2"
_G_EVENT, _G_SWEEP, _G_VEHICLE = "events", "sweeps", "vehicle KPIs"
_G_COSIM, _G_CHANNELS, _G_COSIM_CHANNELS = "co-simulation", "channels", "co-simulation channels"
_OL = "with `compat=\"optimumlap\"` only"

QUANTITIES: tuple[Quantity, ...] = (
    # -- a run's KPIs (qsslap.solver.kpis.kpis_from_values), in their order
    _q("lap_time_s", "lap time", "time of the lap or run: the sum of the step times (endurance: a flying lap)",
       (*_RUN_EVENT, COSIM), group=_G_KPIS),
    _q("distance_m", "distance", "length of the lap or run (endurance: of all its laps)", _RUN_EVENT, group=_G_KPIS),
    _q("v_max_mps", "highest speed", "highest node speed", _RUN_EVENT, group=_G_SPEED,
       wording={FIRST_SCREEN: "top speed"}),
    _q("v_min_mps", "lowest speed", "lowest node speed", _RUN_EVENT, group=_G_SPEED),
    _q("v_avg_mps", "average speed", "distance / time: the true average speed", _RUN_EVENT, group=_G_SPEED,
       wording={PAPER: "average speed (distance / time)"}),
    _q("v_mean_nodes_mps", "mean node speed", "mean of the node speeds: OptimumLap's \"average speed\"", _RUN_EVENT,
       group=_G_SPEED, wording={PAPER: "average speed (mean of nodes, OptimumLap)"}),
    _q("energy_J", "energy spent", "mechanical energy delivered by the engine or motor: the work at the wheels / "
       "drivetrain efficiency (OptimumLap numerics: its \"energy spent\", (m a + drag) ds over the accelerating "
       "nodes)", _RUN_EVENT, group=_G_ENERGY, additive=True),
    _q("fuel_kg", "fuel mass", "fuel burnt: energy_J / (fuel energy density x thermal efficiency); 0 for an "
       "electric car", _RUN_EVENT, group=_G_SOURCE, short="fuel_mass", wording={PAPER: "fuel consumption"},
       additive=True, scope="combustion"),
    _q("gear_shifts", "gear shifts", "changes of the engaged gear from node to node", _RUN_EVENT, group=_G_GEARS,
       unit="1"),
    _q("ay_max_mps2", "max lateral acceleration", "largest |v^2 curvature| over the nodes", _RUN_EVENT,
       group=_G_SPEED, wording={FIRST_SCREEN: "max lateral accel."}),
    _q("ax_max_mps2", "max longitudinal acceleration", "largest longitudinal acceleration (ax_mps2), >= 0",
       _RUN_EVENT, group=_G_SPEED, wording={FIRST_SCREEN: "max longitudinal accel."}),
    _q("ax_min_mps2", "min longitudinal acceleration (braking < 0)", "largest deceleration, signed: <= 0",
       _RUN_EVENT, group=_G_SPEED, wording={FIRST_SCREEN: "min longitudinal accel. {unit} (braking < 0)"}),
    _q("time_in_corners_pct", "time in corners", "steps with |curvature| > 1/500 1/m (radius below 500 m; "
       "`qsslap.solver.kpis.CORNER_CURVATURE_1PM`). OptimumLap numerics: the end node's |curvature| > 1/500 1/m",
       _RUN_EVENT, group=_G_BESIDE),
    _q("time_accelerating_pct", "time accelerating", "steps with a > 0", _RUN_EVENT, group=_G_BESIDE,
       wording={PAPER: "% accelerating"}),
    _q("time_braking_pct", "time braking", "not full throttle and `brake` > 0: the brakes are on", _RUN_EVENT,
       group=_G_SHARES, wording={PAPER: "% braking"}),
    _q("time_constant_speed_pct", "time at constant speed", "steps with a = 0", _RUN_EVENT, group=_G_BESIDE,
       wording={PAPER: "% coasting (constant speed)"}),
    _q("time_full_throttle_pct", "time at full throttle", "a full-throttle step: the forward pass's uncapped step, "
       "gaining speed (> 1e-10 relative), engine- or traction-limited: delivered = min(engine force, traction "
       "limit) within round-off. OptimumLap numerics: throttle >= 1 - 1e-9", _RUN_EVENT, group=_G_SHARES),
    _q("time_traction_limited_pct", "time traction-limited", "`traction_limited` = 1 (full-throttle steps that "
       "gain speed at the tyres' limit, and steady corners at it)", _RUN_EVENT, group=_G_BESIDE),
    _q("time_part_throttle_pct", "time at part throttle", "neither full throttle nor braking, and `throttle` > 0 "
       "(a steady corner at the tyres' limit is part throttle: the throttle holds the speed)", _RUN_EVENT,
       group=_G_SHARES),
    _q("time_coasting_pct", "time coasting", "none of these: no drive, no brake", _RUN_EVENT, group=_G_SHARES),
    _q("time_decelerating_pct", "time decelerating", "steps with a < 0 (with accelerating and constant speed: "
       "100)", _RUN_EVENT, group=_G_BESIDE),
    _q("optimumlap_time_in_corners_pct", "time in corners (OptimumLap)", "end node k = i + 1: curvature_k != 0 "
       "(\"Percent in Corners\": on `.OLTra` tracks nearly every segment has some curvature); " + _OL,
       _RUN_EVENT, group=_G_OL),
    _q("optimumlap_time_accelerating_pct", "time accelerating (OptimumLap)", "a_k > 0; " + _OL, _RUN_EVENT,
       group=_G_OL),
    _q("optimumlap_time_braking_pct", "time braking (OptimumLap)", "a_k < 0, or a_k = 0 below the corner limit "
       "(its round-off leaves -4e-14 m/s^2 there); " + _OL, _RUN_EVENT, group=_G_OL),
    _q("optimumlap_time_constant_speed_pct", "time at constant speed (OptimumLap)", "a_k = 0 and not braking; "
       + _OL, _RUN_EVENT, group=_G_OL),
    _q("optimumlap_time_full_throttle_pct", "time at full throttle (OptimumLap)", "its throttle >= 1 - 1e-9 "
       "(\"Percent 100% Throttle\"); " + _OL, _RUN_EVENT, group=_G_OL),
    _q("ay_max_g", "max lateral acceleration", "ay_max_mps2 in g (of qsslap_vehicle.constants.G_MPS2, 9.81 m/s^2)",
       _RUN_EVENT, group=_G_SPEED, unit="g"),
    _q("nodes_in_gear_<g>_pct", "nodes in gear <g>", "share of the nodes in gear <g> (1 ... the number of gears)",
       _RUN_EVENT, group=_G_GEARS),
    _q("wheel_energy_J", "energy at the wheels", "work delivered at the wheels: the sum of the positive step work "
       "m a ds + resistance x ds", _RUN_EVENT, group=_G_ENERGY, additive=True),
    _q("braking_energy_J", "braking energy", "work of the brakes: the sum of the negative step work", _RUN_EVENT,
       group=_G_ENERGY, additive=True),
    _q("resistance_energy_J", "resistance energy", "work against the resistance: drag + rolling + grade",
       _RUN_EVENT, group=_G_ENERGY, additive=True),
    _q("drag_energy_J", "drag energy", "work against aerodynamic drag (default numerics)", _RUN_EVENT,
       group=_G_ENERGY, additive=True),
    _q("rolling_energy_J", "rolling energy", "work against rolling resistance (default numerics)", _RUN_EVENT,
       group=_G_ENERGY, additive=True),
    _q("grade_energy_J", "grade energy", "work against the grade, m g sin(grade) ds (default numerics)", _RUN_EVENT,
       group=_G_ENERGY, additive=True),
    _q("tank_energy_J", "tank energy", "fuel energy: energy_J / thermal efficiency (0 for an electric car)",
       _RUN_EVENT, group=_G_SOURCE, additive=True, scope="combustion"),
    _q("battery_out_energy_J", "battery energy out", "energy drawn from the battery: energy_J / motor efficiency "
       "(0 for a combustion car)", _RUN_EVENT, group=_G_SOURCE, additive=True, scope="electric"),
    _q("regen_energy_J", "regenerated energy", "regen.efficiency of the driven wheels' braking work, capped at "
       "regen.power_limit_W at the battery (default numerics; 0 for a combustion car)", _RUN_EVENT,
       group=_G_SOURCE, additive=True, scope="electric"),
    _q("battery_energy_J", "battery energy", "net battery energy: battery_out_energy_J - regen_energy_J (0 for a "
       "combustion car)", _RUN_EVENT, group=_G_SOURCE, table_units={FIRST_SCREEN: "kWh"}, additive=True,
       scope="electric"),
    _q("fuel_l", "fuel volume", "fuel burnt: tank energy / fuel energy density / fuel density; 0 for an electric "
       "car", _RUN_EVENT, group=_G_SOURCE, short="fuel_volume", wording={FIRST_SCREEN: "fuel"}, additive=True,
       scope="combustion"),
    _q("co2_kg", "CO2", "fuel_l x engine.fuel_co2_kgpl; electric: battery energy [kWh] x 0.65 kg/kWh "
       "(qsslap_vehicle.constants.CO2_ELECTRIC_KGPKWH, FSAE D.13.4)", _RUN_EVENT, group=_G_SOURCE, additive=True),
    _q("battery_used_pct", "battery used", "battery_energy_J / battery.energy_kWh (electric cars with a capacity; "
       "the endurance: of the whole run)", _RUN_EVENT, group=_G_SOURCE, scope="electric"),
    _q("sweeps", "sweeps", "passes of the closed-lap solver (internal)", _RUN_EVENT, group=_G_KPIS, unit="1",
       scope="internal"),
    # -- an event's own (qsslap.simulation.events)
    _q("time_s", "time", "the event's time: the run from the start line (acceleration), one timed circle (skid "
       "pad), the run (autocross), all laps (endurance)", _EVENT, group=_G_EVENT, wording={PAPER: "event time"}),
    _q("staged_m", "staged distance", "acceleration: the car starts from rest this far behind the start line",
       _EVENT, group=_G_EVENT),
    _q("v_at_start_line_mps", "speed at the start line", "acceleration from a staged start: the speed crossing the "
       "line", _EVENT, group=_G_EVENT),
    _q("ay_steady_mps2", "steady lateral acceleration", "skid pad: the mean |ay| of the steady lap", _EVENT,
       group=_G_EVENT),
    _q("gear_engaged", "engaged gear", "skid pad: the gear at most nodes", _EVENT, group=_G_EVENT, unit="1"),
    _q("first_lap_time_s", "first lap time", "endurance: the standing-start first lap", _EVENT, group=_G_EVENT),
    _q("laps", "laps", "endurance: laps to about 22 km (or as given)", _EVENT, group=_G_EVENT, unit="1"),
    _q("lap_energy_J", "energy spent per flying lap", "endurance: energy_J of one flying lap", _EVENT,
       group=_G_EVENT),
    _q("lap_fuel_kg", "fuel mass per flying lap", "endurance: fuel_kg of one flying lap", _EVENT, group=_G_EVENT,
       scope="combustion"),
    # -- a sweep's own columns (qsslap.sweeps)
    _q("setup", "setup", "the setup's number in the sweep (its row of the setup table)", (SWEEP,), group=_G_SWEEP,
       unit="1"),
    _q("points", "points", "with competition data: the event's points", (SWEEP,), group=_G_SWEEP, unit="1"),
    _q("points_at_cap", "points at the cap", "1 where the time is at or below the competition's fastest (the "
       "points sit at their maximum), else 0", (SWEEP,), group=_G_SWEEP, unit="1"),
    _q("efficiency_points", "efficiency points", "endurance with competition data: the efficiency points",
       (SWEEP,), group=_G_SWEEP, unit="1"),
    _q("warnings", "warnings", "the codes of the warnings that hold for the setup, `;`-separated (empty: none)",
       (SWEEP,), group=_G_SWEEP, unit=""),
    _q("error", "error", "empty, or why the setup has no result", (SWEEP,), group=_G_SWEEP, unit=""),
    # -- vehicle KPIs (qsslap.model.vehicle_kpis.vehicle_kpis)
    _q("top_speed_mps", "top speed (drag-limited)", "highest speed reached from rest at full throttle on the flat "
       "(drive force = resistance), capped at the rev limit in top gear", (VEHICLE,), group=_G_VEHICLE,
       wording={PAPER: "highest speed (drag-limited)"}),
    _q("top_speed_rev_limit_mps", "top speed at the rev limit (top gear)", "speed at the rev limit in top gear "
       "(OptimumLap's \"top speed\")", (VEHICLE,), group=_G_VEHICLE),
    _q("top_speed_none_mps", "top speed without resistance", "top speed with no resistive force", (VEHICLE,),
       group=_G_VEHICLE, wording={PAPER: "none"}),
    _q("top_speed_rolling_mps", "top speed with rolling resistance", "top speed with rolling resistance only",
       (VEHICLE,), group=_G_VEHICLE, wording={PAPER: "rolling"}),
    _q("top_speed_aero_mps", "top speed with drag", "top speed with aerodynamic drag only", (VEHICLE,),
       group=_G_VEHICLE, wording={PAPER: "aerodynamic"}),
    _q("top_speed_rolling_aero_no_downforce_mps", "top speed with rolling resistance and drag, neglecting downforce",
       "top speed with rolling resistance and drag, the rolling resistance on the weight alone", (VEHICLE,),
       group=_G_VEHICLE, wording={PAPER: "rolling + aerodynamic, neglecting downforce"}),
    _q("top_speed_rolling_aero_mps", "top speed with rolling resistance and drag, incl. downforce", "top speed with "
       "rolling resistance (on weight + downforce) and drag: top_speed_mps", (VEHICLE,), group=_G_VEHICLE,
       wording={PAPER: "rolling + aerodynamic, incl. downforce"}),
    _q("shift_speeds_crossover_mps", "up-shift speeds (crossover)", "a list: the up-shift speeds where the tractive "
       "forces of neighbouring gears cross", (VEHICLE,), group=_G_VEHICLE),
    _q("shift_speeds_stored_mps", "up-shift speeds (stored)", "a list: OptimumLap's stored up-shift speeds (None "
       "unless the vehicle file stores them)", (VEHICLE,), group=_G_VEHICLE),
    _q("traction_limit_speed_mps", "traction limit (speed)", "speed below which the tyres, not the engine, limit "
       "full throttle in first gear", (VEHICLE,), group=_G_VEHICLE),
    _q("traction_limit_force_N", "traction limit (force)", "the driving force the tyres can take at that speed",
       (VEHICLE,), group=_G_VEHICLE),
    _q("time_0_100kph_euler_s", "time 0-100 km/h (OptimumLap Euler)", "OptimumLap's explicit Euler in distance "
       "(0.1 m steps from 1 m/s)", (VEHICLE,), group=_G_VEHICLE),
    _q("time_0_100kph_exact_s", "time 0-100 km/h", "the exact integral", (VEHICLE,), group=_G_VEHICLE,
       wording={PAPER: "time 0-100 km/h (exact)"}),
    _q("time_0_100m_euler_s", "time 0-100 m (OptimumLap Euler)", "OptimumLap's explicit Euler in distance",
       (VEHICLE,), group=_G_VEHICLE),
    _q("time_0_100m_exact_s", "time 0-100 m", "the exact integral", (VEHICLE,), group=_G_VEHICLE,
       wording={PAPER: "time 0-100 m (exact)"}),
    _q("braking_distance_100_0kph_euler_m", "distance 100-0 km/h (OptimumLap Euler)", "OptimumLap's explicit Euler "
       "in distance", (VEHICLE,), group=_G_VEHICLE),
    _q("braking_distance_100_0kph_exact_m", "braking distance 100-0 km/h", "the exact integral", (VEHICLE,),
       group=_G_VEHICLE, wording={PAPER: "distance 100-0 km/h (exact)"}),
    _q("braking_time_100_0kph_euler_s", "time 100-0 km/h (OptimumLap Euler)", "OptimumLap's explicit Euler (its "
       "last step, ds / v just above 0, is an artefact)", (VEHICLE,), group=_G_VEHICLE),
    _q("braking_time_100_0kph_exact_s", "braking time 100-0 km/h", "the exact integral", (VEHICLE,),
       group=_G_VEHICLE, wording={PAPER: "time 100-0 km/h (exact)"}),
    _q("downforce_100kph_N", "downforce at 100 km/h", "aerodynamic downforce at 100 km/h", (VEHICLE,),
       group=_G_VEHICLE),
    _q("drag_100kph_N", "drag at 100 km/h", "aerodynamic drag at 100 km/h", (VEHICLE,), group=_G_VEHICLE,
       wording={PAPER: "aerodynamic drag at 100 km/h"}),
    _q("drag_rolling_100kph_N", "drag + rolling resistance at 100 km/h", "aerodynamic drag and rolling resistance "
       "(on weight + downforce) at 100 km/h", (VEHICLE,), group=_G_VEHICLE),
    # -- a closed-loop lap (qsslap.cosim.run.CosimResult.kpis; lap_time_s above)
    _q("engine", "engine", "the co-simulation engine (fmpy, libcosim, ecos)", (COSIM,), group=_G_COSIM, unit=""),
    _q("qss_lap_time_s", "QSS lap time", "the quasi-steady-state flying lap the driver's profile comes from",
       (COSIM,), group=_G_COSIM),
    _q("lap_time_delta_pct", "lap time against the QSS lap", "100 (lap_time_s / qss_lap_time_s - 1)", (COSIM,),
       group=_G_COSIM),
    _q("step_s", "communication step", "the co-simulation's communication step", (COSIM,), group=_G_COSIM),
    _q("wall_time_s", "wall time", "wall-clock time of the co-simulation", (COSIM,), group=_G_COSIM),
    _q("distance_within_2pct_pct", "distance within 2 % of the QSS speed", "share of the lap's distance where "
       "|error_mps| <= 2 % of the QSS speed", (COSIM,), group=_G_COSIM),
    _q("speed_error_rms_mps", "speed error (RMS)", "distance-weighted RMS of error_mps over the lap", (COSIM,),
       group=_G_COSIM),
    _q("speed_error_max_mps", "largest speed error", "largest |error_mps| over the lap", (COSIM,), group=_G_COSIM),
    _q("speed_error_mean_mps", "mean speed error", "distance-weighted mean of error_mps over the lap", (COSIM,),
       group=_G_COSIM),
    _q("grip_used_max", "largest grip used", "largest grip_used over the lap", (COSIM,), group=_G_COSIM, unit="1"),
    _q("time_grip_above_1_s", "time with grip used above 1", "time of the lap with grip_used > 1", (COSIM,),
       group=_G_COSIM),
    # -- channels (Result.channels, qsslap.simulation.results.make_channels), in their order
    _q("s_m", "distance", "distance along the line", (CHANNEL, COSIM_CHANNEL), group=_G_CHANNELS, at="node",
       symbol="s"),
    _q("t_s", "time", "elapsed time (the sum of the step times)", (CHANNEL, COSIM_CHANNEL), group=_G_CHANNELS,
       at="node", symbol="t"),
    _q("v_mps", "speed", "speed", (CHANNEL, COSIM_CHANNEL), group=_G_CHANNELS, at="node", symbol="v"),
    _q("v_limit_mps", "corner speed limit", "corner speed limit on the node's curvature", (CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("ax_mps2", "longitudinal acceleration", "(v_i+1^2 - v_i^2) / (2 ds) of the step that starts at the node "
       "(OptimumLap numerics: its export's channel)", (CHANNEL,), group=_G_CHANNELS, at="step", symbol="ax"),
    _q("ay_mps2", "lateral acceleration", "v^2 curvature of the node (left positive)", (CHANNEL,),
       group=_G_CHANNELS, at="node", symbol="ay"),
    _q("curvature_1pm", "curvature", "signed curvature of the node (left positive)", (CHANNEL, COSIM_CHANNEL),
       group=_G_CHANNELS, at="node"),
    _q("gear", "gear", "engaged gear (1 = first), of the operating point at the node for its demanded "
       "acceleration (full-throttle capability on full-throttle steps, else ax_mps2)", (CHANNEL,),
       group=_G_CHANNELS, at="node", unit="1"),
    _q("engine_speed_radps", "engine speed", "engine speed at the node's operating point", (CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("torque_Nm", "torque", "engine torque delivered at the node's operating point", (CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("power_W", "power", "engine power delivered (not available) at the node's operating point", (CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("drag_N", "aerodynamic drag", "aerodynamic drag at the node", (CHANNEL,), group=_G_CHANNELS, at="node"),
    _q("downforce_N", "downforce", "aerodynamic downforce at the node", (CHANNEL,), group=_G_CHANNELS, at="node"),
    _q("normal_load_N", "normal load", "total normal load on the tyres at the node", (CHANNEL,), group=_G_CHANNELS,
       at="node"),
    _q("grip_used", "grip used", "combined friction use sqrt((F_x / F_x,max)^2 + (a_y / a_y,max)^2), F_x = m a + "
       "resistance, a_y = v^2 curvature of the step (co-simulation: the car's td.grip_used)",
       (CHANNEL, COSIM_CHANNEL), group=_G_CHANNELS, at="step", unit="1"),
    _q("throttle", "throttle", "delivered drive force / full-throttle engine force [0..1], always (not forced to 1 "
       "where the tyres limit: there it is traction limit / engine force < 1); co-simulation: the driver's command",
       (CHANNEL, COSIM_CHANNEL), group=_G_CHANNELS, at="step", unit="1"),
    _q("brake", "brake", "braking force / braking limit [0..1] (co-simulation: the driver's command)",
       (CHANNEL, COSIM_CHANNEL), group=_G_CHANNELS, at="step", unit="1"),
    _q("traction_limited", "traction limited", "1 where the tyres, not the engine, cap the drive force (drive >= "
       "traction limit < engine force)", (CHANNEL,), group=_G_CHANNELS, at="step", unit="1"),
    _q("fuel_rate_kgps", "fuel mass flow", "fuel mass flow at the node's operating point", (CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("engine_speed_rpm", "engine speed", "engine_speed_radps in rpm, beside it in a channels CSV", (CSV,),
       group=_G_CHANNELS, at="node"),
    # -- the load-transfer model's channels and KPIs (model = "load_transfer")
    _q("fz_front_inner_N", "front inner wheel load", "normal load on the front inner wheel (inner: towards the "
       "curve's centre; left on a straight) at the node's acceleration", (LT_CHANNEL,), group=_G_CHANNELS,
       at="node"),
    _q("fz_front_outer_N", "front outer wheel load", "normal load on the front outer wheel", (LT_CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("fz_rear_inner_N", "rear inner wheel load", "normal load on the rear inner wheel", (LT_CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("fz_rear_outer_N", "rear outer wheel load", "normal load on the rear outer wheel", (LT_CHANNEL,),
       group=_G_CHANNELS, at="node"),
    _q("limiting_axle", "axle limiting the corner", "the axle that sets the node's corner speed limit: 1 front "
       "(understeer), 2 rear (oversteer), 0 none (a straight, or the top speed lower)", (LT_CHANNEL,),
       group=_G_CHANNELS, at="node", unit="1"),
    _q("time_inner_wheel_lifted_s", "time with an inner wheel lifted", "time at nodes where a wheel carries no "
       "load (trapezoid weights: half of each adjacent step)", (LT_RUN,), group=_G_KPIS),
    _q("distance_inner_wheel_lifted_m", "distance with an inner wheel lifted", "distance at nodes where a wheel "
       "carries no load (half of each adjacent step)", (LT_RUN,), group=_G_KPIS),
    _q("time_front_limited_s", "time at the limit, front axle", "time at nodes on a curve at their corner speed "
       "limit (within 1e-6) where the front axle sets it (understeer)", (LT_RUN,), group=_G_KPIS),
    _q("time_rear_limited_s", "time at the limit, rear axle", "time at nodes on a curve at their corner speed "
       "limit (within 1e-6) where the rear axle sets it (oversteer)", (LT_RUN,), group=_G_KPIS),
    # -- co-simulation channels (qsslap.cosim.run; s_m, t_s, v_mps, throttle, brake, curvature_1pm, grip_used above)
    _q("v_target_mps", "target speed", "the driver's target (QSS) speed at the car's position", (COSIM_CHANNEL,),
       group=_G_COSIM_CHANNELS),
    _q("v_qss_mps", "QSS speed", "the QSS profile's speed at the car's distance", (COSIM_CHANNEL,),
       group=_G_COSIM_CHANNELS),
    _q("error_mps", "speed error", "v_mps - v_qss_mps", (COSIM_CHANNEL,), group=_G_COSIM_CHANNELS),
)

#: the time shares that partition a lap, in the order the KPI kernel takes them (exclusive, adding up to 100)
PARTITION = ("time_full_throttle_pct", "time_braking_pct", "time_part_throttle_pct", "time_coasting_pct")

BY_NAME: dict[str, Quantity] = {q.name: q for q in QUANTITIES}
_PATTERNS = tuple((re.compile(re.escape(q.name).replace("<g>", r"(\d+)") + "$"), q) for q in QUANTITIES
                  if "<g>" in q.name)


def find(name: str) -> tuple[Quantity, int | None] | None:
    """(quantity, gear number of a ``<g>`` name or None) of ``name``, or None where it is not registered."""
    q = BY_NAME.get(name)
    if q is not None:
        return q, None
    for pattern, q in _PATTERNS:
        m = pattern.match(name)
        if m:
            return q, int(m.group(1))
    return None


def quantity(name: str) -> Quantity:
    """The quantity ``name`` (``nodes_in_gear_3_pct``: the ``nodes_in_gear_<g>_pct`` one); KeyError if unknown."""
    found = find(name)
    if found is None:
        raise KeyError(f"{name!r} is not a quantity of qsslap.model.quantities")
    return found[0]


def names(carrier: str, scope: str | None = None) -> tuple[str, ...]:
    """The names a result carries (:data:`CARRIERS`), in the registry's order; ``scope``: only those of it."""
    return tuple(q.name for q in QUANTITIES if carrier in q.carried_by and (scope is None or q.scope == scope))


def label(name: str, table: str | None = None) -> str:
    """What ``table`` (None: any) prints for ``name``, before the unit: ``label("v_max_mps") == "highest speed"``."""
    q, gear = _found(name)
    return q.label_for(table, gear).replace(" {unit}", "")


def display_unit(name: str, table: str | None = None) -> str:
    return _found(name)[0].unit_for(table)[0]


def factor(name: str, table: str | None = None) -> float:
    """SI -> display unit (in ``table``): ``value * factor(name)``."""
    return _found(name)[0].unit_for(table)[1]


def heading(name: str, table: str | None = None, *, si: bool = False, sep: str = " ") -> str:
    """The label and the unit in brackets, as a table or an axis prints it: ``"highest speed [km/h]"`` (``si``: in
    the SI unit, for values not converted: ``"highest speed [m/s]"``); a pure number has no unit."""
    q, gear = _found(name)
    text = q.label_for(table, gear)
    unit = (q.unit if q.unit not in ("1", "") else "") if si else q.unit_for(table)[0]
    unit_text = f"[{unit}]" if unit else ""
    if "{unit}" in text:
        return text.replace("{unit}", unit_text)
    return f"{text}{sep}{unit_text}" if unit_text else text


def suffix_display(name: str) -> tuple[str, float]:
    """(display unit, factor SI -> it) of any unit-suffixed name: a quantity's, else its suffix's (a vehicle input
    such as ``engine.power_limit_W`` in kW); "" for a pure number."""
    found = find(name)
    if found is not None:
        return found[0].display_unit, found[0].factor
    _, _, unit, f, _ = _suffix(name)
    return unit, f


def axis_label(name: str, *, sep: str = " ", symbol: bool = False) -> str:
    """A figure's axis label of ``name`` in display units: ``"speed [km/h]"``; ``symbol``: the compact name
    (``"ax [g]"``) where the figure has little room."""
    q, _ = _found(name)
    if symbol and q.symbol:
        return f"{q.symbol}{sep}[{q.display_unit}]" if q.display_unit else q.symbol
    return heading(name, sep=sep)


def display(key, value):
    """(row name, text) of one KPI in display units, as the detail tables print it: ``("v_max [km/h]",
    "104.2560")``; a quantity without a display conversion is shown under its name, in SI (``%g``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return key, str(value)
    found = find(key)
    if found is None:  # not registered (a test keeps every KPI registered): the unit suffix decides
        suffix, _, unit, f, stem = _suffix(key)
        short = key[: -len(suffix)] if stem else None
    else:
        q, gear = found
        unit, f = q.display_unit, q.factor
        short = q.short.replace("<g>", str(gear)) if q.short is not None and gear is not None else q.short
    if short is None:
        return key, f"{value:g}" if isinstance(value, float) else str(value)
    return f"{short} [{unit}]", f"{value * f:.4f}"


def _found(name):
    found = find(name)
    if found is None:
        raise KeyError(f"{name!r} is not a quantity of qsslap.model.quantities")
    return found


#: the KPIs that add up over the runs of an event (endurance: first lap + (n - 1) flying laps)
ADDITIVE_KPIS = tuple(q.name for q in QUANTITIES if q.additive)
