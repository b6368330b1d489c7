"""docs/validation.md is what scripts/make_validation.py computes now; vehicle-only figures within 1 %."""

from __future__ import annotations

import importlib.util

import pytest

from tests.helpers import ROOT


@pytest.fixture(scope="module")
def mv():
    spec = importlib.util.spec_from_file_location("make_validation", ROOT / "scripts" / "make_validation.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def data(mv):
    return mv.compute()


def test_vehicle_only_figures_within_one_percent(mv, data):
    rows = [r for r in mv.rows(data) if r[3] == "vehicle"]
    assert len(rows) >= 16
    bad = [(r[0], r[1], r[5], r[8]) for r in rows if r[8] is None or abs(r[8]) > 1.0]
    assert not bad


def test_document_matches_the_code(mv, data):
    if not mv.MICHIGAN.exists():
        pytest.skip("../shared is absent: docs/validation.md was generated with it")
    doc = (ROOT / "docs" / "validation.md").read_text(encoding="utf-8")
    assert doc == mv.render(data), "docs/validation.md is stale: run python scripts/make_validation.py"
