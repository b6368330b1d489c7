"""``qsslap report VEHICLE... -o DIR``: a design-review document, one self-contained HTML page and its Markdown twin.

In order: a summary (each event's times, the deltas to the first car, the points where a
competition is given, the warnings), the cars' inputs side by side with the differences
marked, the vehicle KPIs (0-100 km/h, braking, top speed, shift speeds), the points, the
vehicle figures, then per event the overlay figures of :func:`.plots.event_figures` and a short
KPI table (the full table and the energy behind a ``<details>`` fold); headers are the
questions each part answers.  Images are inlined as
base64 PNG, so ``report.html`` reads offline on its own; ``report.md`` links the PNG files
written beside it in ``DIR/figures/``.
"""

from __future__ import annotations

import base64
import html
import math
import os
from datetime import UTC, datetime
from pathlib import Path

from qsslap_vehicle.errors import InputError

from ..model import quantities as Q
from ..simulation.events import EVENTS
from . import plots
from .display import display

EVENT_TITLES = {"acceleration": "Acceleration", "skidpad": "Skid pad", "autocross": "Autocross",
                "endurance": "Endurance"}
FIG_FORMATS = ("png",)  #: the page inlines PNG; the Markdown links the same files
ENERGY_KEYS = ("energy_J", "wheel_energy_J", "braking_energy_J", "drag_energy_J", "rolling_energy_J",
               "tank_energy_J", "battery_energy_J", "regen_energy_J", "fuel_kg", "fuel_l", "co2_kg")


def fmt(key, value):
    """(label, text) in display units, as the command line prints them."""
    return display(key, value)


def kpi_rows(kpi_dicts, keys=None):
    """Rows [label, text per car] over the union of numeric KPI names (first car's order)."""
    names = []
    for k in kpi_dicts:
        for key, val in k.items():
            if key not in names and isinstance(val, (int, float)) and not isinstance(val, bool):
                names.append(key)
    if keys is not None:
        names = [n for n in keys if n in names]
    names = [n for n in names if not (n.endswith("_g") and n[:-2] + "_mps2" in names)]
    rows = []
    for key in names:
        label = None
        texts = []
        for k in kpi_dicts:
            if key in k:
                lab, text = fmt(key, k[key])
                label = lab
                texts.append(text)
            else:
                texts.append("")
        rows.append([label or key] + texts)
    return rows


def points_rows(scores):
    """Rows [event, points per car] and the total."""
    rows = []
    for ev in (*EVENTS, "efficiency"):
        if all(ev in s for s in scores):
            mx = scores[0][ev]["max_points"]
            rows.append([f"{ev} (max {mx:g})"] + [f"{s[ev]['points']:.2f}" for s in scores])
    rows.append(["total"] + [f"{s['total']:.2f}" for s in scores])
    return rows


def _html_table(header, rows):
    h = "".join(f"<th>{html.escape(str(x))}</th>" for x in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _md_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def _img_html(png, alt):
    data = base64.b64encode(Path(png).read_bytes()).decode("ascii")
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"/>' \
           f"<figcaption>{html.escape(alt)}</figcaption></figure>"


CSS = """body{font-family:sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:3px 8px;font-size:90%}
td:not(:first-child){text-align:right;font-family:monospace}th{background:#eee}
tr.diff td{background:#fff4d6}tr.diff td:first-child::before{content:"\\2260  ";color:#b60}
td.faster{font-weight:bold}
figure{display:inline-block;margin:0.5em;vertical-align:top}img{max-width:100%}
figure.half img{max-width:540px}
figcaption{font-size:85%;color:#555}details{margin:0.5em 0 1.5em}summary{cursor:pointer;color:#336}
ul.warnings li{color:#8a4b00}
@media print{details{display:block}figure{page-break-inside:avoid}}"""

#: the inputs side by side: (canonical key or callable name, label); display unit and factor by the key's unit
#: suffix (:func:`qsslap.model.quantities.suffix_display`)
INPUT_LABELS = (
    ("mass_kg", "mass (with driver)"),
    ("aero.lift_coefficient", "downforce coefficient CL"),
    ("aero.drag_coefficient", "drag coefficient CD"),
    ("aero.frontal_area_m2", "frontal area"),
    ("tyre.mu_long", "friction coefficient, longitudinal"),
    ("tyre.mu_lat", "friction coefficient, lateral"),
    ("tyre.radius_m", "tyre radius"),
    ("drivetrain.driven_weight_fraction", "share of weight on driven wheels"),
    ("drivetrain.gear_ratios", "gear ratios"),
    ("drivetrain.final_drive_ratio", "final drive"),
    ("drivetrain.efficiency", "drivetrain efficiency"),
    ("engine.rev_limit_rpm", "rev limit"),
    ("peak_power_W", "peak power (engine shaft)"),
    ("peak_torque_Nm", "peak torque"),
    ("engine.power_limit_W", "power cap (0 = none)"),
    ("engine.electric", "electric (1) or combustion (0)"),
)
#: (key, label, display unit, factor) of the input rows
INPUT_ROWS = tuple((key, lab, *Q.suffix_display(key)) for key, lab in INPUT_LABELS)

#: the vehicle KPIs (keys in compare.vehicle_section()["vehicle_kpis"]; labels, units, factors: the registry's)
VEHICLE_KPI_KEYS = ("time_0_100kph_exact_s", "time_0_100m_exact_s", "braking_distance_100_0kph_exact_m",
                    "top_speed_mps", "top_speed_rev_limit_mps", "downforce_100kph_N", "drag_100kph_N")
#: (key, label, display unit, factor) of the vehicle-KPI rows
VEHICLE_KPI_ROWS = tuple((k, Q.label(k), Q.display_unit(k), Q.factor(k)) for k in VEHICLE_KPI_KEYS)

#: the short per-event table (at most 10 rows); the full one is behind a details fold
SHORT_KEYS = ("time_s", "lap_time_s", "v_avg_mps", "v_max_mps", "v_min_mps", "ay_max_mps2", "ax_max_mps2",
              "ax_min_mps2", "gear_shifts", "energy_J")

#: the question each part of the report answers
QUESTIONS = {
    "summary": "Which car is faster, by how much, in which event?",
    "warnings": "What should we be careful with?",
    "inputs": "How do the cars differ?",
    "vehicle": "How do they accelerate, shift and top out?",
    "points": "How many points does each car score?",
    "vehicle_figures": "What do the engine and gearing deliver?",
    "acceleration": "Acceleration: where is time won off the line?",
    "skidpad": "Skid pad: how much lateral grip does each car have?",
    "autocross": "Autocross: where on the lap is time won or lost?",
    "endurance": "Endurance: where on the lap is time won or lost, and what does it cost in energy?",
}


def _num(x, factor=1.0, digits=None):
    """Display text: ``digits`` decimals, or (None) up to 6 significant digits."""
    if x is None:
        return "-"
    if isinstance(x, (tuple, list)):
        return ", ".join(_num(v, factor, digits) for v in x)
    x = float(x) * factor
    if not math.isfinite(x):
        return "n/a" if math.isnan(x) else "never"
    return f"{x:.6g}" if digits is None else f"{x:.{digits}f}"


def _value(car, key):
    if key in ("peak_power_W", "peak_torque_Nm"):
        _, tq, pw = plots.engine_curve(car)
        return float(pw.max() if key == "peak_power_W" else tq.max())
    v = car[key]
    return tuple(v) if isinstance(v, (tuple, list)) else float(v)


def input_rows(cars):
    """Rows (label, [text per car], differs) of the cars' inputs, in display units."""
    rows = []
    for key, label, unit, f in INPUT_ROWS:
        vals = [_value(c, key) for c in cars]
        texts = [_num(v, f) for v in vals]
        rows.append((f"{label} [{unit}]" if unit else label, texts, len(set(texts)) > 1))
    return rows


def vehicle_kpi_rows(cars):
    """Rows (label, [text per car], differs): 0-100 km/h, braking, top speeds and the shift speeds."""
    from ..analysis.compare import vehicle_section

    secs = [vehicle_section(c) for c in cars]
    rows = []
    for key, label, unit, f in VEHICLE_KPI_ROWS:
        texts = [_num(s["vehicle_kpis"][key], f, 3) for s in secs]
        rows.append((f"{label} [{unit}]", texts, len(set(texts)) > 1))
    n = max(len(s["shift_speeds_mps"]["crossover"]) for s in secs)
    unit, f = Q.display_unit("shift_speeds_crossover_mps"), Q.factor("shift_speeds_crossover_mps")
    for i in range(n):
        texts = [_num(s["shift_speeds_mps"]["crossover"][i] if i < len(s["shift_speeds_mps"]["crossover"]) else None,
                      f, 1) for s in secs]
        rows.append((f"shift speed gear {i + 1}-{i + 2} [{unit}]", texts, len(set(texts)) > 1))
    return rows


def summary_rows(results, scores, labels, with_points):
    """Rows of the summary: per event each car's time [s], its delta to the first car [s] and its points.

    Times are ``kpis["time_s"]`` (what the event command prints as JSON), 3 decimals.
    Returns ``(header, rows)``; each row is ``(event, [cells])``.
    """
    header = ["event"]
    for i, lab in enumerate(labels):
        header.append(f"{lab} {Q.heading('time_s')}")
        if i:
            header.append(f"{lab} - {labels[0]} [s]")
        if with_points:
            header.append(f"{lab} points")
    rows = []
    for e in EVENTS:
        if not all(e in r for r in results):
            continue
        times = [float(r[e].kpis["time_s"]) for r in results]
        cells = []
        for i, t in enumerate(times):
            cells.append(f"{t:.3f}")
            if i:
                cells.append(f"{t - times[0]:+.3f}")
            if with_points:
                cells.append(f"{scores[i][e]['points']:.2f}" if e in scores[i] else "-")
        rows.append((e, cells))
    if with_points:
        cells = []
        for i, s in enumerate(scores):
            cells += ["", *([""] if i else []), f"{s['total']:.2f}"]
        rows.append(("total (incl. efficiency)", cells))
    return header, rows


def collect_warnings(scores, results=()):
    """The warnings the scores and the runs carry (``"warnings"`` lists), labelled, without repeats."""
    out = []
    for s in scores:
        for w in s.get("warnings", ()) or ():
            if str(w) not in out:
                out.append(str(w))
    for r in results:
        for run in getattr(r, "values", lambda: ())():
            for w in (getattr(run, "kpis", {}) or {}).get("warnings", ()) or ():
                if str(w) not in out:
                    out.append(str(w))
    return out


def render_warnings(warnings):
    """(html, markdown) of the warnings list: where the numbers need care (empty list: "none")."""
    if not warnings:
        return "<p>None.</p>", "None."
    return ('<ul class="warnings">' + "".join(f"<li>{html.escape(w)}</li>" for w in warnings) + "</ul>",
            "\n".join(f"- {w}" for w in warnings))


def _html_diff_table(header, rows):
    h = "".join(f"<th>{html.escape(str(x))}</th>" for x in header)
    diff_attr = ' class="diff"'
    body = "".join(f"<tr{diff_attr if diff else ''}><td>{html.escape(lab)}</td>"
                   + "".join(f"<td>{html.escape(t)}</td>" for t in texts) + "</tr>" for lab, texts, diff in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _md_diff_table(header, rows):
    return _md_table(header, [[f"**≠ {lab}**" if diff else lab, *texts] for lab, texts, diff in rows])


def _summary_html(header, rows):
    h = "".join(f"<th>{html.escape(str(x))}</th>" for x in header)
    body = "".join(f'<tr data-event="{html.escape(e)}"><td>{html.escape(e)}</td>'
                   + "".join(f'<td data-col="{j}">{html.escape(c)}</td>' for j, c in enumerate(cells)) + "</tr>"
                   for e, cells in rows)
    return f'<table id="summary"><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>'


def _details(summary, inner):
    return f"<details><summary>{html.escape(summary)}</summary>{inner}</details>"


def report_files(out_dir) -> list[Path]:
    """The files of a report in a folder that are there now.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The report's folder.

    Returns
    -------
    list of pathlib.Path
        ``report.html``, ``report.md`` and the report's figures in ``figures/`` (the vehicle
        figures and ``<event>_*.png``), those that exist.
    """
    out = Path(out_dir)
    figdir = out / "figures"
    found = [p for p in (out / "report.html", out / "report.md") if os.path.lexists(p)]
    found += [figdir / f"{stem}.{ext}" for stem, _cap, _f in plots.VEHICLE_FIGURES for ext in FIG_FORMATS
              if os.path.lexists(figdir / f"{stem}.{ext}")]
    if figdir.is_dir():
        found += sorted(p for e in EVENTS for ext in FIG_FORMATS for p in figdir.glob(f"{e}_*.{ext}"))
    return found


def build_report(vehicle_paths, out_dir, *, tracks=None, starts=None, ds=None, competition=None, rules=None,
                 labels=None, overwrite=False):
    """Run all four events for every vehicle file and write ``report.html`` and ``report.md``.

    The page is a design-review document: the summary (event times, deltas to the first car,
    points where a ``competition`` is given, the warnings), the inputs side by side with the
    differences marked, the vehicle KPIs, the points, then per event the overlay figures of
    :func:`.plots.event_figures` and a short KPI table (the full table behind a fold).

    Every file is written by the one writer (:func:`qsslap.io.outputs.atomic_write`); images are
    inlined in the page as base64 PNG (it reads offline on its own), the Markdown links the PNG
    files in ``OUT_DIR/figures/``.

    Parameters
    ----------
    vehicle_paths : list of str or os.PathLike
        The cars' vehicle files (``.toml`` or ``.OLVeh``); the first is the reference of the deltas.
    out_dir : str or os.PathLike
        The report's folder (made).
    tracks : dict, optional
        Event -> track file, instead of the bundled track.
    starts : dict, optional
        Event -> ``"standing"`` or ``"rolling"``, overriding the event's start.
    ds : float, optional
        Mesh spacing [m] (default 0.5 m).
    competition : qsslap.analysis.points.Competition, optional
        The competition's fastest times and CO2 (`qsslap.analysis.points.load_competition`); what
        it leaves out is the best of these cars (`qsslap.analysis.points.score_field`).
    rules : {None, "fsae", "fsg"}, optional
        The points formulas (default: the competition's, else FSAE).
    labels : list of str, optional
        The cars' names (default: their files' names, made unique:
        `qsslap.analysis.labels.vehicle_labels`).
    overwrite : bool, default False
        Replace a report already in ``out_dir`` (:func:`report_files`: the page, its Markdown or
        one of its figures; the command line does); else it is refused before any work, nothing
        written.

    Returns
    -------
    html_path, md_path : pathlib.Path
        ``report.html`` and ``report.md``.
    scores : list of dict
        The points of each car (`qsslap.analysis.points.score_car`).

    Raises
    ------
    qsslap.InputError
        A bad vehicle, track or output, naming it.
    """
    from qsslap_vehicle.vehicle import load_vehicle

    from ..analysis.labels import vehicle_labels
    from ..analysis.points import Competition, endurance_totals, score_field
    from ..io.outputs import check_new, write_text
    from ..simulation.events import run_event

    out = Path(out_dir)
    figdir = out / "figures"
    if not overwrite:
        check_new(report_files(out))
    try:
        figdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(out_dir, None, f"cannot create the report directory ({exc.strerror})") from None
    tracks, starts = tracks or {}, starts or {}
    comp = competition or Competition()
    cars = [load_vehicle(p) for p in vehicle_paths]
    labels = vehicle_labels(cars, labels)
    results = [{e: run_event(e, car, tracks.get(e), ds=ds, start=starts.get(e)) for e in EVENTS} for car in cars]
    scores = score_field(results, comp, rules, [bool(car["engine.electric"]) for car in cars])
    header = ["", *labels]
    H, M = [], []  # html parts, markdown lines

    def section(key, level=2):
        H.append(f"<h{level}>{html.escape(QUESTIONS[key])}</h{level}>")
        M.extend([f"{'#' * level} {QUESTIONS[key]}", ""])

    def figure(stem, caption, half=True):
        H.append(_img_html(figdir / f"{stem}.png", caption).replace("<figure>", '<figure class="half">' if half
                                                                     else "<figure>", 1))
        M.extend([f"![{caption}](figures/{stem}.png)", ""])

    H += [f"<h1>Design review: {html.escape(' vs '.join(labels))}</h1>",
          f"<p>Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by qsslap from "
          f"{html.escape(', '.join(map(str, vehicle_paths)))}. Default numerics"
          f"{'' if ds is None else f', ds = {ds:g} m'}; deltas are against {html.escape(labels[0])}.</p>"]
    M += [f"# Design review: {' vs '.join(labels)}", "",
          f"Vehicle files: {', '.join(map(str, vehicle_paths))}; deltas are against {labels[0]}.", ""]

    # 1. summary and warnings
    section("summary")
    sh, srows = summary_rows(results, scores, labels, competition is not None)
    H.append(_summary_html(sh, srows))
    M += [_md_table(sh, [[e, *c] for e, c in srows]), ""]
    section("warnings", 3)
    from ..analysis.warnings import car_caveats

    used = {e: tracks.get(e) for e in EVENTS}
    caveat_lines = [f"{lab}: {c.message} [{c.code}]" for car, lab, res, sc in zip(cars, labels, results, scores)
                    for c in car_caveats(car, res, sc, comp, used)]
    wh, wm = render_warnings(caveat_lines + [w for w in collect_warnings(scores, results) if w not in caveat_lines])
    H.append(wh)
    M += [wm, ""]

    # 2. inputs, 3. vehicle KPIs
    section("inputs")
    rows = input_rows(cars)
    H.append(_html_diff_table(["input", *labels], rows))
    M += [_md_diff_table(["input", *labels], rows), ""]
    section("vehicle")
    rows = vehicle_kpi_rows(cars)
    H.append(_html_diff_table(["vehicle KPI", *labels], rows))
    M += [_md_diff_table(["vehicle KPI", *labels], rows), ""]

    # points
    section("points")
    prow = points_rows(scores)
    note = (f"Rules: {scores[0]['rules'].upper()}; competition data: {scores[0]['competition']} ({comp.source}). "
            "Where the competition data gives no fastest time, CO2 or EF_max, the best of the cars in this "
            "report stands in.")
    H += [f"<p>{html.escape(note)}</p>", _html_table(["event", *labels], prow)]
    M += [note, "", _md_table(["event", *labels], prow), ""]

    # vehicle figures, once
    section("vehicle_figures")
    plots.write_vehicle_plots(cars, figdir, labels, formats=FIG_FORMATS, overwrite=overwrite)
    for stem, cap, _f in plots.VEHICLE_FIGURES:
        figure(stem, cap)

    # per event
    for e in EVENTS:
        runs = [r[e].result for r in results]
        section(e)
        H.append(f"<p>Track: {html.escape(runs[0].track_name)}.</p>")
        M += [f"Track: {runs[0].track_name}.", ""]
        for name, cap, draw in plots.event_figures(runs, labels, cars):
            stem = f"{e}_{name}"
            draw(figdir / stem, FIG_FORMATS, overwrite)
            figure(stem, f"{EVENT_TITLES[e]}: {cap}", half=name not in ("traces", "track_map"))
        kd = [r[e].kpis for r in results]
        keys = [k for k in SHORT_KEYS
                if not (k == "lap_time_s" and e != "endurance")  # the event time is the lap time
                and not (k == "ay_max_mps2" and not any(plots.has_corners(r) for r in runs))]  # a straight
        short = kpi_rows(kd, keys)[:10]
        H.append(_html_table(header, short))
        M += [_md_table(header, short), ""]
        full = kpi_rows(kd)
        inner = _html_table(header, full)
        M += ["<details><summary>All KPIs</summary>", "", _md_table(header, full), ""]
        if e == "endurance":
            erows = kpi_rows([endurance_totals(r[e]) for r in results], ENERGY_KEYS)
            inner += "<h4>Energy (whole event)</h4>" + _html_table(header, erows)
            M += ["#### Energy (whole event)", "", _md_table(header, erows), ""]
        M += ["</details>", ""]
        H.append(_details("All KPIs", inner))

    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>qsslap design review</title>"
            f"<style>{CSS}</style></head><body>" + "\n".join(H) + "</body></html>\n")
    html_path, md_path = out / "report.html", out / "report.md"
    for path, text in ((html_path, page), (md_path, "\n".join(M) + "\n")):
        write_text(path, text, "the report", replace=overwrite)
    return html_path, md_path, scores
