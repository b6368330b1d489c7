"""Side-by-side comparison of any number of cars: the seed paper's Tables 2, 3 and 5-8.

:func:`compare` computes everything (SI, unit-suffixed keys); :func:`format_tables` prints it
in display units (km/h, g, kN ...), one column per car.  Sections:

* ``vehicle``: Table 5's vehicle KPIs (OptimumLap's explicit-Euler definitions and the exact
  values beside them);
* ``shift``: Table 2's up-shift speeds (crossover; OptimumLap-stored where the file has them);
* ``top_speed``: Table 3's top speed with the resistive forces switched on one by one;
* one section per event: Tables 6-8's event KPIs.
"""

from __future__ import annotations

import math
from pathlib import Path

from qsslap_vehicle.errors import ArgumentError

from ..model import vehicle_kpis as vk
from ..model.quantities import PAPER, display_unit, factor, label
from ..simulation.events import DEFAULT_TRACKS, EVENTS, run_event

#: the vehicle-KPI rows (Table 5); labels, units and factors: the registry's, in the paper's words
VEHICLE_KEYS = ("top_speed_mps", "top_speed_rev_limit_mps", "traction_limit_force_N", "traction_limit_speed_mps",
                "time_0_100kph_euler_s", "time_0_100kph_exact_s", "time_0_100m_euler_s", "time_0_100m_exact_s",
                "braking_distance_100_0kph_euler_m", "braking_distance_100_0kph_exact_m",
                # (the Euler braking time is left out: its last step, ds / v at a speed just above 0, is an artefact)
                "braking_time_100_0kph_exact_s", "downforce_100kph_N", "drag_100kph_N", "drag_rolling_100kph_N")

#: Table 3's rows: the top speed with the resistive forces switched on one by one (``top_speed_<key>_mps``)
TOP_SPEED_KEYS = ("none", "rolling", "aero", "rolling_aero_no_downforce", "rolling_aero")

#: the event rows (Tables 6-8); ``gear_engaged``: skid pad only
EVENT_KEYS = ("lap_time_s", "time_s", "time_accelerating_pct", "time_braking_pct", "time_constant_speed_pct",
              "v_min_mps", "v_avg_mps", "v_mean_nodes_mps", "v_max_mps", "fuel_kg", "energy_J", "gear_shifts",
              "ay_max_mps2", "ax_max_mps2", "ax_min_mps2",  # ax_min signed, as everywhere
              "gear_engaged")


def _rows(keys):
    return tuple((k, label(k, PAPER), display_unit(k), factor(k)) for k in keys)


#: (key, label, display unit, factor) of the vehicle-KPI rows and of the event rows
VEHICLE_ROWS = _rows(VEHICLE_KEYS)
EVENT_ROWS = _rows(EVENT_KEYS)
#: (key, label) of Table 3's rows
TOP_SPEED_ROWS = tuple((k, label(f"top_speed_{k}_mps", PAPER)) for k in TOP_SPEED_KEYS)
#: the display unit and factor of the shift speeds (Table 2) and of the top speeds (Table 3)
SHIFT_UNIT, SHIFT_FACTOR = display_unit("shift_speeds_crossover_mps"), factor("shift_speeds_crossover_mps")
SPEED_UNIT, SPEED_FACTOR = display_unit("top_speed_mps"), factor("top_speed_mps")


def default_events(tracks=None) -> tuple[str, ...]:
    """The events that have a track: a bundled one, or one given.

    Parameters
    ----------
    tracks : dict, optional
        Event -> track given.

    Returns
    -------
    tuple of str
        Event names, in the order acceleration, skidpad, autocross, endurance.
    """
    tracks = tracks or {}
    return tuple(e for e in EVENTS if e in tracks or DEFAULT_TRACKS[e].exists())


def vehicle_section(vehicle) -> dict:
    """Tables 2, 3 and 5 of one car, SI.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The car.

    Returns
    -------
    dict
        ``vehicle_kpis`` (the keys of :data:`VEHICLE_ROWS`: top speeds [m/s], traction limit [N]
        and its speed, 0-100 km/h and 0-100 m times [s], 100-0 km/h braking distance [m] and time,
        forces at 100 km/h [N]; OptimumLap's Euler definitions beside the exact values),
        ``shift_speeds_mps`` (``crossover`` and ``stored`` up-shift speeds [m/s]) and
        ``top_speeds_mps`` (the top speed [m/s] with the resistive forces on one by one, keys of
        :data:`TOP_SPEED_ROWS`).
    """
    k = vk.vehicle_kpis(vehicle)
    return {
        "vehicle_kpis": {key: k[key] for key, *_ in VEHICLE_ROWS},
        "shift_speeds_mps": {"crossover": k["shift_speeds_crossover_mps"], "stored": k["shift_speeds_stored_mps"]},
        "top_speeds_mps": {key: k[f"top_speed_{key}_mps"] for key, _ in TOP_SPEED_ROWS},
    }


def event_section(vehicle, events, tracks=None, starts=None, *, compat=None, ds=None, results=None) -> dict:
    """Tables 6-8 of one car: each event's KPIs of :data:`EVENT_ROWS`, SI.

    Parameters
    ----------
    vehicle : qsslap.Vehicle
        The car.
    events : sequence of str
        Event names.
    tracks : dict, optional
        Event -> Track or track file (default: the bundled track).
    starts : dict, optional
        Event -> ``"standing"`` or ``"rolling"``.
    compat : {None, "optimumlap"}, optional
        OptimumLap 1.0.5's numerics.
    ds : float or dict, optional
        Mesh spacing [m]: one value, or event -> value.
    results : dict, optional
        Collects each event's main run: event -> list of qsslap.Result (appended to).

    Returns
    -------
    dict
        Event -> KPI name -> value (SI; with ``battery_used_pct`` [%] where the car has a battery).
    """
    tracks, starts = tracks or {}, starts or {}
    out = {}
    for e in events:
        ds_e = ds.get(e) if isinstance(ds, dict) else ds
        r = run_event(e, vehicle, tracks.get(e), ds=ds_e, compat=compat, start=starts.get(e))
        out[e] = {key: r.kpis[key] for key in EVENT_KEYS if key in r.kpis}
        if "battery_used_pct" in r.kpis:  # for the warnings (a battery over capacity)
            out[e]["battery_used_pct"] = r.kpis["battery_used_pct"]
        if results is not None:
            results.setdefault(e, []).append(r.result)
    return out


def compare(vehicles, events=None, tracks=None, starts=None, *, compat=None, ds=None, results=None) -> dict:
    """The paper's tables for any number of cars, side by side: everything they show, SI.

    Parameters
    ----------
    vehicles : list of qsslap.Vehicle
        The cars (at least one).
    events : sequence of str, optional
        Event names (default: those with a track, :func:`default_events`).
    tracks : dict, optional
        Event -> Track or track file, instead of the bundled track.
    starts : dict, optional
        Event -> ``"standing"`` or ``"rolling"``.
    compat : {None, "optimumlap"}, optional
        OptimumLap 1.0.5's numerics.
    ds : float or dict, optional
        Mesh spacing [m]: one value, or event -> value.
    results : dict, optional
        Collects the runs: event -> list of qsslap.Result, one per car (appended to).

    Returns
    -------
    dict
        ``events`` (the names), ``compat``, ``vehicles`` (per car: ``name``, ``source``, the
        :func:`vehicle_section` entries and ``events``: the :func:`event_section`) and ``warnings``
        (`qsslap.analysis.warnings` records, each with the ``vehicle`` file it concerns).

    Raises
    ------
    qsslap.ArgumentError
        An unknown event (``events``, ``tracks``, ``starts``) or no vehicle.

    Examples
    --------
    >>> import qsslap
    >>> from qsslap.analysis.compare import compare, format_tables
    >>> cars = [qsslap.load_vehicle(f"vehicles/{n}.toml") for n in ("rs8", "rs9")]
    >>> print(format_tables(compare(cars, events=["skidpad"])))
    """
    tracks = dict(tracks or {})
    for argument, given in (("tracks", tracks), ("starts", starts or {})):
        for e in given:
            if e not in EVENTS:
                raise ArgumentError(argument, f"{e}: unknown event (expected one of {', '.join(EVENTS)})")
    events = default_events(tracks) if events is None else tuple(events)
    for e in events:
        if e not in EVENTS:
            raise ArgumentError("events", f"{e}: unknown event (expected one of {', '.join(EVENTS)})")
    if not vehicles:
        raise ArgumentError("vehicles", "give at least one vehicle")
    from .warnings import battery_caveats, vehicle_caveats

    cars, warnings = [], []
    for v in vehicles:
        row = {"name": v.name, "source": str(v.source)}
        row.update(vehicle_section(v))
        row["events"] = event_section(v, events, tracks, starts, compat=compat, ds=ds, results=results)
        cars.append(row)
        found = vehicle_caveats(v)
        if "endurance" in row["events"]:
            found += battery_caveats(row["events"]["endurance"])
        warnings += [{**c.to_dict(), "vehicle": str(v.source)} for c in found]
    return {"events": list(events), "compat": compat, "vehicles": cars, "warnings": warnings}


# ----------------------------------------------------------------------------- printing

def _fmt(x, factor=1.0):
    if x is None:
        return "-"
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x)
    x = float(x) * factor
    if not math.isfinite(x):
        return "n/a" if math.isnan(x) else "never"
    return f"{x:.2f}" if abs(x) >= 100 else f"{x:.3f}"


def _column_names(cars):
    """The cars' column headers: their labels where given, else :func:`~.labels.unique` names."""
    if all(c.get("label") for c in cars):
        return [c["label"] for c in cars]
    from .labels import unique

    return unique([c["name"] for c in cars], [Path(c["source"]) for c in cars])


def _table(title, rows, names):
    """rows: (label, unit, [cell text per car])."""
    labels = [f"{lab} [{unit}]" if unit else lab for lab, unit, _ in rows]
    w0 = max([len(title)] + [len(x) for x in labels])
    widths = [max(10, len(n), *(len(r[2][i]) for r in rows)) for i, n in enumerate(names)]
    out = [f"{title:<{w0}}  " + "  ".join(f"{n:>{w}}" for n, w in zip(names, widths))]
    out.append("-" * len(out[0]))
    for lab, (_, _, cells) in zip(labels, rows):
        out.append(f"{lab:<{w0}}  " + "  ".join(f"{c:>{w}}" for c, w in zip(cells, widths)))
    return "\n".join(out)


def table_rows(data) -> dict:
    """The tables' rows as :func:`format_tables` prints them, in display units.

    Parameters
    ----------
    data : dict
        What :func:`compare` returns.

    Returns
    -------
    dict
        Section title -> list of ``(label, display unit, [cell text per car])``.
    """
    cars = data["vehicles"]
    sections = {}
    sections["Vehicle KPIs (Table 5)"] = [
        (lab, unit, [_fmt(c["vehicle_kpis"][key], f) for c in cars]) for key, lab, unit, f in VEHICLE_ROWS]
    n_shift = max(len(c["shift_speeds_mps"]["crossover"]) for c in cars)
    rows = []
    for i in range(n_shift):
        for kind in ("crossover", "stored"):
            vals = [c["shift_speeds_mps"][kind] for c in cars]
            if kind == "stored" and all(v is None for v in vals):
                continue
            rows.append((f"gear {i + 1}-{i + 2} ({kind})", SHIFT_UNIT,
                         [_fmt(v[i] if v is not None and i < len(v) else None, SHIFT_FACTOR) for v in vals]))
    sections["Shift speeds (Table 2)"] = rows
    sections["Top speed by resistive force (Table 3)"] = [
        (lab, SPEED_UNIT, [_fmt(c["top_speeds_mps"][key], SPEED_FACTOR) for c in cars]) for key, lab in TOP_SPEED_ROWS]
    for e in data["events"]:
        rows = []
        for key, lab, unit, f in EVENT_ROWS:
            if not any(key in c["events"][e] for c in cars):
                continue
            rows.append((lab, unit, [_fmt(c["events"][e].get(key), f) for c in cars]))
        sections[f"Event: {e}"] = rows
    return sections


def format_tables(data) -> str:
    """The tables as text, one column per car, in display units (km/h, g, kJ, ...).

    Parameters
    ----------
    data : dict
        What :func:`compare` returns (a car's ``label`` entry, where every car has one, heads its
        column; else the cars' names, made unique).

    Returns
    -------
    str
        The tables, one per section, separated by blank lines.
    """
    names = _column_names(data["vehicles"])
    return "\n\n".join(_table(title, rows, names) for title, rows in table_rows(data).items())
