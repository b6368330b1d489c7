"""Pictures of a track: the map coloured by curvature, and curvature against distance.

Both are drawn with matplotlib's object interface on the Agg canvas (no pyplot, no display)
and written as PNG and SVG.  Where the track holds the unfiltered curvature of its source
(``track.meta["raw_s_m"]``, ``["raw_curvature_1pm"]``, set by the importers), the curvature
plot shows it behind the filtered one, so the effect of the filter can be judged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.importers import geometry as geo
from ..model.quantities import axis_label
from ..model.track import Track

FORMATS = ("png", "svg")
CMAP = "coolwarm"


def track_line(track: Track, ds: float = 0.5):
    """Stations and the line of a track: ``s`` [m], curvature [1/m], ``x``, ``y`` [m].

    The line is ``track.meta["x_m"], ["y_m"]`` when the track has it (imported tracks); else it
    is integrated from the curvature (segment tracks, station tracks without positions).
    """
    if not track.segments and track.meta.get("x_m") is not None and track.meta.get("y_m") is not None \
            and len(track.meta["x_m"]) == len(track.station_s_m):
        return (np.asarray(track.station_s_m, float), np.asarray(track.station_curvature_1pm, float),
                np.asarray(track.meta["x_m"], float), np.asarray(track.meta["y_m"], float))
    mesh = track.mesh(ds)
    s = mesh.s_m
    k = mesh.curvature_1pm
    if track.segments:  # the steps carry the segment curvature; the nodes would blur boundaries
        k = np.append(mesh.cell_curvature_1pm, mesh.cell_curvature_1pm[-1])
    _, x, y = geo.heading_and_position(s, k, closed=False)
    return s, k, x, y


def _limit(k):
    finite = np.abs(k[np.isfinite(k)])
    return float(np.max(finite)) if finite.size and np.max(finite) > 0 else 1.0


def figure_track_map(track: Track):
    """The track's line coloured by signed curvature [1/m] (left positive), on one symmetric scale.

    Parameters
    ----------
    track : qsslap.Track
        The track; its line is ``track.meta``'s ``x_m``/``y_m`` where an importer left them,
        else integrated from the curvature.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (Agg canvas; not shown, not written).
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    s, k, x, y = track_line(track)
    fig = Figure(figsize=(7.5, 6.0), dpi=120, layout="constrained")  # long titles are not clipped
    ax = fig.add_subplot()
    pts = np.column_stack([x, y])
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    lim = _limit(k)
    lc = LineCollection(segs, cmap=CMAP, linewidths=2.5)
    lc.set_array(0.5 * (k[1:] + k[:-1]))
    lc.set_clim(-lim, lim)
    ax.add_collection(lc)
    ax.plot(x[0], y[0], "ko", ms=5, label="start")
    if len(x) > 2:
        ax.annotate("", xy=(x[min(5, len(x) - 1)], y[min(5, len(y) - 1)]), xytext=(x[0], y[0]),
                    arrowprops={"arrowstyle": "->", "color": "k"})
    left, right = track.meta.get("cones_left"), track.meta.get("cones_right")
    if left is not None and right is not None:
        ax.plot(*np.asarray(left).T, "o", color="tab:blue", ms=3, label="cones left")
        ax.plot(*np.asarray(right).T, "o", color="gold", mec="k", mew=0.3, ms=3, label="cones right")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    how = f", filter {track.meta['smooth_m']:g} m" if "smooth_m" in track.meta else ""
    ax.set_title(f"{track.name}: {track.length:.1f} m, {'closed' if track.closed else 'open'}{how}")
    ax.legend(loc="best", fontsize="small")
    cb = fig.colorbar(lc, ax=ax, shrink=0.8)
    cb.set_label(f"{axis_label('curvature_1pm')} (left +)")
    return fig


def figure_curvature(track: Track):
    """Curvature [1/m] against distance [m]: the track's, with the raw source curvature behind it where known.

    Parameters
    ----------
    track : qsslap.Track
        The track; ``track.meta``'s ``raw_s_m``/``raw_curvature_1pm`` (set by the importers) are
        drawn as points behind the filtered curvature.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (Agg canvas; not shown, not written).
    """
    from matplotlib.figure import Figure

    s, k, _, _ = track_line(track)
    fig = Figure(figsize=(9.0, 4.0), dpi=120, layout="constrained")
    ax = fig.add_subplot()
    raw_s, raw_k = track.meta.get("raw_s_m"), track.meta.get("raw_curvature_1pm")
    if raw_s is not None and raw_k is not None:
        ax.plot(raw_s, raw_k, ".", color="0.6", ms=2.5, label="raw (source points)")
    label = f"filtered ({track.meta['smooth_m']:g} m)" if "smooth_m" in track.meta else "track"
    ax.plot(s, k, "-", color="tab:red", lw=1.2, label=label)
    ax.axhline(0.0, color="k", lw=0.5)
    lim = _limit(k)
    ax.set_ylim(-1.3 * lim, 1.3 * lim)
    ax.set_xlim(0.0, float(s[-1]))
    ax.set_xlabel(axis_label("s_m"))
    ax.set_ylabel(f"{axis_label('curvature_1pm')} (left +)")
    ax.set_title(f"{track.name}: curvature along the line")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    return fig


def write_track_plots(track: Track, directory, stem: str | None = None, formats=FORMATS, *,
                      overwrite: bool = False) -> list[Path]:
    """Write ``<stem>_map`` and ``<stem>_curvature`` in each format into ``directory``.

    Parameters
    ----------
    track : qsslap.Track
        The track.
    directory : str or os.PathLike
        Created if missing.
    stem : str, optional
        File name stem (default: the track name, made file-safe).
    formats : sequence of str
        Image formats (default PNG and SVG).
    overwrite : bool
        Replace figures already there (the command line does: a re-run replaces its figures).  Default
        False: every file is checked first and an existing one refused (an InputError naming it), with
        nothing written.

    Returns
    -------
    list of Path
        The files written (by the one writer, :func:`qsslap.io.outputs.save_figures`).
    """
    from ..io.outputs import check_new, make_dir, save_figures

    directory = make_dir(directory)
    stem = stem or "".join(c if c.isalnum() or c in "-_." else "_" for c in track.name) or "track"
    figures = (("map", figure_track_map), ("curvature", figure_curvature))
    if not overwrite:
        check_new([directory / f"{stem}_{what}.{fmt}" for what, _make in figures for fmt in formats])
    written = []
    for what, make in figures:
        fig = make(track)
        written += save_figures(fig, [directory / f"{stem}_{what}.{fmt}" for fmt in formats], replace=overwrite)
    return written
