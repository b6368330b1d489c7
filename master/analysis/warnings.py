"""Warnings where a number stops meaning what it seems: pure functions over results, and the rules, once.

The rules (:func:`over_capacity`, :func:`at_points_cap`, :func:`typical_problem`) are what every consumer calls:
the command line, compare, the report, the app, the points and the sweeps.  Each ``*_caveats`` function returns a
list of :class:`Caveat` records (``code``, ``message``, ``subject``);
the command line prints them under ``warnings:``, its JSON output holds them as a ``warnings`` list,
sweeps write their codes in a ``warnings`` column and the report has a warnings section.

=======================  ===================================================================
code                     meaning
=======================  ===================================================================
``points_at_cap``        the car's time is at or below the competition's fastest: the event
                         scores its maximum and the points no longer change with the car
``own_field``            no competition data for an event: scored against the cars given
                         (a car scored alone scores the maximum)
``track_not_competition`` a competition file is given but the event ran on the bundled track
                         (no ``[tracks]`` entry) or on another track than the ``[tracks]`` one
``battery_over_capacity`` an electric car's endurance needs more than its battery holds: it does
                         not finish (time score 0, laps score for the laps covered, efficiency 0)
``outside_validated``    a vehicle parameter lies outside the schema's validated (typical) range
=======================  ===================================================================
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path

from qsslap_vehicle.schema import BY_NAME, KEYS, OVERRIDE_KEYS, check_typical

#: keys that mean nothing for an electric car / a combustion car (not checked against their ranges)
_IC_ONLY = ("engine.thermal_efficiency", "engine.fuel_energy_density_Jpkg", "engine.fuel_density_kgpl",
            "engine.fuel_co2_kgpl")
_EV_ONLY = ("engine.motor_efficiency", "battery.energy_kWh", "regen.efficiency", "regen.power_limit_W")


@dataclass(frozen=True)
class Caveat:
    """One warning: a stable ``code``, a one-line ``message`` and its ``subject`` (event, key, car)."""

    code: str
    message: str
    subject: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


# ----------------------------------------------------------------------------- the rules

def typical_problem(vehicle, key: str, value) -> str | None:
    """The rule ``outside_validated``: why ``value`` of parameter ``key`` lies outside the schema's validated
    (typical) range (``schema.check_typical``), or None: in range, no range, or a key that means nothing for this
    kind of car (an engine's efficiency on an electric car, a battery on a combustion one)."""
    electric = bool(vehicle.values.get("engine.electric", 0.0))
    spec = BY_NAME.get(key)
    if spec is None or spec.typical is None or key in (_IC_ONLY if electric else _EV_ONLY):
        return None
    return check_typical(key, float(value))


def outside_validated(vehicle) -> dict:
    """Parameter -> the problem of its first value outside the validated range (:func:`typical_problem`), in the
    schema's order."""
    out = {}
    for spec in KEYS + OVERRIDE_KEYS:
        if spec.key not in vehicle.values:
            continue
        val = vehicle.values[spec.key]
        for v in (list(val) if isinstance(val, (list, tuple)) else [val]):
            problem = typical_problem(vehicle, spec.key, v)
            if problem:
                out[spec.key] = problem
                break
    return out


def over_capacity(kpis: dict) -> float | None:
    """The rule ``battery_over_capacity``: the share [%] of the battery an electric car's run needs
    (``battery_used_pct``) where it is more than the battery holds (> 100), else None."""
    pct = kpis.get("battery_used_pct")
    if isinstance(pct, bool) or not isinstance(pct, (int, float)) or not pct > 100.0:
        return None
    return pct


def at_points_cap(event_score: dict) -> bool:
    """The rule ``points_at_cap``: an event's score (of ``points.score_car``) whose time is at or below the
    competition's fastest, so its time points sit at their maximum (a car that did not finish is not at the cap)."""
    return bool(event_score.get("finished", True) and event_score.get("fastest_from") == "competition"
                and event_score["time_s"] <= event_score["fastest_s"])


# ----------------------------------------------------------------------------- the warnings

def vehicle_caveats(vehicle) -> list[Caveat]:
    """Parameters of ``vehicle`` outside the schema's validated ranges (:func:`outside_validated`)."""
    return [Caveat("outside_validated", f"{key}: {problem} (results are extrapolated)", key)
            for key, problem in outside_validated(vehicle).items()]


def battery_caveats(kpis: dict, event: str = "endurance") -> list[Caveat]:
    """An event that uses more than the battery holds (:func:`over_capacity`)."""
    pct = over_capacity(kpis)
    if pct is None:
        return []
    return [Caveat("battery_over_capacity",
                   f"{event}: uses {pct:.0f} % of the battery: the car does not finish (no time or efficiency "
                   "points; laps points only for the laps the battery covers)", event)]


def points_caveats(score: dict) -> list[Caveat]:
    """Points that stopped meaning what they seem, from one ``points.score_car`` dict."""
    out = []
    own = []
    for event in ("acceleration", "skidpad", "autocross", "endurance"):
        s = score.get(event)
        if not s:
            continue
        if s.get("finished") is False:
            continue
        if at_points_cap(s):
            out.append(Caveat("points_at_cap",
                              f"{event}: {s['time_s']:.4g} s beats the competition's fastest {s['fastest_s']:.4g} s: "
                              f"maximum points, no longer sensitive to the car", event))
        elif s.get("fastest_from") in ("own", "cars"):
            own.append(event)
    if own:
        out.append(Caveat("own_field", f"no competition data for {', '.join(own)}: scored against the cars given "
                                       "(a car alone scores the maximum); give competition data for a real field",
                          ", ".join(own)))
    for event in ("endurance", "efficiency"):
        reason = (score.get(event) or {}).get("reason")
        if reason and not any(c.code == "battery_over_capacity" for c in out):
            out.append(Caveat("battery_over_capacity", f"{event}: {reason}", event))
    return out


def sha1_of(path) -> str | None:
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def track_caveats(comp, tracks_used: dict) -> list[Caveat]:
    """Events run on a track that is not the competition's.

    ``comp``: a ``points.Competition`` (``None`` or one without a file: no warning);
    ``tracks_used``: event -> the track file run (``None``: the bundled one).
    """
    if comp is None or comp.source == "<defaults>":
        return []
    from ..simulation.events import DEFAULT_TRACKS

    out, bundled = [], []
    given = getattr(comp, "tracks", {}) or {}
    for event, used in tracks_used.items():
        used_path = Path(used) if used is not None else DEFAULT_TRACKS[event]
        want = given.get(event)
        if want is None:
            if used is None:
                bundled.append(event)
            continue
        if len(want) == 40 and all(c in "0123456789abcdef" for c in want.lower()):
            ok = sha1_of(used_path) == want.lower()
        else:
            ok = Path(want).resolve() == used_path.resolve() or sha1_of(want) == sha1_of(used_path)
        if not ok:
            out.append(Caveat("track_not_competition",
                              f"{event}: run on {used_path.name}, not the competition's track ({want})", event))
    if bundled:
        out.insert(0, Caveat("track_not_competition",
                             f"{', '.join(bundled)}: run on qsslap's bundled tracks, not the competition's "
                             "(no [tracks] "
                             "entry in the competition file): times and points not comparable with its field",
                             ", ".join(bundled)))
    return out


def car_caveats(vehicle, events: dict, score: dict | None = None, comp=None, tracks_used=None) -> list[Caveat]:
    """All warnings of one car: vehicle ranges, battery, points, tracks (``events``: event -> EventResult)."""
    out = vehicle_caveats(vehicle)
    end = events.get("endurance")
    reason = ((score or {}).get("endurance") or {}).get("reason")
    if end is not None:
        out += [Caveat(c.code, f"endurance: {reason}" if reason else c.message, c.subject)
                for c in battery_caveats(end.kpis)]
    if score is not None:
        out += [c for c in points_caveats(score) if c.code != "battery_over_capacity" or
                not any(o.code == c.code for o in out)]
    if tracks_used is not None:
        out += track_caveats(comp, tracks_used)
    return out


def as_dicts(caveats) -> list[dict]:
    return [c.to_dict() for c in caveats]


def codes(caveats) -> str:
    """The distinct codes, ``;``-separated (a sweep row's ``warnings`` cell; empty: none)."""
    seen = []
    for c in caveats:
        if c.code not in seen:
            seen.append(c.code)
    return ";".join(seen)


def format_block(caveats, label: str = "") -> str:
    """``warnings:`` and one line per warning (empty text for none)."""
    if not caveats:
        return ""
    head = f"warnings ({label}):" if label else "warnings:"
    return "\n".join([head, *(f"  - {c.message}" for c in caveats)])


__all__ = ["Caveat", "as_dicts", "at_points_cap", "battery_caveats", "car_caveats", "codes", "format_block",
           "outside_validated", "over_capacity", "points_caveats", "track_caveats", "typical_problem",
           "vehicle_caveats"]
