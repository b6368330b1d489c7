"""``cosim run`` of hostile or broken SSP archives: each refused as an input error (status 2, the archive and
the element named) before anything runs, nothing written outside the temporary folder and nothing left in it.

The archives are small and made here (tests/cosim/hostile.py): stand-in FMUs that pass every check made
before an FMU runs (their binaries are empty: nothing in them ever runs)."""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qsslap.cosim import names
from qsslap.cosim.format import CAR_FMU, DRIVER_FMU, MAX_STEPS, SSD_NAME
from qsslap_vehicle.errors import InputError
from tests.helpers import examples, run_cli

pytest.importorskip("fmpy")

from qsslap.cosim import run  # noqa: E402
from tests.cosim import hostile  # noqa: E402


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """A private temporary folder (tempfile's) and cache root: what a run leaves there is checked after it."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.setenv("QSSLAP_CACHE_DIR", str(tmp_path / "cache"))
    return tmp


def _leftovers(tmp_path: Path, sandbox: Path) -> list:
    """What a refused run left: anything in the temporary folder or the cache root, and any stray file or folder
    beside the test's own archives (a name of the hostile entries or sources)."""
    left = [p for p in sandbox.rglob("*")]
    cache = tmp_path / "cache"
    left += [p for p in cache.rglob("*") if p.is_file() or (p.is_dir() and not any(p.iterdir()))] \
        if cache.exists() else []
    left += [p for p in tmp_path.rglob("*") if p.name in ("evil", "evil.txt", "x", "pwned")]
    return left


def _refused(tmp_path, sandbox, ssp, match, field=None, **kw):
    with pytest.raises(InputError, match=match) as err:
        run.run_ssp(ssp, "fmpy", **kw)
    assert err.value.source == str(ssp)
    if field is not None:
        assert field in (err.value.field or ""), err.value
    assert _leftovers(tmp_path, sandbox) == []
    return err.value


def test_the_stand_in_archive_passes_every_check_and_fails_only_at_loading(tmp_path, sandbox):
    ssp = hostile.fake_ssp(tmp_path / "ok.ssp")
    ar = run.unpack(ssp, tmp_path / "work")
    assert set(ar.components) == {names.CAR, names.DRIVER} and ar.stop_s == 7.0 and ar.step_s == 0.01
    cwd = os.getcwd()
    err = _refused(tmp_path, sandbox, ssp, "the FMU cannot be loaded")  # an empty binary: nothing ran
    assert os.getcwd() == cwd  # fmpy's failed load does not leave the process in the removed folder
    assert str(sandbox) not in str(err) and "<its unpacked copy>" in str(err)  # no temporary path named


# ----------------------------------------------------------------------------- entries and sources

@pytest.mark.parametrize("entry", [("../evil", b"x"), ("resources/../../../evil", b"x"), ("/tmp/evil", b"x"),
                                   hostile.link_entry("resources/pwned", "/etc/passwd"), hostile.device_entry("x"),
                                   hostile.bomb_entry("resources/bomb.bin", 8)])
def test_hostile_entries_of_the_archive_are_refused(tmp_path, sandbox, entry):
    ssp = hostile.fake_ssp(tmp_path / "h.ssp", extra=[entry])
    _refused(tmp_path, sandbox, ssp, "entry")


@pytest.mark.parametrize("entry", [("../../evil", b"x"), hostile.link_entry("binaries/linux64/x.so", "/bin/sh"),
                                   hostile.bomb_entry("resources/bomb.bin", 8)])
def test_hostile_entries_of_a_component_fmu_are_refused(tmp_path, sandbox, entry):
    driver = hostile.fmu_entries(hostile.DRIVER_VARS, ident="Driver", extra=[entry])
    ssp = hostile.fake_ssp(tmp_path / "h.ssp", driver=driver)
    _refused(tmp_path, sandbox, ssp, "entry", field="Component 'driver' source")


@pytest.mark.parametrize("name", ["/../../../some/dir/x", "../x", "driver/../../x"])
def test_a_component_named_as_a_path_is_refused_and_never_a_folder(tmp_path, sandbox, name):
    ssp = hostile.fake_ssp(tmp_path / "n.ssp", ssd_edit=lambda t: t.replace('name="driver"', f'name="{name}"')
                           .replace('startElement="driver"', f'startElement="{name}"')
                           .replace('endElement="driver"', f'endElement="{name}"'))
    _refused(tmp_path, sandbox, ssp, "driver")
    assert not (tmp_path / "some").exists()


@pytest.mark.parametrize("kind", ["absolute", "dotdot"])
def test_a_source_outside_the_archive_is_refused_unless_allowed(tmp_path, sandbox, kind):
    outside = hostile.fake_fmu(tmp_path / "outside.fmu", hostile.DRIVER_VARS, ident="Driver")
    ref = str(outside) if kind == "absolute" else "../outside.fmu"  # relative to the archive, as if a folder
    ssp = hostile.fake_ssp(tmp_path / "o.ssp", ssd_edit=lambda t: t.replace(f'source="{DRIVER_FMU}"',
                                                                               f'source="{ref}"'))
    err = _refused(tmp_path, sandbox, ssp, "outside the archive", field="Component 'driver' source")
    assert "allow_outside_sources" in str(err)
    ar = run.unpack(ssp, tmp_path / "work", allow_outside_sources=True)  # asked for: copied in and named there
    assert ar.components[names.DRIVER].read_bytes() == outside.read_bytes()
    assert ar.components[names.DRIVER].is_relative_to(ar.folder)
    assert str(ar.components[names.DRIVER].relative_to(ar.folder)) in (ar.folder / SSD_NAME).read_text()


def test_a_source_that_is_missing_or_a_uri_is_refused(tmp_path, sandbox):
    for ref, match in (("resources/none.fmu", "is not a file in the archive"), ("http://example.invalid/x.fmu",
                                                                               "is a URI")):
        ssp = hostile.fake_ssp(tmp_path / "s.ssp", ssd_edit=lambda t, ref=ref: t.replace(f'source="{CAR_FMU}"',
                                                                                          f'source="{ref}"'))
        _refused(tmp_path, sandbox, ssp, match, field="Component 'car' source")


# ----------------------------------------------------------------------------- the XML and the values

BOMB = ('<!DOCTYPE x [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
        '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]>')
XXE = '<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'


def _ssd(old, new):
    return lambda t: t.replace(old, new, 1)


SSD_CASES = {
    "not XML": (lambda t: "this is not XML", "not valid XML"),
    "an entity bomb": (lambda t: t.replace("?>", "?>" + BOMB, 1), "document type declaration"),
    "an external entity": (lambda t: t.replace("?>", "?>" + XXE, 1), "document type declaration"),
    "another root": (lambda t: '<?xml version="1.0"?><html/>', "root element"),
    "no DefaultExperiment": (lambda t: t.replace("DefaultExperiment", "Other"), "no DefaultExperiment"),
    "no stopTime": (_ssd('stopTime="7.0"', ""), "no stopTime"),
    "stopTime NaN": (_ssd('stopTime="7.0"', 'stopTime="nan"'), "not a finite number"),
    "stopTime negative": (_ssd('stopTime="7.0"', 'stopTime="-7"'), "must be a finite number > 0"),
    "stopTime huge": (_ssd('stopTime="7.0"', 'stopTime="1e300"'), "more than the 1,000,000 a run may take"),
    "stopTime text": (_ssd('stopTime="7.0"', 'stopTime="soon"'), "is not a number"),
    "step 0": (_ssd('baseStepSize="0.01"', 'baseStepSize="0"'), "step 0.0 s must be a finite number > 0"),
    "step negative": (_ssd('baseStepSize="0.01"', 'baseStepSize="-0.01"'), "must be a finite number > 0"),
    "step tiny": (_ssd('baseStepSize="0.01"', 'baseStepSize="1e-300"'), "more than the 1,000,000"),
    "step longer than the run": (_ssd('baseStepSize="0.01"', 'baseStepSize="8"'), "longer than the stop time"),
    "no step": (_ssd("FixedStepAlgorithm", "OtherAlgorithm"), "no fixed step"),
    "startTime": (_ssd('startTime="0.0"', 'startTime="3"'), "must be 0"),
    "no source": (_ssd(f'source="{CAR_FMU}"', ""), "has no source"),
    "no car": (lambda t: t.replace('"car"', '"auto"'), "no Component named 'car'"),
    "a third component": (lambda t: t.replace("<ssd:Component ", '<ssd:Component name="x" source="resources/car.fmu"'
                                              ' type="application/x-fmu-sharedlibrary" /><ssd:Component ', 1),
                          "is not one of qsslap's closed loop"),
    "an unknown connector": (_ssd('endConnector="throttle"', 'endConnector="nitro"'), "has no variable 'nitro'"),
    "an unknown element": (_ssd('startElement="driver"', 'startElement="ghost"'), "names no component"),
    "an input as a start": (_ssd('startConnector="throttle"', 'startConnector="s_m"'), "not a Real output"),
    "no parameter set": (lambda t: t.replace("ParameterBinding ", "Other "), "no ParameterBinding source"),
}


@pytest.mark.parametrize("case", sorted(SSD_CASES))
def test_a_broken_ssd_is_an_input_error(tmp_path, sandbox, case):
    edit, match = SSD_CASES[case]
    ssp = hostile.fake_ssp(tmp_path / "b.ssp", ssd_edit=edit)
    err = _refused(tmp_path, sandbox, ssp, match)
    assert SSD_NAME in str(err)


SSV_CASES = {
    "NaN mass": ({**hostile.CAR_VALUES, "mass_kg": math.nan}, "'mass_kg': value is 'nan', not a finite number"),
    "negative mass": ({**hostile.CAR_VALUES, "mass_kg": -255.0}, "mass_kg: must be > 0"),
    "negative start speed": ({**hostile.CAR_VALUES, names.CAR_V_START: -1.0}, "must be >= 0"),
    "throttle above 1": ({**hostile.CAR_VALUES, names.CAR_THROTTLE: 3.0}, "must be in \\[0, 1\\]"),
    "infinite start speed": ({**hostile.CAR_VALUES, names.CAR_V_START: math.inf}, "not a finite number"),
    "an unknown parameter": ({**hostile.CAR_VALUES, "nitro": 1.0}, "the car FMU has no such variable"),
}


@pytest.mark.parametrize("case", sorted(SSV_CASES))
def test_bad_values_in_the_parameter_set_are_input_errors(tmp_path, sandbox, case):
    values, match = SSV_CASES[case]
    ssp = hostile.fake_ssp(tmp_path / "v.ssp", car_values=values)
    err = _refused(tmp_path, sandbox, ssp, match)
    assert "car.ssv" in str(err)


def test_a_parameter_set_with_a_document_type_is_refused(tmp_path, sandbox):
    ssp = hostile.fake_ssp(tmp_path / "x.ssv.ssp", ssv_text='<?xml version="1.0"?>' + XXE + "<x/>")
    _refused(tmp_path, sandbox, ssp, "document type declaration", field="car.ssv")


FMU_CASES = {
    "not a zip": ([("modelDescription.xml", b"")], None, "no binary|not a readable zip|not valid XML"),
    "no modelDescription": ([("binaries/x", b"")], None, "no modelDescription.xml"),
    "DOCTYPE in the modelDescription": (None, hostile.model_description(hostile.CAR_VARS, ident="Car", extra=BOMB),
                                        "document type declaration"),
    "no GUID": (None, hostile.model_description(hostile.CAR_VARS, ident="Car", guid=""), "has no guid"),
    "no variables": (None, hostile.model_description([], ident="Car"), "has no variables|ModelVariables"),
    "no binary": ([("modelDescription.xml", hostile.model_description(hostile.CAR_VARS, ident="Car"))], None,
                  "no binary for this platform"),
}


@pytest.mark.parametrize("case", sorted(FMU_CASES))
def test_a_broken_component_fmu_is_an_input_error(tmp_path, sandbox, case):
    entries, md, match = FMU_CASES[case]
    car = entries if entries is not None else hostile.fmu_entries(hostile.CAR_VARS, ident="Car", md=md)
    ssp = hostile.fake_ssp(tmp_path / "f.ssp", car=car)
    _refused(tmp_path, sandbox, ssp, match, field="Component 'car' source")


def test_a_component_fmu_that_is_not_a_zip(tmp_path, sandbox):
    parts = hostile.ssp_entries(tmp_path / "parts")
    parts = [(n, b"not a zip" if n == CAR_FMU else d) for n, d in parts]
    ssp = hostile.write_zip(tmp_path / "nz.ssp", parts)
    _refused(tmp_path, sandbox, ssp, "not a readable zip", field="Component 'car' source")


def test_an_archive_that_is_not_a_zip(tmp_path, sandbox):
    (tmp_path / "n.ssp").write_text("PK but not really")
    _refused(tmp_path, sandbox, tmp_path / "n.ssp", "not a readable zip")


def test_overrides_of_stop_and_step_are_bounded(tmp_path, sandbox):
    from qsslap_vehicle.errors import ArgumentError

    ssp = hostile.fake_ssp(tmp_path / "ok.ssp")
    for kw in ({"step_s": 0.0}, {"step_s": -1.0}, {"stop_s": math.nan}, {"stop_s": math.inf}):
        with pytest.raises(ArgumentError):
            run.run_ssp(ssp, "fmpy", **kw)
    _refused(tmp_path, sandbox, ssp, "more than the 1,000,000", stop_s=1e5, step_s=1e-3)
    assert run.check_steps("x", None, 7.0, 0.01) == 700


# ----------------------------------------------------------------------------- the command line

@pytest.mark.parametrize("case", ["step 0", "stopTime NaN", "an entity bomb", "an unknown connector", "no source"])
def test_the_command_line_says_one_line_and_exits_2(tmp_path, sandbox, capsys, case):
    edit, _ = SSD_CASES[case]
    ssp = hostile.fake_ssp(tmp_path / "c.ssp", ssd_edit=edit)
    code, _, err = run_cli(capsys, "cosim", "run", ssp)
    assert code == 2, err
    assert err.count("\n") == 1 and "internal error" not in err and str(ssp) in err and SSD_NAME in err


def test_the_command_line_allows_outside_sources_only_by_its_flag(tmp_path, sandbox, capsys):
    outside = hostile.fake_fmu(tmp_path / "outside.fmu", hostile.DRIVER_VARS, ident="Driver")
    ssp = hostile.fake_ssp(tmp_path / "o.ssp", ssd_edit=_ssd(f'source="{DRIVER_FMU}"', f'source="{outside}"'))
    code, _, err = run_cli(capsys, "cosim", "run", ssp)
    assert code == 2 and "outside the archive" in err and "--allow-outside-sources)" in err
    code, _, err = run_cli(capsys, "cosim", "run", ssp, "--allow-outside-sources")
    assert code == 2 and "the FMU cannot be loaded" in err  # the checks passed; the stand-in's binary is empty


@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_the_c_engines_report_an_fmu_they_cannot_load_as_an_input_error(tmp_path, sandbox, engine):
    import importlib.util

    from tests.conftest import require

    require(importlib.util.find_spec("libcosimpy" if engine == "libcosim" else "ecospy") is not None,
            f"the {engine} engine is not installed")
    ssp = hostile.fake_ssp(tmp_path / "ok.ssp")
    with pytest.raises(InputError, match="an FMU whose library cannot be loaded") as err:
        run.run_ssp(ssp, engine)
    assert err.value.source == str(ssp) and str(sandbox) not in str(err.value)
    assert list(sandbox.iterdir()) == []


_NUMBER_TEXT = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
                         st.text(max_size=12), st.sampled_from(["nan", "-inf", "1e308", "0", "-0.0", "1e-320", " 7 "]))


@settings(max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stop=_NUMBER_TEXT, step=_NUMBER_TEXT, mass=st.floats(allow_nan=True, allow_infinity=True))
def test_fuzzed_experiment_and_values_are_accepted_or_input_errors(tmp_path_factory, stop, step, mass):
    from xml.sax.saxutils import quoteattr

    tmp = tmp_path_factory.mktemp("fz")
    def edit(t):
        return (t.replace('stopTime="7.0"', f"stopTime={quoteattr(stop)}")
                .replace('baseStepSize="0.01"', f"baseStepSize={quoteattr(step)}"))
    ssp = hostile.fake_ssp(tmp / "f.ssp", ssd_edit=edit, car_values={**hostile.CAR_VALUES, "mass_kg": mass})
    try:
        ar = run.unpack(ssp, tmp / "work")
    except InputError as exc:
        assert exc.source == str(ssp)
    else:
        assert 0 < ar.step_s <= ar.stop_s and ar.stop_s / ar.step_s <= MAX_STEPS
        assert math.isfinite(ar.car_values["mass_kg"]) and ar.car_values["mass_kg"] > 0
