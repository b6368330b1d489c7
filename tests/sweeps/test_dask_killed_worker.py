"""A sweep streamed to Parquet on a local Dask cluster survives a worker killed (SIGKILL) while it
runs chunks, and an interrupted client resumes it: every setup is written exactly once, and the table
is a local run's.

``integration``: a real two-worker cluster (worker processes import numpy, numba and qsslap).  No
timing: the kill waits for a chunk written and a worker busy, the scheduler reruns what was lost.
"""

from __future__ import annotations

import os
import signal

import pytest

import qsslap
from qsslap.sweeps import Target, parse_param, read_table, run_sweep, setup_table
from tests.helpers import ROOT

pytestmark = pytest.mark.integration


def test_a_killed_worker_and_an_interrupted_client_leave_every_setup_once(tmp_path):
    pytest.importorskip("dask.distributed")
    import pyarrow.parquet as pq

    from qsslap.sweeps import DaskRunner

    veh = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
    track = qsslap.load_track(ROOT / "tracks" / "skidpad.csv")
    keys, table = setup_table([parse_param("mass_kg=200:300"), parse_param("tyre.mu_lat=1.3:1.9")], samples=60,
                              method="lhs", seed=3)
    target = Target(track=track, kpis="time")
    local = tmp_path / "local.parquet"
    run_sweep(veh, target, keys, table, local, chunk=3)
    out = tmp_path / "d.parquet"
    written, killed = [], []

    with DaskRunner(workers=2) as runner:
        def kill_then_stop(rows):
            written.extend(r["setup"] for r in rows)
            if not killed:
                busy = [w for w, keys_ in runner.client.processing().items() if keys_]
                if busy:  # a worker with chunks in flight: killed, the scheduler runs them elsewhere
                    pid = runner.client.run(os.getpid, workers=[busy[0]])[busy[0]]
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
            elif len(written) >= 30:
                raise KeyboardInterrupt  # the client stops here; the same call resumes it

        with pytest.raises(KeyboardInterrupt):
            run_sweep(veh, target, keys, table, out, chunk=3, runner=runner, on_chunk=kill_then_stop)
        assert killed and 30 <= len(written) < 60
        assert sorted(written) == sorted(set(written))  # nothing twice so far
        counts = run_sweep(veh, target, keys, table, out, chunk=3, runner=runner,
                           on_chunk=lambda rows: written.extend(r["setup"] for r in rows))
    assert counts["skipped"] + counts["done"] == 60
    assert sorted(written) == list(range(60))  # every setup written exactly once over the two runs
    assert pq.read_table(out).column("setup").to_pylist() == list(range(60))
    assert read_table(out).equals(read_table(local))
