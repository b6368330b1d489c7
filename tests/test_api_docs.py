"""The API reference (scripts/build_api_docs.py, pdoc) is built from the public docstrings, and refuses
docstrings that do not hold: a broken reference, a parameter left out or invented, a value returned with
no Returns section, what pdoc cannot render (an rst table, a role's ~), anything pdoc warns about."""

from __future__ import annotations

import importlib.util
import inspect
import re
import subprocess
import sys
import textwrap

import pytest

from tests.conftest import require
from tests.helpers import ROOT

SCRIPT = ROOT / "scripts" / "build_api_docs.py"


def _need_pdoc():
    require(importlib.util.find_spec("pdoc") is not None, "pdoc is not installed (pip install -e '.[docs]')")


def _script():
    spec = importlib.util.spec_from_file_location("build_api_docs", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _probe(tmp_path, monkeypatch, name, source):
    """A module ``name`` importable from ``tmp_path`` with ``source``; forgotten after the test."""
    _need_pdoc()
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(source), encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)
    return name


def _build(tmp_path, name):
    out = tmp_path / "api"
    return _script().build(out, {name: None}), out


def _parameters(section: str) -> list[str]:
    """The names a section's Parameters list documents (pdoc renders them as ``<li><strong>NAME</strong>``)."""
    start = section.index(">Parameters</h6>")
    end = section.find("<h6", start)
    return re.findall(r"<li><strong>([^<]+)</strong>", section[start:end if end > 0 else len(section)])


def _section(html: str, name: str) -> str:
    """The HTML of one member's section of a pdoc page (up to the next member's)."""
    start = html.index(f'<section id="{name}">')
    end = html.find("<section", start + 1)
    return html[start:end if end > 0 else len(html)]


@pytest.mark.integration
def test_reference_builds_with_warnings_as_errors_and_documents_every_keyword_of_sweep(tmp_path):
    _need_pdoc()
    out = tmp_path / "api"
    proc = subprocess.run([sys.executable, "-W", "error", str(SCRIPT), "-o", str(out)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for page in ("index.html", "qsslap.html", "qsslap/sweeps.html", "qsslap/sweeps/sensitivity.html",
                 "qsslap/analysis/points.html", "qsslap/present/plots.html", "qsslap/cosim.html",
                 "qsslap/fmu/build.html", "qsslap/io/importers.html"):
        assert (out / page).is_file(), page
    import qsslap

    keywords = list(inspect.signature(qsslap.sweep).parameters)
    assert len(keywords) == 24
    page = (out / "qsslap" / "sweeps.html").read_text(encoding="utf-8")
    assert _parameters(_section(page, "sweep")) == keywords
    face = (out / "qsslap.html").read_text(encoding="utf-8")
    for name in qsslap.__all__:
        if name != "__version__":
            assert f'<section id="{name}">' in face, name


def test_a_reference_that_names_nothing_fails_the_build(tmp_path, monkeypatch):
    name = _probe(tmp_path, monkeypatch, "apidoc_probe_refs", '''
        """A probe: the reference of :func:`qsslap.simulate` holds."""


        def lap():
            """See :func:`qsslap.no_such_function` and `qsslap.sweeps.no_such_name`."""
    ''')
    problems, out = _build(tmp_path, name)
    assert any(":func:`qsslap.no_such_function`" in p for p in problems), problems
    assert any("qsslap.sweeps.no_such_name" in p for p in problems), problems
    assert not any("qsslap.simulate" in p for p in problems), problems
    assert not out.exists()


def test_parameters_left_out_or_invented_and_returns_missing_fail_the_build(tmp_path, monkeypatch):
    name = _probe(tmp_path, monkeypatch, "apidoc_probe_params", '''
        """A probe."""


        def lap_time(track, ds, *, start_speed_mps=None):
            """A lap time.

            Parameters
            ----------
            track : Track
                The track.
            ds_m : float
                Not a parameter of this function.
            start_speed_mps : float, optional
                Speed [m/s].
            """
            return 1.0


        def speed(v_mps):
            """Nothing about ``v_mps`` (:func:`~qsslap.simulate` shows its ~).

            =====  ======
            kind   meaning
            =====  ======
            """


        class Result:
            """A result without its constructor's arguments."""

            def __init__(self, lap_time_s):
                self.lap_time_s = lap_time_s
    ''')
    problems, out = _build(tmp_path, name)
    text = "\n".join(problems)
    assert f"{name}.lap_time: parameters not documented: ds" in text
    assert f"{name}.lap_time: documents parameters it does not have: ds_m" in text
    assert f"{name}.lap_time: returns a value but has no Returns section" in text
    assert f"{name}.speed: no Parameters section (parameters: v_mps)" in text
    assert f"{name}.speed: an rst table, which pdoc renders as plain text (write a list)" in text
    assert f"{name}.speed: :func:`~qsslap.simulate`: pdoc shows the ~" in text
    assert f"{name}.Result: constructor arguments not under Parameters or Attributes: lap_time_s" in text
    assert not out.exists()


def test_what_pdoc_warns_about_fails_the_build(tmp_path, monkeypatch):
    name = _probe(tmp_path, monkeypatch, "apidoc_probe_warns", '''
        """A probe whose __all__ names what it does not have."""

        __all__ = ["no_such_member"]
    ''')
    problems, out = _build(tmp_path, name)
    assert any(p.startswith("pdoc: UserWarning") and "no_such_member" in p for p in problems), problems
    assert not out.exists()


def test_a_documented_module_builds_and_hash_colon_comments_document_its_constants(tmp_path, monkeypatch):
    name = _probe(tmp_path, monkeypatch, "apidoc_probe_good", '''
        """A probe that holds: see :func:`top_speed_mps`."""

        #: the gravity of the model [m/s^2]
        G_MPS2 = 9.81
        LIMIT_M = 10.0  #: the longest step [m]


        def top_speed_mps(power_W, *, drag_N=1.0):
            """The top speed.

            Parameters
            ----------
            power_W : float
                Power [W].
            drag_N : float, default 1.0
                Drag [N].

            Returns
            -------
            float
                The speed [m/s].
            """
            return power_W / drag_N
    ''')
    problems, out = _build(tmp_path, name)
    assert problems == []
    page = (out / f"{name}.html").read_text(encoding="utf-8")
    assert "the gravity of the model [m/s^2]" in page
    assert "the longest step [m]" in page
    assert _parameters(_section(page, "top_speed_mps")) == ["power_W", "drag_N"]


def test_a_folder_that_holds_anything_but_a_reference_is_refused_and_kept(tmp_path, monkeypatch):
    name = _probe(tmp_path, monkeypatch, "apidoc_probe_folder", '''
        """A probe that holds."""
    ''')
    out = tmp_path / "api"
    out.mkdir()
    (out / "notes.html").write_text("mine", encoding="utf-8")
    problems = _script().build(out, {name: None})
    assert problems == [f"{out}: not empty and not an API reference (give a new or empty folder)"]
    assert [p.name for p in out.iterdir()] == ["notes.html"]
    (out / "notes.html").unlink()
    assert _script().build(out, {name: None}) == []
    (out / f"{name}.html").write_text("an old page", encoding="utf-8")
    (out / "gone.html").write_text("a page of a module left out", encoding="utf-8")
    assert _script().build(out, {name: None}) == []
    assert sorted(p.name for p in out.iterdir()) == ["apidoc_probe_folder.html", "index.html", "search.js"]
    assert "an old page" not in (out / f"{name}.html").read_text(encoding="utf-8")
