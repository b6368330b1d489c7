"""Numbers to trust at the command line: a conversion names what it drops, a misspelled key gets a "did you
mean"."""

from __future__ import annotations

import re

import pytest

from qsslap.cli import main
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"


def e100(tmp_path):
    text = RS8.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^fuel_density_kgpl = .*$", "fuel_density_kgpl = 0.789", text)
    text = re.sub(r"(?m)^fuel_co2_kgpl = .*$", "fuel_co2_kgpl = 1.51", text)
    path = tmp_path / "e100.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_conversion_to_olveh_names_what_it_drops_with_the_value_read_back(tmp_path, capsys):
    assert main(["vehicle", "convert", str(e100(tmp_path)), "-o", str(tmp_path / "e100.OLVeh")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1:] == ["  warning: conversion_drops: an .OLVeh has no field for engine.fuel_density_kgpl = 0.789 "
                   "(read back as 0.745); engine.fuel_co2_kgpl = 1.51 (read back as 2.31): left out of the file"]
    import qsslap

    back = qsslap.load_vehicle(tmp_path / "e100.OLVeh")
    assert back["engine.fuel_density_kgpl"] == 0.745 and back["engine.fuel_co2_kgpl"] == 2.31  # as the warning says


def test_a_conversion_that_drops_nothing_says_nothing(tmp_path, capsys):
    text = RS8.read_text(encoding="utf-8")  # the RS8 runs on E100: this one on the schema's gasoline
    text = re.sub(r"(?m)^fuel_(density_kgpl|co2_kgpl) = .*$", "", text)
    (tmp_path / "gasoline.toml").write_text(text, encoding="utf-8")
    assert main(["vehicle", "convert", str(tmp_path / "gasoline.toml"), "-o", str(tmp_path / "g.OLVeh")]) == 0
    out = capsys.readouterr().out
    assert "warning" not in out and len(out.splitlines()) == 1


@pytest.mark.parametrize("line, wrong, meant", [
    ("mass_kg = 255.0", "mas_kg = 255.0", "mas_kg: unknown parameter (did you mean mass_kg?)"),
    ("mu_lat = 1.75", "mu_lta = 1.75", "tyre.mu_lta: unknown parameter (did you mean tyre.mu_lat?)"),
    ("mass_kg = 255.0", "nitro_boost = 3.0", "nitro_boost: unknown parameter (the keys: docs/files.md"),
])
def test_a_misspelled_key_is_named_as_written_with_the_key_meant(tmp_path, capsys, line, wrong, meant):
    text = RS8.read_text(encoding="utf-8")
    key = line.split(" = ")[0]
    text = re.sub(rf"(?m)^{re.escape(key)} = [^#\n]*", wrong, text, count=1)
    path = tmp_path / "typo.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["vehicle", "show", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"qsslap: error: {path}: {meant}") and err.count("\n") == 1
