"""The compiled KPI kernel (qsslap.solver.kpis) against the un-compiled code path, and the lazy Result.

References: numpy's own ``np.sum``; the vectorised numpy physics of qsslap_vehicle (the path
the FMU backend takes, here with the native backend's numpy functions); the kernels run as
plain Python.
"""

from __future__ import annotations

import numpy as np
import pytest

import qsslap
from qsslap import InputError
from qsslap.simulation.results import CHANNELS, Nodes, node_arrays
from qsslap.simulation.simulate import make_backend
from qsslap.solver import kpis as K
from qsslap.solver.native import NativeVehicle
from tests.helpers import ROOT, synthetic_car


class NumpyVehicle(NativeVehicle):
    """The native capability object, not recognised as native: channels and KPIs take the
    array path (numpy physics, as for the FMU backend)."""

    backend = "numpy"


def test_pairwise_sum_is_numpy_sum():
    """Bit for bit, below and above numpy's block of 128 and at odd splits, compiled and not."""
    import numba

    compiled = numba.njit(K.pairwise_sum)
    rng = np.random.default_rng(1)
    for n in [*range(0, 140), 255, 256, 257, 1000, 4666, 8193, 100_001]:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)
        assert compiled(a) == np.sum(a), n
        assert K.pairwise_sum(a) == np.sum(a), n


def _solved(vehicle_file, track_file, **kw):
    car = qsslap.load_vehicle(ROOT / "vehicles" / vehicle_file)
    res = qsslap.simulate(car, qsslap.load_track(ROOT / "tracks" / track_file), **kw)
    return car, res._solution


@pytest.mark.parametrize("vehicle_file", ["rs8.toml", "ev_example.toml"])
@pytest.mark.parametrize("track_file", ["endurance.csv", "autocross.csv"])
def test_compiled_node_arrays_equal_numpy_physics(vehicle_file, track_file):
    _, sol = _solved(vehicle_file, track_file)
    fast = sol.nodes
    slow = node_arrays(NumpyVehicle(sol.caps.p), sol.mesh, sol.v, sol.vlim)
    for name, a, b in zip(Nodes._fields, fast, slow):
        assert np.array_equal(a, b), name
    assert np.any(fast.nodes[5] == 1.0) and np.any(fast.nodes[5] < 1.0)  # full and part throttle both occur


@pytest.mark.parametrize("vehicle_file", ["rs8.toml", "ev_example.toml"])
def test_kpi_kernel_compiled_equals_plain_python(vehicle_file):
    _, sol = _solved(vehicle_file, "endurance.csv")
    nd, m = sol.nodes, sol.mesh
    r = nd.nodes
    args = (nd.h, sol.dt, sol.v, sol.vlim, nd.ax, m.curvature_1pm, m.cell_curvature_1pm, r[0], r[5], r[6], r[7],
            r[12], nd.wheel, nd.res_work, nd.drag_work, nd.grade_work, 0, False, sol.caps.n_gears,
            *K.regen_args(sol.caps.p, False))
    compiled = K.kpi_values_c(*args)
    plain = np.asarray(K.kpi_values(*args), dtype=float)
    assert np.array_equal(compiled, plain)


def test_kpis_through_the_array_path_equal_native():
    """simulate().kpis of a backend answering with arrays (the FMU's way) == the native backend's."""
    car = qsslap.load_vehicle(ROOT / "vehicles" / "ev_example.toml")
    track = qsslap.load_track(ROOT / "tracks" / "endurance.csv")
    native = qsslap.simulate(car, track)
    other = qsslap.simulate(car, track, caps=NumpyVehicle(make_backend(car).p))
    assert other.kpis == native.kpis
    assert other.channels.equals(native.channels)


def test_kpi_values_closed_form():
    """A one-gear constant-torque car on a straight from rest: distance, energy and shares by hand."""
    car = synthetic_car()
    track = qsslap.Track("straight", False, (qsslap.Segment(60.0),))
    res = qsslap.simulate(car, track, ds=0.5)
    k = res.kpis
    assert k["distance_m"] == pytest.approx(60.0, rel=1e-12)
    # no resistance: the wheel work is the kinetic energy at the end (braking to 0 is not asked on an open track)
    v_end = res.channels["v_mps"].iloc[-1]
    assert k["wheel_energy_J"] == pytest.approx(0.5 * 250.0 * v_end**2, rel=1e-9)
    assert k["braking_energy_J"] == 0.0 and k["resistance_energy_J"] == 0.0
    assert k["time_in_corners_pct"] == 0.0 and k["nodes_in_gear_1_pct"] == 100.0 and k["gear_shifts"] == 0
    assert k["time_accelerating_pct"] + k["time_braking_pct"] + k["time_constant_speed_pct"] == pytest.approx(100.0)


def test_result_is_lazy_and_cached(monkeypatch):
    """The KPIs and the channels are computed when first asked for, once each (the calls of the functions
    that compute them are counted), and asking for the KPIs does not compute the channels."""
    from qsslap.simulation import results

    computed = []

    def counted(name, real):
        def f(*args, **kwargs):
            computed.append(name)
            return real(*args, **kwargs)

        return f

    monkeypatch.setattr(K, "kpis_from_values", counted("kpis", K.kpis_from_values))
    monkeypatch.setattr(results, "make_channels", counted("channels", results.make_channels))
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    res = qsslap.simulate(car, qsslap.load_track(ROOT / "tracks" / "endurance.csv"))
    assert res.lap_time > 0.0 and res.lap_time_s == res.lap_time
    assert computed == []
    k = res.kpis
    assert res.kpis == k and computed == ["kpis"]
    ch = res.channels
    assert res.channels.equals(ch) and list(ch.columns) == list(CHANNELS)
    assert computed == ["kpis", "channels"]
    assert ch["t_s"].iloc[-1] == res.lap_time
    assert res.info["mesh"].n == len(ch)


def _same(a, b):
    """Equal KPI dicts, NaN equal to NaN (bit for bit otherwise)."""
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        assert x == y or (isinstance(x, float) and np.isnan(x) and np.isnan(y)), (key, x, y)


@pytest.mark.parametrize("track_file", ["endurance.csv", "autocross.csv", "acceleration.csv", "skidpad.csv"])
def test_kpis_asked_first_equal_kpis_after_the_channels(track_file):
    """Result.kpis asked before the channels takes only the rows a KPI reads, with the passes' kept
    queries; asked after them, the channels' full per-node arrays: the same figures, for random setups
    (grade and lift included), closed and open runs."""
    rng = np.random.default_rng(14)
    base = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    track = qsslap.load_track(ROOT / "tracks" / track_file)
    for _ in range(6):
        car = base.replace({"mass_kg": float(rng.uniform(200, 320)), "tyre.mu_lat": float(rng.uniform(1.2, 2.0)),
                            "aero.lift_coefficient": float(rng.uniform(-0.5, 4.0)),
                            "scaling.power_factor": float(rng.uniform(0.5, 1.5))})
        for start in (None, 5.0):
            first = qsslap.simulate(car, track, start_speed_mps=start)
            k_first = first.kpis
            assert first._solution._nodes is None  # the channels' arrays were not built for the KPIs
            after = qsslap.simulate(car, track, start_speed_mps=start)
            after.channels  # noqa: B018
            _same(k_first, after.kpis)


def test_car_that_cannot_move_still_raises_in_simulate():
    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml").replace(
        {"scaling.power_factor": 1e-9, "tyre.rolling_resistance_coefficient": 0.5})
    with pytest.raises(InputError, match="cannot move"):
        qsslap.simulate(car, qsslap.load_track(ROOT / "tracks" / "acceleration.csv"))


def test_result_pickles_with_its_kpis_and_channels():
    import pickle

    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    res = qsslap.simulate(car, qsslap.load_track(ROOT / "tracks" / "skidpad.csv"))
    back = pickle.loads(pickle.dumps(res))
    assert back.lap_time == res.lap_time and back.kpis == res.kpis and back.channels.equals(res.channels)
