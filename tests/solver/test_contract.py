"""The capability contract between the master and its backends (qsslap.solver.contract)."""

from __future__ import annotations

import numpy as np
import pytest

import qsslap
from qsslap.simulation.simulate import make_backend
from qsslap.solver.contract import MEMBERS, Backend, missing_members
from qsslap.solver.native import NativeVehicle
from qsslap.solver.python import PythonSolver
from qsslap_vehicle import envelope
from tests.helpers import ROOT

CAR = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
TRACK = qsslap.Track("t", True, (qsslap.Segment(60.0), qsslap.Segment(25.0, 12.0, 1), qsslap.Segment(30.0),
                                 qsslap.Segment(40.0, 20.0, -1)))

#: what simulate(), the results, the events and the sweeps ask of a backend
EXPECTED = {"backend", "p", "corner", "accel", "decel", "mass_kg", "efficiency", "fuel_energy_density_Jpkg",
            "thermal_efficiency", "n_gears", "corner_many", "accel_many", "decel_many", "operating_points",
            "forces", "resistance"}


def test_contract_members():
    assert set(MEMBERS) == EXPECTED and len(MEMBERS) == len(EXPECTED)


def test_native_backend_implements_the_contract():
    caps = make_backend(CAR)
    assert isinstance(caps, NativeVehicle)
    assert missing_members(caps) == []
    assert isinstance(caps, Backend)
    assert caps.backend == "native" and caps.n_gears == len(CAR["drivetrain.gear_ratios"])


def test_native_array_methods_agree_with_the_scalar_capabilities():
    caps = make_backend(CAR)
    rng = np.random.default_rng(1)
    v = rng.uniform(0.0, 35.0, 50)
    k = rng.uniform(-0.1, 0.1, 50)
    g = np.zeros(50)
    for many, scalar, args in ((caps.corner_many, caps.corner, (k, g)),
                               (caps.accel_many, caps.accel, (v, k, g)),
                               (caps.decel_many, caps.decel, (v, k, g))):
        got = many(*args)
        assert got.shape == (50,)
        np.testing.assert_allclose(got, [scalar(caps.p, *a) for a in zip(*args)], rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(caps.corner_many(k, g), envelope.corner_speed_limit_mps(caps.p, k, g), rtol=0)


class _Lacking:
    backend = "lacking"
    p = None


def test_simulate_rejects_an_object_that_is_not_a_backend():
    with pytest.raises(qsslap.ArgumentError, match="caps: _Lacking is not a qsslap backend: it lacks corner") as e:
        qsslap.simulate(CAR, TRACK, caps=_Lacking())
    assert e.value.argument == "caps"
    assert not isinstance(_Lacking(), Backend)


class _Wrapped:
    """A backend written against the contract only: the native physics behind another name."""

    backend = "wrapped"

    def __init__(self, inner):
        self._inner = inner
        for name in MEMBERS:
            if name != "backend":
                setattr(self, name, getattr(inner, name))


@pytest.mark.parametrize("compat", [None, "optimumlap"])
@pytest.mark.parametrize("closed", [True, False])
def test_any_backend_is_walked_by_the_python_solver(compat, closed):
    track = TRACK if closed else qsslap.Track("open", False, TRACK.segments)
    caps = _Wrapped(make_backend(CAR, compat=compat))
    assert isinstance(caps, Backend)
    from qsslap.simulation.simulate import _solver

    assert isinstance(_solver(caps), PythonSolver)
    native = qsslap.simulate(CAR, track, compat=compat)
    plain = qsslap.simulate(CAR, track, compat=compat, caps=caps)
    assert abs(plain.lap_time / native.lap_time - 1.0) <= 1e-12
    np.testing.assert_allclose(plain.channels["v_mps"], native.channels["v_mps"], rtol=0, atol=1e-12)


def test_unknown_backend_names_the_argument():
    with pytest.raises(qsslap.ArgumentError, match="^backend: unknown backend 'gpu'") as e:
        make_backend(CAR, "gpu")
    assert e.value.argument == "backend"
