"""README's "Commands" table against the parser: every flag a row names exists on its command."""

from __future__ import annotations

import argparse
import re

import pytest

from qsslap.cli import build_parser
from tests.helpers import ROOT

FLAG = re.compile(r"(?<![\w-])(--[a-z0-9][a-z0-9-]*|-[a-zA-Z])(?![\w-])")


def readme_rows():
    """(command words, the row's text) of every ``| `qsslap ...` | ... |`` row of the Commands section."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        m = re.match(r"^\| `qsslap ([^`]*)` \|(.*)\|$", line)
        if not m:
            continue
        words = []
        for word in m.group(1).split():
            if not re.fullmatch(r"[a-z][a-z-]*", word):  # VEHICLE, {a,b}, [--opt], -p ...
                break
            words.append(word)
        rows.append((tuple(words), m.group(1) + " " + m.group(2)))
    return rows


def subparsers(parser):
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return actions[0].choices if actions else {}


def command_parser(words):
    p = build_parser()
    for w in words:
        p = subparsers(p)[w]
    return p


def flags_of(parser):
    return {s for a in parser._actions for s in a.option_strings}


def test_the_table_is_found():
    rows = readme_rows()
    assert len(rows) >= 9
    assert ("sweep",) in [w for w, _ in rows] and ("track", "import") in [w for w, _ in rows]


@pytest.mark.parametrize("words, text", readme_rows(), ids=lambda x: " ".join(x) if isinstance(x, tuple) else "")
def test_every_flag_in_the_row_exists(words, text):
    parser = command_parser(words)
    assert not subparsers(parser), f"'qsslap {' '.join(words)}' needs a sub-command in README"
    named = set(FLAG.findall(text.replace("\\|", "|")))
    missing = sorted(named - flags_of(parser))
    assert not missing, f"README names {missing} for 'qsslap {' '.join(words)}', the parser has no such option"


def test_every_command_has_a_row():
    documented = {w for w, _ in readme_rows()}

    def leaves(parser, words=()):
        subs = subparsers(parser)
        if not subs:
            yield words
        for name, sub in subs.items():
            yield from leaves(sub, (*words, name))

    assert set(leaves(build_parser())) <= documented
