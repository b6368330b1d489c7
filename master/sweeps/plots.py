"""Pictures of a sweep and its best setup (``qsslap sweep-plot``, and the end of ``qsslap sweep``).

* :func:`plot_sweep`: one parameter -> the target against it (a line); two -> a heat map (a full
  grid) or filled contours of scattered samples, the best setup marked (a star, ``gid="best"``);
  three or more -> main-effects panels (the target's mean at each level of each parameter, in
  quantile bins for random samples), the best setup marked in every panel.
* :func:`best_setup` / :func:`report_best`: the setup with the lowest time (the highest points)
  and its change against the baseline (the vehicle as its file says).

A table is what :func:`qsslap.sweeps.read_table` returns: ``setup``, the parameters, the time
column (``time_s`` for an event, ``lap_time_s`` for a track), optionally ``points``, the KPIs,
``error``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import ArgumentError, InputError

#: the time column of a sweep table: ``time_s`` for an event, ``lap_time_s`` for a track
TIME_COLUMNS = ("time_s", "lap_time_s")
#: target column -> True where higher is better
HIGHER_IS_BETTER = {"points": True, "efficiency_points": True}


def sweep_layout(table) -> tuple[list[str], str]:
    """The parameter columns and the time column of a sweep table.

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep table (`qsslap.sweeps.read_table`).

    Returns
    -------
    params : list of str
        The columns between ``setup`` and the time (the swept keys).
    time_column : str
        ``time_s`` (an event) or ``lap_time_s`` (a track).

    Raises
    ------
    qsslap.ArgumentError
        Not a sweep table (``table``).
    """
    cols = list(table.columns)
    idx = next((i for i, c in enumerate(cols) if c in TIME_COLUMNS), None)
    if not cols or cols[0] != "setup" or idx is None:
        raise ArgumentError("table", f"not a sweep table (columns {', '.join(cols[:4])}, ...)")
    return cols[1:idx], cols[idx]


def _valid(table, target_column):
    if target_column not in table.columns:
        raise ArgumentError("target_column", f"{target_column!r} is not a column of the table")
    vals = np.asarray(table[target_column], dtype=float)
    ok = np.isfinite(vals)
    if "error" in table.columns:
        ok &= np.array([not (isinstance(e, str) and e.strip()) for e in table["error"]])
    return ok, vals


def best_setup(table, params, target_column, baseline=None) -> dict:
    """The best setup of a sweep table (the lowest time; the highest points) and its change against the baseline.

    Rows with an ``error`` or no value are left out.

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep table.
    params : list of str
        The parameter columns.
    target_column : str
        What "best" is judged by: a time (lowest), ``points`` or ``efficiency_points`` (highest).
    baseline : dict, optional
        The baseline's parameter values (in the table's units), optionally with ``target_column``
        (its value at the baseline) (:func:`sweep_baseline`).

    Returns
    -------
    dict
        ``setup``, ``target``, ``value``, ``params`` (the best row's values), ``higher_is_better``
        and, with a baseline, ``baseline``, ``change`` (best - baseline per parameter),
        ``baseline_value`` and ``value_change``.

    Raises
    ------
    qsslap.InputError
        No setup has a valid value; `qsslap.ArgumentError` for a ``target_column`` not in the table.
    """
    ok, vals = _valid(table, target_column)
    if not ok.any():
        raise InputError("<sweep>", target_column, "no setup has a valid value")
    higher = HIGHER_IS_BETTER.get(target_column, False)
    masked = np.where(ok, vals, -np.inf if higher else np.inf)
    i = int(np.argmax(masked) if higher else np.argmin(masked))
    row = table.iloc[i]
    out = {"setup": int(row["setup"]), "target": target_column, "value": float(vals[i]),
           "params": {p: float(row[p]) for p in params}, "higher_is_better": higher}
    if baseline:
        base = {p: float(baseline[p]) for p in params if p in baseline}
        out["baseline"] = base
        out["change"] = {p: out["params"][p] - base[p] for p in base}
        bv = baseline.get(target_column)
        if bv is not None and math.isfinite(float(bv)):
            out["baseline_value"] = float(bv)
            out["value_change"] = out["value"] - float(bv)
    return out


def format_best(best: dict) -> str:
    """One line of a best setup: ``best time_s: 4.3790 (setup 7: mass_kg=230 (-25), ...), -0.1470 (-3.25 %)
    against the baseline 4.5260``.

    Parameters
    ----------
    best : dict
        What :func:`best_setup` returns.

    Returns
    -------
    str
        The line.
    """
    change = best.get("change", {})

    def param(p, v):
        d = f" ({change[p]:+g})" if p in change else ""
        return f"{p}={v:g}{d}"

    text = (f"best {best['target']}: {best['value']:.4f} (setup {best['setup']}: "
            + ", ".join(param(p, v) for p, v in best["params"].items()) + ")")
    if "value_change" in best:
        rel = best["value_change"] / best["baseline_value"] * 100 if best["baseline_value"] else math.nan
        text += f", {best['value_change']:+.4f} ({rel:+.2f} %) against the baseline {best['baseline_value']:.4f}"
    return text


def report_best(table, params=None, target_columns=None, baseline=None) -> str:
    """The best-setup lines a sweep ends with: one per target (the time, and the points where present).

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep table.
    params : list of str, optional
        The parameter columns (default: the table's, :func:`sweep_layout`).
    target_columns : list of str, optional
        The targets (default: the time, then ``points`` and ``efficiency_points`` where present).
    baseline : dict, optional
        As for :func:`best_setup` (its values per target column where known).

    Returns
    -------
    str
        One line per target (:func:`format_best`; ``best COLUMN: none (...)`` where no setup has a value).
    """
    lay_params, time_col = sweep_layout(table)
    params = lay_params if params is None else list(params)
    if target_columns is None:
        target_columns = [time_col] + [c for c in HIGHER_IS_BETTER if c in table.columns]
    lines = []
    for col in target_columns:
        try:
            lines.append(format_best(best_setup(table, params, col, baseline)))
        except InputError as exc:
            lines.append(f"best {col}: none ({exc.problem})")
    return "\n".join(lines)


def sweep_baseline(output) -> dict | None:
    """The baseline of the sweep written to an output: the car's values of the swept parameters and the
    target's KPIs at them, run once from the definition in ``OUT.sweep.json``.

    Parameters
    ----------
    output : str or os.PathLike
        The sweep's output table.

    Returns
    -------
    dict or None
        Parameter key -> baseline value and KPI name -> value (SI); None where ``OUT.sweep.json``
        is absent.
    """
    from .evaluate import Target, evaluate_setup

    meta_path = Path(str(output) + ".sweep.json")
    if not meta_path.exists():
        return None
    from qsslap_vehicle.vehicle import load_vehicle

    from ..io.track_files import load_track
    from ..simulation.events import EVENTS, default_track

    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    opts = meta.get("options", {})
    vehicle = load_vehicle(meta["vehicle"])
    keys = [p.split("=", 1)[0].strip() for p in meta.get("params", [])]
    base = {k: vehicle.values[k] for k in keys if k in vehicle.values and not isinstance(vehicle.values[k], tuple)}
    common = {"ds": opts.get("ds"), "compat": opts.get("compat"), "backend": opts.get("backend") or "native",
              "fmu": opts.get("fmu")}
    target = meta["target"]
    if target in EVENTS:
        track = load_track(opts["track"]) if opts.get("track") else default_track(target)
        tgt = Target(track=track, event=target, competition=opts.get("competition"), staged_m=opts.get("staged") or 0.0,
                     laps=opts.get("laps"), start=opts.get("start"), **common)
    else:
        tgt = Target(track=load_track(target), start_speed_mps=opts.get("start_speed"), **common)
    kpis = evaluate_setup(vehicle, tgt)
    base.update({k: v for k, v in kpis.items() if isinstance(v, (int, float)) and not isinstance(v, bool)})
    return base


# ----------------------------------------------------------------------------- figures

def _label(col):
    """A target column's axis label: the registry's, in SI (a table's values are SI); else the column's name."""
    from ..model.quantities import find, heading

    return heading(col, si=True) if find(col) else col


def _is_grid(x, y):
    ux, uy = np.unique(x), np.unique(y)
    pairs = {(a, b) for a, b in zip(x, y)}
    return len(ux) * len(uy) == len(pairs) and len(ux) > 1 and len(uy) > 1, ux, uy


def _levels(x, n_bins=8):
    """Levels of a parameter: its unique values (a grid) or quantile bins (samples)."""
    ux = np.unique(x)
    if len(ux) <= 12:
        return [(float(u), x == u) for u in ux]
    edges = np.quantile(x, np.linspace(0, 1, n_bins + 1))
    out = []
    for k in range(n_bins):
        sel = (x >= edges[k]) & ((x < edges[k + 1]) if k < n_bins - 1 else (x <= edges[k + 1]))
        if sel.any():
            out.append((float(np.mean(x[sel])), sel))
    return out


def sweep_figures(table, params, target_column) -> list:
    """The figures of :func:`plot_sweep`, not saved.

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep table.
    params : list of str
        The parameter columns: one gives a line, two a heat map (a full grid) or filled contours
        (scattered samples), three or more main-effects panels; the best setup is marked.
    target_column : str
        The column drawn.

    Returns
    -------
    list of tuple
        ``(name, matplotlib.figure.Figure)`` pairs.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = list(params)
    if not params:
        raise ArgumentError("params", "no parameter to plot")
    for p in params:
        if p not in table.columns:
            raise ArgumentError("params", f"{p!r} is not a column of the table")
    ok, vals = _valid(table, target_column)
    if not ok.any():
        raise InputError("<sweep>", target_column, "no setup has a valid value")
    best = best_setup(table, params, target_column)
    data = {p: np.asarray(table[p], dtype=float)[ok] for p in params}
    z = vals[ok]
    label = _label(target_column)
    figs = []
    # a parameter that holds one value in every valid setup (a list of one, a one-value grid) is not an axis
    params = [p for p in params if np.unique(data[p]).size > 1] or params[:1]
    if len(params) == 1:
        p = params[0]
        order = np.argsort(data[p], kind="stable")
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        ax.plot(data[p][order], z[order], "o-", ms=3, lw=1.2)
        ax.plot([best["params"][p]], [best["value"]], "*", ms=14, color="tab:red", gid="best",
                label=f"best: {best['params'][p]:g} ({best['value']:.4f})")
        ax.set_xlabel(p)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        figs.append((f"{_safe(p)}", fig))
    elif len(params) == 2:
        px, py = params
        x, y = data[px], data[py]
        grid, ux, uy = _is_grid(x, y)
        fig, ax = plt.subplots(figsize=(6.8, 5.2))
        if grid:
            zz = np.full((len(uy), len(ux)), np.nan)
            zz[np.searchsorted(uy, y), np.searchsorted(ux, x)] = z
            mesh = ax.pcolormesh(ux, uy, zz, shading="nearest", cmap="viridis_r" if not best["higher_is_better"]
                                 else "viridis")
            if len(ux) > 2 and len(uy) > 2 and np.isfinite(zz).all():
                cs = ax.contour(ux, uy, zz, colors="w", linewidths=0.7, levels=8)
                ax.clabel(cs, fontsize=7, fmt="%.3f")
        else:
            mesh = ax.tricontourf(x, y, z, levels=14, cmap="viridis_r" if not best["higher_is_better"] else "viridis")
            ax.plot(x, y, ".", ms=2, color="k", alpha=0.4)
        fig.colorbar(mesh, ax=ax, label=label)
        ax.plot([best["params"][px]], [best["params"][py]], "*", ms=16, color="tab:red", mec="w", gid="best",
                label=f"best: {best['value']:.4f} (setup {best['setup']})")
        ax.set_xlabel(px)
        ax.set_ylabel(py)
        ax.legend(fontsize=8, loc="upper right")
        fig.tight_layout()
        figs.append((f"{_safe(px)}__{_safe(py)}", fig))
    else:
        n = len(params)
        cols = min(n, 3)
        rows = int(math.ceil(n / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), sharey=True, squeeze=False)
        for ax, p in zip(axes.flat, params):
            lv = _levels(data[p])
            ax.plot([a for a, _ in lv], [float(np.mean(z[sel])) for _, sel in lv], "o-", ms=3)
            ax.plot([best["params"][p]], [best["value"]], "*", ms=12, color="tab:red", gid="best")
            ax.set_xlabel(p)
            ax.grid(alpha=0.3)
        for ax in axes.flat[n:]:
            ax.set_visible(False)
        for ax in axes[:, 0]:
            ax.set_ylabel(f"mean {label}")
        fig.suptitle(f"main effects on {label} (star: best setup {best['setup']}, {best['value']:.4f})", fontsize=10)
        fig.tight_layout()
        figs.append(("main_effects", fig))
    return figs


def _safe(name):
    return name.replace(".", "-")


def plot_sweep(table, params, target_column, out_dir, *, stem="sweep", formats=("png", "svg"),
               overwrite=False) -> list[Path]:
    """Write a sweep's figures (the module's description) as ``OUT_DIR/STEM_TARGET_WHAT.png`` and ``.svg``.

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep table.
    params : list of str
        The parameter columns.
    target_column : str
        The column drawn.
    out_dir : str or os.PathLike
        The folder (made if missing).
    stem : str, default "sweep"
        The files' stem.
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace figures already there (the command line does); else every figure is drawn and
        checked first and an existing one refused, nothing written.

    Returns
    -------
    list of pathlib.Path
        The files written (by the one writer).
    """
    import matplotlib.pyplot as plt

    from ..io.outputs import check_new, save_figures

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(out_dir, None, f"cannot write plots ({exc.strerror})") from None
    figs = sweep_figures(table, params, target_column)
    files = [[out_dir / f"{stem}_{_safe(target_column)}_{name}.{ext}" for ext in formats] for name, _fig in figs]
    paths = []
    try:
        if not overwrite:
            check_new([p for group in files for p in group])
        for (_name, fig), group in zip(figs, files):
            paths += save_figures(fig, group, replace=overwrite, dpi=110)
    finally:
        for _name, fig in figs:
            plt.close(fig)
    return paths


def after_sweep(output, plots=None, *, baseline=True, overwrite=False) -> str:
    """What ``qsslap sweep`` prints at the end: the best setup per target against the baseline, and
    (given a folder) the figures' paths.

    Parameters
    ----------
    output : str or os.PathLike
        The sweep's output table.
    plots : str or os.PathLike, optional
        A folder for the figures (:func:`plot_sweep`); None: no figures.
    baseline : bool, default True
        Run the baseline once (:func:`sweep_baseline`) for the changes against it.
    overwrite : bool, default False
        Replace figures already in ``plots``.

    Returns
    -------
    str
        The lines.

    Examples
    --------
    >>> from qsslap.sweeps.plots import after_sweep
    >>> print(after_sweep("sweep.csv", "plots/"))
    """
    from .store import read_table

    table = read_table(output)
    params, time_col = sweep_layout(table)
    base = sweep_baseline(output) if baseline else None
    lines = [report_best(table, params, baseline=base)]
    if plots:
        lines += [f"  wrote {p}" for p in plot_sweep(table, params, time_col, plots, stem=Path(output).stem,
                                                     overwrite=overwrite)]
    return "\n".join(lines)
