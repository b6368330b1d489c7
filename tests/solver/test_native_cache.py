"""Where numba caches qsslap's compiled functions: qsslap's own directory keyed by the source
digest, under NUMBA_CACHE_DIR where the user set one; numba.config.CACHE_DIR is never written and
other numba users in the process keep numba's own choice.

(The cache paths are read from numba's dispatcher, ``dispatcher._cache._cache_path``.)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from qsslap.solver import batch, native

pytestmark = pytest.mark.skipif(not native.ENABLED, reason="QSSLAP_JIT=0: nothing is compiled")


def _expected_base():
    user = os.environ.get("NUMBA_CACHE_DIR", "")
    return native._cache_dir(Path(user) / "qsslap" if user else None)


def test_qsslap_functions_cache_in_qsslap_directory():
    base = _expected_base()
    for f in (native.corner_limits, native.profile_open, native.profile_closed, native.profile_optimumlap,
              native.step_times, batch._solve):
        assert Path(f._cache._cache_path).parent == base, f


def test_numba_config_is_not_written_and_other_users_keep_numba_choice():
    assert numba.config.CACHE_DIR == os.environ.get("NUMBA_CACHE_DIR", "")

    def other(x):
        return x + 1.0

    other = numba.njit(cache=True)(other)
    assert not Path(other._cache._cache_path).is_relative_to(_expected_base().parent)


SCRIPT = """
import json, numba
from qsslap.solver import native
print(json.dumps([numba.config.CACHE_DIR, native.corner_limits._cache._cache_path]))
"""


@pytest.mark.integration
@pytest.mark.parametrize("user_dir", [False, True])
def test_numba_cache_dir_of_the_user_is_respected(tmp_path, user_dir):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    if user_dir:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "user")
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    config_dir, path = json.loads(proc.stdout.strip().splitlines()[-1])
    parent = tmp_path / "user" / "qsslap" if user_dir else tmp_path / "xdg" / "qsslap"
    assert config_dir == (str(tmp_path / "user") if user_dir else "")
    assert Path(path).parent.parent == parent
    assert Path(path).parent.name.startswith("numba-")
