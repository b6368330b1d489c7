"""The first run says what it does: with nothing compiled, a command of a few runs uses the plain-Python solver
(the same numbers) and compiles in the background once; a command of many runs compiles in the foreground
with a note; once compiled, nothing is said."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys

import pytest

from qsslap.solver import compiled
from tests.helpers import ROOT

RS8 = str(ROOT / "vehicles" / "rs8.toml")


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("QSSLAP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv(compiled.NOTES_ENV, "1")  # stderr is captured, not a terminal
    for name in ("QSSLAP_JIT", compiled.NOTE_ENV, compiled.ROLE_ENV, compiled.BACKGROUND_ENV):
        # set, then removed: monkeypatch records the variable, so what choose_solver writes into os.environ is
        # undone after the test (a QSSLAP_JIT=0 left behind would reach every later test's processes)
        monkeypatch.setenv(name, "")
        monkeypatch.delenv(name)
    return tmp_path / "cache"


def test_a_first_run_of_few_simulations_uses_plain_python_and_compiles_in_the_background(empty_cache, monkeypatch,
                                                                                            capsys):
    started = []
    monkeypatch.setattr(compiled, "start_background_compile", lambda: started.append(1) or True)
    compiled.choose_solver(["event"])
    assert os.environ["QSSLAP_JIT"] == "0" and started == [1]
    note = capsys.readouterr().err
    assert note.startswith("qsslap: the compiled solver is not built yet: this run uses the plain-Python solver")
    assert "in the background" in note and str(empty_cache) in note and note.count("\n") == 1


def test_a_first_run_of_many_simulations_compiles_here_with_a_note(empty_cache, monkeypatch, capsys):
    monkeypatch.setattr(compiled, "start_background_compile", lambda: pytest.fail("no background compile"))
    compiled.choose_solver(["sweep"])
    assert "QSSLAP_JIT" not in os.environ and os.environ[compiled.NOTE_ENV] == "1"
    assert capsys.readouterr().err == ""  # the note comes at the first compile (qsslap.solver.native)


def test_once_compiled_nothing_changes_and_nothing_is_said(empty_cache, monkeypatch, capsys):
    folder = compiled.cache_dir()
    folder.mkdir(parents=True)
    (folder / compiled.MARKER).write_text("done\n")
    monkeypatch.setattr(compiled, "start_background_compile", lambda: pytest.fail("no background compile"))
    for command in (["event"], ["sweep"], ["--version"], []):
        compiled.choose_solver(command)
    assert "QSSLAP_JIT" not in os.environ and compiled.NOTE_ENV not in os.environ
    assert capsys.readouterr().err == ""


def test_the_note_is_for_a_terminal(empty_cache, monkeypatch, capsys):
    monkeypatch.delenv(compiled.NOTES_ENV)
    monkeypatch.setattr(compiled, "start_background_compile", lambda: True)
    compiled.choose_solver(["event"])  # stderr captured: not a terminal
    assert os.environ["QSSLAP_JIT"] == "0" and capsys.readouterr().err == ""


def test_plain_python_asked_for_is_left_alone(empty_cache, monkeypatch, capsys):
    monkeypatch.setenv("QSSLAP_JIT", "0")
    monkeypatch.setattr(compiled, "start_background_compile", lambda: pytest.fail("no background compile"))
    compiled.choose_solver(["event"])
    assert capsys.readouterr().err == "" and compiled.NOTE_ENV not in os.environ


def test_what_choose_solver_sets_is_undone_after_each_test():
    assert "QSSLAP_JIT" not in os.environ and compiled.NOTE_ENV not in os.environ


def test_the_digest_is_the_native_backends(empty_cache):
    from qsslap.solver import native

    assert native._cache_dir() == compiled.cache_dir()


def _run(env, *argv):
    return subprocess.run([sys.executable, "-m", "qsslap.cli", *argv], env=env, capture_output=True, text=True,
                          cwd=ROOT)


def _wait_for_the_background_compile(cache):
    """Block until no background compile holds the lock (readiness, not a timeout)."""
    (lock,) = cache.glob("numba-*/compile.lock")
    with open(lock) as f:
        fcntl.flock(f, fcntl.LOCK_EX)


def _env(cache, **extra):
    env = {k: v for k, v in os.environ.items() if k not in ("QSSLAP_JIT", "NUMBA_CACHE_DIR", compiled.NOTE_ENV)}
    return {**env, "QSSLAP_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT), compiled.NOTES_ENV: "1", **extra}


@pytest.mark.integration
def test_the_first_run_prints_the_same_table_then_the_compiled_runs_say_nothing(tmp_path):
    cache = tmp_path / "cache"
    env = _env(cache)
    first = _run(env, "event", "all", RS8)
    assert first.returncode == 0, first.stderr
    assert first.stderr.startswith("qsslap: the compiled solver is not built yet")
    _wait_for_the_background_compile(cache)
    assert (compiled_dir := next(cache.glob("numba-*"))).joinpath(compiled.MARKER).is_file()
    assert any(compiled_dir.rglob("*.nbi"))  # numba's index files: the compiled code
    warm = _run(env, "event", "all", RS8)
    assert warm.returncode == 0 and warm.stderr == ""
    assert warm.stdout == first.stdout  # the same numbers, plain Python or compiled
    json_first = _run(_env(tmp_path / "other", QSSLAP_JIT="0"), "event", "all", RS8, "--json").stdout
    assert _run(env, "event", "all", RS8, "--json").stdout == json_first  # bit for bit


@pytest.mark.integration
def test_a_foreground_compile_says_so_once(tmp_path):
    cache = tmp_path / "cache"
    proc = _run(_env(cache, QSSLAP_BACKGROUND_COMPILE="0"), "event", "skidpad", RS8)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("qsslap: compiling the solver on first use (about ")
    assert str(cache) in lines[0]
