"""Competition points: FSAE 2024 scoring (rules D.9-D.13) and a Formula Student Germany variant.

The score formulas take corrected times [s] (run time + penalties) and the field's data; what a
competition supplies (fastest times, the lowest CO2, the laps-score table, EF_max) comes from a
``competition.toml`` (:func:`load_competition`, format in ``docs/energy.md`` and
``examples/competition.toml``).  Whatever the file leaves out takes the documented default:
the best of the cars scored together (:func:`score_field`; a car scored alone stands in for its
own field and scores the maximum, except efficiency, whose EF_min is fixed by the rules).

FSAE 2024 maximum points: acceleration 100, skid pad 75, autocross 125, endurance 275
(250 time + 25 laps), efficiency 100.  Formula Student Germany (``rules="fsg"``; from secondary
sources, unverified against the official FS rules): acceleration 75, skid pad 75, autocross 100,
endurance 250, efficiency 75.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from qsslap_vehicle.constants import CO2_ELECTRIC_KGPKWH  # noqa: F401 (FSAE D.13.4; with the points it is for)
from qsslap_vehicle.errors import MAX_TOML_FILE_BYTES, ArgumentError, InputError, parse_toml, read_text_file
from qsslap_vehicle.units import J_PER_KWH, M_PER_KM

#: the points rules: FSAE 2024, Formula Student Germany (from secondary sources, unverified)
RULES = ("fsae", "fsg")

#: FSAE 2024 D.13.4.c: the EF_min car emits this much per 100 km at 1.45 Tmin
EF_MIN_CO2_IC_KGP100KM = 60.06
EF_MIN_CO2_EV_KGP100KM = 20.02

#: cone penalty [s] by rules and event (FSAE D.9-D.11; FSG skid pad 0.2 s)
CONE_S = {"fsae": {"acceleration": 2.0, "skidpad": 0.125, "autocross": 2.0, "endurance": 2.0},
          "fsg": {"acceleration": 2.0, "skidpad": 0.2, "autocross": 2.0, "endurance": 2.0}}
#: maximum points by rules and event
MAX_POINTS = {"fsae": {"acceleration": 100.0, "skidpad": 75.0, "autocross": 125.0, "endurance": 275.0,
                       "efficiency": 100.0},
              "fsg": {"acceleration": 75.0, "skidpad": 75.0, "autocross": 100.0, "endurance": 250.0,
                      "efficiency": 75.0}}


def _check_rules(rules):
    if rules not in RULES:
        raise ArgumentError("rules", f"must be one of {', '.join(RULES)}, got {rules!r}")


def _check_times(t, t_min, what):
    for name, x in ((what, t), (f"fastest {what}", t_min)):
        if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
            raise InputError("points", name, f"time must be a positive number of seconds, got {x!r}")


def _linear(t, t_min, tmax_factor):
    """((Tmax/T) - 1) / ((Tmax/Tmin) - 1), clipped at 0 (T >= Tmax) and 1 (T <= Tmin)."""
    tmax = tmax_factor * t_min
    return min(max((tmax / t - 1.0) / (tmax / t_min - 1.0), 0.0), 1.0)


def _squared(t, t_min, tmax_factor):
    tmax = tmax_factor * t_min
    return min(max(((tmax / t) ** 2 - 1.0) / ((tmax / t_min) ** 2 - 1.0), 0.0), 1.0)


# ----------------------------------------------------------------------------- event scores

def acceleration_score(t_s, t_min_s, rules="fsae", cones=0):
    """Acceleration points (FSAE D.9: Tmax = 1.5 Tmin, 95.5 x ratio + 4.5; 4.5 at T >= Tmax).

    FSG: 0.95 Pmax x ratio + 0.05 Pmax, Pmax 75. The ratio is ((Tmax / T) - 1) / ((Tmax / Tmin) - 1),
    clipped to [0, 1].

    Parameters
    ----------
    t_s : float
        The car's time [s].
    t_min_s : float
        The field's fastest corrected time [s].
    rules : {"fsae", "fsg"}, default "fsae"
        The formulas.
    cones : int, default 0
        Cones down: 2 s each.

    Returns
    -------
    float
        The points.

    Raises
    ------
    qsslap.ArgumentError
        Unknown ``rules``; `qsslap.InputError` for a time that is not a positive number.
    """
    _check_rules(rules)
    t = t_s + CONE_S[rules]["acceleration"] * cones
    _check_times(t, t_min_s, "acceleration")
    if rules == "fsae":
        return 95.5 * _linear(t, t_min_s, 1.5) + 4.5
    pm = MAX_POINTS["fsg"]["acceleration"]
    return 0.95 * pm * _linear(t, t_min_s, 1.5) + 0.05 * pm


def skidpad_score(t_s, t_min_s, rules="fsae", cones=0):
    """Skid pad points (FSAE D.10: Tmax = 1.25 Tmin, 71.5 x squared ratio + 3.5).

    FSG: 0.95 Pmax x squared ratio + 0.05 Pmax, Pmax 75; the squared ratio is
    ((Tmax / T)^2 - 1) / ((Tmax / Tmin)^2 - 1), clipped to [0, 1].

    Parameters
    ----------
    t_s : float
        The corrected time [s]: (right + left lap) / 2.
    t_min_s : float
        The field's fastest corrected time [s].
    rules : {"fsae", "fsg"}, default "fsae"
        The formulas.
    cones : int, default 0
        Cones down: 0.125 s each (FSG 0.2 s).

    Returns
    -------
    float
        The points.
    """
    _check_rules(rules)
    t = t_s + CONE_S[rules]["skidpad"] * cones
    _check_times(t, t_min_s, "skid pad")
    if rules == "fsae":
        return 71.5 * _squared(t, t_min_s, 1.25) + 3.5
    pm = MAX_POINTS["fsg"]["skidpad"]
    return 0.95 * pm * _squared(t, t_min_s, 1.25) + 0.05 * pm


def autocross_score(t_s, t_min_s, rules="fsae", cones=0, off_course=0):
    """Autocross points (FSAE D.11: Tmax = 1.45 Tmin, 118.5 x ratio + 6.5; FSG: Tmax = 1.25 Tmin, Pmax 100).

    Parameters
    ----------
    t_s : float
        The car's time [s].
    t_min_s : float
        The field's fastest corrected time [s].
    rules : {"fsae", "fsg"}, default "fsae"
        The formulas.
    cones : int, default 0
        Cones down: 2 s each.
    off_course : int, default 0
        Off-courses: 20 s each.

    Returns
    -------
    float
        The points.
    """
    _check_rules(rules)
    t = t_s + CONE_S[rules]["autocross"] * cones + 20.0 * off_course
    _check_times(t, t_min_s, "autocross")
    if rules == "fsae":
        return 118.5 * _linear(t, t_min_s, 1.45) + 6.5
    pm = MAX_POINTS["fsg"]["autocross"]
    return 0.95 * pm * _linear(t, t_min_s, 1.25) + 0.05 * pm


def endurance_time_score(t_s, t_min_s, rules="fsae"):
    """Endurance time points (FSAE D.12: 250 x ratio with Tmax = 1.45 Tmin, 0 at T >= Tmax).

    FSG: 0.9 Pmax x ratio + 0.1 Pmax for finishing, Tmax = 1.333 Tmin, Pmax 250.

    Parameters
    ----------
    t_s : float
        The car's endurance total [s].
    t_min_s : float
        The field's fastest corrected endurance total [s].
    rules : {"fsae", "fsg"}, default "fsae"
        The formulas.

    Returns
    -------
    float
        The points (without the laps points).
    """
    _check_rules(rules)
    _check_times(t_s, t_min_s, "endurance")
    if rules == "fsae":
        return 250.0 * _linear(t_s, t_min_s, 1.45)
    pm = MAX_POINTS["fsg"]["endurance"]
    return 0.9 * pm * _linear(t_s, t_min_s, 1.333) + 0.1 * pm


def laps_score(laps_completed, laps_points):
    """Endurance laps points (FSAE D.12): the points of the laps completed, at most 25.

    Parameters
    ----------
    laps_completed : int
        Laps completed.
    laps_points : sequence of float
        Points for completing lap 1, 2, ... (default table: 25 points shared evenly over the laps).

    Returns
    -------
    float
        The points.
    """
    n = int(laps_completed)
    return min(float(sum(laps_points[:n])), 25.0)


def default_laps_points(laps_total):
    """Default laps-score table: the 25 points shared evenly over the event's laps."""
    return [25.0 / laps_total] * int(laps_total)


def efficiency_factor(t_s, laps, co2_kg, t_min_s, laps_t_min, co2_min_kg, laps_co2_min):
    """FSAE D.13 efficiency factor: EF = [(Tmin / Laps_Tmin) / (T / Laps)] x [(CO2min / Laps_CO2min) / (CO2 / Laps)].

    Parameters
    ----------
    t_s : float
        The car's endurance total [s].
    laps : int
        The car's laps.
    co2_kg : float
        The car's CO2 over the endurance [kg].
    t_min_s : float
        The field's fastest endurance total [s].
    laps_t_min : int
        Laps of that team.
    co2_min_kg : float
        The field's lowest CO2 [kg].
    laps_co2_min : int
        Laps of that team.

    Returns
    -------
    float
        EF (larger is better).
    """
    return (t_min_s / laps_t_min) / (t_s / laps) * (co2_min_kg / laps_co2_min) / (co2_kg / laps)


def ef_min(t_min_s, laps_t_min, co2_min_kg, laps_co2_min, lap_length_m, electric=False):
    """EF of the reference worst car: average lap 1.45 x the fastest one and 60.06 kg CO2 per
    100 km (IC) or 20.02 kg/100 km (EV) over a lap of ``lap_length_m``."""
    per_100km = EF_MIN_CO2_EV_KGP100KM if electric else EF_MIN_CO2_IC_KGP100KM
    co2_lap = per_100km * lap_length_m / (100.0 * M_PER_KM)
    return (1.0 / 1.45) * (co2_min_kg / laps_co2_min) / co2_lap


def efficiency_score(ef, ef_min_value, ef_max, eligible=True, rules="fsae"):
    """Efficiency points: Pmax (EF - EF_min) / (EF_max - EF_min), clipped to [0, Pmax].

    Parameters
    ----------
    ef : float
        The car's efficiency factor (:func:`efficiency_factor`).
    ef_min_value : float
        EF of the rules' reference worst car (average lap 1.45 x the fastest, 60.06 kg CO2 per
        100 km for IC, 20.02 kg for EV).
    ef_max : float
        The field's best EF.
    eligible : bool, default True
        False where the average lap is slower than 1.45 x the fastest average lap: 0 points.
    rules : {"fsae", "fsg"}, default "fsae"
        Pmax: 100 (FSAE) or 75 (FSG).

    Returns
    -------
    float
        The points.
    """
    _check_rules(rules)
    pm = MAX_POINTS[rules]["efficiency"]
    if not eligible or ef_max <= ef_min_value:
        return 0.0
    return min(max(pm * (ef - ef_min_value) / (ef_max - ef_min_value), 0.0), pm)


def fsg_efficiency_factor(t_s, energy_kWh):
    """FSG efficiency factor (from secondary sources, unverified): T^2 x E, smaller is better.

    Parameters
    ----------
    t_s : float
        The car's endurance total [s].
    energy_kWh : float
        The energy it used [kWh] (battery or tank).

    Returns
    -------
    float
        EF [s^2 kWh].
    """
    return t_s * t_s * energy_kWh


def fsg_efficiency_score(ef, ef_best):
    """FSG efficiency points (unverified): Pmax ((EF_max / EF) - 1) / ((EF_max / EF_best) - 1), EF_max = 1.5 EF_best.

    Parameters
    ----------
    ef : float
        The car's :func:`fsg_efficiency_factor` [s^2 kWh].
    ef_best : float
        The field's smallest one [s^2 kWh].

    Returns
    -------
    float
        The points, clipped to [0, 75].
    """
    pm = MAX_POINTS["fsg"]["efficiency"]
    ef_max = 1.5 * ef_best
    return min(max(pm * (ef_max / ef - 1.0) / (ef_max / ef_best - 1.0), 0.0), pm)


# ----------------------------------------------------------------------------- competition data

@dataclass
class Competition:
    """What a competition supplies for the points; None means the cars' own results stand in.

    Read from a ``competition.toml`` (:func:`load_competition`; format in docs/energy.md and
    ``examples/competition.toml``); what it leaves out is the best of the cars scored together
    (:func:`score_field`), and a car scored alone stands in for its own field.

    Attributes
    ----------
    name : str, default "own field (defaults)"
        The competition's name.
    rules : {"fsae", "fsg"}, default "fsae"
        The points formulas.
    acceleration_s, skidpad_s, autocross_s : float, optional
        The field's fastest corrected times [s].
    endurance_s : float, optional
        The field's fastest corrected endurance total [s].
    endurance_laps : int, optional
        Laps of the fastest endurance team (Laps_Tmin).
    co2_min_kg : float, optional
        The field's lowest endurance CO2 [kg].
    co2_min_laps : int, optional
        Laps of that team (Laps_CO2min).
    ef_max : float, optional
        The field's best efficiency factor (default: max(own EF, 1)).
    fsg_ef_best : float, optional
        FSG: the field's smallest T^2 E [s^2 kWh].
    laps_points : list of float, optional
        Points for completing lap 1, 2, ... (default: 25 points shared evenly).
    penalties : dict
        ``acceleration_cones``, ``skidpad_cones``, ``autocross_cones``, ``autocross_off_course``: counts.
    tracks : dict
        Event -> the competition's track (a path or its SHA-1), for the ``track_not_competition`` warning.
    from_cars : tuple
        What :func:`field_competition` took from the cars scored (event names, ``"co2"``, ...).
    source : str, default "<defaults>"
        The file it was read from.
    """

    name: str = "own field (defaults)"
    rules: str = "fsae"
    acceleration_s: float | None = None  #: fastest corrected time
    skidpad_s: float | None = None
    autocross_s: float | None = None
    endurance_s: float | None = None  #: fastest endurance total (corrected)
    endurance_laps: int | None = None  #: laps of the fastest endurance team (Laps_Tmin)
    co2_min_kg: float | None = None  #: lowest CO2 of the field
    co2_min_laps: int | None = None  #: laps of that team (Laps_CO2min)
    ef_max: float | None = None  #: best efficiency factor of the field (default max(own EF, 1))
    fsg_ef_best: float | None = None  #: FSG: smallest T^2 E of the field [s^2 kWh]
    laps_points: list | None = None  #: points for completing lap 1, 2, ...
    penalties: dict = field(default_factory=dict)  #: e.g. {"acceleration_cones": 1}
    tracks: dict = field(default_factory=dict)  #: event -> the competition's track: a path or its SHA-1
    from_cars: tuple = ()  #: what :func:`field_competition` took from the cars scored (event names, "co2", ...)
    source: str = "<defaults>"


_FIELDS = {
    ("rules",): "rules", ("name",): "name",
    ("fastest", "acceleration_s"): "acceleration_s", ("fastest", "skidpad_s"): "skidpad_s",
    ("fastest", "autocross_s"): "autocross_s", ("fastest", "endurance_s"): "endurance_s",
    ("fastest", "endurance_laps"): "endurance_laps",
    ("efficiency", "co2_min_kg"): "co2_min_kg", ("efficiency", "co2_min_laps"): "co2_min_laps",
    ("efficiency", "ef_max"): "ef_max", ("efficiency", "fsg_ef_best"): "fsg_ef_best",
    ("endurance", "laps_points"): "laps_points",
}
_PENALTIES = ("acceleration_cones", "skidpad_cones", "autocross_cones", "autocross_off_course")


def load_competition(path) -> Competition:
    """Read a competition file (``competition.toml``; see ``examples/competition.toml``, docs/energy.md).

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file (at most 1 MiB): ``rules``, ``name``, ``[fastest]``, ``[efficiency]``,
        ``[endurance] laps_points``, ``[penalties]``, ``[tracks]``.

    Returns
    -------
    Competition
        The competition's data.

    Raises
    ------
    qsslap.InputError
        A bad file, an unknown section or key, or a bad value, naming the file and the key.
    """
    path = Path(path)
    doc = parse_toml(path, read_text_file(path, max_bytes=MAX_TOML_FILE_BYTES))  # bounded, a FIFO refused
    comp = Competition(source=str(path))
    seen = set()
    for keys, attr in _FIELDS.items():
        node = doc
        for k in keys:
            node = node.get(k) if isinstance(node, dict) else None
        if node is None:
            continue
        seen.add(".".join(keys))
        name = ".".join(keys)
        if attr in ("rules", "name"):
            if not isinstance(node, str):
                raise InputError(path, name, "must be a string")
        elif attr == "laps_points":
            if not isinstance(node, list) or not all(_num(x) and x >= 0 for x in node):
                raise InputError(path, name, "must be a list of numbers >= 0 (points for lap 1, 2, ...)")
            node = [float(x) for x in node]
        elif not (_num(node) and node > 0):
            raise InputError(path, name, f"must be a number > 0, got {node!r}")
        setattr(comp, attr, node)
    if comp.rules not in RULES:
        raise InputError(path, "rules", f"must be one of {', '.join(RULES)}, got {comp.rules!r}")
    pen = doc.get("penalties", {})
    if not isinstance(pen, dict):
        raise InputError(path, "penalties", "must be a table")
    for k, val in pen.items():
        if k not in _PENALTIES:
            raise InputError(path, f"penalties.{k}", f"unknown (expected one of {', '.join(_PENALTIES)})")
        if not (_num(val) and val >= 0 and int(val) == val):
            raise InputError(path, f"penalties.{k}", f"must be a whole number >= 0, got {val!r}")
        comp.penalties[k] = int(val)
        seen.add(f"penalties.{k}")
    trk = doc.get("tracks", {})
    if not isinstance(trk, dict):
        raise InputError(path, "tracks", "must be a table")
    for k, val in trk.items():
        if k not in ("acceleration", "skidpad", "autocross", "endurance"):
            raise InputError(path, f"tracks.{k}",
                             "unknown event (expected acceleration, skidpad, autocross, endurance)")
        if not isinstance(val, str) or not val:
            raise InputError(path, f"tracks.{k}", "must be a track file path or its SHA-1 (a string)")
        is_sha1 = len(val) == 40 and all(c in "0123456789abcdefABCDEF" for c in val)
        comp.tracks[k] = val.lower() if is_sha1 else str((path.parent / val).resolve())
        seen.add(f"tracks.{k}")
    known_sections = {"fastest", "efficiency", "endurance", "penalties", "tracks"}
    for sec, val in doc.items():
        if isinstance(val, dict):
            if sec not in known_sections:
                raise InputError(path, sec, "unknown section")
            for k in val:
                if f"{sec}.{k}" not in seen:
                    raise InputError(path, f"{sec}.{k}", "unknown key")
        elif sec not in ("rules", "name", "description"):
            raise InputError(path, sec, "unknown key")
    return comp


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


# ----------------------------------------------------------------------------- a car's points

def endurance_totals(ev) -> dict:
    """Totals of an endurance EventResult from its runs (first lap + (laps - 1) flying laps)."""
    from ..model.quantities import ADDITIVE_KPIS

    k = dict(ev.kpis)
    runs = ev.runs
    if "first_lap" in runs and "lap" in runs:
        n = int(k.get("laps", 1))
        first, lap = runs["first_lap"].kpis, runs["lap"].kpis
        for key in ADDITIVE_KPIS:
            if key in first and key in lap:
                k[key] = first[key] + (n - 1) * lap[key]
    return k


def field_competition(cars: list, comp: Competition | None = None, rules: str | None = None,
                      electric=None) -> Competition:
    """A competition with its missing field data taken from the cars scored together.

    Parameters
    ----------
    cars : list of dict
        `qsslap.run_all` results (event -> EventResult), one per car.
    comp : Competition, optional
        What is known of the field (default: nothing).
    rules : {None, "fsae", "fsg"}, optional
        The formulas (default: ``comp.rules``).
    electric : list of bool, optional
        Per car, whether it is electric (None: from its endurance energy).

    Returns
    -------
    Competition
        A copy of ``comp`` with the fastest times, the lowest CO2 and the best EF of these cars
        where it had none; ``from_cars`` names what was taken.
    """
    from dataclasses import replace

    comp = replace(comp or Competition())
    rules = rules or comp.rules
    origin = {}
    for event in ("acceleration", "skidpad", "autocross"):
        times = [float(c[event].kpis["time_s"]) for c in cars if event in c]
        if getattr(comp, f"{event}_s") is None and times:
            setattr(comp, f"{event}_s", min(times))
            origin[event] = "cars"
    end = [endurance_totals(c["endurance"]) for c in cars if "endurance" in c]
    if end:
        if comp.endurance_s is None:
            best = min(end, key=lambda k: k["time_s"])
            comp.endurance_s, origin["endurance"] = float(best["time_s"]), "cars"
            comp.endurance_laps = comp.endurance_laps or int(best.get("laps", 1))
        if comp.co2_min_kg is None:
            best = min(end, key=lambda k: k["co2_kg"])
            comp.co2_min_kg, origin["co2"] = float(best["co2_kg"]), "cars"
            comp.co2_min_laps = comp.co2_min_laps or int(best.get("laps", 1))
        if comp.ef_max is None and rules == "fsae":
            efs = [score_car(c, comp, rules, None if e is None else bool(e))["efficiency"]["ef"]
                   for c, e in zip(cars, electric or [None] * len(cars)) if "endurance" in c]
            comp.ef_max, origin["ef_max"] = max(efs), "cars"
        if comp.fsg_ef_best is None and rules == "fsg":
            efs = [score_car(c, comp, rules)["efficiency"]["ef"] for c in cars if "endurance" in c]
            comp.fsg_ef_best, origin["ef_best"] = min(efs), "cars"
    if origin:
        comp.name = f"{comp.name}; from the cars given: {', '.join(origin)}"
        comp.from_cars = tuple(comp.from_cars) + tuple(origin)
    return comp


def score_field(cars: list, comp: Competition | None = None, rules: str | None = None, electric=None) -> list:
    """Points of every car, scored as one field: what ``comp`` leaves out comes from these cars.

    Parameters
    ----------
    cars : list of dict
        `qsslap.run_all` results (event -> EventResult), one per car.
    comp : Competition, optional
        The competition's data (default: the cars' own field, :func:`field_competition`).
    rules : {None, "fsae", "fsg"}, optional
        The formulas (default: ``comp.rules``).
    electric : list of bool, optional
        Per car, whether it is electric (None: from its endurance energy).

    Returns
    -------
    list of dict
        One :func:`score_car` dict per car.
    """
    full = field_competition(cars, comp, rules, electric)
    electric = electric or [None] * len(cars)
    return [score_car(c, full, rules, None if e is None else bool(e)) for c, e in zip(cars, electric)]


def score_vehicles(vehicles: list, comp: Competition | None = None, rules: str | None = None, *, tracks=None,
                   starts=None, ds=None) -> list:
    """Run the four events for every car and score them as one field (:func:`score_field`).

    Parameters
    ----------
    vehicles : list of qsslap.Vehicle
        The cars.
    comp : Competition, optional
        The competition's data (default: the cars' own field).
    rules : {None, "fsae", "fsg"}, optional
        The formulas (default: ``comp.rules``).
    tracks : dict, optional
        Event -> track (a path or a Track), instead of the bundled track.
    starts : dict, optional
        Event -> ``"standing"`` or ``"rolling"``.
    ds : float, optional
        Mesh spacing [m].

    Returns
    -------
    list of dict
        One :func:`score_car` dict per car.
    """
    from ..simulation.events import EVENTS, run_event

    tracks, starts = tracks or {}, starts or {}
    results = [{e: run_event(e, car, tracks.get(e), ds=ds, start=starts.get(e)) for e in EVENTS} for car in vehicles]
    return score_field(results, comp or Competition(), rules, [bool(car["engine.electric"]) for car in vehicles])


def battery_laps(ev) -> int | None:
    """Laps of an endurance EventResult the battery covers, or None where it covers them all
    (or no capacity is given): the first lap, then flying laps, while the energy lasts."""
    from .warnings import over_capacity

    k = ev.kpis
    pct = over_capacity(k)
    if pct is None:
        return None
    laps = int(k.get("laps", 1))
    capacity = float(k["battery_energy_J"]) * 100.0 / float(pct)
    runs = ev.runs
    if "first_lap" in runs and "lap" in runs:
        first = float(runs["first_lap"].kpis["battery_energy_J"])
        lap = float(runs["lap"].kpis["battery_energy_J"])
        if first > capacity:
            return 0
        return min(laps - 1, 1 + int((capacity - first) // lap)) if lap > 0 else laps - 1
    return min(laps - 1, int(laps * 100.0 / float(pct)))


def _is_electric(ek):
    return float(ek.get("battery_out_energy_J", 0.0)) > 0.0 and float(ek.get("tank_energy_J", 0.0)) == 0.0


def score_car(events: dict, comp: Competition | None = None, rules: str | None = None,
              electric: bool | None = None) -> dict:
    """Points of one car from its event results.

    An electric car whose endurance needs more than its battery holds (``battery_used_pct`` > 100)
    does not finish: time points 0, laps points for the laps the battery covers, efficiency 0,
    each with a ``reason``.

    Parameters
    ----------
    events : dict
        Event name -> EventResult (`qsslap.run_all`); events left out are not scored.
    comp : Competition, optional
        The field's data; what it leaves out is the car's own result (it scores the maximum).
    rules : {None, "fsae", "fsg"}, optional
        The formulas (default: ``comp.rules``).
    electric : bool, optional
        Picks the EV EF_min (None: from the endurance energy: a battery and no tank). The CO2 is
        the endurance's ``co2_kg`` (electric: battery kWh x 0.65 kg/kWh, FSAE D.13).

    Returns
    -------
    dict
        Per event ``{"time_s", "fastest_s", "fastest_from", "points", "max_points", ...}``
        (``fastest_from``: ``"competition"``, ``"cars"`` or ``"own"``; endurance also
        ``time_points``, ``laps_points``, ``laps``), ``"efficiency"`` (``ef``, ``co2_kg``,
        ``eligible``, ``points``, ...), ``"total"`` (the points), ``"rules"`` and ``"competition"``.

    Raises
    ------
    qsslap.ArgumentError
        Unknown ``rules``.
    """
    comp = comp or Competition()
    rules = rules or comp.rules
    _check_rules(rules)
    pen = comp.penalties
    out = {}

    def fastest(attr, own):
        val = getattr(comp, attr)
        if val is None:
            return own, "own"
        return float(val), "cars" if attr[:-2] in comp.from_cars else "competition"

    for event, func, kw in (("acceleration", acceleration_score, {"cones": pen.get("acceleration_cones", 0)}),
                            ("skidpad", skidpad_score, {"cones": pen.get("skidpad_cones", 0)}),
                            ("autocross", autocross_score, {"cones": pen.get("autocross_cones", 0),
                                                            "off_course": pen.get("autocross_off_course", 0)})):
        if event not in events:
            continue
        t = float(events[event].kpis["time_s"])
        tmin, src = fastest(f"{event}_s", t)
        out[event] = {"time_s": t, "fastest_s": tmin, "fastest_from": src,
                      "points": func(t, tmin, rules, **kw), "max_points": MAX_POINTS[rules][event]}
    if "endurance" in events:
        ek = endurance_totals(events["endurance"])
        t, laps = float(ek["time_s"]), int(ek.get("laps", 1))
        lap_len = float(ek["distance_m"]) / laps
        tmin, src = fastest("endurance_s", t)
        laps_tmin = comp.endurance_laps or laps
        table = comp.laps_points or default_laps_points(laps)
        time_pts = endurance_time_score(t, tmin, rules)
        covered = battery_laps(events["endurance"])
        lap_pts = laps_score(laps if covered is None else covered, table) if rules == "fsae" else 0.0
        out["endurance"] = {"time_s": t, "fastest_s": tmin, "fastest_from": src, "laps": laps,
                            "time_points": time_pts, "laps_points": lap_pts, "points": time_pts + lap_pts,
                            "max_points": MAX_POINTS[rules]["endurance"]}
        if electric is None:
            electric = _is_electric(ek)
        if covered is not None:
            pct = float(ek["battery_used_pct"])
            out["endurance"].update(
                time_points=0.0, points=lap_pts, finished=False, laps_completed=covered,
                reason=f"did not finish: needs {pct:.0f} % of the battery; time points 0, laps points for the "
                       f"{covered} of {laps} laps the battery covers")
        co2 = float(ek["co2_kg"])
        co2_min = comp.co2_min_kg if comp.co2_min_kg is not None else co2
        laps_co2 = comp.co2_min_laps or laps
        eligible = (t / laps) <= 1.45 * (tmin / laps_tmin)
        eff = {"co2_kg": co2, "co2_min_kg": co2_min, "eligible": eligible,
               "max_points": MAX_POINTS[rules]["efficiency"]}
        if rules == "fsae":
            ef = efficiency_factor(t, laps, co2, tmin, laps_tmin, co2_min, laps_co2)
            efm = ef_min(tmin, laps_tmin, co2_min, laps_co2, lap_len, electric)
            ef_max = comp.ef_max if comp.ef_max is not None else max(ef, 1.0)
            eff.update(ef=ef, ef_min=efm, ef_max=ef_max, points=efficiency_score(ef, efm, ef_max, eligible, rules))
        else:
            e_kwh = (float(ek.get("battery_energy_J", 0.0)) or float(ek.get("tank_energy_J", 0.0))) / J_PER_KWH
            ef = fsg_efficiency_factor(t, e_kwh)
            best = comp.fsg_ef_best if comp.fsg_ef_best is not None else ef
            eff.update(ef=ef, ef_best=best, points=fsg_efficiency_score(ef, best) if eligible else 0.0)
        if covered is not None:
            eff.update(points=0.0, eligible=False, reason="did not finish endurance (battery over capacity)")
        out["efficiency"] = eff
    out["total"] = float(sum(v["points"] for v in out.values() if isinstance(v, dict)))
    out["rules"] = rules
    out["competition"] = comp.name
    return out
