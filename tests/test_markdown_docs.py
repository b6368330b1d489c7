"""README and docs/ as a Markdown renderer reads them: no broken table, and every ``qsslap`` command line they
show names a command and flags that exist; docs/commands.md names every flag of every command."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from tests.helpers import ROOT

markdown_it = pytest.importorskip("markdown_it", reason="markdown-it-py (the test extra) renders the documents")

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FLAG = re.compile(r"(?<![\w-])(--[a-z0-9][a-z0-9-]*|-[a-zA-Z])(?![\w-])")
CELL_SPLIT = re.compile(r"(?<!\\)\|")


def tokens(text: str):
    return markdown_it.MarkdownIt("commonmark").enable("table").parse(text)


def _ranges(toks, kinds) -> list[range]:
    return [range(t.map[0], t.map[1]) for t in toks if t.type in kinds and t.map]


def broken_tables(text: str) -> list[str]:
    """Problems of the tables of one Markdown text: a table row the renderer does not read as one (a table cut in
    two by a paragraph, a row after a blank line), and a row with another number of cells than its header."""
    toks = tokens(text)
    lines = text.splitlines()
    tables = _ranges(toks, {"table_open"})
    code = _ranges(toks, {"fence", "code_block", "html_block"})
    problems = []
    for i, line in enumerate(lines):
        s = line.strip()
        if len(s) > 1 and s.startswith("|") and s.endswith("|") and not any(i in r for r in tables + code):
            problems.append(f"line {i + 1}: a table row outside any table (the table is broken): {s[:60]}")
    for r in tables:
        rows = [lines[i].strip() for i in r if lines[i].strip()]
        width = len(cells(rows[0]))
        for k, row in enumerate(rows[1:], start=2):
            if len(cells(row)) != width:
                problems.append(f"line {r.start + k}: {len(cells(row))} cells, the header has {width}: {row[:60]}")
    return problems


def cells(row: str) -> list[str]:
    """A table row's cells as GitHub's renderer splits them (an unescaped ``|`` splits, in code spans too)."""
    row = row.strip()
    row = row[1:] if row.startswith("|") else row
    row = row[:-1] if row.endswith("|") and not row.endswith("\\|") else row
    return CELL_SPLIT.split(row)


def test_a_table_cut_by_a_paragraph_is_found():
    text = "| a | b |\n|---|---|\n| 1 | 2 |\n\nA paragraph.\n| 3 | 4 |\n"
    assert broken_tables(text) == ["line 6: a table row outside any table (the table is broken): | 3 | 4 |"]
    assert broken_tables("| a | b |\n|---|---|\n| 1 | 2 | 3 |\n") == [
        "line 3: 3 cells, the header has 2: | 1 | 2 | 3 |"]
    assert broken_tables("| a | b |\n|---|---|\n| `x\\|y` | 2 |\n\n```\n| not | a table |\n```\n") == []


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_table_renders(path):
    assert broken_tables(path.read_text(encoding="utf-8")) == []


# ----------------------------------------------------------------------------- commands and flags

def _parser():
    from qsslap.cli import build_parser

    return build_parser()


def subparsers(parser) -> dict:
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return actions[0].choices if actions else {}


def command_lines(text: str) -> list[tuple[int, str]]:
    """(line, text) of every ``qsslap ...`` command shown: inline code that starts with ``qsslap `` and the lines
    of code blocks that do (a synopsis' indented ``[--flag ...]`` continuation lines joined to their command)."""
    out = []
    for tok in tokens(text):
        if tok.type in ("fence", "code_block"):
            current = None
            for k, line in enumerate(tok.content.splitlines()):
                s = line.strip().removeprefix("$ ")
                if s.startswith("qsslap "):
                    current = [tok.map[0] + k + 1, s]
                    out.append(current)
                elif current is not None and (s.startswith("[") or s.startswith("--")):
                    current[1] += " " + s
                else:
                    current = None
        elif tok.type == "inline":
            for child in tok.children or ():
                if child.type == "code_inline" and child.content.startswith("qsslap "):
                    out.append([tok.map[0] + 1 if tok.map else 0, child.content])
    return [tuple(x) for x in out]


def check_command(line: str, parser) -> str | None:
    """What is wrong with one shown command line (None: its command and every flag it names exist)."""
    words = line.replace("\\|", "|").split()[1:]
    p, path = parser, ["qsslap"]
    for w in words:
        subs = subparsers(p)
        if not subs:
            break
        if w not in subs:
            if re.fullmatch(r"[a-z][a-z-]*", w):
                return f"'{' '.join(path)} {w}': no such command"
            break  # an argument (VEHICLE, {a,b}, a path), or output such as "qsslap: ..."
        p, path = subs[w], [*path, w]
    if len(path) == 1:
        return None  # not a command line ("qsslap: error ...", "qsslap --version")
    known = {s for a in p._actions for s in a.option_strings}
    named = set(FLAG.findall(" ".join(words)))
    missing = sorted(named - known)
    return f"'{' '.join(path)}' has no option {', '.join(missing)}" if missing else None


def test_a_misspelled_flag_or_command_is_found():
    parser = _parser()
    assert check_command("qsslap event all vehicles/rs8.toml --competiton x.toml", parser) == \
        "'qsslap event' has no option --competiton"
    assert check_command("qsslap trak show t.csv", parser) == "'qsslap trak': no such command"
    assert check_command("qsslap track show TRACK [--plots DIR]", parser) is None
    assert check_command("qsslap: sweep: 25 setups", parser) is None
    text = "```sh\nqsslap sweep V T -p K=1:2:1\n       [--no-such-flag]\n```\n"
    assert [check_command(c, parser) for _, c in command_lines(text)] == ["'qsslap sweep' has no option --no-such-flag"]


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_command_and_flag_shown_exists(path):
    parser = _parser()
    found = [(n, check_command(c, parser)) for n, c in command_lines(path.read_text(encoding="utf-8"))]
    assert [f"line {n}: {p}" for n, p in found if p] == []


def test_the_readme_and_the_commands_page_show_commands():
    """The scan above finds what it checks (not a vacuous pass)."""
    assert len(command_lines((ROOT / "README.md").read_text(encoding="utf-8"))) >= 25
    assert len(command_lines((ROOT / "docs" / "commands.md").read_text(encoding="utf-8"))) >= 17


def leaves(parser, words=()):
    subs = subparsers(parser)
    if not subs:
        yield words, parser
    for name, sub in subs.items():
        yield from leaves(sub, (*words, name))


def test_the_commands_page_names_every_flag_of_every_command():
    text = (ROOT / "docs" / "commands.md").read_text(encoding="utf-8")
    sections = {m[1]: m[2] for m in re.finditer(r"^## `qsslap ([a-z -]+)`\n(.*?)(?=^## |\Z)", text, re.M | re.S)}
    problems = []
    for words, p in leaves(_parser()):
        if not words:
            continue
        name = " ".join(words)
        if name not in sections:
            problems.append(f"no section for 'qsslap {name}'")
            continue
        named = set(FLAG.findall(sections[name].replace("\\|", "|")))
        for a in p._actions:
            if a.option_strings and "-h" not in a.option_strings and not named & set(a.option_strings):
                problems.append(f"'qsslap {name}': {'/'.join(a.option_strings)} is not named")
    assert problems == []


def test_the_markdown_parser_is_a_table_parser():
    """The renderer used here reads a GitHub table (a CommonMark-only parser would pass any text)."""
    assert any(t.type == "table_open" for t in tokens("| a |\n|---|\n| 1 |\n"))


if __name__ == "__main__":  # pragma: no cover - a quick look while editing the documents
    for doc in DOCS:
        for problem in broken_tables(doc.read_text(encoding="utf-8")):
            print(f"{Path(doc).relative_to(ROOT)}: {problem}")
