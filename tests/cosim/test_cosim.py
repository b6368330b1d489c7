"""The closed loop: driver FMU + vehicle FMU in an SSP archive, run in qsslap's fmpy master, libcosim and
the ecos command-line host: the closed-loop lap matches the QSS lap, the engines agree within one step,
the grip use stays within its bound, the archive is valid to the SSP schema, a mass change reaches the lap.

FMUs are built and archives exported once per session; each engine runs each lap once.
"""

from __future__ import annotations

import math
import os
import subprocess
import tempfile
import zipfile
from pathlib import Path

import pytest

from tests.helpers import ROOT, shared_path

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

pytestmark = [pytest.mark.integration, pytest.mark.requires_fmu]

RS8 = ROOT / "vehicles" / "rs8.toml"
ENDURANCE = ROOT / "tracks" / "endurance.csv"
MICHIGAN = ("reference", "optimumlap", "raw", "FSAE Michigan Endurance 2014.OLTra")
STEP = 0.01


@pytest.fixture(scope="session")
def car_fmu(tmp_path_factory):
    from qsslap.cosim import build_vehicle

    return build_vehicle(RS8, tmp_path_factory.mktemp("car") / "car.fmu")


@pytest.fixture(scope="session")
def endurance_ssp(tmp_path_factory, car_fmu):
    from qsslap.cosim import export_ssp

    return export_ssp(RS8, ENDURANCE, tmp_path_factory.mktemp("ssp") / "lap.ssp", car_fmu=car_fmu)


@pytest.fixture(scope="session")
def michigan_ssp(tmp_path_factory, car_fmu):
    from qsslap.cosim import export_ssp

    track = shared_path(*MICHIGAN)
    return export_ssp(RS8, track, tmp_path_factory.mktemp("ssp") / "michigan.ssp", car_fmu=car_fmu)


_RUNS = {}


def _run(info, engine):
    from qsslap.cosim import run_ssp

    key = (str(info.path), engine)
    if key not in _RUNS:
        if engine == "libcosim":
            pytest.importorskip("libcosimpy")
        if engine == "ecos":
            pytest.importorskip("ecospy")
        _RUNS[key] = run_ssp(info.path, engine)
    return _RUNS[key]


def _check_lap(info, engine):
    res = _run(info, engine)
    assert res.qss_lap_time_s == pytest.approx(info.qss_lap_time_s)
    assert abs(res.lap_time_s / info.qss_lap_time_s - 1.0) < 0.01, res.kpis
    assert res.stats["distance_within_2pct_pct"] >= 95.0, res.kpis
    return res


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])  # ecos: test_ecos_binary_straight_gives_the_same_lap
def test_endurance_closed_loop_matches_the_qss_lap(endurance_ssp, engine):
    _check_lap(endurance_ssp, engine)


@pytest.mark.requires_shared
@pytest.mark.parametrize("engine", ["fmpy", "libcosim", "ecos"])
def test_michigan_closed_loop_matches_the_qss_lap(michigan_ssp, engine):
    _check_lap(michigan_ssp, engine)


@pytest.mark.parametrize("which", ["endurance", "michigan"])
def test_engines_agree_within_one_step(request, which):
    info = request.getfixturevalue(f"{which}_ssp")
    laps = {e: _run(info, e).lap_time_s for e in ("fmpy", "libcosim")}
    laps["ecos"] = _ecos_straight_lap(info) if which == "endurance" else _run(info, "ecos").lap_time_s
    spread = max(laps.values()) - min(laps.values())
    print(f"{which}: closed-loop laps {laps!r}, spread {spread:.3g} s")
    assert spread <= max(STEP, 1e-4 * laps["fmpy"]), laps


#: the bound on the time-domain grip use over the lap
GRIP_BOUND = 1.02


def _check_grip(info, engine):
    res = _run(info, engine)
    assert 0.0 <= res.stats["time_grip_above_1_s"] < 1.0, res.kpis
    assert res.stats["grip_used_max"] <= GRIP_BOUND, res.kpis
    # from the car's own td.grip_used output, logged every step
    assert res.channels["grip_used"].notna().all() and res.channels["grip_used"].max() > 0.9
    print(f"{info.path.name} {engine}: grip use max {res.stats['grip_used_max']:.4f}, "
          f"{res.stats['time_grip_above_1_s']:.2f} s above 1, lap {res.lap_time_s:.4f} s")
    return res


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])
def test_grip_use_stays_within_the_bound_on_the_bundled_lap(endurance_ssp, engine):
    _check_grip(endurance_ssp, engine)


@pytest.mark.requires_shared
def test_grip_use_stays_within_the_bound_on_michigan(michigan_ssp):
    _check_grip(michigan_ssp, "fmpy")


def test_archive_contents_and_schema(endurance_ssp, tmp_path):
    xmlschema = pytest.importorskip("xmlschema")
    import fmpy

    from qsslap.cosim import names
    from qsslap.cosim.format import CAR_FMU, CAR_SSV, DRIVER_FMU, SSD_NAME

    with zipfile.ZipFile(endurance_ssp.path) as z:
        assert {SSD_NAME, CAR_FMU, DRIVER_FMU, CAR_SSV} <= set(z.namelist())
        z.extractall(tmp_path)
    schemas = Path(fmpy.__file__).parent / "ssp" / "schema"
    xmlschema.XMLSchema(str(schemas / "SystemStructureDescription.xsd")).validate(str(tmp_path / SSD_NAME))
    xmlschema.XMLSchema(str(schemas / "SystemStructureParameterValues.xsd")).validate(str(tmp_path / CAR_SSV))
    # every Real connector carries its unit, defined in ssd:Units (the FMUs' units: m, m/s, 1/m, rad, 1, ...)
    import xml.etree.ElementTree as ET

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    root = ET.parse(tmp_path / SSD_NAME).getroot()
    defined = {u.get("name") for u in root.findall("ssd:Units/ssc:Unit", ns)}
    reals = [(c.get("name"), c.find("ssc:Real", ns).get("unit")) for c in root.iter(f"{{{ns['ssd']}}}Connector")
             if c.find("ssc:Real", ns) is not None]
    assert reals and all(unit in defined for _, unit in reals), [r for r in reals if r[1] not in defined]
    units = dict(reals)
    assert (units[names.CAR_V], units[names.CAR_CURVATURE], units[names.CAR_THROTTLE]) == ("m/s", "1/m", "1")
    from qsslap.cosim.run import unpack

    ar = unpack(endurance_ssp.path, tmp_path / "u")
    assert set(ar.components) == {names.CAR, names.DRIVER}
    assert set(names.CONNECTIONS) <= set(ar.connections)
    assert ar.car_values["mass_kg"] == 255.0 and ar.car_values["engine.torque_Nm[1]"] > 0
    assert ar.car_values["v_start_mps"] == pytest.approx(endurance_ssp.v_start_mps)
    assert ar.stop_s > endurance_ssp.qss_lap_time_s and ar.step_s == STEP


def test_ten_kilograms_more_cost_the_closed_loop_what_they_cost_the_qss_lap(endurance_ssp, car_fmu, tmp_path):
    import qsslap
    from qsslap.cosim import export_ssp

    car = qsslap.load_vehicle(RS8)
    heavy = export_ssp(car.replace({"mass_kg": car.values["mass_kg"] + 10.0}), ENDURANCE, tmp_path / "heavy.ssp",
                       car_fmu=car_fmu)
    base = _run(endurance_ssp, "fmpy")
    res = _run(heavy, "fmpy")
    qss_delta = heavy.qss_lap_time_s - endurance_ssp.qss_lap_time_s
    closed_delta = res.lap_time_s - base.lap_time_s
    assert qss_delta > 0
    assert abs(closed_delta / qss_delta - 1.0) < 0.10, (closed_delta, qss_delta)
    # the heavier car on its own profile stays within its grip too (the feed-forward pedal is the mean over
    # the step, so where the braking points fall against the communication points does not matter)
    assert res.stats["grip_used_max"] <= 1.02, res.stats


def test_mass_changed_in_the_ssv_alone(endurance_ssp, tmp_path):
    from qsslap.cosim import run_ssp
    from qsslap.cosim.format import CAR_SSV

    src, dst = endurance_ssp.path, tmp_path / "ssv_only.ssp"
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == CAR_SSV:
                text = data.decode()
                assert '<ssv:Parameter name="mass_kg"><ssv:Real value="255.0" />' in text
                data = text.replace('<ssv:Parameter name="mass_kg"><ssv:Real value="255.0" />',
                                    '<ssv:Parameter name="mass_kg"><ssv:Real value="265.0" />').encode()
            zo.writestr(item, data)
    heavier = run_ssp(dst, "fmpy")
    assert heavier.lap_time_s > _run(endurance_ssp, "fmpy").lap_time_s


def _ecos_straight_lap(info):
    """The lap of the archive run by the ecos executable itself (no qsslap in the loop), from its CSV."""
    pytest.importorskip("ecospy")
    import qsslap
    from qsslap.cosim.run import crossing_time_s, ecos_command, read_ecos_csv

    key = (str(info.path), "ecos-binary")
    if key not in _RUNS:
        with tempfile.TemporaryDirectory() as tmp:
            # both FMUs on the native layer: no LD_PRELOAD, PYTHONHOME or PYTHONPATH (removed if set)
            env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
            cmd = ecos_command(info.path, STEP, info.stop_time_s)
            subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, timeout=600)
            ch = read_ecos_csv(tmp)
        _RUNS[key] = crossing_time_s(ch["t_s"], ch["s_m"], qsslap.load_track(ENDURANCE).length_m)
    return _RUNS[key]


def test_ecos_binary_straight_gives_the_same_lap(endurance_ssp):
    lap = _ecos_straight_lap(endurance_ssp)
    assert math.isfinite(lap)
    assert abs(lap / endurance_ssp.qss_lap_time_s - 1.0) < 0.01
    assert lap == pytest.approx(_run(endurance_ssp, "fmpy").lap_time_s, abs=STEP)


def test_driver_fmu_is_on_the_native_layer(endurance_ssp, tmp_path):
    from fmpy import read_model_description

    from qsslap.cosim import names
    from qsslap.cosim.format import DRIVER_FMU

    with zipfile.ZipFile(endurance_ssp.path) as z:
        (tmp_path / "driver.fmu").write_bytes(z.read(DRIVER_FMU))
    md = read_model_description(str(tmp_path / "driver.fmu"))
    with zipfile.ZipFile(tmp_path / "driver.fmu") as z:
        so = z.read(f"binaries/linux64/{names.DRIVER_MODEL}.so")
        listing = z.namelist()
    # the GUID and the bundled modules' prefix are compiled into the native layer
    assert md.guid.encode() in so and b"qssdrv_" in so and b"QSSDriver" in so
    prefix = next(n.split("/")[1][: -len("slave.py")] for n in listing if n.endswith("_slave.py"))
    assert f"resources/{prefix}pythonfmu/fmi2slave.py" in listing and "resources/pythonfmu/fmi2slave.py" not in listing
    assert "resources/qssfmu_python.txt" not in listing  # no path of the build machine
    assert md.coSimulation.canGetAndSetFMUstate is False


def test_driver_sources_found_where_the_vehicle_sources_are(tmp_path, monkeypatch):
    from qsslap.cosim import build
    from qsslap.fmu import build as fmu_build

    assert build.driver_template() == fmu_build._fmu_src() / "QSSDriver.py"
    assert (build.driver_package_dir() / "controller.py").is_file()
    installed = tmp_path / "_fmu_src"  # as an installed qsslap has them (qsslap/_fmu_src)
    installed.mkdir()
    (installed / "QSSDriver.py").write_text(build.driver_template().read_text())
    monkeypatch.setattr(fmu_build, "_fmu_src", lambda: installed)
    assert build.driver_template() == installed / "QSSDriver.py"
    (installed / "QSSDriver.py").unlink()
    with pytest.raises(build.BuildError, match="not installed"):
        build.driver_template()
