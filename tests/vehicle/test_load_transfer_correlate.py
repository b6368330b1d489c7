"""``qsslap correlate`` on a load-transfer car: the factors of a logged lap of the same car with known factors
(the log made by the simulator, as tests/analysis/test_correlate.py makes them) are fitted back."""

from __future__ import annotations

import pytest

import qsslap
from qsslap.analysis.correlate import correlate
from tests.analysis.test_correlate import bundled, write_log
from tests.helpers import ROOT

TRUTH = {"scaling.grip_factor": 0.95, "scaling.power_factor": 1.05}


def test_correlate_fits_the_factors_of_a_load_transfer_car(tmp_path):
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8_load_transfer.toml")
    log = tmp_path / "lt.csv"
    write_log(log, car.replace(TRUTH), bundled())
    res = correlate(car, log)
    # the point mass's tolerances on this lap (tests/analysis/test_correlate.py): 1 % grip, 2 % power
    assert res.multipliers["grip"] == pytest.approx(0.95, rel=0.01)
    assert res.multipliers["power"] == pytest.approx(1.05, rel=0.02)
    fitted = car.replace(res.factors)
    assert fitted["model"] == 1.0 and fitted["chassis.cg_height_m"] == car["chassis.cg_height_m"]
