"""``qsslap report VEHICLE... -o DIR``: one self-contained HTML page and its Markdown twin.

The page holds, for all four FSAE events and every car, the KPI tables (display units), the
points (:mod:`.points`), the energy and the figures of :mod:`.plots`.  Images are inlined as
base64 PNG, so ``report.html`` reads offline on its own; ``report.md`` links the PNG files
written beside it in ``DIR/figures/``.
"""

from __future__ import annotations

import base64
import html
from datetime import UTC, datetime
from pathlib import Path

from qsslap_vehicle.errors import InputError

from . import plots
from .display import display
from .events import EVENTS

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


CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:3px 8px;font-size:90%}
td:not(:first-child){text-align:right;font-family:monospace}th{background:#eee}
figure{display:inline-block;margin:0.5em;vertical-align:top}img{max-width:520px}
figcaption{font-size:85%;color:#555}"""


def build_report(vehicle_paths, out_dir, *, tracks=None, starts=None, ds=None, competition=None, rules=None,
                 labels=None):
    """Run all four events for every vehicle file and write ``report.html`` and ``report.md``.

    ``tracks`` / ``starts`` map event -> track path / "standing" | "rolling"; ``competition``
    is a :class:`~.points.Competition` (what it leaves out: the best of these cars, :func:`~.points.score_field`).
    Returns ``(html_path, md_path, scores)`` (scores: one :func:`~.points.score_car` dict per car).
    """
    from qsslap_vehicle.vehicle import load_vehicle

    from .events import run_event
    from .points import Competition, score_field

    out = Path(out_dir)
    figdir = out / "figures"
    try:
        figdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(out_dir, None, f"cannot create the report directory ({exc.strerror})") from None
    tracks, starts = tracks or {}, starts or {}
    comp = competition or Competition()
    from .labels import vehicle_labels

    cars = [load_vehicle(p) for p in vehicle_paths]
    labels = vehicle_labels(cars, labels)
    results = [{e: run_event(e, car, tracks.get(e), ds=ds, start=starts.get(e)) for e in EVENTS} for car in cars]
    scores = score_field(results, comp, rules, [bool(car["engine.electric"]) for car in cars])
    header = ["", *labels]

    html_parts = [f"<h1>qsslap report: {html.escape(', '.join(c.name for c in cars))}</h1>",
                  f"<p>Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC from "
                  f"{html.escape(', '.join(map(str, vehicle_paths)))}. Default numerics"
                  f"{'' if ds is None else f', ds = {ds:g} m'}.</p>"]
    md = [f"# qsslap report: {', '.join(c.name for c in cars)}", "",
          f"Vehicle files: {', '.join(map(str, vehicle_paths))}.", ""]

    # points
    prow = points_rows(scores)
    note = (f"Rules: {scores[0]['rules'].upper()}; competition data: {scores[0]['competition']} ({comp.source}). "
            "Where the competition data gives no fastest time, CO2 or EF_max, the best of the cars in this "
            "report stands in.")
    html_parts += ["<h2>Points</h2>", f"<p>{html.escape(note)}</p>", _html_table(["event", *header[1:]], prow)]
    md += ["## Points", "", note, "", _md_table(["event", *header[1:]], prow), ""]

    # vehicle figures
    plots.plot_engine(cars, figdir / "engine", labels, formats=FIG_FORMATS)
    plots.plot_tractive_force(cars, figdir / "tractive_force", labels, formats=FIG_FORMATS)
    html_parts.append("<h2>Vehicles</h2>")
    md += ["## Vehicles", ""]
    for stem, cap in (("engine", "Engine torque and power vs engine speed"),
                      ("tractive_force", "Tractive force per gear and resistive force vs speed")):
        html_parts.append(_img_html(figdir / f"{stem}.png", cap))
        md += [f"![{cap}](figures/{stem}.png)", ""]

    for e in EVENTS:
        runs = [r[e].result for r in results]
        title = f"{EVENT_TITLES[e]} ({runs[0].track_name})"
        rows = kpi_rows([r[e].kpis for r in results])
        html_parts += [f"<h2>{html.escape(title)}</h2>", _html_table(header, rows)]
        md += [f"## {title}", "", _md_table(header, rows), ""]
        if e == "endurance":
            from .points import endurance_totals

            erows = kpi_rows([endurance_totals(r[e]) for r in results], ENERGY_KEYS)
            html_parts += ["<h3>Energy (whole event)</h3>", _html_table(header, erows)]
            md += ["### Energy (whole event)", "", _md_table(header, erows), ""]
        figs = [(f"{e}_speed", plots.plot_speed, "Speed vs distance"),
                (f"{e}_lateral", plots.plot_lateral, "Lateral acceleration vs distance"),
                (f"{e}_ay_vs_radius", plots.plot_ay_vs_radius, "Lateral acceleration vs corner radius"),
                (f"{e}_gg", plots.plot_gg, "g-g diagram")]
        for stem, func, _cap in figs:
            func(runs, figdir / stem, labels, formats=FIG_FORMATS)
        for i, (run, lab) in enumerate(zip(runs, labels)):
            stem = f"{e}_track_map_{i + 1}"
            plots.plot_track_map(run, figdir / stem, lab, formats=FIG_FORMATS)
            figs.append((stem, None, f"Track map coloured by speed ({lab})"))
        for stem, _f, cap in figs:
            html_parts.append(_img_html(figdir / f"{stem}.png", f"{EVENT_TITLES[e]}: {cap}"))
            md += [f"![{EVENT_TITLES[e]}: {cap}](figures/{stem}.png)", ""]

    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>qsslap report</title>"
            f"<style>{CSS}</style></head><body>" + "\n".join(html_parts) + "</body></html>\n")
    html_path, md_path = out / "report.html", out / "report.md"
    for path, text in ((html_path, page), (md_path, "\n".join(md) + "\n")):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    return html_path, md_path, scores
