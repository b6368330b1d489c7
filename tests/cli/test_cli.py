"""The command line: JSON keys, the readable table, channels CSV, bad arguments and an internal error on one
line, the installed entry point."""

from __future__ import annotations

import json
import math
import shutil
import subprocess

import pandas as pd
import pytest

from qsslap.cli import main
from qsslap.simulation.results import CHANNELS
from tests.helpers import ROOT

RS8 = str(ROOT / "vehicles" / "rs8.toml")
REQUIRED = ("lap_time_s", "v_max_mps", "v_min_mps", "v_avg_mps", "v_mean_nodes_mps", "energy_J", "fuel_kg",
            "gear_shifts", "ay_max_mps2", "ax_max_mps2", "ax_min_mps2")


def run_json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_event_all_json(capsys):
    out = run_json(capsys, "event", "all", RS8, "--json")
    assert set(out) == {"acceleration", "skidpad", "autocross", "endurance", "warnings"}
    assert out.pop("warnings") == []
    for event, kpis in out.items():
        for key in REQUIRED + ("time_s",):
            assert key in kpis, (event, key)
        assert kpis["ay_max_mps2"] >= 0 and kpis["ax_max_mps2"] >= 0 and kpis["ax_min_mps2"] <= 0
        assert kpis["v_min_mps"] * (1 - 1e-12) <= kpis["v_avg_mps"] <= kpis["v_max_mps"] * (1 + 1e-12)
    end = out["endurance"]
    assert end["time_s"] == pytest.approx(end["first_lap_time_s"] + (end["laps"] - 1) * end["lap_time_s"])
    assert 21_000 < end["distance_m"] < 23_000
    assert end["fuel_kg"] == pytest.approx(end["energy_J"] / (26.8e6 * 0.30), rel=0.2)  # E100, ~30 %
    # the skid pad lap is steady: one speed all round
    sk = out["skidpad"]
    assert sk["v_max_mps"] == pytest.approx(sk["v_min_mps"], rel=1e-3)


def test_run_json_and_channels(capsys, tmp_path):
    csv = tmp_path / "ch.csv"
    kpis = run_json(capsys, "run", RS8, str(ROOT / "tracks" / "endurance.csv"), "--json", "--channels", str(csv),
                    "--ds", "1.0")
    ch = pd.read_csv(csv)
    names = list(CHANNELS)
    names.insert(names.index("engine_speed_radps") + 1, "engine_speed_rpm")  # the display unit beside the SI one
    assert list(ch.columns) == names
    assert ch["engine_speed_rpm"].to_numpy() == pytest.approx(ch["engine_speed_radps"].to_numpy() * 30 / math.pi,
                                                               rel=1e-9)
    assert ch["t_s"].iloc[-1] == pytest.approx(kpis["lap_time_s"], rel=1e-9)
    assert ch["s_m"].iloc[-1] == pytest.approx(kpis["distance_m"])
    assert not (tmp_path / "ch.csv.tmp").exists()


def test_readable_table(capsys):
    assert main(["event", "skidpad", RS8, "--details"]) == 0
    text = capsys.readouterr().out
    assert "time [s]" in text and "v_max [km/h]" in text and "ay_max [g]" in text


def test_event_with_track_and_compat(capsys):
    track = str(ROOT / "tracks" / "acceleration.csv")
    default = run_json(capsys, "event", "acceleration", RS8, "--track", track, "--json")
    compat = run_json(capsys, "event", "acceleration", RS8, "--track", track, "--json", "--compat", "optimumlap")
    staged = run_json(capsys, "event", "acceleration", RS8, "--json", "--staged", "0.3")
    assert compat["v_min_mps"] == pytest.approx(1.0)  # OptimumLap starts open tracks at 1 m/s
    assert default["v_min_mps"] == 0.0
    assert staged["time_s"] < default["time_s"]  # rolling over the line is faster
    assert staged["v_at_start_line_mps"] > 0


def test_bad_arguments_exit_2_with_one_line(capsys):
    assert main(["event", "endurance", RS8, "--track", str(ROOT / "tracks" / "acceleration.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "closed" in err[0]
    assert main(["run", RS8, str(ROOT / "tracks" / "skidpad.csv"), "--ds", "-1"]) == 2


def test_an_internal_error_is_one_line_with_status_1(capsys, monkeypatch):
    import qsslap

    def bug(*a, **k):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(qsslap, "simulate", bug)
    assert main(["run", RS8, str(ROOT / "tracks" / "skidpad.csv")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("qsslap: internal error: ZeroDivisionError: boom") and "please report" in err, err


@pytest.mark.integration
@pytest.mark.skipif(shutil.which("qsslap") is None, reason="qsslap entry point not installed")
def test_entry_point():
    proc = subprocess.run(["qsslap", "event", "skidpad", RS8, "--json"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["time_s"] > 0


def test_readme_vehicle_keys_are_current():
    """docs/files.md's vehicle-keys table is the schema's (in process: scripts/update_readme.py's own table)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("update_readme", ROOT / "scripts" / "update_readme.py")
    update_readme = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(update_readme)
    text = update_readme.KEYS_DOC.read_text(encoding="utf-8")
    assert update_readme.START in text
    new = update_readme._replace(text, update_readme.START, update_readme.END, update_readme.keys_table())
    assert new == text, "docs/files.md is out of date: run python scripts/update_readme.py"


@pytest.mark.integration
def test_readme_tables_are_current():
    """``scripts/update_readme.py --check`` as CI runs it: both tables (the FMU's interface needs an FMU build)."""
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "update_readme.py"), "--check"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_event_channels_one_file_or_a_folder(capsys, tmp_path):
    """``event --channels``: one event writes the file, ``all`` a folder with one CSV per event, each equal to
    the timed run's channels (the standing-start acceleration run too)."""
    import qsslap
    from qsslap.simulation.events import run_event

    one = tmp_path / "acc.csv"
    assert main(["event", "acceleration", RS8, "--channels", str(one), "--json"]) == 0
    ch = pd.read_csv(one)
    ref = run_event("acceleration", qsslap.load_vehicle(RS8)).result.channels
    assert ch["v_mps"].to_numpy() == pytest.approx(ref["v_mps"].to_numpy(), rel=1e-9, abs=1e-12)
    assert ch["v_mps"].iloc[0] == 0.0  # the standing start
    folder = tmp_path / "all"
    assert main(["event", "all", RS8, "--channels", str(folder), "--json"]) == 0
    assert sorted(p.name for p in folder.iterdir()) == ["acceleration.csv", "autocross.csv", "endurance.csv",
                                                        "skidpad.csv"]
    capsys.readouterr()
    assert main(["event", "skidpad", RS8, "--channels", RS8]) == 2  # an output that is an input
    assert "input" in capsys.readouterr().err


@pytest.mark.parametrize("exc, line", [
    (OSError("libtbb.so.12: cannot open shared object file: No such file or directory"),
     "qsslap: error: the system library libtbb.so.12 is missing (on Debian/Ubuntu: apt-get install libtbb12)"),
    (ImportError("libpython3.11.so.1.0: cannot open shared object file: No such file or directory"),
     "qsslap: error: the system library libpython3.11.so.1.0 is missing (on Debian/Ubuntu: apt-get install "
     "libpython3.11)"),
    (ModuleNotFoundError("No module named 'distributed'", name="distributed"),
     "qsslap: error: the Python package 'distributed' is not installed (it comes with the 'dask' extra: "
     "pip install 'qsslap[dask]', or -e '.[dask]' in a clone)"),
])
def test_a_missing_extra_or_system_library_is_named_with_what_to_install(capsys, exc, line):
    from qsslap.cli.errors import run_command

    def command(args):
        raise exc

    assert run_command(command, None) == 2
    assert capsys.readouterr().err == line + "\n"


def test_another_missing_module_is_still_an_internal_error(capsys):
    from qsslap.cli.errors import run_command

    def command(args):
        raise ModuleNotFoundError("No module named 'qsslap.nothing'", name="qsslap.nothing")

    assert run_command(command, None) == 1
    assert "internal error" in capsys.readouterr().err
