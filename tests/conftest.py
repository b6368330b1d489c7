"""Shared fixtures, the test markers and the hypothesis profiles.

Markers (registered in pyproject.toml):

* ``integration``: builds an FMU, starts a subprocess, a browser or Dask worker processes, or
  draws a whole command's figures again (each figure has its own fast test); ``pytest -m "not
  integration"`` is the fast local loop, the full suite (what CI runs) runs everything.
* ``requires_shared``: reads ../shared (tests skip, saying why, where it is absent).
* ``requires_fmu``: needs fmpy and pythonfmu (the ``fmu`` extra).

With ``QSSLAP_REQUIRE_ALL=1`` (set by ``.ci/run``) a test that would skip because a host, a
browser or a package that CI installs is missing fails instead: under CI every dependency is
there, so a skip would hide a broken install.  Skips for ../shared stay skips.

Hypothesis: the ``ci`` profile (derandomized, a fixed number of examples) is loaded where
``CI`` is set, the ``dev`` profile (random, its own database) elsewhere;
``HYPOTHESIS_PROFILE`` chooses explicitly.  The fuzz tests' example counts are
:func:`tests.helpers.examples`: the full count in the full suite, a fifth in the fast loop.
"""

from __future__ import annotations

import os

import pytest

from tests.helpers import shared_path

try:
    from hypothesis import HealthCheck, settings

    settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))
except ImportError:  # pragma: no cover - hypothesis is in the test extra
    pass

REQUIRE_ALL = os.environ.get("QSSLAP_REQUIRE_ALL") == "1"


def require(condition: bool, reason: str) -> None:
    """Skip (locally) or fail (under CI, ``QSSLAP_REQUIRE_ALL=1``) unless ``condition`` holds."""
    if condition:
        return
    if REQUIRE_ALL:
        pytest.fail(f"required under CI: {reason}")
    pytest.skip(reason)


@pytest.fixture
def nebraska():
    """(vehicle, track) of OptimumLap's export case."""
    import qsslap

    veh = qsslap.load_vehicle(shared_path("reference", "optimumlap", "raw", "FSAE No Aero.OLVeh"))
    track = qsslap.load_track(shared_path("reference", "optimumlap", "raw", "FSAE Endurance Nebraska 2012.OLTra"))
    return veh, track


@pytest.fixture(scope="session", autouse=True)
def compiled_solver():
    """The compiled solver built (or loaded from numba's cache) once, before the first test: no test's time
    includes the first compile, and the processes the tests start find it cached (marked complete, so the
    command line does not fall back to the plain-Python solver; see qsslap.solver.compiled)."""
    from qsslap.solver import compiled
    from qsslap_vehicle._jit import ENABLED

    if ENABLED and not compiled.is_complete():
        import qsslap
        from qsslap.simulation.events import EVENTS, run_event
        from tests.helpers import ROOT

        car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml")
        for event in EVENTS:
            run_event(event, car).result.channels  # noqa: B018 - the passes, the KPIs and the channels compiled
        compiled.mark_complete()


def pytest_configure(config):
    """The fast loop (``-m "not integration"``) draws fewer fuzz examples (:func:`tests.helpers.examples`)."""
    from tests import helpers

    helpers.FAST_LOOP = "not integration" in (config.getoption("markexpr", "") or "")


def pytest_collection_modifyitems(config, items):
    """Tests under tests/fmu/ need the fmu extra; those that use ``nebraska`` read ../shared."""
    for item in items:
        if "/tests/fmu/" in str(item.path).replace(os.sep, "/"):
            item.add_marker(pytest.mark.requires_fmu)
        if "nebraska" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.requires_shared)


# pythonfmu's native library can abort at interpreter exit ("free(): corrupted ...") after all
# results are written (../shared/reference/fmi-notes.md): a test run that loaded an FMU in
# process ends through os._exit with pytest's own status, after pytest has finished reporting.
_EXIT = {}


def pytest_sessionfinish(session, exitstatus):
    _EXIT["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import sys

    if "fmpy" in sys.modules and "status" in _EXIT:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["status"])
