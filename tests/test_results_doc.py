"""docs/results.md is what scripts/make_results_doc.py writes from the registry of quantities now."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

from tests.helpers import ROOT


def _generator():
    spec = importlib.util.spec_from_file_location("make_results_doc", ROOT / "scripts" / "make_results_doc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_results_doc_is_the_registrys():
    doc = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert doc == _generator().render(), "docs/results.md is stale: run python scripts/make_results_doc.py"


def test_the_results_doc_lists_every_quantity():
    from qsslap.model.quantities import QUANTITIES

    doc = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert all(f"| `{q.name}` |" in doc for q in QUANTITIES)


def test_the_check_flag_fails_on_a_stale_doc(tmp_path):
    """``--check`` (as CI runs it) exits 1 when the document differs from the registry's, 0 when it is current."""
    mod = _generator()
    stale = tmp_path / "results.md"
    stale.write_text("# stale\n", encoding="utf-8")
    mod.OUT = stale
    assert _check(mod) == 1
    stale.write_text(mod.render(), encoding="utf-8")
    assert _check(mod) == 0


def _check(mod):
    argv = sys.argv
    sys.argv = ["make_results_doc.py", "--check"]
    try:
        return mod.main()
    finally:
        sys.argv = argv


def test_the_script_runs_as_ci_runs_it():
    proc = subprocess.run([sys.executable, "scripts/make_results_doc.py", "--check"], cwd=ROOT, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
