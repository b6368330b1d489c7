"""``qsslap correlate``: fitting the scaling factors to a logged lap.

The logs are made from the simulator with known factors (the reference from outside the fit):
the car's simulated channels resampled at 20 Hz in time, written as ``t_s,v_mps,ay_mps2`` and
read back through the log importer; the noise (2 % of the speed, 0.3 m/s^2 on the lateral
acceleration) from a fixed seed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import qsslap
from qsslap.analysis.correlate import correlate, parse_fit
from qsslap.cli import main
from qsslap.model import limits
from tests.helpers import ROOT, refused, shared_path, write_file

RS8 = ROOT / "vehicles" / "rs8.toml"
TRUTH = {"scaling.grip_factor": 0.93, "scaling.power_factor": 1.06}
SEED = 20140612


def write_log(path, car, track, *, noise=False, seed=SEED, hz=20.0):
    """A logged lap of ``car`` on ``track`` from the simulator, sampled at ``hz`` over one lap."""
    res = qsslap.simulate(car, track)
    ch = res.channels
    n = int(round(res.lap_time * hz))
    t = np.linspace(0.0, res.lap_time, n + 1)
    v = np.interp(t, ch["t_s"], ch["v_mps"])
    ay = np.interp(t, ch["t_s"], ch["ay_mps2"])
    if noise:
        rng = np.random.default_rng(seed)
        v = v * (1.0 + 0.02 * rng.standard_normal(len(t)))
        ay = ay + 0.3 * rng.standard_normal(len(t))
    np.savetxt(path, np.column_stack([t, v, ay]), delimiter=",", header="t_s,v_mps,ay_mps2", comments="",
               fmt="%.10g")
    return res


def michigan():
    return qsslap.load_track(shared_path("reference", "optimumlap", "raw", "FSAE Michigan Endurance 2014.OLTra"))


def bundled():
    return qsslap.load_track(ROOT / "tracks" / "endurance.csv")


@pytest.fixture(scope="module")
def car():
    return qsslap.load_vehicle(RS8)


@pytest.mark.requires_shared
def test_noisy_log_fitted_back_within_1_percent(car, tmp_path):
    log = tmp_path / "michigan_noisy.csv"
    write_log(log, car.replace(TRUTH), michigan(), noise=True)
    res = correlate(car, log)
    assert res.multipliers["grip"] == pytest.approx(0.93, rel=0.01)
    assert res.multipliers["power"] == pytest.approx(1.06, rel=0.01)
    assert 0 < res.std_errors["grip"] < 0.01 and 0 < res.std_errors["power"] < 0.02
    assert abs(res.lap_time_error_after_s) < 0.1 * abs(res.lap_time_error_before_s)
    assert res.rms_after_mps < res.rms_before_mps


@pytest.mark.requires_shared
def test_noise_free_log_of_the_car_itself_gives_1(car, tmp_path):
    log = tmp_path / "michigan_clean.csv"
    write_log(log, car, michigan())
    res = correlate(car, log)
    assert res.multipliers["grip"] == pytest.approx(1.0, abs=0.005)
    assert res.multipliers["power"] == pytest.approx(1.0, abs=0.005)


def test_bundled_track_noise_free_and_noisy(car, tmp_path):
    """The same without ../shared, on the bundled endurance lap (~1 km of constant-radius arcs)."""
    clean = tmp_path / "clean.csv"
    write_log(clean, car, bundled())
    res = correlate(car, clean)
    assert res.multipliers["grip"] == pytest.approx(1.0, abs=0.005)
    assert res.multipliers["power"] == pytest.approx(1.0, abs=0.005)
    noisy = tmp_path / "noisy.csv"
    write_log(noisy, car.replace(TRUTH), bundled(), noise=True)
    res = correlate(car, noisy)
    assert res.multipliers["grip"] == pytest.approx(0.93, rel=0.01)
    # the power factor is the less determined one on this lap: seed to seed it scatters by ~1 %
    # (docs/correlation.md), more than its standard error says
    assert res.multipliers["power"] == pytest.approx(1.06, rel=0.02)
    assert res.factors == {"scaling.grip_factor": res.multipliers["grip"],
                           "scaling.power_factor": res.multipliers["power"]}


def test_aero_alone_and_overlay(car, tmp_path):
    log = tmp_path / "aero.csv"
    write_log(log, car.replace({"scaling.aero_factor": 1.1}), bundled())
    res = correlate(car, log, fit="aero")
    assert res.fit == ("aero",)
    assert res.multipliers["aero"] == pytest.approx(1.1, rel=0.03)
    o = res.overlay
    assert len(o["s_log_m"]) == len(o["v_log_mps"]) == len(o["dt_after_s"])
    assert len(o["s_sim_m"]) == len(o["v_after_mps"]) == len(o["v_before_mps"])


def test_bad_arguments_are_refused_naming_them(car, tmp_path):
    with pytest.raises(qsslap.ArgumentError, match="fit: unknown factor 'mass'"):
        parse_fit("grip,mass")
    with pytest.raises(qsslap.ArgumentError, match="fit: no factor"):
        parse_fit("")
    with pytest.raises(qsslap.ArgumentError, match="kind"):
        correlate(car, tmp_path / "x.csv", kind="gps")
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,v_mps\n0,1\n1,2\n", encoding="utf-8")
    with pytest.raises(qsslap.InputError, match="no lateral acceleration or yaw rate column"):
        correlate(car, bad)


def test_the_command_writes_the_fitted_vehicle_and_refuses_bad_flags(car, tmp_path, capsys):
    log = tmp_path / "lap.csv"
    write_log(log, car.replace(TRUTH), bundled(), noise=True)
    out = tmp_path / "calibrated.toml"
    plots = tmp_path / "plots"
    assert main(["correlate", str(RS8), str(log), "--write", str(out), "--plots", str(plots), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["multipliers"]) == {"grip", "power"}
    cal = qsslap.load_vehicle(out)
    assert cal["scaling.grip_factor"] == data["factors"]["scaling.grip_factor"]
    assert "# Table 1, with fuel and driver" in out.read_text(encoding="utf-8")
    assert (plots / "correlate_lap.png").stat().st_size > 0 and (plots / "correlate_lap.svg").exists()
    assert main(["correlate", str(RS8), str(log), "--fit", "grip,foo"]) == 2
    assert capsys.readouterr().err.startswith("qsslap: error: --fit: unknown factor 'foo'")
    assert main(["correlate", str(RS8), str(log), "--write", str(RS8)]) == 2
    assert "--write" in capsys.readouterr().err
    assert main(["correlate", str(RS8), str(log), "--fit", "grip"]) == 0
    text = capsys.readouterr().out
    assert "grip   x" in text and "lap time: logged" in text


def test_yaw_rate_log(car, tmp_path):
    """A log with the yaw rate instead of the lateral acceleration (r = ay / v), and in km/h."""
    src = tmp_path / "ay.csv"
    write_log(src, car, bundled())
    t, v, ay = np.loadtxt(src, delimiter=",", skiprows=1, unpack=True)
    log = tmp_path / "yaw.csv"
    np.savetxt(log, np.column_stack([t, v * 3.6, ay / np.maximum(v, 1e-6)]), delimiter=",",
               header="t_s,v_kph,yaw_rate_radps", comments="", fmt="%.10g")
    res = correlate(car, log, fit=["grip", "power"])
    assert res.multipliers["grip"] == pytest.approx(1.0, abs=0.005)
    assert res.multipliers["power"] == pytest.approx(1.0, abs=0.005)


# ----------------------------------------------------------------------------- logs beyond the limits

def test_correlate_refuses_a_log_beyond_the_line_limit_before_any_work(tmp_path):
    path = write_file(tmp_path, "huge.csv", b"t_s,v_mps,ay_mps2\n" + b"0.5,15.0,0.5\n" * limits.MAX_TABLE_LINES)
    refused(lambda: correlate(RS8, path), "huge.csv", "lines", f"limit of {limits.MAX_TABLE_LINES:,}")


def test_correlate_refuses_a_log_longer_than_its_limit_before_the_fit(tmp_path, monkeypatch):
    from qsslap.analysis import correlate as cmod

    def lap(*args, **kw):
        raise AssertionError("simulated")

    monkeypatch.setattr(cmod, "_lap", lap)
    t = np.arange(0.0, 2000.0, 0.05)                      # 2000 s at 30 m/s: a 60 km "lap"
    rows = "\n".join(f"{ti:.2f},30.0,{2.0 * math.sin(ti / 7):.4f}" for ti in t)
    path = write_file(tmp_path, "long.csv", "t_s,v_mps,ay_mps2\n" + rows + "\n")
    refused(lambda: cmod.correlate(RS8, path), "long.csv", "distance", "60 km", "limit of 50 km")
