"""The same sweep on a real local Dask cluster (two worker processes) gives the local table.

``integration``: the cluster starts worker processes (each imports numpy, numba and qsslap) and one
test builds the FMU in a subprocess; ~15 s, so the fast loop (``-m "not integration"``) leaves them out.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

import qsslap
from qsslap.sweeps import Target, parse_param, read_table, run_sweep, setup_table
from tests.helpers import ROOT

pytestmark = pytest.mark.integration

RS8 = ROOT / "vehicles" / "rs8.toml"


@pytest.fixture(scope="module")
def runner():
    pytest.importorskip("dask.distributed")  # here, not at import: collecting the fast loop need not import dask
    from qsslap.sweeps import DaskRunner

    r = DaskRunner(workers=2)
    yield r
    r.close()


@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory):
    dist = ROOT / "dist" / "QSSVehicle.fmu"
    if dist.exists():
        return dist
    out = tmp_path_factory.mktemp("fmu") / "QSSVehicle.fmu"
    try:
        r = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "-o", str(out)], capture_output=True,
                           text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"cannot build the FMU ({exc})")
    if r.returncode != 0 or not out.exists():
        pytest.skip(f"python build_fmu.py failed: {(r.stderr or r.stdout).strip()[-300:]}")
    return out


def _both(tmp_path, runner, veh, target, keys, table, chunk):
    local, dask = tmp_path / "local.csv", tmp_path / "dask.csv"
    run_sweep(veh, target, keys, table, local, chunk=chunk)
    counts = run_sweep(veh, target, keys, table, dask, chunk=chunk, runner=runner)
    assert counts["done"] == len(table)
    return read_table(local), read_table(dask)


def test_native_sweep_on_two_workers(tmp_path, runner):
    veh = qsslap.load_vehicle(RS8)
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    keys, table = setup_table([parse_param("mass_kg=200:300"), parse_param("aero.lift_coefficient=0:4")],
                              samples=40, method="lhs", seed=2)
    a, b = _both(tmp_path, runner, veh, Target(track=track), keys, table, chunk=7)
    assert a["setup"].tolist() == list(range(40))
    assert a.equals(b)
    assert runner.n_workers == 2


def test_event_sweep_on_two_workers_resumes(tmp_path, runner):
    veh = qsslap.load_vehicle(RS8)
    track = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
    keys, table = setup_table([parse_param("mass_kg=240:270:10"), parse_param("scaling.power_factor=0.9,1.1")])
    target = Target(track=track, event="acceleration")
    full = tmp_path / "full.parquet"
    run_sweep(veh, target, keys, table, full, chunk=3)
    out = tmp_path / "d.parquet"
    seen = []

    def stop(rows):
        seen.append(rows)
        if len(seen) == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(veh, target, keys, table, out, chunk=3, runner=runner, on_chunk=stop)
    run_sweep(veh, target, keys, table, out, chunk=3, runner=runner)
    assert read_table(out).equals(read_table(full))


def test_fmu_backend_in_the_workers(tmp_path, runner, fmu_path):
    veh = qsslap.load_vehicle(RS8)
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    keys, table = setup_table([parse_param("mass_kg=240,260"), parse_param("tyre.mu_lat=1.6,1.8")])
    target = Target(track=track, event="skidpad", backend="fmu", fmu=str(fmu_path))
    a, b = _both(tmp_path, runner, veh, target, keys, table, chunk=1)
    assert a.equals(b)
    assert (a["error"] == "").all()
    native = Target(track=track, event="skidpad")
    n = tmp_path / "native.csv"
    run_sweep(veh, native, keys, table, n)
    assert read_table(n)["time_s"].to_numpy() == pytest.approx(a["time_s"].to_numpy(), rel=1e-9)
