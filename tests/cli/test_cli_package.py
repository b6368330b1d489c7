"""The command line's structure: one error path (flags for API arguments), no argparse or flag
outside ``qsslap.cli``, ``--version``, ``track import`` passing only given options (no import cycle:
tests/test_architecture.py)."""

from __future__ import annotations

import argparse
import ast
import json
import re

import pytest

import qsslap
from qsslap.cli import FLAGS, build_parser, main
from qsslap.cli.format import to_json
from tests.helpers import ROOT

RS8 = str(ROOT / "vehicles" / "rs8.toml")
SKIDPAD = str(ROOT / "tracks" / "skidpad.csv")
MASTER = ROOT / "master"


def err_line(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


def test_api_argument_errors_show_the_flag(capsys):
    assert main(["run", RS8, SKIDPAD, "--ds", "-1"]) == 2
    assert err_line(capsys) == "qsslap: error: --ds: mesh spacing must be a positive number of metres, got -1.0"
    assert main(["event", "acceleration", RS8, "--staged", "-0.3"]) == 2
    assert err_line(capsys) == "qsslap: error: --staged: must be >= 0 m, got -0.3"
    assert main(["event", "endurance", RS8, "--laps", "0"]) == 2
    assert err_line(capsys).startswith("qsslap: error: --laps: must be a whole number >= 1")
    assert main(["sweep", RS8, SKIDPAD, "-p", "nope=1,2", "-o", "never.csv"]) == 2
    assert err_line(capsys).startswith("qsslap: error: --param: nope: unknown parameter")


def all_parsers(parser=None):
    parser = parser or build_parser()
    yield parser
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                yield from all_parsers(sub)


def test_every_mapped_flag_exists():
    flags = {s for p in all_parsers() for a in p._actions for s in a.option_strings}
    for argument, flag in FLAGS.items():
        for f in flag.split("/"):
            assert f in flags, (argument, f)


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"qsslap {qsslap.__version__}"


def test_json_has_no_nan():
    text = to_json({"a": float("nan"), "b": [1.5, float("inf")], "c": {"d": -float("inf")}})
    assert text == '{"a": null, "b": [1.5, null], "c": {"d": null}}'
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON {c}")) is not None


def test_track_import_passes_only_the_options_given(monkeypatch, tmp_path, capsys):
    from qsslap.io import importers

    seen = []

    def fake(path, kind=None, **opts):
        seen.append((kind, opts))
        raise qsslap.InputError(path, None, "stop here")

    monkeypatch.setattr(importers, "import_track", fake)
    src, out = str(tmp_path / "a.csv"), str(tmp_path / "o.csv")
    assert main(["track", "import", src, "-o", out]) == 2
    assert main(["track", "import", src, "-o", out, "--kind", "xy", "--smooth", "3", "--allow-crossing", "--open",
                 "--ds", "0.5"]) == 2
    assert main(["track", "import", src, "-o", out, "--v-min", "2", "--circle", "left", "--name", "n"]) == 2
    assert seen == [(None, {}),
                    ("xy", {"closed": False, "smooth_m": 3.0, "ds": 0.5, "allow_crossing": True}),
                    (None, {"name": "n", "circle": "left", "v_min_mps": 2.0})]
    assert "stop here" in capsys.readouterr().err


#: flags library modules name (none: library code names the API parameter, master/cli/errors.py FLAGS maps it)
KNOWN_FLAGS_OUTSIDE_CLI: set = set()


def test_no_argparse_or_flag_outside_the_cli():
    flags = {s for p in all_parsers() for a in p._actions for s in a.option_strings if s.startswith("--")}
    found = set()
    for path in MASTER.rglob("*.py"):
        rel = path.relative_to(MASTER).as_posix()
        if rel.startswith("cli/"):
            continue
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"^\s*(import argparse|from argparse import)", text, re.M), rel
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", node.value):
                    if flag in flags | {"--vehicle"}:
                        found.add((rel, flag))
    assert found <= KNOWN_FLAGS_OUTSIDE_CLI, sorted(found - KNOWN_FLAGS_OUTSIDE_CLI)


def test_the_fmu_backends_build_error_names_the_parameter_and_the_cli_its_flag(monkeypatch, tmp_path):
    """Library code names the API parameter (``fmu_path``), the command line shows it as ``--fmu`` (FLAGS)."""
    pytest.importorskip("fmpy", reason="fmpy is not installed (pip install -e .[fmu])")
    from qsslap.cli.errors import message
    from qsslap.fmu import build as fmu_build
    from qsslap.fmu.backend import resolve_fmu_path

    def no_compiler(*args, **kwargs):
        raise fmu_build.BuildError("gcc not found")

    monkeypatch.setattr(fmu_build, "default_fmu_path", lambda: tmp_path / "QSSVehicle-x.fmu")
    monkeypatch.setattr(fmu_build, "build", no_compiler)
    with pytest.raises(qsslap.InputError) as exc:
        resolve_fmu_path(None)
    assert str(exc.value).startswith("fmu_path: cannot build the default FMU (gcc not found); name an FMU file")
    assert message(exc.value).startswith("--fmu: cannot build the default FMU (gcc not found); name an FMU file")
