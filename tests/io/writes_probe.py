"""Every public writer run under an audit hook: which files it opens for writing, renames or links, and whether
the one writer (:mod:`qsslap.io.outputs`) is on the stack when it does.  Run as
``python -m tests.io.writes_probe DIR [--control]`` (``--control`` adds one direct write, which must be caught);
prints ``{"writes": [...], "bypass": [...]}`` (paths under DIR) as JSON.  Used by tests/io/test_no_bypass.py."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC
#: audit events that write at their path arguments (besides "open" in a writing mode)
PATH_EVENTS = {"os.rename", "os.link", "os.symlink", "os.truncate", "os.mkfifo", "os.mknod", "shutil.copyfile",
               "shutil.copytree", "shutil.move", "shutil.make_archive"}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0]).resolve()
    from qsslap.io import outputs

    writer_file = os.path.realpath(outputs.__file__)
    writes, bypass, active = [], [], [False]

    def by_writer() -> bool:
        f = sys._getframe(2)
        while f is not None:
            if os.path.realpath(f.f_code.co_filename) == writer_file:
                return True
            f = f.f_back
        return False

    def hook(event, args):
        if not active[0]:
            return
        if event == "open":
            path, mode, flags = args
            writing = (isinstance(mode, str) and any(c in mode for c in "wax+")) or bool((flags or 0) & WRITE_FLAGS)
            paths = [path] if writing else []
        elif event in PATH_EVENTS:
            paths = list(args[:2])
        else:
            return
        paths = [os.path.abspath(os.fsdecode(p)) for p in paths if isinstance(p, (str, bytes, os.PathLike))]
        paths = [p for p in paths if p.startswith(str(root) + os.sep)]
        if not paths:
            return
        active[0] = False
        try:
            ok = by_writer()
        finally:
            active[0] = True
        (writes if ok else bypass).extend(f"{event} {os.path.relpath(p, root)}" for p in paths)

    import qsslap
    from qsslap.sweeps.plots import after_sweep
    from tests.io.test_writers import RS8, WRITERS, make_ctx

    inputs = root / "inputs"
    inputs.mkdir()
    ctx = make_ctx(inputs)
    sys.addaudithook(hook)
    active[0] = True
    for w in WRITERS:
        where = root / w.name.replace(" ", "_")
        where.mkdir()
        w.call(ctx, w.dest(where), False)
    for ext, chunk in (("csv", None), ("parquet", 1)):
        out = root / f"sweep.{ext}"
        qsslap.sweep(str(RS8), "skidpad", ["mass_kg=250,260"], str(out), chunk=chunk, progress=False)
        after_sweep(out, root / f"sweep_{ext}_plots", baseline=False)
    if "--control" in argv:
        with open(root / "control.txt", "w") as f:  # a direct write: the probe must see it
            f.write("x")
    active[0] = False
    print(json.dumps({"writes": writes, "bypass": bypass}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
