"""The load-transfer model's channels and KPIs: registered, after the point mass's, physically consistent."""

from __future__ import annotations

import numpy as np
import pytest

import qsslap
from qsslap.model import quantities as Q
from qsslap.model.vehicle_kpis import LOAD_TRANSFER_CHANNELS as CHANNELS
from qsslap.simulation.events import run_event
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"
GEOMETRY = {"model": "load_transfer", "chassis.cg_height_m": 0.3, "chassis.front_weight_fraction": 0.5}


@pytest.fixture(scope="module")
def autocross():
    car = qsslap.load_vehicle(RS8).replace(GEOMETRY)
    return run_event("autocross", car)


def test_channels_and_kpis_are_registered_and_only_on_a_load_transfer_car(autocross):
    ch = autocross.result.channels
    assert list(ch.columns) == list(Q.names(Q.CHANNEL)) + list(Q.names(Q.LT_CHANNEL)) == \
        list(Q.names(Q.CHANNEL)) + list(CHANNELS)
    assert set(Q.names(Q.LT_RUN)) <= set(autocross.kpis) and set(Q.names(Q.LT_RUN)) <= set(autocross.result.kpis)
    pm = run_event("autocross", qsslap.load_vehicle(RS8))
    assert not set(Q.names(Q.LT_RUN)) & set(pm.kpis) and not set(CHANNELS) & set(pm.result.channels.columns)


def test_wheel_loads_add_up_to_the_normal_load(autocross):
    ch = autocross.result.channels
    total = ch[list(CHANNELS[:4])].sum(axis=1).to_numpy()
    np.testing.assert_allclose(total, ch["normal_load_N"].to_numpy(), rtol=1e-12)
    assert (ch[list(CHANNELS[:4])].to_numpy() >= 0.0).all()
    # braking loads the front, accelerating the rear
    front = (ch["fz_front_inner_N"] + ch["fz_front_outer_N"]).to_numpy()
    rear = (ch["fz_rear_inner_N"] + ch["fz_rear_outer_N"]).to_numpy()
    ax = ch["ax_mps2"].to_numpy()
    assert (front[ax < -1.0] > rear[ax < -1.0]).all() and (front[ax > 1.0] < rear[ax > 1.0]).all()


def test_inner_wheel_lift_time_grows_with_the_cg_height():
    base = qsslap.load_vehicle(RS8).replace(GEOMETRY)
    low = run_event("skidpad", base.replace({"chassis.cg_height_m": 0.1})).kpis
    high = run_event("skidpad", base.replace({"chassis.cg_height_m": 0.6})).kpis
    assert low["time_inner_wheel_lifted_s"] == 0.0 and low["distance_inner_wheel_lifted_m"] == 0.0
    assert high["time_inner_wheel_lifted_s"] == pytest.approx(high["time_s"], rel=1e-9)  # lifted all the way


@pytest.mark.parametrize("lltd, front", [(0.8, True), (0.2, False)])
def test_the_axle_with_more_roll_moment_limits_the_corner(lltd, front):
    car = qsslap.load_vehicle(RS8).replace({**GEOMETRY, "chassis.lltd_front": lltd})
    ev = run_event("autocross", car)
    ch = ev.result.channels
    curved = ch["curvature_1pm"].to_numpy() != 0.0
    axle = ch["limiting_axle"].to_numpy()[curved]
    assert (axle == (1.0 if front else 2.0)).mean() > 0.95
    kp = ev.kpis
    assert (kp["time_front_limited_s"] > 0.0) == front and (kp["time_rear_limited_s"] > 0.0) == (not front)
