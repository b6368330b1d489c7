"""``qsslap app`` on the command line: its flags and its refusals."""

from __future__ import annotations

import pytest

from qsslap.cli.parser import build_parser


def test_app_flags_parse():
    args = build_parser().parse_args(["app", "a.toml", "b.OLVeh", "--track", "endurance=x.csv", "--port", "8123",
                                      "--no-browser"])
    assert args.vehicles == ["a.toml", "b.OLVeh"] and args.port == 8123 and args.no_browser
    assert args.track == ["endurance=x.csv"]


def test_bad_port_is_refused(capsys):
    from qsslap.cli import main

    pytest.importorskip("starlette")
    assert main(["app", "--port", "99999", "--no-browser"]) == 2
    assert "--port: must be 0 .. 65535, got 99999" in capsys.readouterr().err
