"""Where numba caches qsslap's compiled functions: qsslap's own directory keyed by the source digest, under
the one cache root, or under NUMBA_CACHE_DIR where the user set one; numba.config.CACHE_DIR is never written
and other numba users in the process keep numba's own choice; a second process loads the compiled code from
the cache and writes nothing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest

from qsslap.solver import batch, native
from tests.helpers import ROOT

pytestmark = pytest.mark.skipif(not native.ENABLED, reason="QSSLAP_JIT=0: nothing is compiled")


def test_every_compiled_entry_point_caches_in_qsslaps_directory():
    """Read from numba's dispatcher (``dispatcher._cache._cache_path``, an internal of numba): seeing the files
    of every entry point means compiling them all (a minute in a fresh cache, the batched solver included), so
    this reads where numba will put them; the integration test below sees the files of one, and that a second
    process loads them."""
    user = os.environ.get("NUMBA_CACHE_DIR", "")
    base = native._cache_dir(Path(user) / "qsslap" if user else None)
    for f in (native.corner_limits, native.profile_open, native.profile_closed, native.profile_optimumlap,
              native.step_times, batch._solve):
        assert Path(f._cache._cache_path).parent == base, f


def test_numba_config_is_not_written():
    assert numba.config.CACHE_DIR == os.environ.get("NUMBA_CACHE_DIR", "")


PROBE = textwrap.dedent("""
    import json
    import numba
    import numpy as np
    from qsslap.solver import native

    @numba.njit(cache=True)
    def user_function(x):
        return x + 1.0

    dt = native.step_times(np.array([0.0, 1.0, 3.0]), np.array([1.0, 2.0, 2.0]))
    print(json.dumps([numba.config.CACHE_DIR, dt.tolist(), user_function(1.0)]))
""")


def _files(folder):
    """{file: (size, modification time [ns])} of every file under ``folder``."""
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.integration
@pytest.mark.parametrize("user_dir", [False, True], ids=["the cache root", "NUMBA_CACHE_DIR"])
def test_compiled_code_is_cached_where_it_belongs_and_loaded_by_the_next_process(tmp_path, user_dir):
    """A process compiles one of qsslap's functions and a function of its own (both ``cache=True``), with the
    cache root from XDG_CACHE_HOME, or under the user's NUMBA_CACHE_DIR: qsslap's compiled code lands in
    ``<root>/numba-<digest>/`` only, the user's function where numba puts it (beside its script, or in
    NUMBA_CACHE_DIR outside qsslap's folder); a second process gives the same results and creates or rewrites
    no file (the code is loaded, not compiled again)."""
    script = tmp_path / "probe.py"
    script.write_text(PROBE, encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "QSSLAP_CACHE_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    if user_dir:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "user")
    root = tmp_path / "user" / "qsslap" if user_dir else tmp_path / "xdg" / "qsslap"

    def run():
        proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, cwd=ROOT,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout.strip().splitlines()[-1])

    config_dir, dt, user_value = run()
    assert config_dir == (str(tmp_path / "user") if user_dir else "")
    assert dt == pytest.approx([2.0 * 1.0 / (1.0 + 2.0), 2.0 * 2.0 / (2.0 + 2.0)])  # 2 ds / (v0 + v1)
    assert user_value == 2.0
    written = _files(tmp_path)
    ours = [p for p in written if p.suffix in (".nbi", ".nbc") and "user_function" not in p.name]
    assert ours and all(p.is_relative_to(root) and p.relative_to(root).parts[0].startswith("numba-") for p in ours)
    assert any(p.name.startswith("passes.step_times-") for p in ours), ours
    users = [p for p in written if "user_function" in p.name]
    assert users and not any(p.is_relative_to(root) for p in users)
    expected = tmp_path / "user" if user_dir else tmp_path / "__pycache__"
    assert all(p.is_relative_to(expected) for p in users), users
    assert run() == [config_dir, dt, user_value]
    assert _files(tmp_path) == written
