"""The import graph of the library: no cycle, every import runs down the layers, the CLI imported by nothing
outside it, and no module at master/'s root but the package face.

The graph is read from the syntax tree of every module of ``master/`` (the package ``qsslap``) and of
``fmu_src/``'s packages (``qsslap_vehicle``, ``qsslap_driver``): every ``import`` and ``from ... import``
anywhere in a module counts, inside functions, classes, ``if TYPE_CHECKING:`` and ``try:`` blocks too (a
lazy import is an import), and so does ``importlib.import_module``/``__import__`` of a literal name.
``from pkg import name`` is an edge to the module ``pkg.name`` where that is a module, else to ``pkg``;
``import a.b.c`` an edge to ``a.b.c``.

The rules (:func:`problems`):

* no cycle among the modules (lazy imports included);
* :data:`LAYERS`, bottom to top: a module may import modules of its own layer and of the layers below,
  never above.  A module's layer is its package's (the longest prefix listed; a sub-package such as
  ``qsslap.io.importers`` is in its parent's layer, a package's ``__init__`` in its own);
* the package face, ``qsslap`` itself (``master/__init__.py``: the public API), may import every layer but
  ``qsslap.app`` and ``qsslap.cli``; of the other modules only the CLI's may import the face (``import
  qsslap``, ``from qsslap import name``): the library imports a name from the module it lives in;
* nothing outside ``qsslap.cli`` imports ``qsslap.cli``, and nothing below the app imports ``qsslap.app``
  (the layers say so too; these two get their own message);
* ``master/`` holds no module but ``__init__.py`` at its root, and every package of ``master/`` has a layer.

The physics (``fmu_src/``) is below everything: it imports nothing of the master.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from tests.helpers import ROOT

FACE = "qsslap"
#: package -> layer, bottom (0) to top
LAYERS = {
    "qsslap_vehicle": 0,  # the physics (fmu_src/; also in the FMU)
    "qsslap_driver": 0,  # the driver FMU's controller and profile (fmu_src/)
    "qsslap.model": 1,  # the model's data and definitions: track, limits, vehicle KPIs
    "qsslap.io": 2,  # files in and out: readers, importers, the one writer, the unpacker, the cache root
    "qsslap.solver": 3,  # the passes, the native and batched solvers, the KPI kernels, the backend contract
    "qsslap.fmu": 4,  # the FMU: its build, cache, host and the backend on it
    "qsslap.simulation": 5,  # running the model: simulate, results, events
    "qsslap.analysis": 6,  # compare, points, correlate, warnings, labels
    "qsslap.sweeps": 7,  # sweeps and sensitivities
    "qsslap.present": 8,  # figures, the report, display units
    "qsslap.cosim": 9,  # the closed-loop co-simulation
    "qsslap.app": 10,  # the local web app
    "qsslap.cli": 11,  # the command line
}
#: where each top-level package's source is: (folder, package name)
SOURCES = (("master", "qsslap"), ("fmu_src/qsslap_vehicle", "qsslap_vehicle"),
           ("fmu_src/qsslap_driver", "qsslap_driver"))


def modules(root: Path) -> dict:
    """module name -> (path, is a package) of every module of :data:`SOURCES` under ``root``."""
    out = {}
    for folder, top in SOURCES:
        base = root / folder
        for path in sorted(base.rglob("*.py")):
            parts = path.relative_to(base).with_suffix("").parts
            pkg = parts[-1] == "__init__"
            out[".".join((top, *(parts[:-1] if pkg else parts)))] = (path, pkg)
    return out


def _ours(name: str) -> bool:
    return any(name == top or name.startswith(top + ".") for _, top in SOURCES)


def _known(name: str, known) -> str | None:
    """``name`` or its longest prefix that is a module."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def imports(name: str, path: Path, is_pkg: bool, known) -> dict:
    """module imported -> line of its first import in ``name`` (at module level or anywhere inside)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = name if is_pkg else name.rpartition(".")[0]
    found: dict = {}

    def add(target, line):
        target = _known(target, known) if _ours(target) else None
        if target and target != name:
            found.setdefault(target, line)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                add(a.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            for a in node.names:
                sub = f"{base}.{a.name}"
                add(sub if sub in known else base, node.lineno)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            f = node.func
            called = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if called in ("import_module", "__import__"):
                add(node.args[0].value, node.lineno)
    return found


def graph(root: Path) -> dict:
    """module -> {module it imports: line} over every module under ``root``."""
    known = modules(root)
    return {m: imports(m, p, pkg, known) for m, (p, pkg) in known.items()}


def layer_of(module: str) -> tuple[str, int] | None:
    """(package, layer) of ``module`` (None: the face, or a package without a layer)."""
    if module == FACE:
        return None
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len, default=None)
    return (best, LAYERS[best]) if best else None


def cycles(g: dict) -> list[list[str]]:
    """The strongly connected components of more than one module, each as a cycle through it."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(_cycle_through(g, sorted(comp)))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def _cycle_through(g, comp):
    """A cycle from the first module of the component ``comp`` back to it (breadth first, inside ``comp``)."""
    start, members = comp[0], set(comp)
    paths, seen = [[start]], {start}
    while paths:
        path = paths.pop(0)
        for w in sorted(g[path[-1]]):
            if w == start:
                return [*path, start]
            if w in members and w not in seen:
                seen.add(w)
                paths.append([*path, w])
    return comp  # pragma: no cover - a component always has a cycle


def problems(root: Path) -> list[str]:
    """Every breach of the rules of this module's docstring in the tree at ``root``, one line each."""
    g = graph(root)
    known = modules(root)
    out = []
    for cyc in cycles(g):
        out.append("import cycle: " + " -> ".join(cyc))
    for a, targets in sorted(g.items()):
        where = known[a][0].relative_to(root)
        la = layer_of(a)
        for b, line in sorted(targets.items()):
            lb = layer_of(b)
            edge = f"{where}:{line}: {a} imports {b}"
            if (b == "qsslap.cli" or b.startswith("qsslap.cli.")) and not a.startswith("qsslap.cli"):
                out.append(f"{edge}: only the CLI imports the CLI")
            elif (b == "qsslap.app" or b.startswith("qsslap.app.")) and not a.startswith(("qsslap.app", "qsslap.cli")):
                out.append(f"{edge}: the library does not import the app")
            elif b == FACE:
                if not a.startswith("qsslap.cli"):
                    out.append(f"{edge}: only the CLI imports the package face (import the name from its module)")
            elif a == FACE:
                continue  # the face may import every library layer (the CLI and the app: above)
            elif la is None or lb is None:
                out.append(f"{edge}: {a if la is None else b} is in no layer (LAYERS)")
            elif lb[1] > la[1]:
                out.append(f"{edge}: runs up from {la[0]} (layer {la[1]}) to {lb[0]} (layer {lb[1]})")
    master = root / "master"
    for path in sorted(master.glob("*.py")):
        if path.name != "__init__.py":
            out.append(f"master/{path.name}: a module at master/'s root (only the package face is; put it in "
                       "the package of its layer)")
    for m, (path, _) in sorted(known.items()):
        if m != FACE and layer_of(m) is None:
            out.append(f"{path.relative_to(root)}: {m} is in no layer (add its package to LAYERS)")
    return out


def test_the_import_graph_has_no_cycle_no_upward_import_and_no_root_module():
    found = problems(ROOT)
    assert not found, "the layout's rules (tests/test_architecture.py) are broken:\n" + "\n".join(found)


def test_the_graph_sees_the_whole_library():
    g = graph(ROOT)
    assert len(g) > 90 and all(layer_of(m) for m in g if m != FACE)
    assert "qsslap.simulation.simulate" in g["qsslap"]  # the face's imports
    assert "qsslap.sweeps.spec" in g["qsslap.sweeps"] or "qsslap.sweeps.run" in g["qsslap.sweeps"]  # a package's
    assert "qsslap.fmu.backend" in g["qsslap.simulation.simulate"]  # a lazy import, inside a function
    assert "qsslap.io.cache" in g["qsslap.fmu.cache"]  # a relative one, inside a function
    assert "qsslap_vehicle.errors" in g["qsslap.simulation.simulate"]


def layout_table(readme: str) -> dict:
    """folder -> the module files README's "Layout" table names in that folder's row (rows of ``master/``)."""
    section = readme.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        m = re.match(r"`(master/[^`]*)`", cells[0]) if len(cells) == 2 else None
        if m:
            rows[m[1]] = set(re.findall(r"`([A-Za-z_0-9]+\.py)`", cells[1]))
    return rows


def test_readme_layout_names_every_module_of_master():
    """README's Layout table has a row per package folder of master/ naming each of its modules (a package's
    ``__init__.py`` only for the face), and names nothing that is not there."""
    rows = layout_table((ROOT / "README.md").read_text(encoding="utf-8"))
    master = ROOT / "master"
    tree = {}
    for path in sorted(master.rglob("*.py")):
        folder = path.parent.relative_to(ROOT).as_posix() + "/"
        if path.name != "__init__.py" or path.parent == master:
            tree.setdefault(folder, set()).add(path.name)
    assert rows == tree


def _tree(tmp_path: Path, files: dict) -> Path:
    """A tree with the library's layout: ``files`` (path -> source) under master/ and fmu_src/."""
    for rel in ("master/__init__.py", "fmu_src/qsslap_vehicle/__init__.py", "fmu_src/qsslap_driver/__init__.py",
                *(f"master/{p.split('.')[1]}/__init__.py" for p in LAYERS if p.startswith("qsslap."))):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    return tmp_path


def test_a_planted_cycle_of_lazy_imports_is_found(tmp_path):
    root = _tree(tmp_path, {"master/simulation/a.py": "def f():\n    from . import b\n",
                            "master/simulation/b.py": "from .c import x\n",
                            "master/simulation/c.py": "def g():\n    import qsslap.simulation.a\n"})
    assert problems(root) == ["import cycle: qsslap.simulation.a -> qsslap.simulation.b -> qsslap.simulation.c -> "
                              "qsslap.simulation.a"]


@pytest.mark.parametrize("source, rule", [
    ("def f():\n    from ..simulation.results import Result\n", "runs up from qsslap.solver (layer 3) to "
                                                                "qsslap.simulation (layer 5)"),
    ("from ..cli.format import number\n", "only the CLI imports the CLI"),
    ("import importlib\nM = importlib.import_module('qsslap.app.model')\n", "the library does not import the app"),
    ("def f():\n    import qsslap\n    return qsslap.simulate\n", "only the CLI imports the package face"),
    ("from .. import __version__\n", "only the CLI imports the package face"),
])
def test_a_planted_import_against_the_layers_is_found(tmp_path, source, rule):
    root = _tree(tmp_path, {"master/solver/low.py": source, "master/simulation/results.py": "",
                            "master/cli/format.py": "", "master/app/model.py": ""})
    [found] = problems(root)
    assert found.startswith("master/solver/low.py:") and rule in found, found


def test_the_physics_importing_the_master_is_found(tmp_path):
    root = _tree(tmp_path, {"fmu_src/qsslap_vehicle/vehicle.py": "from qsslap.model.track import Track\n",
                            "master/model/track.py": ""})
    [found] = problems(root)
    assert "runs up from qsslap_vehicle (layer 0) to qsslap.model (layer 1)" in found


def test_a_module_at_the_root_or_in_no_layer_is_found(tmp_path):
    root = _tree(tmp_path, {"master/helpers.py": "", "master/extra/thing.py": ""})
    found = problems(root)
    assert any(f.startswith("master/helpers.py: a module at master/'s root") for f in found), found
    assert any("qsslap.extra.thing is in no layer" in f for f in found), found


def test_what_the_rules_allow_is_not_reported(tmp_path):
    """Imports down the layers, within a layer, the face importing a library layer, the CLI importing the face."""
    root = _tree(tmp_path, {"master/__init__.py": "from .simulation.simulate import simulate\n",
                            "master/simulation/simulate.py": "from ..solver import passes\nfrom . import results\n",
                            "master/simulation/results.py": "import qsslap_vehicle\n",
                            "master/solver/passes.py": "",
                            "master/cli/run.py": "import qsslap\nfrom ..app import model\n",
                            "master/app/model.py": "from ..present import plots\n", "master/present/plots.py": ""})
    assert problems(root) == []
