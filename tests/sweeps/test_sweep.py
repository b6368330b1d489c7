"""Sweeps: parameter specs, setup tables, rows, and resumption after SIGINT / SIGKILL."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import qsslap
from qsslap import InputError
from qsslap.sweeps import Target, parse_param, read_table, run_sweep, setup_table
from qsslap.sweeps.run import PAUSE_ENV, PAUSED
from qsslap.sweeps.store import CSVStore
from tests.helpers import ROOT, synthetic_car

RS8 = ROOT / "vehicles" / "rs8.toml"
SKIDPAD = ROOT / "tracks" / "skidpad.csv"


def test_grid_includes_stop():
    s = parse_param("mass_kg=240:260:5")
    assert s.kind == "grid" and s.values == (240.0, 245.0, 250.0, 255.0, 260.0)
    assert len(parse_param("tyre.mu_lat=1.2:1.8:0.1").values) == 7  # (1.8-1.2)/0.1 + 1, to round-off
    assert parse_param("mass_kg=250:240:-5").values == (250.0, 245.0, 240.0)
    assert parse_param("aero.lift_coefficient=1,2.5,3").values == (1.0, 2.5, 3.0)
    assert parse_param("drivetrain.gear_ratios[2]=1.5,1.6").key == "drivetrain.gear_ratios[2]"


@pytest.mark.parametrize("text, field", [
    ("mass=1,2", "mass"), ("mass_kg", "mass_kg"), ("mass_kg=1:2:0", "mass_kg"), ("mass_kg=2:1:1", "mass_kg"),
    ("mass_kg=a,b", "mass_kg"), ("drivetrain.gear_ratios=1,2", "drivetrain.gear_ratios"),
    ("mass_kg[1]=1", "mass_kg[1]"), ("mass_kg=3:1", "mass_kg"),
])
def test_bad_params_name_the_field(text, field):
    with pytest.raises(InputError) as e:
        parse_param(text)
    assert e.value.field == field


@pytest.mark.parametrize("text, ends", [("mass_kg=250:280:4", "278 or 282"), ("tyre.mu_lat=1.4:1.6:3", "1.4 or 4.4")])
def test_a_step_that_passes_or_misses_stop_is_refused(text, ends):
    with pytest.raises(InputError, match=f"would end at {ends}"):
        parse_param(text)


def test_setup_table_grid_order_and_sampling():
    keys, t = setup_table([parse_param("mass_kg=1,2"), parse_param("tyre.mu_lat=3,4,5")])
    assert keys == ["mass_kg", "tyre.mu_lat"]
    assert t.tolist() == [[1, 3], [1, 4], [1, 5], [2, 3], [2, 4], [2, 5]]
    specs = [parse_param("mass_kg=200:300"), parse_param("tyre.mu_lat=1:2")]
    _, a = setup_table(specs, samples=50, method="lhs", seed=3)
    _, b = setup_table(specs, samples=50, method="lhs", seed=3)
    assert np.array_equal(a, b)  # seeded
    for j, (lo, hi) in enumerate([(200, 300), (1, 2)]):  # one sample per stratum
        strata = np.floor((a[:, j] - lo) / (hi - lo) * 50).astype(int)
        assert sorted(strata) == list(range(50))
    _, r = setup_table(specs, samples=10, method="random", seed=1)
    assert r.shape == (10, 2) and (r[:, 0] >= 200).all() and (r[:, 0] < 300).all()
    _, c = setup_table([parse_param("mass_kg=1,2"), parse_param("tyre.mu_lat=1:2")], samples=4, seed=0)
    assert c.shape == (8, 2) and c[:4, 0].tolist() == [1, 1, 1, 1]
    with pytest.raises(InputError):
        setup_table(specs)  # ranges need --samples


def test_rows_match_simulate_and_events(tmp_path):
    veh = qsslap.load_vehicle(RS8)
    track = qsslap.load_track(SKIDPAD)
    keys, table = setup_table([parse_param("mass_kg=240:260:10"), parse_param("tyre.mu_lat=1.6,1.8")])
    out = tmp_path / "t.csv"
    run_sweep(veh, Target(track=track), keys, table, out, chunk=4)
    df = read_table(out)
    assert df["setup"].tolist() == list(range(6))
    for _, row in df.iterrows():
        res = qsslap.simulate(veh.replace({"mass_kg": row["mass_kg"], "tyre.mu_lat": row["tyre.mu_lat"]}), track)
        assert row["lap_time_s"] == res.lap_time
        assert row["v_max_mps"] == res.kpis["v_max_mps"]
    ev = tmp_path / "e.parquet"
    run_sweep(veh, Target(track=track, event="skidpad"), keys, table, ev, chunk=4)
    de = read_table(ev)
    assert not (tmp_path / "e.parquet.parts").exists()
    from qsslap.simulation.events import run_event

    r = run_event("skidpad", veh.replace({"mass_kg": 250.0, "tyre.mu_lat": 1.8}), track)
    assert de.loc[3, "time_s"] == r.kpis["time_s"] and de.loc[3, "ay_steady_mps2"] == r.kpis["ay_steady_mps2"]


def test_csv_row_cut_short_is_dropped(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("setup,a\n0,1.0\n1,2.0\n2,3.")
    st = CSVStore(p)
    assert st.done() == {0, 1}
    assert p.read_text() == "setup,a\n0,1.0\n1,2.0\n"


def test_parquet_resume_in_process(tmp_path):
    veh = synthetic_car()
    track = qsslap.load_track(SKIDPAD)
    keys, table = setup_table([parse_param("mass_kg=200:300:10"), parse_param("tyre.mu_lat=1.2,1.5")])
    full = tmp_path / "full.parquet"
    run_sweep(veh, Target(track=track, kpis="time"), keys, table, full, chunk=3)
    part = tmp_path / "part.parquet"
    seen = []

    def stop(rows):
        seen.append(rows)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(veh, Target(track=track, kpis="time"), keys, table, part, chunk=3, on_chunk=stop)
    counts = run_sweep(veh, Target(track=track, kpis="time"), keys, table, part, chunk=3)
    assert counts["skipped"] == 9 and counts["done"] == len(table) - 9
    assert read_table(part).equals(read_table(full))


def _cmd(out, extra=()):
    return [sys.executable, "-m", "qsslap.cli", "sweep", str(RS8), str(SKIDPAD), "-p", "mass_kg=230:270:2",
            "-p", "tyre.mu_lat=1.6,1.7", "-o", str(out), "--chunk", "1", *extra]


SIGINT_AS_FROM_A_TERMINAL = ("import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
                             "runpy.run_module('qsslap.cli', run_name='__main__', alter_sys=True)")


def _rows(path):
    try:
        return max(0, len(path.read_bytes().splitlines()) - 1)
    except FileNotFoundError:
        return 0


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    from qsslap.cli import main

    out = tmp_path_factory.mktemp("sweep") / "full.csv"
    assert main(_cmd(out)[3:]) == 0  # the same command, in this process
    return read_table(out)


def _wait_for_pause(proc, timeout):
    """The sweep's own synchronisation line (``QSSLAP_SWEEP_PAUSE_AFTER``) from its stderr, or fail."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stderr, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
            break
        line = proc.stderr.readline()
        if not line:  # the sweep ended without pausing
            break
        seen.append(line)
        if line.startswith(PAUSED):
            return line
    proc.kill()
    pytest.fail(f"the sweep did not pause (status {proc.wait()}); stderr: {''.join(seen)[-500:]!r}")


@pytest.mark.integration
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_killed_half_way_and_restarted(tmp_path, uninterrupted, sig):
    out = tmp_path / "s.csv"
    n = len(uninterrupted)
    env = dict(os.environ, **{PAUSE_ENV: str(n // 3)})  # --chunk 1: paused with exactly n // 3 rows written
    # `python -m qsslap.cli ...` with SIGINT at Python's default (KeyboardInterrupt), as from a terminal, even
    # where this test process was started with SIGINT ignored (a background job of a script, nohup), which
    # a child inherits and Python keeps
    cmd = [sys.executable, "-c", SIGINT_AS_FROM_A_TERMINAL, *_cmd(out)[3:]]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = _wait_for_pause(proc, timeout=240)
        assert f"after {n // 3} rows" in line
        assert _rows(out) == n // 3
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if sig == signal.SIGINT:
        assert proc.returncode == 130
        assert err.splitlines() == ["qsslap: interrupted"]  # one line, no traceback
    else:
        assert proc.returncode == -signal.SIGKILL
    assert _rows(out) == n // 3
    r = subprocess.run(_cmd(out), check=True, capture_output=True, text=True, timeout=300)
    assert f"{n} setups, {n // 3} already there, {n - n // 3} run" in r.stdout
    df = read_table(out)
    assert df["setup"].tolist() == list(range(n))  # no duplicate, none missing
    assert df.equals(uninterrupted)


def test_restart_with_other_sweep_is_refused(tmp_path, capsys):
    from qsslap.cli import main

    out = tmp_path / "s.csv"
    assert main(_cmd(out, ["-p", "tyre.mu_long=1.7", "--chunk", "40"])[3:]) == 0
    assert main(_cmd(out)[3:]) == 2
    assert "different sweep" in capsys.readouterr().err
    assert main(_cmd(out, ["--overwrite", "--chunk", "40"])[3:]) == 0
    assert main(["sweep", str(RS8), str(SKIDPAD), "-p", "mass_kg=-1,2", "-o", str(tmp_path / "b.csv")]) == 2
    assert "mass_kg" in capsys.readouterr().err


def test_error_row_keeps_table_shape(tmp_path):
    veh = qsslap.load_vehicle(RS8)
    track = qsslap.load_track(ROOT / "tracks" / "acceleration.csv")
    keys, table = setup_table([parse_param("scaling.power_factor=1e-9,1")])
    rows_t = []
    run_sweep(veh.replace({"tyre.rolling_resistance_coefficient": 0.5}), Target(track=track), keys, table,
              tmp_path / "e.csv", on_chunk=rows_t.extend)
    df = read_table(tmp_path / "e.csv")
    assert math.isnan(df.loc[0, "lap_time_s"]) and "cannot move" in df.loc[0, "error"]
    assert df.loc[1, "error"] == "" and df.loc[1, "lap_time_s"] > 0


def test_a_competition_file_gone_mid_sweep_is_an_environment_error(tmp_path):
    from qsslap.sweeps import store
    from qsslap.sweeps.evaluate import evaluate_setup
    from qsslap_vehicle.vehicle import load_vehicle

    gone = tmp_path / "comp.toml"
    row = evaluate_setup(load_vehicle(RS8), Target(event="skidpad", competition=str(gone)))
    assert row["error"].startswith(store.ENVIRONMENT) and str(gone) in row["error"]


def test_a_setup_the_vehicle_checks_refuse_stops_the_sweep_after_the_rows_before_it(tmp_path, capsys):
    """Each parameter's extremes pass the checks, one combination does not (2nd gear above 1st):
    the batched sweep stops there with the field named, and the setup solved before it is written
    (the chunk pipeline writes the chunk solved ahead before the error goes up)."""
    from qsslap.cli import main

    out = tmp_path / "g.csv"
    assert main(["sweep", str(RS8), str(SKIDPAD), "-p", "drivetrain.gear_ratios[1]=2.0,2.6284",
                 "-p", "drivetrain.gear_ratios[2]=1.88738,2.3", "--kpis", "time", "--chunk", "1",
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "drivetrain.gear_ratios[2]: gear ratios must decrease" in err and "Traceback" not in err
    df = read_table(out)
    assert df["setup"].tolist() == [0] and df["drivetrain.gear_ratios[1]"].tolist() == [2.0]
    assert df["lap_time_s"].iloc[0] > 0.0


def test_register_adds_both_commands(tmp_path, monkeypatch, capsys):
    from qsslap import cli

    out = tmp_path / "c.csv"
    assert cli.main(["sweep", str(RS8), str(SKIDPAD), "-p", "mass_kg=250,260", "--kpis", "time", "-o", str(out)]) == 0
    assert read_table(out)["setup"].tolist() == [0, 1]
    assert cli.main(["sensitivity", str(RS8), "skidpad", "-p", "mass_kg", "--json"]) == 0
    assert '"dt_dx"' in capsys.readouterr().out


def test_points_column_with_competition(tmp_path):
    from qsslap.analysis import points

    comp = tmp_path / "comp.toml"
    comp.write_text("[fastest]\nskidpad_s = 4.5\n")
    veh = synthetic_car()
    keys, table = setup_table([parse_param("tyre.mu_lat=1.3,1.5")])
    target = Target(track=qsslap.load_track(SKIDPAD), event="skidpad", competition=str(comp))
    run_sweep(veh, target, keys, table, tmp_path / "p.csv")
    df = read_table(tmp_path / "p.csv")
    assert list(df.columns[:4]) == ["setup", "tyre.mu_lat", "time_s", "points"]
    assert df.loc[1, "points"] == pytest.approx(points.skidpad_score(df.loc[1, "time_s"], 4.5))
    assert df.loc[1, "points"] > df.loc[0, "points"]
