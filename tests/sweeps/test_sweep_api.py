"""``qsslap.sweep()`` (what ``qsslap sweep`` calls), ``samples`` without a range, parameter errors."""

from __future__ import annotations

import pytest

import qsslap
from qsslap import ArgumentError
from qsslap.cli import main
from qsslap.sweeps import ParamError, parse_param, read_table, setup_table
from qsslap_vehicle.errors import ArgumentTypeError
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"
SKIDPAD = ROOT / "tracks" / "skidpad.csv"


def test_samples_without_a_range_is_refused():
    specs = [parse_param("mass_kg=230:290:1"), parse_param("tyre.mu_lat=1.5,1.6,1.7")]  # 61 x 3 setups
    with pytest.raises(ArgumentError) as e:
        setup_table(specs, samples=10)
    assert e.value.argument == "samples"
    assert "LOW:HIGH" in e.value.problem and "183 setups" in e.value.problem
    keys, table = setup_table(specs)  # without samples: the whole grid
    assert table.shape == (183, 2)
    _, mixed = setup_table([*specs, parse_param("aero.lift_coefficient=1:3")], samples=4)  # a range: sampled
    assert mixed.shape == (183 * 4, 3)


def test_cli_samples_with_step_specs_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "g.csv"
    assert main(["sweep", str(RS8), str(SKIDPAD), "-p", "mass_kg=230:290:1", "-p", "tyre.mu_lat=1.5,1.6,1.7",
                 "--samples", "10", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("qsslap: error: --samples: applies to LOW:HIGH ranges") and "183 setups" in err
    assert list(tmp_path.iterdir()) == []


def test_sweep_function_runs_and_resumes(tmp_path):
    assert qsslap.sweep is qsslap.sweeps.sweep
    out = tmp_path / "s.csv"
    counts = qsslap.sweep(RS8, SKIDPAD, ["mass_kg=240,260", "tyre.mu_lat=1.6:1.8"], out, samples=2, seed=4,
                          kpis="time")
    assert (counts.total, counts.skipped, counts.done) == (4, 0, 4) and counts.output == out
    df = read_table(out)
    car, track = qsslap.load_vehicle(RS8), qsslap.load_track(SKIDPAD)
    for _, row in df.iterrows():
        ref = qsslap.simulate(car.replace({"mass_kg": row["mass_kg"], "tyre.mu_lat": row["tyre.mu_lat"]}), track)
        assert row["lap_time_s"] == ref.lap_time
    again = qsslap.sweep(str(RS8), str(SKIDPAD), ["mass_kg=240,260", "tyre.mu_lat=1.6:1.8"], str(out), samples=2,
                         seed=4, kpis="time")
    assert (again.total, again.skipped, again.done) == (4, 4, 0)
    with pytest.raises(qsslap.InputError, match="different sweep") as e:
        qsslap.sweep(RS8, SKIDPAD, ["mass_kg=240,260", "tyre.mu_lat=1.6:1.8"], out, samples=2, seed=5, kpis="time")
    assert e.value.field == "seed" and "overwrite=True" in str(e.value) and "--" not in str(e.value)


def test_cli_names_overwrite_for_an_output_in_use(tmp_path, capsys):
    out = tmp_path / "s.csv"
    out.write_text("setup,x\n0,1\n")  # not a sweep's output
    assert main(["sweep", str(RS8), str(SKIDPAD), "-p", "mass_kg=250", "--kpis", "time", "-o", str(out)]) == 2
    assert capsys.readouterr().err == f"qsslap: error: {out}: exists and is not the output of a sweep " \
                                      f"(--overwrite starts afresh)\n"
    assert main(["sweep", str(RS8), str(SKIDPAD), "-p", "mass_kg=250", "--kpis", "time", "-o", str(out),
                 "--overwrite"]) == 0
    assert read_table(out)["setup"].tolist() == [0]


@pytest.mark.parametrize("kwargs, argument", [
    ({"target": "skidpad", "start_speed_mps": 5.0}, "start_speed_mps"),
    ({"target": SKIDPAD, "track": SKIDPAD}, "track"),
    ({"target": SKIDPAD, "competition": "c.toml"}, "competition"),
    ({"target": SKIDPAD, "workers": 2, "scheduler": "tcp://127.0.0.1:1"}, "workers"),
    ({"target": SKIDPAD, "chunk": 0}, "chunk"),
    ({"target": SKIDPAD, "method": "sobol"}, "method"),
    ({"target": SKIDPAD, "params": ["mass_kg=1:2"]}, "samples"),
    ({"target": SKIDPAD, "params": ["mass_kg=-5,250"]}, "params"),
])
def test_bad_arguments_name_the_parameter(tmp_path, kwargs, argument):
    kw = {"params": ["mass_kg=240,250"], **kwargs}
    with pytest.raises(ArgumentError) as e:
        qsslap.sweep(RS8, kw.pop("target"), kw.pop("params"), tmp_path / "x.csv", **kw)
    assert e.value.argument == argument
    assert "--" not in str(e.value)  # library messages name no flag


def test_a_vehicle_object_or_a_params_string_is_a_type_error_naming_it():
    with pytest.raises(ArgumentTypeError) as e:
        qsslap.sweep(qsslap.load_vehicle(RS8), "skidpad", ["mass_kg=240"], "x.csv")
    assert e.value.argument == "vehicle"
    with pytest.raises(ArgumentTypeError) as e:
        qsslap.sweep(RS8, "skidpad", "mass_kg=240", "x.csv")
    assert e.value.argument == "params"


def test_param_errors_name_the_key():
    with pytest.raises(ParamError) as e:
        parse_param("tyre.mu_lat=1:x")
    assert e.value.argument == "params" and e.value.field == "tyre.mu_lat"
    assert str(e.value) == "params: tyre.mu_lat: HIGH 'x' is not a number"


def test_warnings_column_and_older_outputs_refused(tmp_path, capsys):
    """Every row has a ``warnings`` cell (codes of qsslap.analysis.warnings); the column changed the
    table's layout (``table_version`` 2 in the definition), so resuming an output written before is
    refused with the sweep-definition message (``--overwrite`` starts afresh)."""
    import json

    from qsslap.cli import format as fmt
    from qsslap.sweeps.run import TABLE_VERSION
    from qsslap.sweeps.store import meta_path

    out = tmp_path / "w.csv"
    comp = tmp_path / "comp.toml"
    comp.write_text("[fastest]\nskidpad_s = 9.0\n")  # far slower than RS8: its points sit at the cap
    counts = qsslap.sweep(RS8, "skidpad", ["mass_kg=255,600"], out, competition=comp)
    df = read_table(out)
    assert list(df.columns[-2:]) == ["warnings", "error"]
    cells = [set(str(c).split(";")) for c in df["warnings"]]
    assert {"points_at_cap", "track_not_competition"} <= cells[0] and "outside_validated" not in cells[0]
    assert "outside_validated" in cells[1]  # 600 kg is outside the validated mass range
    assert (df["points"] == 75.0).all() and (df["points_at_cap"] == 1).all()
    again = qsslap.sweep(RS8, "skidpad", ["mass_kg=255,600"], out, competition=comp)
    assert again.done == 0 and "nan" not in fmt.sweep_summary(again) and "nothing left" in fmt.sweep_summary(again)
    assert counts.done == 2
    meta = json.loads(meta_path(out).read_text())
    assert meta["options"]["table_version"] == TABLE_VERSION
    del meta["options"]["table_version"]  # an output of the version before the warnings column
    meta_path(out).write_text(json.dumps(meta, indent=1, sort_keys=True))
    with pytest.raises(qsslap.InputError, match="different sweep") as e:
        qsslap.sweep(RS8, "skidpad", ["mass_kg=255,600"], out, competition=comp)
    assert e.value.field == "options"
    assert qsslap.sweep(RS8, "skidpad", ["mass_kg=255,600"], out, competition=comp, overwrite=True).done == 2
