"""The registry of quantities is complete and unambiguous: every KPI, channel and column a result carries is in it
(and everything it says a result carries is there), the detail tables' rows name each quantity once, and the
tables and figures that print a quantity show the registry's label, unit and factor (the app's g is the
command line's)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import qsslap
from qsslap.model import quantities as Q
from qsslap.model.quantities import CHANNEL, COSIM, COSIM_CHANNEL, CSV, EVENT, RUN, SWEEP, VEHICLE
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"
EV = ROOT / "vehicles" / "ev_example.toml"
COMP = ROOT / "examples" / "competition.toml"


@pytest.fixture(scope="module")
def produced():
    """carrier -> every name the code produces for it (RS8 and the EV, both numerics, a staged acceleration)."""
    from qsslap.model.vehicle_kpis import vehicle_kpis

    out = {RUN: set(), EVENT: set(), VEHICLE: set(), CHANNEL: set()}
    for path in (RS8, EV):
        car = qsslap.load_vehicle(path)
        out[VEHICLE] |= set(vehicle_kpis(car))
        for compat in (None, "optimumlap"):
            for event in qsslap.simulation.events.EVENTS:
                r = qsslap.run_event(event, car, compat=compat, staged_m=0.3 if event == "acceleration" else 0.0)
                out[EVENT] |= set(r.kpis)
                for run in r.runs.values():
                    out[RUN] |= set(run.kpis)
                    out[CHANNEL] |= set(run.channels.columns)
    return out


def _registered(names):
    return {n for n in names if Q.find(n) is None}


@pytest.mark.parametrize("carrier", [RUN, EVENT, VEHICLE, CHANNEL])
def test_every_name_a_result_carries_is_registered_for_it(produced, carrier):
    assert not _registered(produced[carrier]), f"not in qsslap.model.quantities: {_registered(produced[carrier])}"
    wrong = {n for n in produced[carrier] if carrier not in Q.quantity(n).carried_by}
    assert not wrong, f"registered without carrier {carrier!r}: {sorted(wrong)}"


@pytest.mark.parametrize("carrier", [RUN, EVENT, VEHICLE])
def test_everything_the_registry_says_a_result_carries_is_there(produced, carrier):
    templates = {Q.find(n)[0].name for n in produced[carrier]}
    missing = set(Q.names(carrier)) - templates
    assert not missing, f"registered as {carrier} but no result carries them: {sorted(missing)}"


def test_the_channels_are_the_registrys_in_its_order():
    from qsslap.simulation.results import CHANNELS

    res = qsslap.simulate(qsslap.load_vehicle(RS8), qsslap.load_track(ROOT / "tracks" / "skidpad.csv"))
    assert list(res.channels.columns) == list(Q.names(CHANNEL)) == list(CHANNELS)


def test_a_channels_csv_adds_only_registered_columns(tmp_path):
    res = qsslap.simulate(qsslap.load_vehicle(RS8), qsslap.load_track(ROOT / "tracks" / "skidpad.csv"))
    res.to_csv(tmp_path / "ch.csv")
    extra = set(pd.read_csv(tmp_path / "ch.csv").columns) - set(Q.names(CHANNEL))
    assert extra == set(Q.names(CSV)) == {"engine_speed_rpm"}


def test_a_sweep_tables_own_columns_are_registered():
    from qsslap.simulation.events import default_track
    from qsslap.sweeps.evaluate import Target, evaluate_chunk

    target = Target(track=default_track("endurance"), event="endurance", competition=str(COMP))
    row = evaluate_chunk(qsslap.load_vehicle(RS8), target, [], [0], np.empty((1, 0)))[0]
    assert not _registered(row), _registered(row)
    own = {n for n in row if SWEEP in Q.quantity(n).carried_by and RUN not in Q.quantity(n).carried_by
           and EVENT not in Q.quantity(n).carried_by}
    assert own == set(Q.names(SWEEP)) - set(Q.names(RUN)) - set(Q.names(EVENT))


def test_a_closed_loop_laps_kpis_and_channels_are_registered():
    from qsslap.cosim import names
    from qsslap.cosim.run import analyse

    t = np.linspace(0.0, 10.0, 101)
    ch = pd.DataFrame({"t_s": t, **{c: np.full(len(t), 0.5) for _, _, c in names.LOGGED}})
    ch["s_m"] = 10.0 * t
    ch["v_mps"] = 10.0
    profile = SimpleNamespace(length_m=90.0, at=lambda s: {"v_mps": 10.0})
    res = analyse("fmpy", ch, SimpleNamespace(profile=profile, qss_lap_time_s=9.0, step_s=0.1), 1.0)
    assert not _registered(res.kpis) and set(res.kpis) == set(Q.names(COSIM))
    assert not _registered(res.channels.columns)
    assert {n for n in res.channels.columns if COSIM_CHANNEL not in Q.quantity(n).carried_by} == set()


# ----------------------------------------------------------------------------- unambiguous, and read by every table

def test_the_detail_tables_name_each_quantity_once(produced):
    """One row name per quantity in a detail table (``fuel [kg]`` and ``fuel [l]`` were both "fuel"); only
    ``ay_max_g``, the same maximum in g, shares ``ay_max``'s row (the table shows it once)."""
    rows = {}
    for name in sorted(produced[RUN] | produced[EVENT]):
        row = Q.display(name, 1.0)[0].split(" [")[0]
        rows.setdefault(row, set()).add(name)
    shared = {row: keys for row, keys in rows.items() if len(keys) > 1}
    assert shared == {"ay_max": {"ay_max_mps2", "ay_max_g"}}


def test_the_fuel_rows_say_mass_and_volume():
    assert Q.display("fuel_kg", 1.0)[0] == "fuel_mass [kg]" and Q.display("fuel_l", 1.0)[0] == "fuel_volume [l]"
    assert Q.label("fuel_kg") == "fuel mass" and Q.label("fuel_l") == "fuel volume"


def test_a_detail_row_is_the_registrys_unit_and_factor():
    assert Q.display("v_max_mps", 10.0) == ("v_max [km/h]", "36.0000")
    assert Q.display("nodes_in_gear_3_pct", 12.5) == ("nodes_in_gear_3 [%]", "12.5000")
    assert Q.display("traction_limit_force_N", 2450.82) == ("traction_limit_force_N", "2450.82")
    assert Q.display("gear_shifts", 44) == ("gear_shifts", "44")
    assert Q.heading("nodes_in_gear_3_pct") == "nodes in gear 3 [%]"
    assert Q.heading("ax_min_mps2", Q.FIRST_SCREEN) == "min longitudinal accel. [g] (braking < 0)"
    assert Q.heading("battery_energy_J", Q.FIRST_SCREEN) == "battery energy [kWh]"
    assert Q.factor("battery_energy_J", Q.FIRST_SCREEN) == 1.0 / 3.6e6 and Q.factor("battery_energy_J") == 1e-3
    with pytest.raises(KeyError, match="not a quantity"):
        Q.quantity("no_such_kpi_s")


def test_compare_and_the_first_screen_print_the_registrys_rows():
    from qsslap.analysis.compare import EVENT_ROWS, TOP_SPEED_ROWS, VEHICLE_ROWS
    from qsslap.cli.format import _first_screen_rows

    for key, label, unit, f in EVENT_ROWS + VEHICLE_ROWS:
        assert (label, unit, f) == (Q.label(key, Q.PAPER), Q.display_unit(key), Q.factor(key))
    assert [lab for _, lab in TOP_SPEED_ROWS][0] == Q.label("top_speed_none_mps", Q.PAPER) == "none"
    for label, key, f in _first_screen_rows(True, True):
        assert (label, f) == (Q.heading(key, Q.FIRST_SCREEN), Q.factor(key, Q.FIRST_SCREEN))


def test_the_apps_g_is_the_command_lines_g():
    """The app's g-g points are the channels in the command line's g (9.81 m/s^2, OptimumLap's), not 9.80665."""
    from qsslap.app.model import overlays, run_car
    from qsslap_vehicle.constants import G_MPS2

    run = run_car(qsslap.load_vehicle(RS8), {})
    gg = overlays(run, run)["skidpad"]["gg_work"]
    ay = run.events["skidpad"].result.channels["ay_mps2"].to_numpy()
    assert gg["ay"][0] == round(float(ay[0] * Q.factor("ay_mps2")), 4) == round(float(ay[0] / G_MPS2), 4)
    assert not math.isclose(gg["ay"][0], round(float(ay[0] / 9.80665), 4), abs_tol=1e-5)
