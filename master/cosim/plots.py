"""The figure of the closed loop: speed against the QSS profile by distance, and the tracking error."""

from __future__ import annotations

from pathlib import Path


def speed_figure(results, directory, name="cosim_speed", title=None, *, overwrite: bool = False) -> list[Path]:
    """Speed of each closed-loop result and the QSS profile vs distance (top), error (bottom): ``NAME.png`` and
    ``NAME.svg`` in ``directory`` (made if missing), by the one writer; existing files are replaced only with
    ``overwrite=True`` (otherwise refused, before any is written)."""
    import matplotlib

    from ..io.outputs import make_dir, save_figures
    from ..model.quantities import axis_label, factor

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = make_dir(directory)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    first = results[0].channels
    lap = first[first["s_m"] <= first["s_m"].iloc[-1]]
    ax.plot(lap["s_m"], lap["v_qss_mps"] * factor("v_qss_mps"), color="0.4", lw=2.5, label="QSS profile (qsslap run)")
    for res in results:
        ch = res.channels
        ax.plot(ch["s_m"], ch["v_mps"] * factor("v_mps"), lw=1.0,
                label=f"closed loop ({res.engine}), lap {res.lap_time_s:.3f} s")
        ax2.plot(ch["s_m"], ch["error_mps"] * factor("error_mps"), lw=0.8)
    ax.set_ylabel(axis_label("v_mps"))
    ax.legend(loc="lower right")
    ax.set_title(title or f"closed-loop speed vs the QSS profile (QSS lap {results[0].qss_lap_time_s:.3f} s)")
    ax2.set_ylabel(axis_label("error_mps"))
    ax2.set_xlabel(axis_label("s_m"))
    ax2.axhline(0.0, color="0.5", lw=0.5)
    length = max(r.channels["s_m"].max() for r in results)
    ax.set_xlim(0, length)
    fig.tight_layout()
    try:
        return save_figures(fig, [directory / f"{name}.png", directory / f"{name}.svg"], "the figure",
                            replace=overwrite, dpi=120)
    finally:
        plt.close(fig)
