"""The ``qsslap`` command line: a thin layer over the Python API.

Commands parse their arguments and call the library; what they print is formatted in
:mod:`.format`; bad input prints one line (``qsslap: error: ...``) and exits with 2, Ctrl-C
with 130 (:mod:`.errors`).

* :mod:`.parser`: the one parser and the one dispatch;
* :mod:`.options`: options shared by several commands;
* :mod:`.errors`: the error path and the API parameter -> flag table;
* :mod:`.format`: tables, summaries, JSON;
* one module per command, named after it: :mod:`.run`, :mod:`.event`, :mod:`.compare`, :mod:`.points`,
  :mod:`.report`, :mod:`.track` (track import|show), :mod:`.vehicle` (vehicle convert|show), :mod:`.sweep`,
  :mod:`.sensitivity`, :mod:`.sweep_plot`, :mod:`.correlate`, :mod:`.cosim` (cosim export|run),
  :mod:`.build_fmu`, :mod:`.app`; :data:`.parser.COMMAND_MODULES` lists them.
"""

from __future__ import annotations

import sys

from .errors import (
    EXIT_INPUT,
    EXIT_INTERRUPTED,
    FLAGS,
    flush_stdout,
    guard_closed_streams,
    occupy_closed_descriptors,
)

__all__ = ["EXIT_INPUT", "EXIT_INTERRUPTED", "FLAGS", "build_parser", "console_main", "main"]


def __getattr__(name):
    if name in ("build_parser", "dispatch"):  # imported on first use: the parser imports every command module
        from . import parser

        return getattr(parser, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main(argv=None) -> int:
    """Run ``qsslap`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    A stdout closed before the start (``qsslap ... >&-``) ends as a closed pipe does: silently, 141,
    at the first line printed (:func:`.errors.guard_closed_streams`).
    """
    from .parser import build_parser, dispatch

    guard_closed_streams()
    args = build_parser().parse_args(argv)
    return flush_stdout(dispatch(args))  # what an error path printed before it ended, flushed safely too


def console_main() -> None:
    """The ``qsslap`` executable: :func:`main`, then exit without the FMU's exit-time abort.

    pythonfmu's native library can abort at interpreter exit after all output is written;
    when the FMU backend was used the process ends through ``os._exit`` after flushing.
    """
    occupy_closed_descriptors()
    from ..solver.compiled import choose_solver, finish_background_compile

    choose_solver(sys.argv[1:2])  # before the physics is imported: compiled, or plain Python on a first run
    code = main()
    finish_background_compile(code)
    if "qsslap.fmu.host" in sys.modules:
        from ..fmu.host import safe_exit

        safe_exit(code)
    sys.exit(code)
