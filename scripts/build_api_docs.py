"""Build the API reference (HTML, pdoc) from the public docstrings, and check them first.

    python scripts/build_api_docs.py [-o docs/api]

The reference covers what users call: the package face ``qsslap`` (``qsslap.__all__``) and the
modules of :data:`MODULES`, each limited to the names listed there (or to its ``__all__``).  The pages
go into the output folder (default ``docs/api/``, git-ignored; a previous reference there is
replaced) through the library's one writer; open ``index.html``.

The build fails (exit 1, every problem listed, nothing written) where

* pdoc warns (an annotation it cannot resolve, a member of ``__all__`` that does not exist, ...):
  every warning is an error;
* a docstring holds an rst table (pdoc renders it as a run-on paragraph: write a list);
* a reference in a docstring does not resolve: an rst role (``:func:`x```, ``:class:`~a.B```, ...)
  or a dotted ``qsslap...`` / ``qsslap_vehicle...`` name in a code span that names nothing;
* a documented function or method (numpydoc) lacks a docstring, has parameters and no
  ``Parameters`` section, documents a parameter it does not have or leaves one out, or returns a
  value and has no ``Returns`` (``Yields``) section; a class whose constructor takes arguments
  does not list them under ``Parameters`` or ``Attributes``; a documented constant or property
  has no docstring (a ``#:`` comment for a constant).
"""

from __future__ import annotations

import argparse
import ast
import builtins
import dataclasses
import functools
import importlib
import inspect
import re
import sys
import textwrap
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUTPUT = ROOT / "docs" / "api"

#: the modules of the reference and what each shows: the names users call (None: the module's ``__all__``)
MODULES = {
    "qsslap": None,
    "qsslap.sweeps": None,
    "qsslap.sweeps.sensitivity": ["DEFAULT_KEYS", "DEFAULT_STEP", "Sensitivity", "Study", "default_keys",
                                  "format_study", "map_grid", "plot_lines", "plot_map", "sensitivities",
                                  "study_targets", "to_records", "write_map", "write_maps"],
    "qsslap.sweeps.plots": ["TIME_COLUMNS", "after_sweep", "best_setup", "format_best", "plot_sweep", "report_best",
                            "sweep_baseline", "sweep_figures", "sweep_layout"],
    "qsslap.analysis.compare": ["compare", "default_events", "event_section", "format_tables", "table_rows",
                                "vehicle_section"],
    "qsslap.analysis.points": ["CONE_S", "MAX_POINTS", "RULES", "Competition", "acceleration_score", "autocross_score",
                               "efficiency_factor", "efficiency_score", "endurance_time_score", "fsg_efficiency_factor",
                               "fsg_efficiency_score", "laps_score", "load_competition", "score_car",
                               "field_competition", "score_field", "score_vehicles", "skidpad_score"],
    "qsslap.analysis.correlate": ["FACTORS", "SMOOTH_M", "TRACK_DS_M", "CorrelationResult", "correlate", "log_track",
                                  "parse_fit", "plot_correlation", "read_log"],
    "qsslap.present.plots": ["FORMATS", "plot_ay_vs_radius", "plot_delta_time", "plot_engine", "plot_gg",
                             "plot_lateral", "plot_speed", "plot_traces", "plot_track_map", "plot_track_map_delta",
                             "plot_track_maps", "plot_tractive_force", "write_plots", "write_vehicle_plots"],
    "qsslap.present.track_plots": ["figure_curvature", "figure_track_map", "write_track_plots"],
    "qsslap.present.report": ["build_report", "report_files"],
    "qsslap.io.importers": ["IMPORTERS", "KINDS", "OPTIONS", "detect_kind", "detect_skidpad", "import_track",
                            "skidpad_track", "track_from_cones", "track_from_latlon", "track_from_log",
                            "track_from_xy"],
    "qsslap.io.vehicle_files": ["convert", "set_values", "update_vehicle_file", "vehicle_document", "write_document"],
    "qsslap.fmu.build": ["BuildError", "build", "build3", "default_fmu_path", "interface_table", "validate_fmu"],
    "qsslap.cosim": None,
}

ROLE = re.compile(r":(?:py:)?(?:mod|func|data|const|class|meth|attr|exc|obj):`([^`]+)`")
CODE = re.compile(r"``([^`]+)``|`([^`]+)`")
DOTTED = re.compile(r"^~?((?:qsslap|qsslap_vehicle|qsslap_driver)(?:\.[A-Za-z_]\w*)+)(?:\(\))?$")
SECTION = re.compile(r"^([A-Z][A-Za-z ]+)\n-{3,}\n", re.MULTILINE)
PARAM_SECTIONS = ("Parameters", "Other Parameters")
RETURN_SECTIONS = ("Returns", "Yields")


# ----------------------------------------------------------------------------- numpydoc sections

def sections(docstring: str) -> dict[str, str]:
    """The numpydoc sections of ``docstring``: heading -> its text (up to the next heading)."""
    parts = SECTION.split(docstring)
    return {head: body for head, body in zip(parts[1::2], parts[2::2])}


def entry_names(body: str) -> list[str]:
    """The names a Parameters-like section documents: its unindented lines up to a colon, split at commas."""
    names = []
    for line in body.splitlines():
        if not line.strip() or line[0].isspace():
            continue
        head = line.split(" : ", 1)[0].strip().rstrip(":")
        names += [n.strip() for n in head.split(",") if n.strip()]
    return names


def signature_names(sig: inspect.Signature) -> list[str]:
    """The parameters a caller passes, as numpydoc names them (``*args``, ``**kwargs``); no self/cls."""
    names = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls") or p.name.startswith("_"):
            continue
        prefix = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}.get(p.kind, "")
        names.append(prefix + p.name)
    return names


def returns_value(func) -> bool:
    """True where ``func``'s own body returns a value or yields (nested functions not counted)."""
    func = inspect.unwrap(func)
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError, SyntaxError):
        return False
    top = tree.body[0]

    def walk(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
                continue
            if isinstance(child, ast.Return) and child.value is not None and not (
                    isinstance(child.value, ast.Constant) and child.value.value is None):
                return True
            if isinstance(child, (ast.Yield, ast.YieldFrom)):
                return True
            if walk(child):
                return True
        return False

    return walk(top)


# ----------------------------------------------------------------------------- references

def _attr(obj, name):
    """``obj.name``, also a dataclass field without default, a NamedTuple field or an attribute set
    in a method (``self.name = ...``); raises AttributeError for none of these."""
    if hasattr(obj, name):
        return getattr(obj, name)
    if inspect.isclass(obj):
        for klass in obj.__mro__:
            if name in getattr(klass, "__annotations__", {}) or name in getattr(klass, "__dataclass_fields__", {}):
                return None
            try:
                source = inspect.getsource(klass)
            except (OSError, TypeError):
                continue
            if re.search(rf"\bself\.{re.escape(name)}\s*=", source):
                return None
    raise AttributeError(name)


def _lookup(dotted: str):
    """The object an absolute dotted name names (a module, then attributes), or raise LookupError."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for name in parts[i:]:
                obj = _attr(obj, name)
        except AttributeError:
            raise LookupError(dotted) from None
        return obj
    raise LookupError(dotted)


def resolves(target: str, module, context=None) -> bool:
    """Whether a reference ``target`` (as written in a role) names something, seen from ``module``
    (and the class ``context`` it is written in)."""
    name = target.strip().lstrip("~").removesuffix("()")
    if not name or " " in name:
        return False
    if name.startswith("."):
        base = module.__name__ if hasattr(module, "__path__") else module.__name__.rpartition(".")[0]
        candidates = [module.__name__ + name, base + name]
        parent = base
        while name.startswith("..") and "." in parent:  # ..x: one package up per extra dot
            parent = parent.rpartition(".")[0]
            name = name[1:]
            candidates.append(parent + name)
        for c in candidates:
            try:
                _lookup(c)
                return True
            except LookupError:
                pass
        return False
    head, *rest = name.split(".")
    scopes = ([context] if context is not None else []) + [module]
    for scope in scopes:
        try:
            obj = _attr(scope, head)
            for part in rest:
                obj = _attr(obj, part)
            return True
        except AttributeError:
            pass
    if not rest and hasattr(builtins, head):
        return True
    try:
        _lookup(name)
        return True
    except LookupError:
        return False


RST_TABLE = re.compile(r"^ *=+(?: +=+)+ *$", re.MULTILINE)


ROLE_TILDE = re.compile(r":(?:py:)?(?:mod|func|data|const|class|meth|attr|exc|obj):`~[^`]*`")


def format_problems(docstring: str) -> list[str]:
    """What pdoc cannot render: an rst table (``====  ====`` rows) comes out as one run-on paragraph, and a
    role's ``~`` (Sphinx: show the last name only) is shown as it is."""
    problems = ["an rst table, which pdoc renders as plain text (write a list)"] if RST_TABLE.search(docstring) else []
    problems += [f"{m.group(0)}: pdoc shows the ~ (name the target without it)" for m in ROLE_TILDE.finditer(docstring)]
    return problems


def reference_problems(docstring: str, module, context=None) -> list[str]:
    """The references of ``docstring`` that name nothing: rst roles and dotted qsslap names in code spans."""
    problems = []
    for m in ROLE.finditer(docstring):
        if not resolves(m.group(1), module, context):
            problems.append(f"broken reference {m.group(0)}")
    text = ROLE.sub("", docstring)
    for m in CODE.finditer(text):
        code = (m.group(1) or m.group(2)).strip()
        d = DOTTED.match(code)
        if d and not resolves(d.group(1), module, context):
            problems.append(f"broken reference `{code}`")
    return problems


# ----------------------------------------------------------------------------- the checks

def function_problems(fn) -> list[str]:
    """What a documented function or method lacks (numpydoc): see the module docstring."""
    doc = fn.docstring
    if not doc.strip():
        return ["no docstring"]
    secs = sections(doc)
    problems = []
    if fn.obj.__name__ == "__init__":
        return problems
    is_property = isinstance(getattr(fn, "obj", None), property)
    try:
        sig = inspect.signature(fn.obj)
    except (TypeError, ValueError):
        sig = None
    if sig is not None and not is_property:
        wanted = signature_names(sig)
        given = [n for s in PARAM_SECTIONS if s in secs for n in entry_names(secs[s])]
        if wanted and not given:
            problems.append(f"no Parameters section (parameters: {', '.join(wanted)})")
        elif given:
            missing = [n for n in wanted if n not in given]
            extra = [n for n in given if n not in wanted]
            if missing:
                problems.append(f"parameters not documented: {', '.join(missing)}")
            if extra:
                problems.append(f"documents parameters it does not have: {', '.join(extra)}")
    if not is_property and returns_value(fn.obj) and not any(s in secs for s in RETURN_SECTIONS):
        problems.append("returns a value but has no Returns section")
    return problems


def class_problems(cls) -> list[str]:
    """What a documented class lacks: a docstring, and its constructor's arguments under Parameters or Attributes."""
    doc = cls.docstring
    if not doc.strip():
        return ["no docstring"]
    obj = cls.obj
    secs = sections(doc)
    try:
        if dataclasses.is_dataclass(obj) or issubclass(obj, tuple):
            sig = inspect.signature(obj)
        else:
            sig = inspect.signature(obj.__init__) if "__init__" in vars(obj) or any(
                "__init__" in vars(k) for k in obj.__mro__[1:-1] if k.__module__.startswith("qsslap")) else None
    except (TypeError, ValueError):
        sig = None
    if sig is None:
        return []
    wanted = signature_names(sig)
    given = [n for s in PARAM_SECTIONS + ("Attributes",) if s in secs for n in entry_names(secs[s])]
    problems = []
    missing = [n for n in wanted if n not in given]
    if missing:
        problems.append(f"constructor arguments not under Parameters or Attributes: {', '.join(missing)}")
    extra = [n for n in (entry_names(secs.get("Parameters", ""))) if n not in wanted]
    if extra:
        problems.append(f"documents parameters it does not take: {', '.join(extra)}")
    return problems


def hash_colon_docstrings(source: str, is_class: bool) -> dict[str, str]:
    """The ``#:`` comments of ``source`` (a module's, or a class's): name -> text, for the
    assignments they stand above (consecutive ``#:`` lines) or end (``x = 1  #: text``).

    pdoc reads a variable's docstring from a string below it only; the project writes ``#:``
    comments (as Sphinx reads them), so the reference reads both.
    """
    import io
    import tokenize

    import pdoc.doc_ast

    text = pdoc.doc_ast._dedent(source) if is_class else source
    try:
        tree = ast.parse(text)
        comments = {}
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.COMMENT and tok.string.startswith("#:"):
                comments[tok.start[0]] = (tok.start[1], tok.string[2:].strip())
    except (SyntaxError, tokenize.TokenError):
        return {}
    body = tree.body[0].body if is_class and tree.body and isinstance(tree.body[0], ast.ClassDef) else tree.body
    lines = text.splitlines()
    found = {}
    for node in body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            name = node.target.id
        else:
            continue
        above, line = [], node.lineno - 1
        while line in comments and not lines[line - 1][:comments[line][0]].strip():
            above.insert(0, comments[line][1])
            line -= 1
        if above:
            found[name] = " ".join(above)
        elif node.end_lineno in comments:
            found[name] = comments[node.end_lineno][1]
    return found


def imported_hash_colon_docstrings(module, source: str) -> dict[str, str]:
    """The ``#:`` comments of the names ``module`` imports (``from .run import ENGINES``), read in
    the modules they come from: a package's re-exported constants keep their documentation."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return {}
    package = module.__name__ if hasattr(module, "__path__") else module.__name__.rpartition(".")[0]
    found = {}
    for node in tree.body:
        if not isinstance(node, ast.ImportFrom):
            continue
        base = package
        for _ in range(max(node.level - 1, 0)):
            base = base.rpartition(".")[0]
        name = (f"{base}.{node.module}" if node.module else base) if node.level else node.module
        try:
            origin = importlib.import_module(name)
            comments = hash_colon_docstrings(inspect.getsource(origin), False)
        except (ImportError, OSError, TypeError):
            continue
        for alias in node.names:
            if alias.name in comments:
                found[alias.asname or alias.name] = comments[alias.name]
    return found


def read_hash_colon_comments() -> None:
    """Make pdoc read ``#:`` comments as variable docstrings (:func:`hash_colon_docstrings`)."""
    import pdoc.doc_ast

    walk = pdoc.doc_ast.walk_tree
    if getattr(walk, "reads_hash_colon", False):
        return

    def walk_tree(obj):
        info = walk(obj)
        source = pdoc.doc_ast.get_source(obj)
        extra = hash_colon_docstrings(source, isinstance(obj, type))
        if not isinstance(obj, type):
            extra = {**imported_hash_colon_docstrings(obj, source), **extra}
        for name, text in extra.items():
            info.var_docstrings.setdefault(name, text)
        return info

    walk_tree.reads_hash_colon = True
    pdoc.doc_ast.walk_tree = walk_tree


def check(modules) -> list[str]:
    """Every problem of the documented members of ``modules`` (pdoc Module objects), one line each."""
    import pdoc.doc

    problems = []

    def visit(d, module, context=None):
        where = d.fullname
        own = d.obj if isinstance(d, pdoc.doc.Class) else context
        found = reference_problems(d.docstring, module, own) + format_problems(d.docstring)
        if isinstance(d, pdoc.doc.Function):
            found += function_problems(d)
        elif isinstance(d, pdoc.doc.Class):
            found += class_problems(d)
            for m in d.own_members:
                if m.name.startswith("_"):
                    continue
                visit(m, module, d.obj)
        elif isinstance(d, pdoc.doc.Variable) and not d.docstring.strip():
            if context is None:
                found.append("no docstring (a #: comment above or a string below it)")
            elif isinstance(inspect.getattr_static(context, d.name, None), (property, functools.cached_property)):
                found.append("a property without a docstring")
        problems.extend(f"{where}: {p}" for p in found)

    for mod in modules:
        problems.extend(f"{mod.fullname}: {p}" for p in reference_problems(mod.docstring, mod.obj)
                        + format_problems(mod.docstring))
        for member in mod.members.values():
            if member.name.startswith("_") or isinstance(member, pdoc.doc.Module):
                continue
            visit(member, importlib.import_module(member.taken_from[0]) if member.taken_from[0] else mod.obj)
    return problems


def render(modules) -> tuple[dict[str, str], list[str]]:
    """The reference's pages (relative path -> HTML or script) and the problems (warnings included)."""
    import pdoc.doc
    import pdoc.render

    from qsslap import __version__

    read_hash_colon_comments()
    shown = {}  # module -> its own __all__ (or None), restored after the build
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for name, names in modules.items():
                mod = importlib.import_module(name)
                if names is not None:
                    shown[mod] = getattr(mod, "__all__", None)
                    mod.__all__ = list(names)  # what pdoc documents of it
            pdoc.render.configure(docformat="numpy", footer_text=f"qsslap {__version__}", show_source=True)
            docs = {name: pdoc.doc.Module.from_name(name) for name in modules}
            problems = check(docs.values())
            pages = {f"{name.replace('.', '/')}.html": pdoc.render.html_module(mod, docs) for name, mod in docs.items()}
            pages["index.html"] = pdoc.render.html_index(docs)
            pages["search.js"] = pdoc.render.search_index(docs)
        problems = [f"pdoc: {w.category.__name__}: {w.message}" for w in caught] + problems
    finally:
        for mod, names in shown.items():
            if names is None:
                del mod.__all__
            else:
                mod.__all__ = names
    return {rel: text for rel, text in pages.items() if text}, problems


def build(output: Path, modules=MODULES) -> list[str]:
    """Check the docstrings and render the reference into ``output``; returns the problems (warnings
    included), and writes nothing where there are any.

    The pages are written by the library's one writer (``qsslap.io.outputs.write_text``); a previous
    reference in ``output`` is replaced (its pages removed first), a folder that holds anything else is
    refused.
    """
    import qsslap

    for name in qsslap.__all__:  # the face imports its names on first use (PEP 562); pdoc reads the module's own
        getattr(qsslap, name)
    from qsslap.io.outputs import make_dir, write_text

    pages, problems = render(modules)
    if not problems and output.is_dir() and any(output.iterdir()) and not (output / "index.html").is_file():
        problems = [f"{output}: not empty and not an API reference (give a new or empty folder)"]
    if problems:
        return problems
    if output.is_dir():  # a previous reference: its pages go, so that a module left out leaves no page
        for old in [*output.rglob("*.html"), output / "search.js"]:
            if old.is_file():
                old.unlink()
    for rel, text in sorted(pages.items()):
        path = output / rel
        make_dir(path.parent)
        write_text(path, text, "the API reference")
    return []


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=DEFAULT_OUTPUT,
                    help="the folder of the HTML (default docs/api)")
    args = ap.parse_args(argv)
    problems = build(args.output.resolve())
    if problems:
        for p in problems:
            print(p, file=sys.stderr)
        print(f"build_api_docs: {len(problems)} problem(s); nothing written", file=sys.stderr)
        return 1
    print(f"build_api_docs: {args.output}/index.html")
    return 0


if __name__ == "__main__":
    sys.exit(main())
