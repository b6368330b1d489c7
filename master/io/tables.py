"""The one reader of delimited text tables: track data (``io.importers``) and track files.

A table file is text with ``#`` comment lines (anywhere; blank lines are skipped too), an
optional header row and data rows.  :func:`read_table` returns a :class:`Table`: the comments
before the first row (where track files keep their ``# key: value`` directives and TUMFTM its
column names), the column names, and every data row as stripped text cells with its line
number, so each caller parses the cells it needs and names the line in its errors
(``file: line 12 x_m: not a number: 'abc'``).  Numbers are parsed by :func:`parse_float`.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field

import numpy as np

from qsslap_vehicle.errors import MAX_TEXT_FILE_BYTES, InputError, input_path, read_text_file, regular_file_size

from ..model.limits import MAX_TABLE_LINES

#: a comment row whose cells all look like this lists column names (``# x_m,y_m,w_tr_right_m``)
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_ ./%\[\]()-]*$")
DELIMITERS = (",", ";", "\t")  #: tried in this order on the first row; none of them: spaces


@dataclass
class Table:
    """A table read by :func:`read_table`.

    ``names`` are the column names in lower case (``column 1``, ``column 2``, ... without a
    header) and ``raw_names`` as written (stripped); ``rows`` is a list of ``(line number, list
    of stripped cells)``; ``header`` says whether the names come from the file; ``comments``
    holds the text of the comment lines before the first row (without the ``#``).
    """

    source: str
    names: list
    rows: list  #: list of (line number, list of cells)
    header: bool
    raw_names: list = field(default_factory=list)
    comments: list = field(default_factory=list)

    def find(self, aliases):
        """Index of the first column whose name is one of ``aliases`` (lower case), or None."""
        for a in aliases:
            if a in self.names:
                return self.names.index(a)
        return None

    def require(self, aliases, label, position=None):
        """Index of the column named one of ``aliases``, else (for a table without a header) the
        column at ``position``; raises :class:`InputError` ``header: no <label> column``."""
        idx = self.find(aliases)
        if idx is None and not self.header and position is not None and position < len(self.names):
            idx = position
        if idx is None:
            raise InputError(self.source, "header", f"no {label} column (expected one of: {', '.join(aliases)})")
        return idx

    def column(self, index, label):
        """Column ``index`` as floats; a missing or non-numeric cell raises :class:`InputError`
        naming the line and ``label`` (``line 7 x_m: missing value``)."""
        try:  # the usual case at C speed: every cell there and a finite number, as float() reads it
            out = np.fromiter(map(float, [cells[index] for _, cells in self.rows]), float, len(self.rows))
            if np.all(np.isfinite(out)):
                return out
        except (IndexError, ValueError):
            pass
        out = np.empty(len(self.rows))  # else the cell at fault, named by its line
        for k, (no, cells) in enumerate(self.rows):
            text = cells[index] if index < len(cells) else ""
            if not text:
                raise InputError(self.source, f"line {no} {label}", "missing value")
            out[k] = parse_float(self.source, f"line {no} {label}", text)
        return out


def parse_float(source, field, text) -> float:
    """``text`` as a finite float, or :class:`InputError` ``source: field: not a number: ...``
    (or ``must be a finite number, got ...`` for NaN and infinities); a long cell is shown cut."""
    try:
        val = float(text)
    except ValueError:
        raise InputError(source, field, f"not a number: {_short(text)}") from None
    if not math.isfinite(val):
        raise InputError(source, field, f"must be a finite number, got {_short(text)}")
    return val


def _short(text, limit=60) -> str:
    """``repr(text)``, cut to ``limit`` characters (a cell may be megabytes long)."""
    shown = repr(text)
    return shown if len(shown) <= limit else f"{shown[:limit - 3]}... ({len(text):,} characters)"


#: the characters ``str.splitlines`` ends a line at ("\r\n" is one line end)
_LINE_ENDS = ("\n", "\r", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029")


def count_lines(text) -> int:
    """The number of lines ``text.splitlines()`` gives, counted without splitting (no list is built)."""
    ends = sum(text.count(c) for c in _LINE_ENDS) - text.count("\r\n")
    return ends + (1 if text and not text.endswith(_LINE_ENDS) else 0)


def _fewest_lines(path) -> int:
    """At least the number of lines of the file ``path`` (its ``\\n`` or its ``\\r``, whichever are
    more), counted in blocks of 1 MiB without decoding it."""
    newlines = returns = 0
    try:
        with open(path, "rb") as f:
            while block := f.read(2**20):
                newlines += block.count(b"\n")
                returns += block.count(b"\r")
    except OSError as exc:
        raise InputError(path, None, f"cannot read file ({exc.strerror})") from None
    return max(newlines, returns)


def _too_many_lines(path, lines, max_lines, more=""):
    raise InputError(path, "lines", f"{lines:,} lines{more}, more than the limit of {max_lines:,} for a table "
                     "(README, 'Limits')")


def is_number(text) -> bool:
    """Whether ``float(text)`` succeeds."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def _delimiter(line):
    for d in DELIMITERS:
        if d in line:
            return d
    return None


def read_table(path, *, header="detect", delimiter="detect", encoding="utf-8-sig", allow_empty=False,
               max_lines=MAX_TABLE_LINES) -> Table:
    """Read a delimited text table with ``#`` comments.

    Parameters
    ----------
    path : str or Path
        The file (UTF-8 text; unreadable or undecodable files raise :class:`InputError`).
    header : {"detect", "first"}
        ``"detect"``: the header is the first row if it is not all numbers, else the last
        comment row before the data that lists two or more column names (as in TUMFTM's
        ``# x_m,y_m,...``), else there is none.  ``"first"``: the first row is the header.
    delimiter : str or "detect"
        The cell delimiter; ``"detect"``: comma, semicolon or tab, whichever the first row
        holds first, else runs of spaces.
    encoding : str
        Text encoding (the default drops a byte-order mark).
    allow_empty : bool
        Return a table without rows (and, for a file without any row, without a header)
        instead of raising ``rows: no data rows`` / ``rows: no data rows after the header``.
    max_lines : int
        A file of more lines (comments and blank lines included) is refused before it is split
        (:data:`qsslap.model.limits.MAX_TABLE_LINES`); so is one larger than
        :data:`~qsslap_vehicle.errors.MAX_TEXT_FILE_BYTES`, before it is read.

    Returns
    -------
    Table
        Names are compared in lower case without surrounding spaces; cells are stripped.
    """
    path = input_path(path)
    regular_file_size(path, MAX_TEXT_FILE_BYTES)  # a FIFO or a device refused unopened, the size bounded
    fewest = _fewest_lines(path)
    if fewest > max_lines:  # most files too long are refused here, as bytes streamed
        _too_many_lines(path, fewest, max_lines, " or more")
    text = read_text_file(path, encoding=encoding)
    lines = count_lines(text)
    if lines > max_lines:  # every kind of line end counted
        _too_many_lines(path, lines, max_lines)
    comments, body = [], []
    for no, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            if not body:
                comments.append(stripped.lstrip("#").strip())
            continue
        body.append((no, stripped))
    del text  # the lines hold what is left of it
    if not body:
        if allow_empty:
            return Table(str(path), [], [], False, [], comments)
        raise InputError(path, "rows", "no data rows")
    delim = _delimiter(body[0][1]) if delimiter == "detect" else delimiter

    def split(no, line):
        if delim is None:
            return line.split()
        if '"' not in line:  # what the csv module gives for a line without quotes, ~10x faster
            return [c.strip() for c in line.split(delim)]
        try:
            return [c.strip() for c in next(csv.reader(io.StringIO(line), delimiter=delim))]
        except csv.Error as exc:  # e.g. a quoted cell longer than the csv module's field limit
            raise InputError(path, f"line {no}", f"cannot split the line into cells ({exc})") from None

    first = split(*body[0])
    names = raw = None
    if header == "first" or not all(is_number(c) for c in first if c):
        names, raw = [c.lower() for c in first], first
        body = body[1:]
    else:
        for c in reversed(comments):
            try:
                cells = split(0, c) if delim else c.split()
            except InputError:  # a comment the csv module cannot split lists no names
                continue
            if len(cells) >= 2 and all(_NAME.match(t) for t in cells):
                names, raw = [t.lower() for t in cells], cells
                break
    has_header = names is not None
    if not body and not allow_empty:
        raise InputError(path, "rows", "no data rows after the header")
    for k, (no, line) in enumerate(body):  # in place: each line is freed as its cells are made
        body[k] = (no, split(no, line))
    rows = body
    if names is None:
        names = raw = [f"column {i + 1}" for i in range(len(rows[0][1]))]
    return Table(str(path), names, rows, has_header, raw, comments)
