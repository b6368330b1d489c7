"""The load-transfer model's own channels and KPIs (``model = "load_transfer"``): wheel loads, the axle that
limits each corner, time and distance with an inner wheel lifted.  Names, units and meanings:
:mod:`qsslap.model.quantities` (carriers ``load-transfer channel`` and ``load-transfer run``)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from qsslap_vehicle import loadtransfer

#: a node is at its corner speed limit within this share
AT_LIMIT_REL = 1e-6
#: the channels, in their order
CHANNELS = ("fz_front_inner_N", "fz_front_outer_N", "fz_rear_inner_N", "fz_rear_outer_N", "limiting_axle")


def is_load_transfer(vehicle) -> bool:
    """True for a car with model = "load_transfer"."""
    return getattr(vehicle, "values", {}).get("model", 0.0) == 1.0


def channels(p, channels_df: pd.DataFrame, grade_rad) -> pd.DataFrame:
    """The load-transfer channels at every node of a run's channels (``v_mps``, ``curvature_1pm``, ``ax_mps2``)."""
    v = channels_df["v_mps"].to_numpy(dtype=float)
    kappa = channels_df["curvature_1pm"].to_numpy(dtype=float)
    ax = channels_df["ax_mps2"].to_numpy(dtype=float)
    grade = np.broadcast_to(np.asarray(grade_rad, dtype=float), v.shape)
    fi, fo, ri, ro = loadtransfer.wheel_loads_all_N(p, v, kappa, grade, ax)
    axle = loadtransfer.limiting_axle(p, kappa, grade)
    return pd.DataFrame({"fz_front_inner_N": fi, "fz_front_outer_N": fo, "fz_rear_inner_N": ri,
                         "fz_rear_outer_N": ro, "limiting_axle": np.asarray(axle, dtype=float)},
                        index=channels_df.index)


def kpis(channels_df: pd.DataFrame) -> dict:
    """Time and distance with an inner wheel lifted, and time at the corner limit by the axle that sets it."""
    t = channels_df["t_s"].to_numpy(dtype=float)
    s = channels_df["s_m"].to_numpy(dtype=float)
    dt, ds = np.diff(t), np.diff(s)
    w_t = np.concatenate(([0.0], dt)) * 0.5 + np.concatenate((dt, [0.0])) * 0.5
    w_s = np.concatenate(([0.0], ds)) * 0.5 + np.concatenate((ds, [0.0])) * 0.5
    loads = channels_df[list(CHANNELS[:4])].to_numpy(dtype=float)
    lifted = np.any(loads <= 0.0, axis=1)
    v = channels_df["v_mps"].to_numpy(dtype=float)
    at_limit = (channels_df["curvature_1pm"].to_numpy() != 0.0) & (
        v >= channels_df["v_limit_mps"].to_numpy(dtype=float) * (1.0 - AT_LIMIT_REL))
    axle = channels_df["limiting_axle"].to_numpy()
    return {"time_inner_wheel_lifted_s": float(w_t[lifted].sum()),
            "distance_inner_wheel_lifted_m": float(w_s[lifted].sum()),
            "time_front_limited_s": float(w_t[at_limit & (axle == 1.0)].sum()),
            "time_rear_limited_s": float(w_t[at_limit & (axle == 2.0)].sum())}
