"""The load-transfer model in the FMU: the master's walk on the QSSVehicle FMU (built here: slow) gives the native
solver's lap on a load-transfer car to round-off, its parameters set through the FMU's interface table."""

from __future__ import annotations

import numpy as np
import pytest

import qsslap
from qsslap.simulation.events import default_track
from tests.helpers import ROOT

pytest.importorskip("fmpy", reason="fmpy is not installed (pip install -e .[fmu])")
pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    from qsslap.fmu.build import build

    return build(ROOT / "vehicles" / "rs8.toml", tmp_path_factory.mktemp("lt") / "QSSVehicle.fmu")


@pytest.mark.parametrize("event", ["skidpad", "autocross", "acceleration"])
@pytest.mark.parametrize("changes", [{}, {"chassis.cg_height_m": 0.4, "chassis.lltd_front": 0.6,
                                          "drivetrain.layout": "AWD", "brakes.bias_front": 0.6,
                                          "tyre.ellipse_exponent": 2.3, "aero.balance_front": 0.4}])
def test_fmu_walk_equals_native_on_the_load_transfer_model(fmu, event, changes):
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8_load_transfer.toml").replace(changes)
    track = default_track(event)
    native = qsslap.simulate(car, track)
    walked = qsslap.simulate(car, track, backend="fmu", fmu=fmu)
    assert walked.lap_time == pytest.approx(native.lap_time, rel=1e-12)
    np.testing.assert_allclose(walked.channels["v_mps"].to_numpy(), native.channels["v_mps"].to_numpy(),
                               rtol=1e-12, atol=1e-12)
    for key in ("fz_front_inner_N", "fz_rear_outer_N", "limiting_axle"):
        np.testing.assert_allclose(walked.channels[key].to_numpy(), native.channels[key].to_numpy(), rtol=1e-9)
    pm = qsslap.simulate(qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml"), track)
    assert abs(walked.lap_time - pm.lap_time) > 1e-3  # the FMU ran the load-transfer model, not the point mass
