"""The public interface: what the shipped FMU (``qsslap build-fmu``, the car of ``qsslap cosim export``)
declares, counted by kind, with nothing of the master's private protocol (``batch.*``, the ``effective.*``
copies of the parameters) and nothing undocumented (docs/fmu.md "Interface" names every variable); the
master's own profile has the private channel on top of the same table."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile

import pytest

from qsslap_vehicle import interface, schema
from tests.helpers import ROOT

#: the public kinds that do not grow with the vehicle schema (the plant, the capability queries, the derived values)
PUBLIC_INPUTS = {"throttle", "brake", "curvature_1pm", "grade_rad", "query.curvature_1pm", "query.v_mps",
                 "query.grade_rad", "query.ax_mps2"}
#: the settings among the parameters (the rest: one per vehicle schema key, the two counts, the stored overrides)
SETTINGS = {"vehicle_file", "use_stored_shift_speeds", "time_domain", "v_start_mps", "max_substep_s"}
COUNTS = {"drivetrain.n_gears", "engine.n_points"}


def _base(name):
    return re.sub(r"\[\d+\]$", "", name)


def _check_public(variables):
    """``variables``: (name, causality, description) of an FMU (array entries as name[i]); the counts by kind."""
    by_kind = {}
    for name, causality, _ in variables:
        by_kind.setdefault(causality, set()).add(_base(name))
    keys = {k.key for k in schema.KEYS} | {k.key for k in schema.OVERRIDE_KEYS}
    assert by_kind.get("input") == PUBLIC_INPUTS, by_kind.get("input")
    assert by_kind.get("parameter") == keys | COUNTS | SETTINGS, by_kind.get("parameter") ^ (keys | COUNTS | SETTINGS)
    assert by_kind.get("calculatedParameter") == set(interface.DERIVED)
    assert set(by_kind) <= {"input", "output", "parameter", "calculatedParameter", "independent"}, set(by_kind)
    assert by_kind.get("independent", {"time"}) == {"time"}  # FMI 3.0's one independent variable
    private = [n for n, _, _ in variables if n.startswith("batch.")
               or (n.startswith(interface.EFFECTIVE) and _base(n) not in interface.DERIVED)]
    assert not private, private[:5]
    assert len(by_kind["output"]) == 31 and all(d for _, _, d in variables)
    return {k: len(v) for k, v in by_kind.items()}


def _documented():
    """The names docs/fmu.md's interface table shows (``key[1..n]`` as ``key``)."""
    text = (ROOT / "docs" / "fmu.md").read_text(encoding="utf-8")
    return {re.sub(r"\[1\.\.\d+\]$", "", m) for m in re.findall(r"^\| `([^`]+)` \|", text, flags=re.M)}


def test_the_public_profile_is_the_plant_the_parameters_the_derived_values_and_the_queries():
    public = [(n, v.causality, v.description) for n, v, _ in interface.scalar_names("public")]
    counts = _check_public(public)
    assert counts["input"] == 8 and counts["calculatedParameter"] == 2 and counts["output"] == 31
    assert len(public) < 300 < len(interface.scalar_names("master"))  # 1,045 before: 641 batch.*, 180 effective.*


def test_the_master_profile_is_the_public_one_and_its_private_channel():
    public = {n for n, _, _ in interface.scalar_names("public")}
    master = {n for n, _, _ in interface.scalar_names("master")}
    assert public < master
    assert {_base(n).split(".")[0] for n in master - public} == {"batch", "effective"}
    with pytest.raises(ValueError, match="profile"):
        interface.variables("everything")


def test_every_public_variable_is_in_the_documented_table():
    documented = _documented()
    missing = sorted({v.name for v in interface.variables("public")} - documented)
    assert not missing, f"docs/fmu.md's interface table lacks {missing}"
    private = sorted(n for n in documented if n.startswith("batch.")
                     or (n.startswith(interface.EFFECTIVE) and n not in interface.DERIVED))
    assert not private, f"docs/fmu.md's interface table shows private variables {private[:5]}"


@pytest.mark.integration
def test_every_output_constant_in_a_default_run_says_why(native_fmu):
    """fmpy simulate's default experiment (a full-throttle straight: the query.* inputs unset, brake 0,
    curvature 0): every output that stays constant says what it is constant with (18 of 31 did, undocumented)."""
    import numpy as np
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(native_fmu))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    result = simulate_fmu(str(native_fmu), output=[v.name for v in outputs])
    constant = [v for v in outputs if np.ptp(np.asarray(result[v.name], dtype=float)) == 0.0]
    assert constant  # the capability queries, the brake force, the corner limit on a straight
    silent = [v.name for v in constant if "constant while" not in v.description and "0 while" not in v.description]
    assert not silent, silent


@pytest.mark.integration
def test_the_shipped_fmu_declares_the_public_interface_only(native_fmu):
    """The built FMU's modelDescription, counted by kind: no private-protocol variable, none undocumented."""
    with zipfile.ZipFile(native_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = [(sv.get("name"), sv.get("causality") or "local", sv.get("description") or "")
                 for sv in root.find("ModelVariables")]
    counts = _check_public(variables)
    print("public FMU variables by kind (scalars):",
          {k: sum(1 for _, c, _ in variables if c == k) for k in counts}, "of", len(variables))
    missing = sorted({_base(n) for n, _, _ in variables} - _documented())
    assert not missing, f"undocumented: {missing}"
