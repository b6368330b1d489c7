"""Every public writer of the library on the one writer's rules (:mod:`qsslap.io.outputs`).

For each writer (the channels CSV, track CSV, vehicle files, figures and folders of figures, the report, sweep
figures): a device (``/dev/full``, ``/dev/null``) is refused and stays a device, a FIFO is refused without
blocking, a planted ``<file>.tmp`` link and a link at the writer's own first temporary name are never followed,
and an existing file is refused without ``overwrite=True`` and replaced with it.
"""

from __future__ import annotations

import os
import stat
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from qsslap.io import outputs
from qsslap_vehicle.errors import InputError
from tests.helpers import ROOT

RS8 = ROOT / "vehicles" / "rs8.toml"
SKIDPAD = ROOT / "tracks" / "skidpad.csv"
PNG = ("png",)


@pytest.fixture(scope="module")
def ctx(tmp_path_factory):
    return make_ctx(tmp_path_factory.mktemp("inputs"))


def make_ctx(folder: Path):
    """The inputs every writer is given: a run, a track, vehicle files, a sensitivity target, a sweep table."""
    import pandas as pd

    import qsslap
    from qsslap.io import vehicle_files as vf
    from qsslap.sweeps.sensitivity import study_targets

    car = qsslap.load_vehicle(RS8)
    track = qsslap.load_track(SKIDPAD)
    olveh = folder / "rs8.OLVeh"
    vf.convert(RS8, olveh)
    s = np.linspace(0.0, 50.0, 20)
    overlay = {"s_log_m": s, "v_log_mps": 10 + s / 50, "s_sim_m": s, "v_before_mps": 10 + s / 60,
               "v_after_mps": 10 + s / 55, "dt_before_s": s / 500, "dt_after_s": s / 900}
    fit = SimpleNamespace(overlay=overlay, fit=("grip",), multipliers={"grip": 1.01}, lap_time_before_s=5.0,
                          lap_time_after_s=5.1, lap_time_log_s=5.05, baseline=car)
    return SimpleNamespace(car=car, track=track, result=qsslap.simulate(car, track), olveh=olveh, fit=fit,
                           doc=vf.vehicle_toml_document(RS8), targets=study_targets(["skidpad"]),
                           two_targets=study_targets(["skidpad", "acceleration"]),
                           table=pd.DataFrame({"setup": [0, 1, 2], "mass_kg": [250.0, 260.0, 270.0],
                                               "time_s": [5.0, 5.1, 5.2]}))


@dataclass
class Writer:
    """A public writer: ``call(ctx, dest, overwrite)`` writes ``file`` (a file name) at ``dest``: the file
    itself (``folder=False``) or the folder it goes into (``folder=True``)."""

    name: str
    file: str
    call: Callable
    folder: bool = False
    slow: bool = False
    any_name: bool = False  #: takes a destination of any name (``/dev/full`` itself)
    last: str | None = None  #: a folder writer's last file (written after ``file``)

    def dest(self, where: Path) -> Path:
        return where if self.folder else where / self.file


def _vf():
    from qsslap.io import vehicle_files

    return vehicle_files


def _plots():
    from qsslap.present import plots

    return plots


def _sens():
    from qsslap.sweeps import sensitivity

    return sensitivity


WRITERS = [
    Writer("Result.to_csv", "ch.csv", lambda c, d, o: c.result.to_csv(d, overwrite=o), any_name=True),
    Writer("write_track_csv", "t.csv", lambda c, d, o: __import__("qsslap").write_track_csv(c.track, d, overwrite=o),
           any_name=True),
    Writer("convert to .OLVeh", "car.OLVeh", lambda c, d, o: _vf().convert(RS8, d, overwrite=o)),
    Writer("convert to .toml", "car.toml", lambda c, d, o: _vf().convert(c.olveh, d, overwrite=o)),
    Writer("update_vehicle_file", "car.toml",
           lambda c, d, o: _vf().update_vehicle_file(RS8, d, {"mass_kg": 260.0}, overwrite=o)),
    Writer("write_document", "doc.toml", lambda c, d, o: _vf().write_document(c.doc, d, overwrite=o),
           any_name=True),
    Writer("plots.plot_speed", "speed.png",
           lambda c, d, o: _plots().plot_speed([c.result], d / "speed", formats=("png", "svg"), overwrite=o),
           folder=True, last="speed.svg"),
    Writer("plots.write_plots", "lap_speed.png",
           lambda c, d, o: _plots().write_plots([c.result], d, prefix="lap_", formats=PNG, overwrite=o),
           folder=True, last="lap_gg.png"),
    Writer("plots.write_vehicle_plots", "engine.png",
           lambda c, d, o: _plots().write_vehicle_plots([c.car], d, formats=PNG, overwrite=o), folder=True,
           last="tractive_force.png"),
    Writer("trackplots.write_track_plots", "t_map.png",
           lambda c, d, o: __import__("qsslap.present.track_plots").present.track_plots.write_track_plots(
               c.track, d, "t", PNG, overwrite=o),
           folder=True, last="t_curvature.png"),
    Writer("sensitivity.plot_map", "map.png",
           lambda c, d, o: _sens().plot_map(c.car, "skidpad", c.targets["skidpad"], "mass_kg", "tyre.mu_lat", d,
                                            n=2, overwrite=o), any_name=True),
    Writer("sensitivity.plot_lines", "sensitivity_mass_kg.png",
           lambda c, d, o: _sens().plot_lines(c.car, c.targets, ["mass_kg", "tyre.mu_lat"], d, n=2, overwrite=o),
           folder=True, last="sensitivity_tyre_mu_lat.png"),
    Writer("sensitivity.write_maps", "map_skidpad_mass_kg_tyre_mu_lat.png",
           lambda c, d, o: _sens().write_maps(c.car, c.two_targets, "mass_kg", "tyre.mu_lat", d, n=2, overwrite=o),
           folder=True, last="map_acceleration_mass_kg_tyre_mu_lat.png"),
    Writer("correlate.plot_correlation", "c.png",
           lambda c, d, o: __import__("qsslap.analysis.correlate").analysis.correlate.plot_correlation(
               c.fit, d, "c", overwrite=o),
           folder=True, last="c.svg"),
    Writer("sweeps.plots.plot_sweep", "s_time_s_mass_kg.png",
           lambda c, d, o: __import__("qsslap.sweeps.plots").sweeps.plots.plot_sweep(
               c.table, ["mass_kg"], "time_s", d, stem="s", overwrite=o), folder=True, last="s_time_s_mass_kg.svg"),
    Writer("report.build_report", "report.html",
           lambda c, d, o: __import__("qsslap.present.report").present.report.build_report(
               [RS8], d, ds=2.0, overwrite=o),
           folder=True, slow=True, last="report.md"),
]


def writers(full_write=False):
    """The writers as parameters; ``full_write``: the case writes every file (the report's is marked
    integration: it runs all four events)."""
    return [pytest.param(w, id=w.name, marks=[pytest.mark.integration] if full_write and w.slow else [])
            for w in WRITERS]


def _case(tmp_path, w):
    where = tmp_path / "out"
    where.mkdir()
    return where, w.dest(where), where / w.file


@pytest.mark.parametrize("device", ["/dev/full", "/dev/null"])
@pytest.mark.parametrize("w", writers(full_write=True))
def test_a_device_is_refused_and_stays_a_device(ctx, tmp_path, w, device):
    """The device given as the destination (where any name is taken), and a link to it at the file's name."""
    if not os.path.exists(device):
        pytest.skip(f"{device} is absent on this machine")
    where, dest, file = _case(tmp_path, w)
    file.symlink_to(device)
    for target in ([Path(device)] if w.any_name else []) + [dest]:
        for overwrite in (False, True):
            with pytest.raises(InputError, match="character device"):
                w.call(ctx, target, overwrite)
            assert stat.S_ISCHR(os.stat(device).st_mode)
    assert file.is_symlink() and not [p for p in where.iterdir() if outputs.is_temporary(p.name)]


def _without_blocking(call):
    """``call()``'s exception (or None); a call that blocks (a FIFO opened for writing waits for a reader) is
    released by opening the FIFO's reading end, and fails the test."""
    done, box = threading.Event(), {}

    def run():
        try:
            call()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            box["exc"] = exc
        done.set()

    threading.Thread(target=run, daemon=True).start()
    return done, box


@pytest.mark.parametrize("w", writers(full_write=True))
def test_a_fifo_is_refused_without_blocking(ctx, tmp_path, w):
    where, dest, file = _case(tmp_path, w)
    os.mkfifo(file)
    done, box = _without_blocking(lambda: w.call(ctx, dest, True))
    if not done.wait(600):
        os.close(os.open(file, os.O_RDONLY | os.O_NONBLOCK))  # release it
        pytest.fail(f"{w.name} blocked on a FIFO")
    assert isinstance(box.get("exc"), InputError) and "FIFO" in str(box["exc"]), box
    assert stat.S_ISFIFO(os.lstat(file).st_mode)


@pytest.mark.parametrize("w", writers(full_write=True))
def test_planted_temporary_links_are_never_followed(ctx, tmp_path, w, monkeypatch):
    where, dest, file = _case(tmp_path, w)
    victim = tmp_path / "victim"
    victim.write_text("precious")
    first = file.with_name(f".{file.name}{outputs.TMP_MARK}{os.getpid()}-aaaaaaaaaaaa")
    pid = os.getpid()  # the names the library's writers used before the one writer, and the writer's first draw
    old = [f"{file.name}.tmp", f".{file.name}.tmp", f".{file.name}.{pid}.tmp", f"{file.name}.part",
           f".{file.stem}.{pid}.check{file.suffix}", f".{file.stem}.tmp{file.suffix}"]
    planted = [file.with_name(n) for n in old] + [first]
    for p in planted:
        p.symlink_to(victim)
    real, seen = outputs.tmp_name, set()

    def first_draw_is_planted(path):  # the writer's first temporary name for each file is the planted one
        if path in seen:
            return real(path)
        seen.add(path)
        return path.with_name(f".{path.name}{outputs.TMP_MARK}{os.getpid()}-aaaaaaaaaaaa")

    monkeypatch.setattr(outputs, "tmp_name", first_draw_is_planted)
    w.call(ctx, dest, False)
    assert victim.read_text() == "precious"
    assert all(p.is_symlink() for p in planted)
    assert stat.S_ISREG(os.lstat(file).st_mode) and file.stat().st_size > 0
    assert Path(file) in seen  # the planted name was the one drawn first
    assert [p for p in where.iterdir() if outputs.is_temporary(p.name)] == [first]


@pytest.mark.parametrize("w", writers(full_write=True))
def test_an_existing_file_is_replaced_only_with_overwrite(ctx, tmp_path, w):
    where, dest, file = _case(tmp_path, w)
    file.write_bytes(b"keep me")
    with pytest.raises(InputError, match=r"exists \(not replaced; pass overwrite=True to replace it\)") as err:
        w.call(ctx, dest, False)
    assert err.value.source == str(file)
    assert file.read_bytes() == b"keep me"
    w.call(ctx, dest, True)
    assert file.read_bytes() != b"keep me" and file.stat().st_size > 0
    assert not [p for p in where.iterdir() if outputs.is_temporary(p.name)]


@pytest.mark.parametrize("w", [w for w in WRITERS if w.last], ids=lambda w: w.name)
def test_a_folder_writer_refuses_before_writing_any_file(ctx, tmp_path, w):
    """The last file of the set exists: nothing of the set is written (every file is checked first)."""
    where, dest, _file = _case(tmp_path, w)
    last = where / w.last
    last.parent.mkdir(exist_ok=True)
    last.write_bytes(b"keep me")
    with pytest.raises(InputError, match="exists"):
        w.call(ctx, dest, False)
    assert [p for p in where.rglob("*") if p.is_file()] == [last] and last.read_bytes() == b"keep me"


def test_every_public_writer_is_listed():
    """The writers above are the library's public writers: each function with an ``overwrite`` argument
    that writes a file (a sweep's ``overwrite`` starts it afresh: its own tests)."""
    import ast

    listed = {w.name.split(".")[-1].split(" ")[0] for w in WRITERS} | {"to_csv", "write_track_csv", "convert"}
    listed |= set(FIGURES)
    found = set()
    for path in (ROOT / "master").rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(("master/app/", "master/cosim/", "master/cli/")):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("_") and \
                    "overwrite" in [a.arg for a in node.args.args + node.args.kwonlyargs]:
                found.add(node.name)
    internal = {"save", "check_output", "after_sweep", "write_map", "sweep", "check_meta", "run_sweep"}
    assert found - internal - listed == set()


#: every figure of qsslap.present.plots: its name -> its arguments before ``save_as`` (from the module's runs)
FIGURES = {
    "plot_engine": lambda c: ([c.car],), "plot_tractive_force": lambda c: ([c.car],),
    "plot_track_maps": lambda c: ([c.result],), "plot_track_map": lambda c: (c.result,),
    "plot_track_map_delta": lambda c: (c.result, c.other), "plot_speed": lambda c: ([c.result],),
    "plot_lateral": lambda c: ([c.result],), "plot_delta_time": lambda c: ([c.result, c.other],),
    "plot_traces": lambda c: ([c.result],), "plot_ay_vs_radius": lambda c: ([c.result],),
    "plot_gg": lambda c: ([c.result],),
}


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_every_figure_refuses_an_existing_file_without_overwrite(ctx, tmp_path, name):
    import qsslap
    from qsslap.present import plots

    c = SimpleNamespace(**vars(ctx), other=qsslap.simulate(qsslap.load_vehicle(ROOT / "vehicles" / "rs9.toml"),
                                                           ctx.track))
    old = tmp_path / "f.png"
    old.write_bytes(b"keep me")
    func = getattr(plots, name)
    with pytest.raises(InputError, match="exists"):
        func(*FIGURES[name](c), tmp_path / "f", formats=PNG)
    assert old.read_bytes() == b"keep me"
    func(*FIGURES[name](c), tmp_path / "f", formats=PNG, overwrite=True)
    assert old.read_bytes().startswith(b"\x89PNG")
    assert sorted(tmp_path.iterdir()) == [old]
