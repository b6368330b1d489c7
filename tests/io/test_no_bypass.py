"""Every file the library writes goes through the one writer (:mod:`qsslap.io.outputs`).

A scan of the source (its syntax tree, not the text) finds each call that writes a file any other way and
fails naming the file, the line and the call: ``open``/``os.fdopen``/``Path.open``/``ZipFile``/``tarfile.open``
in a writing mode, ``os.open`` with a writing flag, ``write_text``, ``write_bytes``, ``savefig``, ``touch``,
``symlink_to``, ``extract``/``extractall``, ``ElementTree.write``, ``to_csv``/``to_parquet``/``to_json``/...
and ``json.dump``/``pickle.dump``/``np.save`` to anything but the open file the writer hands its callback,
``os.replace``/``os.rename``/``os.link``/``os.symlink``/``os.truncate``, ``shutil.copy*``/``move``,
``tempfile.mkstemp``/``NamedTemporaryFile``, and ``.replace(x)``/``.rename(x)`` of something named like a path.
(A ``to_csv(..., overwrite=...)`` is qsslap's own :meth:`~qsslap.simulation.results.Result.to_csv`, on the writer.)

What may bypass it is :data:`ALLOWED`: a short list naming each file (or folder) and why.
"""

from __future__ import annotations

import ast
import re

import pytest

from tests.helpers import ROOT

#: the source scanned: the library (master/ is ``qsslap``), the physics (``fmu_src``), the tools
SCANNED = ("master", "fmu_src", "scripts", "benchmarks", "build_fmu.py")

#: a build stages its files in its own tempfile.TemporaryDirectory, then writes the archive by atomic_write
STAGING = "stages the files of an archive inside the build's own temporary folder (tempfile.TemporaryDirectory)"
STAGING_KINDS = {"shutil.copytree", "shutil.copyfile", "shutil.copy2", "write_text", "write_bytes", "ElementTree.write"}

#: path (a file, or a folder ending in "/") -> (why it may write by itself, the kinds it may use; None: any)
ALLOWED = {
    "master/io/outputs.py": ("the one writer itself", None),
    "master/io/archive.py": ("the one unpacker: writes archive entries only into the fresh mkdtemp it made, each "
                          "created with O_EXCL, and renames that folder into place when complete",
                          {"os.open", "open", "os.rename"}),
    "master/fmu/build.py": (STAGING, STAGING_KINDS),
    "master/cosim/build.py": (STAGING, STAGING_KINDS),
    "master/cosim/ssp.py": (STAGING, STAGING_KINDS),
    "master/fmu/description.py": ("builds a zip in memory (io.BytesIO) holding the checked modelDescription, "
                                  "for fmpy to read: no file is written", {"open"}),
    "master/cli/errors.py": ("puts a closed stdout or stderr on os.devnull (dup2, open): no file is written",
                             {"os.open", "open"}),
}

#: the names of the writer's calls a callback is handed to: its argument is the open temporary file
WRITER_CALLS = {"atomic_write"}

#: method -> index of the positional argument that is where it writes (a path or a file)
TARGETED = {"to_csv": 0, "to_parquet": 0, "to_json": 0, "to_excel": 0, "to_feather": 0, "to_hdf": 0,
            "to_pickle": 0, "to_html": 0, "to_latex": 0, "to_markdown": 0, "to_stata": 0,
            "to_orc": 0, "tofile": 0, "dump": 1, "save": 0, "savez": 0, "savez_compressed": 0, "savetxt": 0}
TARGET_KEYWORDS = {"path", "path_or_buf", "buf", "excel_writer", "fname", "file", "fp", "stream"}
#: methods that write a file whatever their arguments
ALWAYS = {"write_text", "write_bytes", "savefig", "touch", "symlink_to", "hardlink_to", "extract", "extractall"}
#: dotted functions that write a file whatever their arguments
FUNCTIONS = {"os.replace", "os.rename", "os.renames", "os.link", "os.symlink", "os.truncate", "os.mkfifo",
             "os.mknod", "shutil.copy", "shutil.copy2", "shutil.copyfile", "shutil.copytree", "shutil.move",
             "shutil.make_archive", "shutil.unpack_archive", "tempfile.mkstemp", "tempfile.NamedTemporaryFile",
             "urllib.request.urlretrieve"}
#: dotted functions that write where given a writing mode (index of the mode argument)
OPENERS = {"open": 1, "io.open": 1, "os.fdopen": 1, "codecs.open": 1, "gzip.open": 1, "bz2.open": 1,
           "lzma.open": 1, "tarfile.open": 1, "zipfile.ZipFile": 1}
#: the flags of an ``os.open`` that only reads (any other name, or a flag given as a variable, is a write)
READ_FLAGS = {"O_RDONLY", "O_CLOEXEC", "O_NOFOLLOW", "O_DIRECTORY", "O_NONBLOCK", "O_NOCTTY", "O_BINARY",
              "getattr"}
MODE = re.compile(r"^[rbtU]*[wax+][rwaxbtU+]*(:\w*)?$")
PATHLIKE = re.compile(r"(?i)tmp|temp|path|partial|dest|target|output|\bout\b|_out\b|file|fmu")


def _dotted(node, aliases):
    """``os.replace`` for ``os.replace`` (and for ``replace`` after ``from os import replace``), else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(aliases.get(node.id, node.id))
    return ".".join(reversed(parts))


def _aliases(tree):
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                names[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):  # relative ones too: "from ..outputs import x" -> outputs.x
            for a in node.names:
                module = node.module.split(".")[-1] if node.level and node.module else node.module
                names[a.asname or a.name] = f"{module}.{a.name}" if module else a.name
    return names


def _mode(call, index):
    """The mode of an opening call: a literal, "?" where it is not one, None where none is given."""
    arg = call.args[index] if len(call.args) > index else next(
        (k.value for k in call.keywords if k.arg == "mode"), None)
    if arg is None:
        return None
    return arg.value if isinstance(arg, ast.Constant) and isinstance(arg.value, str) else "?"


class _Scan(ast.NodeVisitor):
    def __init__(self, tree):
        self.aliases = _aliases(tree)
        self.found = []  # (line, kind, source)
        self.stack = []  # enclosing functions and lambdas
        self.handed = set()  # ids of lambdas, names of defs, passed to the writer
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and self._name(node.func) in WRITER_CALLS:
                for a in [*node.args, *(k.value for k in node.keywords)]:
                    self.handed.add(id(a) if isinstance(a, ast.Lambda) else getattr(a, "id", None))

    @staticmethod
    def _name(func):
        return func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)

    def _flag(self, node, kind):
        self.found.append((node.lineno, kind, ast.unparse(node)[:100]))

    def _from_writer(self, target) -> bool:
        """Whether ``target`` is the open file the writer hands the enclosing callback."""
        if not (isinstance(target, ast.Name) and self.stack):
            return False
        fn = self.stack[-1]
        params = {a.arg for a in [*fn.args.posonlyargs, *fn.args.args, *fn.args.kwonlyargs]}
        handed = id(fn) in self.handed if isinstance(fn, ast.Lambda) else fn.name in self.handed
        return target.id in params and handed

    def visit_FunctionDef(self, node):
        self.stack.append(node)
        self.generic_visit(node)
        self.stack.pop()

    visit_AsyncFunctionDef = visit_Lambda = visit_FunctionDef

    def visit_Call(self, node):
        self.generic_visit(node)
        dotted = _dotted(node.func, self.aliases)
        method = node.func.attr if isinstance(node.func, ast.Attribute) else None
        if dotted in FUNCTIONS:
            return self._flag(node, dotted)
        if dotted in OPENERS:
            mode = _mode(node, OPENERS[dotted])
            if mode is not None and (mode == "?" or MODE.match(mode)) \
                    and not (node.args and self._from_writer(node.args[0])):  # e.g. a zip on the writer's file
                self._flag(node, "open")
            return None
        if dotted == "os.open":
            flags = {n.attr if isinstance(n, ast.Attribute) else n.id
                     for a in node.args[1:2] for n in ast.walk(a) if isinstance(n, (ast.Attribute, ast.Name))}
            flags -= {k for k, v in self.aliases.items() if v == "os"} | {"os"}
            if flags - READ_FLAGS or len(node.args) < 2:
                self._flag(node, "os.open")
            return None
        if method is None or (dotted or "").split(".")[-2:-1] == ["outputs"]:  # the writer's own functions
            return None
        if method in ALWAYS:
            return self._flag(node, method)
        if method == "write" and isinstance(node.func.value, ast.Call) \
                and self._name(node.func.value.func) == "ElementTree":
            return self._flag(node, "ElementTree.write")
        if method == "open":  # Path.open(mode), ZipFile.open(name, mode)
            modes = [a.value for a in node.args[:2] if isinstance(a, ast.Constant) and isinstance(a.value, str)]
            modes += [k.value.value for k in node.keywords if k.arg == "mode" and isinstance(k.value, ast.Constant)]
            if any(MODE.match(m) for m in modes):
                self._flag(node, "open")
            return None
        if method in TARGETED:
            if any(k.arg == "overwrite" for k in node.keywords):  # qsslap's own writer (Result.to_csv)
                return None
            i = TARGETED[method]
            target = node.args[i] if len(node.args) > i else next(
                (k.value for k in node.keywords if k.arg in TARGET_KEYWORDS), None)
            if target is not None and not self._from_writer(target):
                self._flag(node, method)
            return None
        if method in ("replace", "rename") and len(node.args) == 1 and not node.keywords:
            arg, receiver = node.args[0], node.func.value
            pathlike = isinstance(arg, ast.BinOp) and isinstance(arg.op, ast.Div)
            pathlike |= isinstance(arg, ast.Call) and self._name(arg.func) in ("with_name", "with_suffix", "Path",
                                                                                "joinpath")
            pathlike |= not isinstance(arg, (ast.Dict, ast.Call)) and bool(
                PATHLIKE.search(ast.unparse(arg)) or PATHLIKE.search(ast.unparse(receiver)))
            if pathlike:
                self._flag(node, f"Path.{method}")
        return None


def scan_source(text: str) -> list[tuple[int, str, str]]:
    """The writes of the Python source ``text`` that bypass the writer: ``[(line, kind, call)]``."""
    s = _Scan(tree := ast.parse(text))
    s.visit(tree)
    return s.found


def _files():
    for name in SCANNED:
        p = ROOT / name
        yield from sorted(p.rglob("*.py")) if p.is_dir() else [p]


def _allowed(rel: str):
    return next(((key, *ALLOWED[key]) for key in ALLOWED if rel == key or (key.endswith("/") and rel.startswith(key))),
                None)


def scan_tree():
    """``({file: [(line, kind, call)]} not allowed, {allow-list entry: number of writes it allowed})``."""
    bypass, used = {}, dict.fromkeys(ALLOWED, 0)
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        found = scan_source(path.read_text(encoding="utf-8"))
        entry = _allowed(rel)
        if entry is not None:
            key, _why, kinds = entry
            ok = [f for f in found if kinds is None or f[1] in kinds]
            used[key] += len(ok)
            found = [f for f in found if f not in ok]
        if found:
            bypass[rel] = found
    return bypass, used


def test_no_file_write_in_the_library_bypasses_the_writer():
    bypass, _used = scan_tree()
    lines = [f"{rel}:{line}: {kind}: {call}" for rel, found in bypass.items() for line, kind, call in found]
    assert not lines, ("these write files without qsslap.io.outputs (atomic_write, write_text, write_bytes, "
                       "save_figure(s), open_append, open_rw); use it, or add the file to ALLOWED saying why:\n"
                       + "\n".join(lines))


def test_every_allow_list_entry_still_allows_something():
    """An entry with nothing left to allow is removed (the writes it let through have moved to the writer)."""
    _bypass, used = scan_tree()
    assert [key for key, n in used.items() if n == 0] == []


def test_every_allow_list_entry_names_a_file_and_why():
    for key, (why, _kinds) in ALLOWED.items():
        assert (ROOT / key).exists(), key
        assert len(why) > 10, key


BYPASSES = [
    'open(path, "w")', 'open(path, "ab")', 'open(path, mode="x")', 'open(path, "r+b")', "open(path, mode)",
    'io.open(p, "wb")', 'os.fdopen(fd, "w")', 'Path(p).open("w")', 'zipfile.ZipFile(p, "w")',
    'tarfile.open(p, "w:gz")', "os.open(p, os.O_WRONLY | os.O_CREAT)", "os.open(p, flags)",
    'p.write_text("x")', 'p.write_bytes(b"x")', "fig.savefig(p)", "p.touch()", "link.symlink_to(p)",
    "z.extractall(d)", "ET.ElementTree(root).write(p)", "df.to_csv(p)", "df.to_parquet(p, index=False)",
    "df.to_json(path_or_buf=p)", "json.dump(doc, f)", "np.save(p, a)", "os.replace(a, b)", "os.rename(a, b)",
    "shutil.copyfile(a, b)", "shutil.move(a, b)", "tempfile.mkstemp()", "tmp.replace(path)",
    "tmp.rename(out / 'x')", "atomic_write(p, lambda f: df.to_csv(p))",
    "def write(f):\n    df.to_csv(f)\nwrite(p)",
]
WRITER = [
    'open(p, encoding="utf-8")', 'open(p, "rb")', "os.open(p, os.O_RDONLY)", "df.to_csv()", "df.to_csv(index=False)",
    "sweep.to_json()", "json.dumps(doc)", "atomic_write(p, lambda f: df.to_csv(f, index=False))",
    "def w(f):\n    df.to_parquet(f)\natomic_write(p, w)", "vehicle.replace(changes)", "base.replace({'a': 1})",
    "s.replace('a', 'b')", "dataclasses.replace(g, length_m=1.0)", "outputs.write_text(p, 'x')",
    "result.to_csv(p, overwrite=True)",
    "save_figure(fig, p)", 'z.open("name")',
]


@pytest.mark.parametrize("source", BYPASSES)
def test_the_scan_finds_a_bypass(source):
    assert scan_source("import io, os, json, shutil, tarfile, tempfile, zipfile\n" + source), source


@pytest.mark.parametrize("source", WRITER)
def test_the_scan_lets_the_writer_and_reads_through(source):
    assert scan_source(source) == [], source


def test_a_bypass_added_to_the_library_fails_the_scan(tmp_path, monkeypatch):
    """The scan of the tree, with one module given a direct write: it is found, named by file and line."""
    import tests.io.test_no_bypass as me

    fake = tmp_path / "master" / "present"
    fake.mkdir(parents=True)
    (fake / "plots.py").write_text((ROOT / "master" / "present" / "plots.py").read_text(encoding="utf-8")
                                   + "\n\ndef leak(fig, p):\n    fig.savefig(p)\n", encoding="utf-8")
    monkeypatch.setattr(me, "ROOT", tmp_path)
    monkeypatch.setattr(me, "SCANNED", ("master",))
    monkeypatch.setattr(me, "ALLOWED", {})
    bypass, _ = scan_tree()
    assert list(bypass) == ["master/present/plots.py"]
    [(line, kind, call)] = bypass["master/present/plots.py"]
    assert kind == "savefig" and call == "fig.savefig(p)" and line > 600


@pytest.mark.integration
def test_the_public_writers_write_only_through_the_writer(tmp_path):
    """Every public writer (tests/io/test_writers.py's list) and a CSV and a Parquet sweep with its figures, run
    under an audit hook (a subprocess: the hook cannot be removed): each file opened for writing, renamed or
    linked in their folder is opened by qsslap.io.outputs; a direct write added as a control is caught."""
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "tests.io.writes_probe", str(tmp_path), "--control"], cwd=ROOT,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout)
    assert seen["bypass"] == ["open control.txt"]
    written = {w.split(" ", 1)[1] for w in seen["writes"] if w.startswith("os.link ") or w.startswith("os.rename ")}
    assert {"Result.to_csv/ch.csv", "report.build_report/report.html", "sweep.csv.sweep.json", "sweep.parquet",
            "sweep.parquet.parts/part-0000000000-1.parquet"} <= written
    assert "open sweep.csv" in seen["writes"] and "open sweep.csv.lock" in seen["writes"]  # open_append, open_rw
