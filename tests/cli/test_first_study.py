"""README's "A first study", run as a user runs it: every command of the section from the top of a clone, each
output line the section shows printed by its commands (``…`` matching what changes from run to run)."""

from __future__ import annotations

import os
import re
import selectors
import shlex
import subprocess
import sys
import time

import pytest

from tests.helpers import ROOT

markdown_it = pytest.importorskip("markdown_it", reason="markdown-it-py (the test extra) reads README")


def study_steps(readme: str) -> list[tuple[list[str], list[str]]]:
    """(commands, shown output lines) of each ``sh`` block of the section and the ``text`` block after it."""
    section = readme.split("\n## A first study\n", 1)[1].split("\n## ", 1)[0]
    fences = [t for t in markdown_it.MarkdownIt("commonmark").parse(section) if t.type == "fence"]
    steps = []
    for sh, shown in zip(fences, fences[1:]):
        if sh.info.strip() == "sh" and shown.info.strip() == "text":
            steps.append(([c for c in sh.content.splitlines() if c.strip()],
                          [s for s in shown.content.splitlines() if s.strip()]))
    return steps


def shown_pattern(line: str) -> re.Pattern:
    return re.compile("".join(".*?" if part == "…" else re.escape(part) for part in re.split("(…)", line.rstrip())))


def missing_lines(shown: list[str], printed: str) -> list[str]:
    lines = [x.rstrip() for x in printed.splitlines()]
    return [s for s in shown if not any(shown_pattern(s).fullmatch(x) for x in lines)]


def test_the_study_has_its_steps():
    steps = study_steps((ROOT / "README.md").read_text(encoding="utf-8"))
    commands = [c for cmds, _ in steps for c in cmds]
    assert len(steps) >= 8
    for needed in ("qsslap compare", "qsslap sweep", "qsslap report", "qsslap app", "qsslap track import",
                   "qsslap correlate", "--competition examples/competition_field.toml", "vehicles/ev_example.toml"):
        assert any(needed in c for c in commands), needed


def test_a_line_that_is_not_printed_is_missing():
    assert missing_lines(["  time [s]  …  DNF", "best: 1.5 (…)"], "  time [s]  4.3  DNF\nbest: 1.6 (x)") == \
        ["best: 1.5 (…)"]


def _clone_like(tmp_path):
    """A folder laid out as the top of a clone (the bundled data linked, nothing else), the study's cwd."""
    for name in ("vehicles", "tracks", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def _qsslap(command: str) -> list[str]:
    argv = shlex.split(command)
    assert argv[0] == "qsslap"
    return [sys.executable, "-m", "qsslap.cli", *argv[1:]]


def _app_first_line(argv, cwd, env) -> str:
    """The app's address line (it prints it once it serves), then the app stopped."""
    proc = subprocess.Popen([*argv, "--no-browser"], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + 600  # a bound on a hang, not a timing: the line comes when it is ready
        while time.monotonic() < deadline:
            if sel.select(timeout=5) or proc.poll() is not None:
                return proc.stdout.readline()
        return ""
    finally:
        proc.terminate()
        proc.wait(timeout=60)


@pytest.mark.integration
def test_the_first_study_prints_what_readme_shows(tmp_path):
    cwd = _clone_like(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    steps = study_steps((ROOT / "README.md").read_text(encoding="utf-8"))
    problems = []
    for commands, shown in steps:
        printed = ""
        for command in commands:
            argv = _qsslap(command)
            if argv[3] == "app":
                printed += _app_first_line(argv, cwd, env)
                continue
            proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
            assert proc.returncode == 0, f"{command}: {proc.stderr}"
            printed += proc.stdout + proc.stderr
        problems += [f"{commands[0]}: not printed: {line}" for line in missing_lines(shown, printed)]
    assert problems == []
    assert (cwd / "study" / "report" / "report.html").stat().st_size > 0
    assert (cwd / "study" / "rs8_calibrated.toml").is_file()
    assert any((cwd / "study" / "aero").glob("*.png"))
