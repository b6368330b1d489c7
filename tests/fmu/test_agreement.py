"""The vehicle FMU against the native solver, one set of checks parametrised over its builds: the shipped
(public) FMI 2.0 FMU (``native_fmu``) and FMI 3.0 FMU (``fmi3_fmu``), both walked through their scalar
capability queries, and the master's own FMI 2.0 FMU (``master_fmu``, profile "master", walked through its
batch block; all in conftest.py, default vehicle vehicles/rs8.toml).  Each build is valid to fmpy; the
master's walk on it gives the native solver's lap time
(1e-9 relative), speeds (1e-9 m/s), gears, channels and KPIs on OptimumLap's Nebraska, the bundled tracks and
the synthetic tracks, in both numerics, also for a vehicle other than the default one (parameters and
arrays set through the FMI calls); a restored FMU state steps to bit-identical results, also in a second
instance.  The FMI 3.0 walk is also held to the FMI 2.0 walk, to 1e-12 relative.

What only one build has is in its own file: test_fmu.py (the FMI 2.0 FMU: its model description, the
importers, hosts and processes it runs in), test_fmi3.py (the FMI 3.0 description, its errors, its C hosts).
Every test here loads an FMU: all are ``integration``.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import qsslap
from qsslap.fmu.backend import FMUVehicle
from tests.fmu.laps import BUNDLED_TRACKS, NUMERICS, NUMERICS_IDS, REL_TOL, RS8, SYNTHETIC_TRACKS, V_TOL_MPS

pytest.importorskip("fmpy", reason="fmpy is not installed (pip install -e .[fmu])")
pytest.importorskip("pythonfmu", reason="pythonfmu is not installed (pip install -e .[fmu])")

from fmpy import read_model_description  # noqa: E402

pytestmark = pytest.mark.integration

FMI2, FMI3, MASTER = "FMI 2.0", "FMI 3.0", "FMI 2.0 master profile"
REL_FMI = 1e-12  #: the FMI 3.0 walk against the FMI 2.0 walk, relative (lap time, every speed)

#: what a build's walk is held to: (reference, lap time relative, speed absolute [m/s], speed relative); the
#: native solver's walk, and for the FMI 3.0 build also the FMI 2.0 build's
REFERENCES = {
    FMI2: (("native", REL_TOL, V_TOL_MPS, 0.0),),
    FMI3: (("native", REL_TOL, V_TOL_MPS, 0.0), (FMI2, REL_FMI, 0.0, REL_FMI)),
    MASTER: (("native", REL_TOL, V_TOL_MPS, 0.0), (FMI2, REL_FMI, 0.0, REL_FMI)),
}
#: channels and KPIs against each reference: (relative, channel absolute, KPI absolute)
CHANNEL_TOLERANCES = {"native": (1e-9, 1e-9, 1e-9), FMI2: (REL_FMI, 0.0, 1e-300)}
#: the shipped (public) FMUs walked through their scalar capability queries, the master's own through its batch block
FIXTURES = {FMI2: "native_fmu", FMI3: "fmi3_fmu", MASTER: "master_fmu"}


@pytest.fixture(scope="module", params=[FMI2, FMI3, MASTER])
def build(request):
    """The build under test: (its name, its FMU file)."""
    return request.param, request.getfixturevalue(FIXTURES[request.param])


@pytest.fixture(scope="module")
def rs8():
    return qsslap.load_vehicle(RS8)


@pytest.fixture(scope="module")
def walks():
    """``walk(on, fmu, vehicle, track, compat, key)``: the master's run of ``vehicle`` on ``track`` on ``on``
    ("native", or a build's name and its ``fmu``), once per (on, key, compat) in this module (the FMI 2.0
    walks are the FMI 3.0 build's reference too)."""
    done = {}

    def walk(on, fmu, vehicle, track, compat, key):
        if (on, key, compat) not in done:
            kw = {} if fmu is None else {"backend": "fmu", "fmu": fmu}
            done[on, key, compat] = qsslap.simulate(vehicle, track, compat=compat, **kw)
        return done[on, key, compat]

    return walk


@pytest.fixture
def references(build, request):
    """The build's references: (name, FMU file or None for the native solver, *tolerances of REFERENCES)."""
    return [(ref, None if ref == "native" else request.getfixturevalue(FIXTURES[ref]), *tol)
            for ref, *tol in REFERENCES[build[0]]]


def _assert_same_lap(run, references, walks, vehicle, track, compat, key):
    """``run`` (a build's walk) against each of its references."""
    v = run.channels["v_mps"].to_numpy(float)
    for ref_name, ref_fmu, lap_rel, v_abs, v_rel in references:
        ref = walks(ref_name, ref_fmu, vehicle, track, compat, key)
        assert abs(run.lap_time / ref.lap_time - 1.0) <= lap_rel, (ref_name, ref.lap_time, run.lap_time)
        v_ref = ref.channels["v_mps"].to_numpy(float)
        assert v.shape == v_ref.shape, ref_name
        assert np.all(np.abs(v - v_ref) <= v_abs + v_rel * np.abs(v_ref)), (ref_name, np.max(np.abs(v - v_ref)))
        assert np.array_equal(run.channels["gear"].to_numpy(), ref.channels["gear"].to_numpy()), ref_name


# ----------------------------------------------------------------------------- validation

def test_fmpy_validate_reports_no_problems(build):
    from fmpy.validation import validate_fmu

    _, fmu = build
    assert validate_fmu(str(fmu)) == []
    proc = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmu)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr


# ----------------------------------------------------------------------------- the master's walk

@pytest.mark.parametrize("compat", NUMERICS, ids=NUMERICS_IDS)
def test_nebraska_agrees(build, references, nebraska, walks, compat):
    vehicle, track = nebraska
    run = walks(*build, vehicle, track, compat, "nebraska")
    _assert_same_lap(run, references, walks, vehicle, track, compat, "nebraska")


@pytest.mark.parametrize("compat", NUMERICS, ids=NUMERICS_IDS)
@pytest.mark.parametrize("track_file", BUNDLED_TRACKS, ids=[p.stem for p in BUNDLED_TRACKS])
def test_bundled_tracks_agree(build, references, rs8, walks, track_file, compat):
    track = qsslap.load_track(track_file)
    if compat == "optimumlap" and not track.segments:
        pytest.skip("OptimumLap's numerics need a track of segments")
    run = walks(*build, rs8, track, compat, track_file.stem)
    _assert_same_lap(run, references, walks, rs8, track, compat, track_file.stem)


@pytest.mark.parametrize("compat", NUMERICS, ids=NUMERICS_IDS)
@pytest.mark.parametrize("track_name", list(SYNTHETIC_TRACKS))
def test_synthetic_tracks_agree(build, references, rs8, walks, track_name, compat):
    track = SYNTHETIC_TRACKS[track_name]
    run = walks(*build, rs8, track, compat, track_name)
    _assert_same_lap(run, references, walks, rs8, track, compat, track_name)


def test_channels_and_kpis_agree(build, references, rs8, walks):
    track = SYNTHETIC_TRACKS["mixed closed"]
    run = walks(*build, rs8, track, None, "mixed closed")
    for ref_name, ref_fmu, *_ in references:
        ref = walks(ref_name, ref_fmu, rs8, track, None, "mixed closed")
        rel, atol, kpi_abs = CHANNEL_TOLERANCES[ref_name]
        for col in ref.channels.columns:
            x, y = ref.channels[col].to_numpy(float), run.channels[col].to_numpy(float)
            assert np.allclose(y, x, rtol=rel, atol=atol), (ref_name, col)
        for key, val in ref.kpis.items():
            assert run.kpis[key] == pytest.approx(val, rel=rel, abs=kpi_abs), (ref_name, key)


def test_a_changed_vehicle_reaches_the_parameters_and_the_arrays(build, references, rs8, walks):
    """A vehicle other than the default one (heavier, less grip, fewer torque points, another final drive) is
    set parameter by parameter and array by array (the entries past the count as the FMU has them): it walks
    as on the native solver (and the FMI 3.0 build as the FMI 2.0 one)."""
    _, fmu = build
    n = len(rs8["engine.speed_rpm"]) - 3
    changed = rs8.replace({"mass_kg": rs8["mass_kg"] + 25.0, "scaling.grip_factor": 0.9,
                           "engine.speed_rpm": rs8["engine.speed_rpm"][:n],
                           "engine.torque_Nm": rs8["engine.torque_Nm"][:n],
                           "drivetrain.final_drive_ratio": rs8["drivetrain.final_drive_ratio"] * 1.1})
    track = SYNTHETIC_TRACKS["mixed closed"]
    caps = FMUVehicle(fmu, changed)
    try:
        assert caps.mass_kg == changed["mass_kg"]
        assert caps.get_integer("engine.n_points") == n
        run = qsslap.simulate(changed, track, caps=caps)
    finally:
        caps.close()
    _assert_same_lap(run, references, walks, changed, track, None, "changed vehicle")


# ----------------------------------------------------------------------------- FMU state

class _Instance:
    """One instance of ``fmu`` through fmpy's FMU2Slave or FMU3Slave, initialised: ``set``/``get`` of Reals
    (FMI 2.0) or Float64s (FMI 3.0) by name, ``step``, and the slave itself as ``f``."""

    def __init__(self, fmu, name, unzip_dir):
        from fmpy import extract

        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        unzip = extract(str(fmu), unzipdir=str(unzip_dir))
        if md.fmiVersion == "3.0":
            from fmpy.fmi3 import FMU3Slave

            f = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=name)
            f.instantiate()
            self._set, self._get = f.setFloat64, f.getFloat64
        else:
            from fmpy.fmi2 import FMU2Slave

            f = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=name)
            f.instantiate()
            f.setupExperiment(startTime=0.0)
            self._set, self._get = f.setReal, f.getReal
        f.enterInitializationMode()
        f.exitInitializationMode()
        self.f = f

    def set(self, values):
        self._set([self.vr[n] for n in values], list(values.values()))

    def get(self, names):
        return self._get([self.vr[n] for n in names])


def test_a_restored_state_steps_bit_identically_also_in_a_second_instance(build, tmp_path):
    """Get/SetFMUState and (de)serialisation through the FMU's binary: after SetFMUState, and in a second
    instance after DeserializeFMUState, the time domain (inputs changed on the way) steps to bit-identical
    results."""
    _, fmu = build
    md = read_model_description(str(fmu))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    out = ("v_mps", "s_m", "td.power_W", "ax_mps2")
    a, b = _Instance(fmu, "a", tmp_path / "a"), _Instance(fmu, "b", tmp_path / "b")

    def run(inst, t0):
        rows = []
        for i in range(30):
            if i == 10:
                inst.set({"throttle": 0.4, "curvature_1pm": 0.02})
            inst.f.doStep(t0 + 0.05 * i, 0.05)
            rows.append(inst.get(out))
        return rows

    run(a, 0.0)
    state = a.f.getFMUState()
    data = a.f.serializeFMUState(state)
    first = run(a, 1.5)
    assert first[0][0] > 0.0 and first[-1][1] > first[0][1] > 0.0  # the car moves: the comparison means something
    a.f.setFMUState(state)
    assert run(a, 1.5) == first
    restored = b.f.deserializeFMUState(data)
    b.f.setFMUState(restored)
    assert run(b, 1.5) == first
    for inst, st in ((a, state), (b, restored)):
        inst.f.freeFMUState(st)
        inst.f.terminate()
        inst.f.freeInstance()
