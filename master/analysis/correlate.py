"""Correlation with data: the model set against a logged lap (``qsslap correlate``).

The logged lap (speed with lateral acceleration or yaw rate) is read and turned into a track by
the importer of ``qsslap track import`` for logs (its column names, units and
``track_from_log``), after a 3-sample running median of the channels (sensor noise would
otherwise become curvature noise and lower every corner limit); the car is simulated on that track (the periodic flying
lap of a closed log, a standing start otherwise) and the chosen scaling factors are fitted so
that the simulated speed matches the logged speed over distance:

* residuals ``r_i = v_sim(s_i) - v_log_i`` at every logged sample (``s_i`` the logged distance,
  the very coordinate the track is built on, so the two line up by construction);
* robust least squares: Levenberg-Marquardt on the Huber loss (iteratively reweighted; the
  Huber threshold 1.345 sigma, sigma from the median absolute deviation), so spikes and the
  distance drift of a noisy speed channel do not drag the fit;
* the Jacobian by central finite differences of the whole lap (each factor +-0.2 %);
* standard errors from ``sigma^2 (J^T W J)^-1``, inflated by ``(1 + rho) / (1 - rho)`` for the
  lag-1 autocorrelation ``rho`` of the residuals (neighbouring samples are not independent).

The fitted values are multipliers of the vehicle's own ``scaling.grip_factor``,
``scaling.power_factor``, ``scaling.aero_factor``; ``docs/correlation.md`` says more.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qsslap_vehicle.errors import ArgumentError, InputError
from qsslap_vehicle.units import M_PER_KM

from ..model.limits import MAX_CORRELATE_LENGTH_M

#: fit name -> the scaling key it multiplies
FACTORS = {"grip": "scaling.grip_factor", "power": "scaling.power_factor", "aero": "scaling.aero_factor"}
HUBER_K = 1.345  #: Huber threshold in robust standard deviations (95 % efficiency for Gaussian noise)
FD_STEP = 2e-3  #: relative finite-difference step of the Jacobian
BOUNDS = (0.2, 5.0)  #: multipliers are kept in this range
#: the log importer's curvature filter [m] for a correlation: finer than ``track import``'s 0.5 m,
#: since the apex curvature of every short corner sets a speed the fit sees (the channels are
#: despiked by a running median first: docs/correlation.md)
SMOOTH_M = 0.25
#: the log importer's station spacing [m] for a correlation (``track import``'s: 1 m)
TRACK_DS_M = 0.5


@dataclass
class CorrelationResult:
    """What :func:`correlate` found, SI throughout.

    Attributes
    ----------
    vehicle : qsslap.Vehicle
        The calibrated car (the fitted factors applied).
    baseline : qsslap.Vehicle
        The car as given.
    track : qsslap.Track
        The track built from the log.
    fit : tuple of str
        The fitted factors' names (``grip``, ``power``, ``aero``).
    multipliers : dict
        Name -> fitted multiplier of the car's scaling factor.
    std_errors : dict
        Name -> standard error of the multiplier.
    factors : dict
        Scaling key -> its value in the calibrated car.
    lap_time_log_s : float
        The logged lap time [s].
    lap_time_before_s, lap_time_after_s : float
        The simulated lap time [s] of the car as given and calibrated.
    rms_before_mps, rms_after_mps : float
        RMS of the speed residual [m/s], before and after the fit.
    iterations : int
        Iterations of the fit.
    overlay : dict
        Arrays for the overlay plot: ``s_log_m``, ``v_log_mps``, ``t_log_s`` (the log),
        ``s_sim_m``, ``v_before_mps``, ``v_after_mps``, ``t_before_s``, ``t_after_s`` (the
        simulations), ``dt_before_s``, ``dt_after_s`` (running time difference simulated - logged
        at the logged samples) [m, m/s, s].
    """

    vehicle: object  #: the calibrated vehicle (factors applied)
    baseline: object  #: the vehicle as given
    track: object  #: the track built from the log
    fit: tuple  #: the fitted factor names (``grip``, ``power``, ``aero``)
    multipliers: dict  #: name -> fitted multiplier of the vehicle's scaling factor
    std_errors: dict  #: name -> standard error of the multiplier
    factors: dict  #: scaling key -> its value in the calibrated vehicle
    lap_time_log_s: float
    lap_time_before_s: float  #: simulated, baseline vehicle
    lap_time_after_s: float  #: simulated, calibrated vehicle
    rms_before_mps: float  #: RMS speed residual
    rms_after_mps: float
    iterations: int
    overlay: dict = field(default_factory=dict)  #: arrays for the overlay plot (see :func:`correlate`)

    @property
    def lap_time_error_before_s(self) -> float:
        """Simulated - logged lap time [s] of the car as given."""
        return self.lap_time_before_s - self.lap_time_log_s

    @property
    def lap_time_error_after_s(self) -> float:
        """Simulated - logged lap time [s] of the calibrated car."""
        return self.lap_time_after_s - self.lap_time_log_s

    def summary(self) -> dict:
        """The numbers as one JSON-able dict (what ``qsslap correlate`` prints as JSON).

        Returns
        -------
        dict
            ``fit``, ``multipliers``, ``std_errors``, ``factors``, the lap times and their errors [s],
            the RMS residuals [m/s], ``iterations``, ``track_length_m`` [m] and ``samples``.
        """
        return {
            "fit": list(self.fit),
            "multipliers": dict(self.multipliers),
            "std_errors": dict(self.std_errors),
            "factors": dict(self.factors),
            "lap_time_log_s": self.lap_time_log_s,
            "lap_time_before_s": self.lap_time_before_s,
            "lap_time_after_s": self.lap_time_after_s,
            "lap_time_error_before_s": self.lap_time_error_before_s,
            "lap_time_error_after_s": self.lap_time_error_after_s,
            "rms_before_mps": self.rms_before_mps,
            "rms_after_mps": self.rms_after_mps,
            "iterations": self.iterations,
            "track_length_m": float(self.track.length),
            "samples": int(len(self.overlay.get("s_log_m", ()))),
        }


def parse_fit(fit) -> tuple:
    """The factor names to fit, checked.

    Parameters
    ----------
    fit : str or sequence of str
        ``"grip,power"`` or a sequence of names, some of ``grip``, ``power``, ``aero``.

    Returns
    -------
    tuple of str
        The names.

    Raises
    ------
    qsslap.ArgumentError
        No name, an unknown one, or one given twice (``fit``).
    """
    names = [x.strip() for x in fit.split(",")] if isinstance(fit, str) else list(fit)
    names = [x for x in names if x]
    if not names:
        raise ArgumentError("fit", f"no factor to fit (expected some of {', '.join(FACTORS)})")
    for x in names:
        if x not in FACTORS:
            raise ArgumentError("fit", f"unknown factor {x!r} (expected some of {', '.join(FACTORS)})")
    if len(set(names)) != len(names):
        raise ArgumentError("fit", f"a factor is named twice: {','.join(names)}")
    return tuple(names)


def running_median(x, closed, width=3):
    """Running median of ``width`` samples (odd): removes sensor noise, keeps steps (corner entries)."""
    x = np.asarray(x, dtype=float)
    h = width // 2
    if len(x) <= width or h == 0:
        return x.copy()
    ext = np.concatenate([x[-h - 1:-1], x, x[1:h + 1]]) if closed else np.pad(x, h, mode="edge")
    return np.median(np.lib.stride_tricks.sliding_window_view(ext, width), axis=1)


def read_log(path) -> dict:
    """The channels of a logged lap, as the log importer reads them (its column names and units).

    Parameters
    ----------
    path : str or os.PathLike
        The log CSV (docs/track-import.md, "log").

    Returns
    -------
    dict
        ``s_m`` [m] or ``t_s`` [s] (None where absent), ``v_mps`` [m/s], ``ay_mps2`` [m/s^2] or
        ``yaw_rate_radps`` [rad/s] (None where absent), as float arrays, and ``source``.

    Raises
    ------
    qsslap.InputError
        A file that is not such a log, naming the file and the column.
    """
    from ..io.importers.log import LOG_AY, LOG_DIST, LOG_SPEED, LOG_TIME, LOG_YAW
    from ..io.tables import read_table

    table = read_table(path)
    src = table.source
    if not table.header:
        raise InputError(src, "header", "a log needs a header row naming its channels (e.g. t_s,v_mps,ay_mps2)")

    def scaled(aliases, label):
        for name, factor in aliases.items():
            if name in table.names:
                i = table.names.index(name)
                return table.column(i, table.names[i]) * factor
        return None

    def plain(aliases):
        i = table.find(aliases)
        return None if i is None else table.column(i, table.names[i])

    out = {"source": src, "v_mps": scaled(LOG_SPEED, "speed"), "s_m": plain(LOG_DIST), "t_s": plain(LOG_TIME),
           "ay_mps2": scaled(LOG_AY, "lateral acceleration"), "yaw_rate_radps": scaled(LOG_YAW, "yaw rate")}
    if out["v_mps"] is None:
        raise InputError(src, "header", f"no speed column (expected one of: {', '.join(LOG_SPEED)})")
    if out["s_m"] is None and out["t_s"] is None:
        raise InputError(src, "header",
                         f"no distance or time column (expected one of: {', '.join(LOG_DIST + LOG_TIME)})")
    if out["ay_mps2"] is None and out["yaw_rate_radps"] is None:
        raise InputError(src, "header", "no lateral acceleration or yaw rate column (expected one of: "
                         f"{', '.join(list(LOG_AY) + list(LOG_YAW))})")
    return out


def log_track(log: dict, *, closed=True, smooth_m=None, ds=None, median=3, name="log"):
    """The track, distance and time of a logged lap: the log importer on the channels after a running median.

    The median (so that sensor noise does not become curvature noise, which would lower every
    corner limit: the solver takes minima) is followed by
    `qsslap.io.importers.track_from_log`; the distance is integrated from the filtered speed
    (unless the log has a distance channel), the time from the speed where absent.

    Parameters
    ----------
    log : dict
        What :func:`read_log` returns.
    closed : bool, default True
        The log is one lap (False: an open run).
    smooth_m : float, optional
        The importer's curvature filter [m] (default its own).
    ds : float, optional
        The importer's station spacing [m] (default its own).
    median : int, default 3
        Samples of the running median (odd).
    name : str, default "log"
        The track's name.

    Returns
    -------
    track : qsslap.Track
        The station track.
    s : numpy.ndarray
        Distance [m] at each logged sample, from 0.
    t : numpy.ndarray
        Time [s] at each logged sample, from 0.
    """
    from ..io.importers.log import distance_from_time, track_from_log

    v = np.maximum(running_median(log["v_mps"], closed, median), 0.0)
    lat = {k: running_median(log[k], closed, median) for k in ("ay_mps2", "yaw_rate_radps") if log[k] is not None}
    lat = {"ay_mps2": lat["ay_mps2"]} if "ay_mps2" in lat else lat
    opts = {k: val for k, val in (("smooth_m", smooth_m), ("ds", ds)) if val is not None}
    track = track_from_log(v, s_m=log["s_m"], t_s=None if log["s_m"] is not None else log["t_s"], closed=closed,
                           name=name, source=log["source"], **lat, **opts)
    if log["s_m"] is not None:
        s = log["s_m"] - log["s_m"][0]
        if log["t_s"] is not None:
            t = log["t_s"] - log["t_s"][0]
        else:
            vm = np.maximum(0.5 * (v[1:] + v[:-1]), 1e-3)
            t = np.concatenate([[0.0], np.cumsum(np.diff(s) / vm)])
    else:
        s = distance_from_time(log["t_s"], v)
        t = log["t_s"] - log["t_s"][0]
    return track, s, t


def _lap(vehicle, track, ds, start_speed_mps, clip=False):
    """(s, v, t, lap time) of ``vehicle`` on ``track``; ``clip``: the start speed is at most the car's
    top speed (:func:`qsslap.simulation.simulate.top_speed_mps`; the passes would cap it there), not refused."""
    from ..simulation.simulate import make_backend, simulate, top_speed_mps

    caps = make_backend(vehicle)
    if clip:
        start_speed_mps = min(start_speed_mps, top_speed_mps(caps))
    res = simulate(vehicle, track, ds=ds, start_speed_mps=start_speed_mps, caps=caps)
    ch = res.channels
    return ch["s_m"].to_numpy(), ch["v_mps"].to_numpy(), ch["t_s"].to_numpy(), float(res.lap_time)


def correlate(vehicle, log_path, *, kind="log", fit=("grip", "power"), ds=None, smooth_m=SMOOTH_M,
              track_ds=TRACK_DS_M, closed=True, start_speed_mps=None, max_iterations=30) -> CorrelationResult:
    """Fit scaling factors of a car to a logged lap: robust least squares on speed over distance.

    The car is simulated on the track built from the log (the periodic lap of a closed log, a
    standing or given start otherwise) and the chosen factors (multipliers of the car's own
    ``scaling.grip_factor``, ``scaling.power_factor``, ``scaling.aero_factor``) are fitted by
    Levenberg-Marquardt on the Huber loss, with standard errors inflated for the residuals'
    autocorrelation (docs/correlation.md).

    Parameters
    ----------
    vehicle : qsslap.Vehicle or str or os.PathLike
        The car, or its vehicle file.
    log_path : str or os.PathLike
        The logged lap (``t_s,v_mps,ay_mps2`` or yaw rate, read as the log importer reads it).
    kind : {"log"}, default "log"
        The importer: a logged lap.
    fit : str or sequence of str, default ("grip", "power")
        The factors to fit (:func:`parse_fit`).
    ds : float, optional
        The simulation's mesh spacing [m] (default 0.5 m).
    smooth_m : float, default 0.25
        The importer's curvature filter [m] (:data:`SMOOTH_M`).
    track_ds : float, default 0.5
        The importer's station spacing [m] (:data:`TRACK_DS_M`).
    closed : bool, default True
        The log is one lap (False: an open run).
    start_speed_mps : float, optional
        An open log's start speed [m/s] (default: the first logged speed, at most the car's top
        speed; a given one above it is refused).
    max_iterations : int, default 30
        Most iterations of the fit.

    Returns
    -------
    CorrelationResult
        The calibrated car, the multipliers and their standard errors, the lap times before and
        after, and the arrays of the overlay plot.

    Raises
    ------
    qsslap.ArgumentError
        A bad ``kind``, ``fit`` or ``max_iterations``.
    qsslap.InputError
        A bad log (more than ``qsslap.model.limits.MAX_TABLE_LINES`` lines is refused before it is
        read; longer than ``qsslap.model.limits.MAX_CORRELATE_LENGTH_M``, before the fit), or a
        factor of 0 in the car.
    """
    from qsslap_vehicle.vehicle import Vehicle, load_vehicle

    if kind != "log":
        raise ArgumentError("kind", f"correlation needs a logged lap (kind 'log'), got {kind!r}")
    names = parse_fit(fit)
    if not isinstance(max_iterations, int) or max_iterations < 1:
        raise ArgumentError("max_iterations", f"must be a whole number >= 1, got {max_iterations!r}")
    base = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    log = read_log(log_path)  # at most limits.MAX_TABLE_LINES lines, refused before it is split
    track, s_log, t_log = log_track(log, closed=closed, smooth_m=smooth_m, ds=track_ds, name=Path(log_path).stem)
    if track.length > MAX_CORRELATE_LENGTH_M:  # every step of the fit simulates the whole log
        raise InputError(log["source"], "distance", f"the log is {track.length / M_PER_KM:.4g} km long, more than the "
                         f"limit of {MAX_CORRELATE_LENGTH_M / M_PER_KM:g} km for a correlation (one lap or run; "
                         "the fit simulates it ~100 times)")
    v_log = np.maximum(log["v_mps"], 0.0)
    clip = not track.closed and start_speed_mps is None  # the first logged speed, at most each car's top speed
    if clip:
        start_speed_mps = float(v_log[0])
    keys = [FACTORS[n] for n in names]
    base_vals = np.array([base[k] for k in keys], dtype=float)
    for name, key, val in zip(names, keys, base_vals):
        if not val > 0:
            raise InputError(base.source, key, f"is {val:g}: a factor of 0 cannot be scaled ({name})")

    def car(m):
        return base.replace({k: float(b * x) for k, b, x in zip(keys, base_vals, m)})

    def speeds(m):
        s, v, _, _ = _lap(car(m), track, ds, start_speed_mps, clip)
        return np.interp(s_log, s, v)

    def resid(m):
        return speeds(m) - v_log

    m = np.ones(len(names))
    r = resid(m)
    r0 = r.copy()
    lam = 1e-3
    it = 0
    for _ in range(max_iterations):
        it += 1
        w = _huber_weights(r)
        jac = _jacobian(resid, m)
        a = jac.T @ (w[:, None] * jac)
        g = jac.T @ (w * r)
        cost = float(np.sum(_huber_rho(r, _scale(r))))
        improved = False
        for _ in range(12):
            step = -np.linalg.solve(a + lam * np.diag(np.diag(a) + 1e-12), g)
            m_new = np.clip(m + step, *BOUNDS)
            r_new = resid(m_new)
            if float(np.sum(_huber_rho(r_new, _scale(r)))) < cost:
                m, r, lam, improved = m_new, r_new, max(lam / 10, 1e-9), True
                break
            lam *= 10
        if not improved or np.max(np.abs(step)) < 1e-6:
            break
    jac = _jacobian(resid, m)
    w = _huber_weights(r)
    se = _std_errors(jac, w, r)
    calibrated = car(m)
    s0, v0, tt0, lap0 = _lap(base, track, ds, start_speed_mps, clip)
    s1, v1, tt1, lap1 = _lap(calibrated, track, ds, start_speed_mps, clip)
    overlay = {
        "s_log_m": s_log, "v_log_mps": v_log, "t_log_s": t_log,
        "s_sim_m": s1, "v_before_mps": np.interp(s1, s0, v0), "v_after_mps": v1,
        "t_before_s": np.interp(s1, s0, tt0), "t_after_s": tt1,
        "dt_before_s": np.interp(s_log, s0, tt0) - t_log, "dt_after_s": np.interp(s_log, s1, tt1) - t_log,
    }
    return CorrelationResult(
        vehicle=calibrated, baseline=base, track=track, fit=names,
        multipliers={n: float(x) for n, x in zip(names, m)},
        std_errors={n: float(e) for n, e in zip(names, se)},
        factors={k: float(calibrated[k]) for k in keys},
        lap_time_log_s=float(t_log[-1]), lap_time_before_s=lap0, lap_time_after_s=lap1,
        rms_before_mps=float(np.sqrt(np.mean(r0 ** 2))), rms_after_mps=float(np.sqrt(np.mean(r ** 2))),
        iterations=it, overlay=overlay)


def _scale(r) -> float:
    """Robust standard deviation of the residuals (median absolute deviation)."""
    mad = float(np.median(np.abs(r - np.median(r))))
    return max(1.4826 * mad, 1e-9)


def _huber_weights(r):
    c = HUBER_K * _scale(r)
    a = np.abs(r)
    return np.where(a <= c, 1.0, c / np.maximum(a, 1e-300))


def _huber_rho(r, sigma):
    c = HUBER_K * sigma
    a = np.abs(r)
    return np.where(a <= c, 0.5 * a * a, c * a - 0.5 * c * c)


def _jacobian(resid, m):
    cols = []
    for j in range(len(m)):
        h = FD_STEP * max(abs(m[j]), 1e-3)
        up, dn = m.copy(), m.copy()
        up[j] += h
        dn[j] -= h
        cols.append((resid(up) - resid(dn)) / (2 * h))
    return np.column_stack(cols)


def _std_errors(jac, w, r):
    n, p = jac.shape
    if n <= p:
        return [math.nan] * p
    a = jac.T @ (w[:, None] * jac)
    try:
        cov = np.linalg.inv(a)
    except np.linalg.LinAlgError:
        return [math.inf] * p
    sigma2 = float(np.sum(w * r * r) / (n - p))
    rc = r - r.mean()
    den = float(np.sum(rc * rc))
    rho = float(np.sum(rc[1:] * rc[:-1]) / den) if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.99)
    inflate = (1 + rho) / (1 - rho)
    return [float(math.sqrt(max(cov[i, i] * sigma2 * inflate, 0.0))) for i in range(p)]


def plot_correlation(result: CorrelationResult, directory, stem="correlation", formats=("png", "svg"), *,
                     overwrite=False) -> list:
    """The overlay figure: logged and simulated speed (before and after the fit) over distance, and
    the running time difference simulated - logged.

    Parameters
    ----------
    result : CorrelationResult
        What :func:`correlate` returned.
    directory : str or os.PathLike
        The folder (made if missing).
    stem : str, default "correlation"
        The file name's stem: ``DIR/STEM.png`` and ``.svg``.
    formats : sequence of str, default ("png", "svg")
        The image formats.
    overwrite : bool, default False
        Replace files already there (the command line does); else an existing one is refused,
        nothing written.

    Returns
    -------
    list of pathlib.Path
        The files written (by the one writer).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from qsslap_vehicle.units import MPS_TO_KMH

    from ..io.outputs import check_new, make_dir, save_figures
    from ..model.quantities import axis_label

    directory = make_dir(directory)
    paths = [directory / f"{stem}.{ext}" for ext in formats]
    if not overwrite:
        check_new(paths)

    o = result.overlay
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, height_ratios=(2.2, 1))
    ax1.plot(o["s_log_m"], o["v_log_mps"] * MPS_TO_KMH, ".", ms=2, color="0.45", label="logged")
    ax1.plot(o["s_sim_m"], o["v_before_mps"] * MPS_TO_KMH, "-", lw=1, color="tab:blue", alpha=0.7,
             label=f"simulated, as given ({result.lap_time_before_s:.3f} s)")
    fitted = ", ".join(f"{n} x{result.multipliers[n]:.4f}" for n in result.fit)
    ax1.plot(o["s_sim_m"], o["v_after_mps"] * MPS_TO_KMH, "-", lw=1.2, color="tab:red",
             label=f"simulated, fitted: {fitted} ({result.lap_time_after_s:.3f} s)")
    ax1.set_ylabel(axis_label("v_mps"))
    ax1.set_title(f"{result.baseline.name} against the log ({result.lap_time_log_s:.3f} s)")
    ax1.legend(loc="lower right", fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.plot(o["s_log_m"], o["dt_before_s"], "-", color="tab:blue", alpha=0.7, label="as given")
    ax2.plot(o["s_log_m"], o["dt_after_s"], "-", color="tab:red", label="fitted")
    ax2.axhline(0.0, color="0.3", lw=0.8)
    ax2.set_xlabel(axis_label("s_m"))
    ax2.set_ylabel("time simulated - logged [s]")
    ax2.legend(loc="best", fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    try:
        return save_figures(fig, paths, replace=overwrite, dpi=110)
    finally:
        plt.close(fig)
