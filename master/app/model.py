"""The app's logic, free of any web framework (tested without a browser).

A :class:`Session` holds the cars loaded, a baseline and a working copy, the track of each event and
an optional competition.  :meth:`Session.edit` applies an edit of the working copy: on bad input it
returns the field's one-line message (``mass_kg: must be > 0, got -5``) and keeps the working copy and
the last good results; otherwise it re-runs the four events.  :func:`comparison` is what the page
shows (event times and deltas, points, warnings, overlays), :func:`vehicle_toml` the working copy as
a TOML vehicle file (the comments of the file it came from kept), :func:`report_html` the report of
the current comparison.
"""

from __future__ import annotations

import html
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import InputError
from qsslap_vehicle.schema import BY_NAME, CHOICES, KEYS, LOAD_TRANSFER_REQUIRED, OVERRIDE_KEYS
from qsslap_vehicle.vehicle import load_vehicle

from ..analysis.warnings import car_caveats, outside_validated
from ..io.bundled import bundled_dir
from ..model.quantities import axis_label, factor
from ..model.track import Track
from ..present.display import number
from ..simulation.events import EVENTS, run_event

#: points per overlay curve sent to the page (a curve is thinned to about this many)
CURVE_POINTS = 600
#: most entries of an array parameter edited from the page (gear ratios, the torque table: tens)
MAX_TABLE_ENTRIES = 256
#: the channels the page's charts plot (their axis labels: the registry's, sent with the data)
CHART_CHANNELS = ("s_m", "v_mps", "ay_mps2", "ax_mps2", "engine_speed_radps", "torque_Nm", "power_W")

def bundled_vehicle_files() -> list[Path]:
    """The vehicle files shipped with qsslap (the repository's ``vehicles/`` or the installed copy:
    :func:`qsslap.io.bundled.bundled_dir`)."""
    root = bundled_dir("vehicles")
    files_ = [p for p in root.iterdir() if p.suffix.lower() in (".toml", ".olveh")]
    return sorted(files_, key=lambda p: (p.name != "rs8.toml", p.name))  # the RS8 of the paper first


# ----------------------------------------------------------------------------- the editor's fields

def editor_fields() -> list[dict]:
    """One entry per canonical key (from the schema): key, section, unit, kind, bounds, description."""
    out = []
    for k in KEYS + OVERRIDE_KEYS:
        if k.key == "engine.electric":
            kind = "choice"
        else:
            kind = k.kind
        lo = "" if k.low is None else (f"> {k.low:g}" if k.strict else f">= {k.low:g}")
        hi = "" if k.high is None else f"<= {k.high:g}"
        out.append(dict(key=k.key, section=k.key.split(".")[0] if "." in k.key else "", unit=k.unit, kind=kind,
                        low=k.low, high=k.high, strict=k.strict, bounds=" and ".join(x for x in (lo, hi) if x),
                        typical=list(k.typical) if k.typical else None, description=k.description,
                        override=k in OVERRIDE_KEYS))
    return out


def base_key(field_name: str | None) -> str | None:
    """``engine.speed_rpm[3]`` -> ``engine.speed_rpm`` (where the message goes on the page)."""
    if field_name is None:
        return None
    return field_name.split("[", 1)[0]


def parse_value(key: str, value):
    """A value from the page: a number (text or float), or for an array key a list of them.

    Raises :class:`InputError` (field ``key`` or ``key[i]``) for what is not a number.
    """
    spec = BY_NAME.get(key) if isinstance(key, str) else None
    if spec is None:
        plain = isinstance(key, str) and key and key.isprintable() and len(key) <= 60
        raise InputError("editor", key if plain else _shown(key), "unknown parameter")
    if spec.kind == "array":
        if isinstance(value, str):
            value = [x for x in re.split(r"[,\s;]+", value.strip().strip("[]")) if x]
        if not isinstance(value, (list, tuple)):
            raise InputError("editor", key, f"must be a list of numbers, got {_shown(value)}")
        if len(value) > MAX_TABLE_ENTRIES:
            raise InputError("editor", key, f"has {len(value)} entries, more than {MAX_TABLE_ENTRIES}")
        return tuple(_one_number(f"{key}[{i + 1}]", x) for i, x in enumerate(value))
    return _one_number(key, value)


def _one_number(name, x):
    if isinstance(x, bool) or not isinstance(x, (int, float, str)):
        raise InputError("editor", name, f"must be a number, got {_shown(x)}")
    if isinstance(x, (int, float)):
        return float(x)
    text = x.strip()
    if len(text) > 64:
        raise InputError("editor", name, f"must be a number, got {_shown(text)}")
    try:
        return float(text)
    except ValueError:
        raise InputError("editor", name, f"must be a number, got {_shown(text)}") from None


def _shown(value, limit: int = 60) -> str:
    """``value`` for a message: its repr, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 4] + "...'"


def message(exc: InputError) -> str:
    """The field's one-line message: ``mass_kg: must be > 0, got -5``."""
    return f"{exc.field}: {exc.problem}" if exc.field else str(exc.problem)


# ----------------------------------------------------------------------------- running

@dataclass
class Run:
    """One car's four events (EventResult per event) and its warnings."""

    vehicle: object
    events: dict
    score: dict | None = None
    warnings: list = field(default_factory=list)


def run_car(vehicle, tracks: dict, competition=None) -> Run:
    """The four events of ``vehicle`` on ``tracks`` (event -> Track, missing: bundled), as the CLI runs them."""
    from ..analysis.points import score_car

    events = {e: run_event(e, vehicle, tracks.get(e)) for e in EVENTS}
    electric = bool(vehicle["engine.electric"])
    score = score_car(events, competition, electric=electric) if competition is not None else None
    used = {e: (tracks[e].source if isinstance(tracks.get(e), Track) else tracks.get(e)) for e in EVENTS}
    warnings = car_caveats(vehicle, events, score, competition, used)
    return Run(vehicle, events, score, warnings)


class Session:
    """The app's state for one browser tab: cars, baseline, working copy, tracks, last good results."""

    def __init__(self, cars: dict, baseline: str | None = None, tracks: dict | None = None, competition=None,
                 texts: dict | None = None):
        if not cars:
            raise InputError("app", "vehicles", "no vehicle loaded")
        self.cars = dict(cars)  #: label -> Vehicle
        self.texts = dict(texts or {})  #: label -> the TOML text the car came from (comments kept on save)
        self.tracks = dict(tracks or {})  #: event -> Track (missing: bundled)
        self.competition = competition
        self.version = 0  #: counts the edits applied; a run for an older version is discarded
        self.set_baseline(baseline or next(iter(self.cars)))

    # -- cars

    def add_car(self, label: str, vehicle, text: str | None = None) -> str:
        while label in self.cars:
            label += "'"
        self.cars[label] = vehicle
        if text is not None:
            self.texts[label] = text
        return label

    def set_baseline(self, label: str, working: str | None = None) -> None:
        """Make ``label`` the baseline and a copy of ``working`` (default: the same car) the working copy."""
        for key, name in (("baseline", label), ("working", working)):
            if name is not None and name not in self.cars:
                raise InputError("app", key, f"no car {_shown(name)} loaded")
        self.baseline_label = label
        self.working_label = working or label
        self.baseline = self.cars[label]
        self.working = self.cars[self.working_label]
        self.version += 1
        self.base_run = run_car(self.baseline, self.tracks, self.competition)
        self.work_run = run_car(self.working, self.tracks, self.competition)

    def set_track(self, event: str, track) -> None:
        if event not in EVENTS:
            raise InputError("app", "event", f"unknown event {event!r}")
        if track is None:
            self.tracks.pop(event, None)
        else:
            self.tracks[event] = track
        self.version += 1
        self.base_run = run_car(self.baseline, self.tracks, self.competition)
        self.work_run = run_car(self.working, self.tracks, self.competition)

    # -- edits

    def check(self, changes: dict):
        """(new working Vehicle, None) or (None, {key: message}) for an edit ``key -> value``."""
        try:
            parsed = {k: parse_value(k, v) for k, v in changes.items()}
            return self.working.replace(parsed), None
        except InputError as exc:
            return None, {base_key(exc.field) or "": message(exc)}

    def edit(self, changes: dict) -> dict:
        """Apply an edit; ``{"ok": True}`` with the results re-run, or ``{"ok": False, "errors": ...}``.

        On bad input the working copy and the last good results stay.
        """
        vehicle, errors = self.check(changes)
        if errors:
            return {"ok": False, "errors": errors}
        self.version += 1
        version = self.version
        run = run_car(vehicle, self.tracks, self.competition)
        if version != self.version:  # a newer edit arrived meanwhile: this run is stale
            return {"ok": False, "stale": True, "errors": {}}
        self.working, self.work_run = vehicle, run
        return {"ok": True, "errors": {}}

    def reset(self) -> None:
        """Working copy back to the baseline."""
        self.set_baseline(self.baseline_label)

    def values(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.working.values.items()}

    def toml(self) -> str:
        return vehicle_toml(self.working, self.texts.get(self.working_label))

    def comparison(self) -> dict:
        return comparison(self.base_run, self.work_run)


# ----------------------------------------------------------------------------- what the page shows

def _thin(n: int, points: int = CURVE_POINTS) -> np.ndarray:
    step = max(1, math.ceil(n / points))
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _list(a, idx, digits=4):
    return [round(float(x), digits) for x in np.asarray(a, dtype=float)[idx]]


def event_rows(base: Run, work: Run) -> list[dict]:
    """Per event: time of baseline and working copy (the CLI's 4 significant digits) and the delta."""
    rows = []
    for e in EVENTS:
        tb, tw = base.events[e].kpis["time_s"], work.events[e].kpis["time_s"]
        row = dict(event=e, baseline_s=tb, working_s=tw, delta_s=tw - tb,
                   baseline=number(tb), working=number(tw), delta=f"{tw - tb:+.3f}")
        if base.score is not None and work.score is not None:
            pb, pw = _points(base.score, e), _points(work.score, e)
            row.update(baseline_points=pb, working_points=pw)
        rows.append(row)
    return rows


def _points(score, event):
    entry = score.get(event)
    if isinstance(entry, dict):
        return entry.get("points")
    return entry


def overlays(base: Run, work: Run) -> dict:
    """Per event: speed and delta time vs distance, the map coloured by speed difference, g-g."""
    from ..present.plots import track_xy

    out = {}
    for e in EVENTS:
        cb, cw = base.events[e].result.channels, work.events[e].result.channels
        s = cw["s_m"].to_numpy()
        idx = _thin(len(s))
        vb = np.interp(s, cb["s_m"].to_numpy(), cb["v_mps"].to_numpy())
        tb = np.interp(s, cb["s_m"].to_numpy(), cb["t_s"].to_numpy())
        x, y = track_xy(s, cw["curvature_1pm"].to_numpy())
        kmh, g = factor("v_mps"), factor("ay_mps2")  # the display units of the CLI: km/h and OptimumLap's g
        out[e] = dict(
            s_m=_list(s, idx, 2),
            v_base_kmh=_list(vb * kmh, idx, 2), v_work_kmh=_list(cw["v_mps"].to_numpy() * kmh, idx, 2),
            dt_s=_list(cw["t_s"].to_numpy() - tb, idx, 4),
            x_m=_list(x, idx, 2), y_m=_list(y, idx, 2),
            dv_kmh=_list((cw["v_mps"].to_numpy() - vb) * kmh, idx, 2),
            gg_base=dict(ay=_list(cb["ay_mps2"] * g, _thin(len(cb))), ax=_list(cb["ax_mps2"] * g, _thin(len(cb)))),
            gg_work=dict(ay=_list(cw["ay_mps2"] * g, idx), ax=_list(cw["ax_mps2"] * g, idx)),
        )
    return out


def powertrain(vehicle) -> dict:
    """Engine torque and power vs rpm and tractive force per gear, for the vehicle overlays."""
    from ..present.plots import engine_curve, tractive_curves

    rpm, torque, power = engine_curve(vehicle, n=120)
    v, forces, resistance = tractive_curves(vehicle, n=120)
    kmh = factor("v_mps")
    return dict(rpm=_list(rpm, slice(None), 1), torque_Nm=_list(torque, slice(None), 2),
                power_kW=_list(power * factor("power_W"), slice(None), 3),
                gears=[dict(v_kmh=_list(vg * kmh, slice(None), 2), force_N=_list(fg, slice(None), 1))
                       for vg, fg in forces],
                resistance=dict(v_kmh=_list(v * kmh, slice(None), 2), force_N=_list(resistance, slice(None), 1)))


def comparison(base: Run, work: Run) -> dict:
    """Everything the page shows of the current comparison (JSON-ready)."""
    warn = [dict(code=c.code, message=c.message) for c in work.warnings]
    typical = outside_validated(work.vehicle)
    return dict(baseline=base.vehicle.name, working=work.vehicle.name, events=event_rows(base, work),
                points=dict(baseline=_total(base.score), working=_total(work.score)) if work.score else None,
                warnings=warn, typical=typical, overlays=overlays(base, work),
                axes={name: axis_label(name) for name in CHART_CHANNELS},
                powertrain=dict(baseline=powertrain(base.vehicle), working=powertrain(work.vehicle)))


def _total(score):
    if not score:
        return None
    return score.get("total")


# ----------------------------------------------------------------------------- TOML writing

def _fmt(x) -> str:
    if isinstance(x, (tuple, list)):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    x = float(x)
    return repr(x) if x != int(x) or abs(x) >= 1e16 else f"{x:.1f}"


def _file_items(vehicle) -> dict:
    """section -> {key: TOML value text} of the file keys (``engine.kind`` for ``engine.electric``)."""
    out: dict = {"": {}}
    for k, v in vehicle.values.items():
        required = k in LOAD_TRANSFER_REQUIRED and vehicle.values.get("model") == 1.0  # the geometry is given
        if BY_NAME[k].default is not None and v == BY_NAME[k].default and not required:
            continue  # a default: the reader fills it in
        if k == "engine.electric":
            sec, key, text = "engine", "kind", '"electric"' if v else '"ic"'
        elif k in CHOICES:
            sec, _, key = k.rpartition(".")
            text = f'"{CHOICES[k][int(v)]}"'
        elif "." in k:
            sec, key = k.split(".", 1)
            text = _fmt(v)
        else:
            sec, key, text = "", k, _fmt(v)
        out.setdefault(sec, {})[key] = text
    return out


_SECTION = re.compile(r"^\s*\[([A-Za-z0-9_.-]+)\]\s*(#.*)?$")
_ASSIGN = re.compile(r"^(\s*)([A-Za-z0-9_-]+)(\s*=\s*)(.*)$")


def _split_value(rest: str):
    """(value text, trailing comment with its spacing) of a one-line TOML value."""
    in_str = None
    for i, ch in enumerate(rest):
        if in_str:
            if ch == in_str:
                in_str = None
        elif ch in "\"'":
            in_str = ch
        elif ch == "#":
            value = rest[:i]
            return value.rstrip(), rest[len(value.rstrip()):]
    return rest.rstrip(), ""


def vehicle_toml(vehicle, original: str | None = None) -> str:
    """The vehicle as a qsslap TOML file; with ``original`` (the file it came from) its comments and layout kept."""
    items = _file_items(vehicle)
    if not original:
        lines = ["# qsslap vehicle file, written by qsslap app (format: README, 'Vehicle files')",
                 f"name = {_toml_string(vehicle.name)}"]
        lines += [f"{k} = {v}" for k, v in items[""].items()]
        for sec, kv in items.items():
            if sec:
                lines += ["", f"[{sec}]"] + [f"{k} = {v}" for k, v in kv.items()]
        return "\n".join(lines) + "\n"
    lines = original.splitlines()
    out: list[str] = []
    section = ""
    written: dict = {s: set() for s in items}
    last_line_of: dict = {}
    seen_sections = [""]
    i = 0
    while i < len(lines):
        line = lines[i]
        m = _SECTION.match(line)
        if m:
            section = m.group(1)
            seen_sections.append(section)
            out.append(line)
            last_line_of[section] = len(out)
            i += 1
            continue
        a = _ASSIGN.match(line)
        if a and not line.lstrip().startswith("#"):
            indent, key, eq, rest = a.groups()
            value, comment = _split_value(rest)
            # a multi-line array: take the lines up to its closing bracket (their comments are dropped)
            if value.startswith("[") and value.count("[") > value.count("]"):
                while i + 1 < len(lines) and value.count("[") > value.count("]"):
                    i += 1
                    v2, _ = _split_value(lines[i].strip())
                    value += " " + v2
            if section == "" and key == "name":
                out.append(f"{indent}{key}{eq}{_toml_string(vehicle.name)}{comment}")
            elif key in items.get(section, {}):
                out.append(f"{indent}{key}{eq}{items[section][key]}{comment}")
                written[section].add(key)
            elif section == "engine" and key == "electric":
                pass  # written as engine.kind
            else:
                out.append(line)
            last_line_of[section] = len(out)
            i += 1
            continue
        out.append(line)
        i += 1
    # keys the file did not have: after the last assignment of their section, or in a new section
    inserts: dict = {}
    for sec, kv in items.items():
        missing = [f"{k} = {v}" for k, v in kv.items() if k not in written[sec]]
        if not missing:
            continue
        if sec in seen_sections and (sec in last_line_of or sec == ""):
            at = last_line_of.get(sec)
            if at is None:  # top level without assignments: before the first section
                at = next((j for j, t in enumerate(out) if _SECTION.match(t)), len(out))
            inserts.setdefault(at, []).extend(missing)
        else:
            inserts.setdefault(len(out), []).extend(["", f"[{sec}]"] + missing)
    for at in sorted(inserts, reverse=True):
        out[at:at] = inserts[at]
    return "\n".join(out) + "\n"


def _toml_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


# ----------------------------------------------------------------------------- loading and the report

def load_car(path) -> tuple[object, str | None]:
    """(Vehicle, TOML text or None) of a vehicle file."""
    path = Path(path)
    vehicle = load_vehicle(path)
    text = path.read_text(encoding="utf-8") if path.suffix.lower() == ".toml" else None
    return vehicle, text


def report_html(session: Session) -> str:
    """A self-contained HTML page of the current comparison: event times, deltas, points, warnings."""
    comp = session.comparison()
    esc = html.escape
    rows = "".join(
        f"<tr><td>{esc(r['event'])}</td><td>{r['baseline']}</td><td>{r['working']}</td><td>{r['delta']}</td></tr>"
        for r in comp["events"])
    warns = "".join(f"<li><code>{esc(w['code'])}</code> {esc(w['message'])}</li>" for w in comp["warnings"])
    changed = "".join(
        f"<tr><td><code>{esc(k)}</code></td><td>{esc(_fmt(session.baseline.values.get(k, '')))}</td>"
        f"<td>{esc(_fmt(v))}</td></tr>"
        for k, v in session.working.values.items() if session.baseline.values.get(k) != v)
    pts = ""
    if comp["points"]:
        pts = (f"<p>Points: baseline {number(comp['points']['baseline'])}, "
               f"working copy {number(comp['points']['working'])}</p>")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>qsslap comparison</title>"
            f"<style>body{{font-family:sans-serif}}td,th{{padding:2px 8px;border-bottom:1px solid #ccc}}</style>"
            f"</head><body><h1>{esc(comp['baseline'])} (baseline) vs {esc(comp['working'])} (working copy)</h1>"
            f"<h2>Event times [s]</h2><table><tr><th>event</th><th>baseline</th><th>working</th>"
            f"<th>delta</th></tr>{rows}</table>{pts}"
            f"<h2>Changed parameters</h2><table><tr><th>key</th><th>baseline</th><th>working</th></tr>"
            f"{changed or '<tr><td colspan=3>none</td></tr>'}</table>"
            f"<h2>Warnings</h2><ul>{warns or '<li>none</li>'}</ul></body></html>\n")
