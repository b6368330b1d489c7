"""A closed stdout ends as a closed pipe does: ``qsslap ... >&-`` (file descriptor 1 closed before the
start) and ``qsslap ... | head -1`` end silently, 141 or 0, never with a traceback; files the command
writes never take the place of the closed descriptor.  A stdout on a full device is one line, status 2."""

from __future__ import annotations

import errno
import subprocess
import sys

import pytest

from qsslap.cli import main
from qsslap.cli.errors import EXIT_PIPE
from tests.helpers import ROOT

RS8 = str(ROOT / "vehicles" / "rs8.toml")
ENDURANCE = str(ROOT / "tracks" / "endurance.csv")
SKIDPAD = str(ROOT / "tracks" / "skidpad.csv")


def test_a_stdout_closed_from_the_start_ends_with_141_in_process(capsys, monkeypatch):
    """With descriptor 1 closed Python sets sys.stdout to None: the first print was an AttributeError
    (``'NoneType' object has no attribute 'flush'``), status 1."""
    monkeypatch.setattr(sys, "stdout", None)
    assert main(["track", "show", ENDURANCE]) == EXIT_PIPE
    assert capsys.readouterr().err == ""


def test_a_closed_stdout_with_an_input_error_still_says_it_on_stderr(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdout", None)
    assert main(["track", "show", str(ROOT / "tracks" / "missing.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("qsslap: error: ") and "missing.csv" in err and err.count("\n") == 1


def _shell(command, tmp_path):
    return subprocess.run(["bash", "-c", command], capture_output=True, text=True, cwd=ROOT, timeout=600,
                          env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "PYTHON": sys.executable,
                               "QSSLAP_JIT": "0"})  # a cache of its own: plain Python, no compile


@pytest.mark.integration
def test_run_with_stdout_closed_is_silent_141(tmp_path):
    proc = _shell(f'"$PYTHON" -m qsslap.cli run {RS8} {ENDURANCE} >&-', tmp_path)
    assert proc.returncode == EXIT_PIPE, proc.stderr
    assert proc.stderr == ""


@pytest.mark.integration
def test_run_into_head_is_silent(tmp_path):
    """``| head -1``: the table is written at once, so the command usually finishes before head goes
    (0); when head goes first it is 141.  Either way: the first line, nothing on stderr."""
    proc = _shell(f'set -o pipefail; "$PYTHON" -m qsslap.cli run {RS8} {ENDURANCE} | head -1; '
                  'echo "status $?" >&2', tmp_path)
    status = int(proc.stderr.strip().rsplit("status ", 1)[1])
    assert status in (0, EXIT_PIPE)
    assert proc.stderr.strip() == f"status {status}"
    assert proc.stdout.startswith("RS8 on FSAE endurance lap") and proc.stdout.count("\n") == 1


@pytest.mark.integration
def test_files_written_with_stdout_closed_do_not_take_its_descriptor(tmp_path):
    """A file opened while descriptor 1 is closed would get number 1, and whatever writes to "stdout"
    at the C level (a native library, a child process) would write into it."""
    probe = tmp_path / "probe.txt"
    code = ("from qsslap.cli.errors import occupy_closed_descriptors as o; o(); import sys; "
            f"f = open({str(probe)!r}, 'w'); sys.stderr.write(str(f.fileno()))")
    proc = _shell(f'"$PYTHON" -c "{code}" >&- <&-', tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stderr) > 2
    channels = tmp_path / "channels.csv"
    proc = _shell(f'"$PYTHON" -m qsslap.cli run {RS8} {ENDURANCE} --channels {channels} >&-', tmp_path)
    assert proc.returncode == EXIT_PIPE and proc.stderr == ""
    assert channels.read_text().startswith("s_m,")


@pytest.mark.integration
@pytest.mark.parametrize("argv", [["track", "show", SKIDPAD], ["event", "all", RS8, "--details"]],
                         ids=["track show", "event all --details"])
def test_a_reader_gone_before_the_first_line_ends_the_command_silently_with_141(argv):
    """``qsslap ... | head -1`` where the reader goes away before any line: no message, no traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "qsslap.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=ROOT)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=600) == EXIT_PIPE, err
    assert err == ""


class FullStdout:
    """stdout on a full device: a flush of pending text fails with ENOSPC (then it is discarded,
    as after the error path points stdout at /dev/null)."""

    pending = ""

    def write(self, text):
        self.pending += text

    def flush(self):
        if self.pending:
            self.pending = ""
            raise OSError(errno.ENOSPC, "No space left on device")


def test_a_stdout_on_a_full_device_is_one_line_with_status_2(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdout", FullStdout())
    assert main(["track", "show", SKIDPAD]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith("qsslap: error: "), err
    assert "<stdout>: cannot write (No space left on device)" in err
