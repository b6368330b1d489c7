"""qsslap.io.tables: the one delimited-table reader of the track importers and track files; a table beyond the
line limit refused before it is split, a cell over the CSV field limit named by file and line, and the fuzz
test of line counts, line ends and cell sizes."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import qsslap
from qsslap.io import importers as im
from qsslap.io.tables import is_number, parse_float, read_table
from qsslap.model import limits
from qsslap_vehicle.errors import InputError
from tests.helpers import deadline, examples, refused, write_file


def write(tmp_path, text, name="t.csv", encoding="utf-8"):
    f = tmp_path / name
    f.write_text(text, encoding=encoding)
    return f


def test_header_row_comments_and_line_numbers(tmp_path):
    f = write(tmp_path, "# name: ring\n# closed: true\n\nX_m , Y_m\n0,1\n# a note\n\n2 , 3\n")
    t = read_table(f)
    assert t.header and t.names == ["x_m", "y_m"] and t.raw_names == ["X_m", "Y_m"]
    assert t.comments == ["name: ring", "closed: true"]
    assert t.rows == [(5, ["0", "1"]), (8, ["2", "3"])]
    assert t.column(1, "y_m").tolist() == [1.0, 3.0]
    assert t.source == str(f)


def test_header_from_the_last_comment_listing_names(tmp_path):
    t = read_table(write(tmp_path, "# TUMFTM\n# x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,5,5\n1,0,5,5\n"))
    assert t.header and t.names == ["x_m", "y_m", "w_tr_right_m", "w_tr_left_m"]
    assert t.find(("w_right_m", "w_tr_right_m")) == 2 and t.find(("z_m",)) is None


@pytest.mark.parametrize("text, cells", [
    ("1;2;3\n4;5;6\n", ["1", "2", "3"]),
    ("1\t2\t3\n4\t5\t6\n", ["1", "2", "3"]),
    ("  1   2 3 \n4 5 6\n", ["1", "2", "3"]),
    ('"1",2,3\n4,5,6\n', ["1", "2", "3"]),
])
def test_delimiters_and_no_header(tmp_path, text, cells):
    t = read_table(write(tmp_path, text))
    assert not t.header and t.names == ["column 1", "column 2", "column 3"]
    assert t.rows[0] == (1, cells)
    assert t.require(("x_m",), "x", 0) == 0
    with pytest.raises(InputError, match="no x column"):
        t.require(("x_m",), "x")


def test_first_row_header_even_when_numeric_and_fixed_delimiter(tmp_path):
    t = read_table(write(tmp_path, "0;1\n2;3\n"), header="first", delimiter=",")
    assert t.header and t.raw_names == ["0;1"] and t.rows == [(2, ["2;3"])]


def test_byte_order_mark(tmp_path):
    f = write(tmp_path, "x_m,y_m\n0,0\n", encoding="utf-8-sig")
    assert read_table(f).names == ["x_m", "y_m"]
    assert read_table(f, encoding="utf-8").raw_names == ["\ufeffx_m", "y_m"]


def test_empty_tables(tmp_path):
    empty, head_only = write(tmp_path, "# nothing\n", "e.csv"), write(tmp_path, "x_m,y_m\n", "h.csv")
    with pytest.raises(InputError, match="rows: no data rows$"):
        read_table(empty)
    with pytest.raises(InputError, match="rows: no data rows after the header"):
        read_table(head_only)
    t = read_table(empty, allow_empty=True)
    assert not t.header and t.rows == [] and t.comments == ["nothing"]
    t = read_table(head_only, allow_empty=True)
    assert t.header and t.names == ["x_m", "y_m"] and t.rows == []


@pytest.mark.parametrize("row, problem", [
    ("1,\n", "line 3 y_m: missing value"),
    ("1\n", "line 3 y_m: missing value"),
    ("1,abc\n", "line 3 y_m: not a number: 'abc'"),
    ("1,nan\n", "line 3 y_m: must be a finite number, got 'nan'"),
    ("1,-inf\n", "line 3 y_m: must be a finite number, got '-inf'"),
])
def test_bad_cells_name_file_line_and_column(tmp_path, row, problem):
    f = write(tmp_path, "x_m,y_m\n0,0\n" + row)
    with pytest.raises(InputError) as exc:
        read_table(f).column(1, "y_m")
    assert str(exc.value) == f"{f}: {problem}"


def test_unreadable_files(tmp_path):
    with pytest.raises(InputError, match="cannot read file"):
        read_table(tmp_path / "missing.csv")
    f = tmp_path / "bin.csv"
    f.write_bytes(b"\xff\xfe\x00x")
    with pytest.raises(InputError, match="is not UTF-8 text"):
        read_table(f)


def test_parse_float_and_is_number():
    assert parse_float("f", "a", " 2.5 ") == 2.5
    with pytest.raises(InputError, match="^f: a: not a number: ''$"):
        parse_float("f", "a", "")
    assert is_number("1e3") and not is_number("x") and not is_number("")


def test_track_files_read_through_it_keep_file_line_and_field(tmp_path):
    from qsslap.io.track_files import read_track_csv

    f = write(tmp_path, "# name: lane\n# closed: false\n\nkind,length_m,radius_m\n# note\n\nstraight,10,\nleft,ten,5\n")
    with pytest.raises(InputError) as exc:
        read_track_csv(f)
    assert str(exc.value) == f"{f}: line 8 length_m: not a number: 'ten'"
    f = write(tmp_path, "# name: lane\n# closed: yes\nkind,length_m,radius_m\n straight , 10 ,\n", "ok.csv")
    track = read_track_csv(f)
    assert track.name == "lane" and track.closed and track.length == pytest.approx(10.0)


# ----------------------------------------------------------------------------- sizes: refused before the work

LOG_HEADER = b"t_s,v_mps,ay_mps2\n"


@pytest.mark.parametrize("reader, ending", [
    (lambda p: im.import_track(p, kind="log"), b"\n"),
    (lambda p: im.import_track(p, kind="xy"), b"\n"),
    (lambda p: im.import_track(p, kind="gps"), b"\n"),
    (im.import_track, b"\n"),
    (read_table, b"\r\n"),
    (read_table, b"\r"),
])
def test_a_table_beyond_the_line_limit_is_refused_before_it_is_split(tmp_path, reader, ending):
    """A 10 M-row log took 2 min 42 s and 5.7 GB to import (and ``correlate`` gave nothing after 180 s)."""
    rows = limits.MAX_TABLE_LINES  # with the header: one line too many
    path = write_file(tmp_path, "huge.csv", LOG_HEADER.replace(b"\n", ending) + b"1.5,15.0,0.5" + ending * 1 +
                 (b"0.5,15.0,0.5" + ending) * (rows - 1))
    refused(lambda: reader(path), "huge.csv", "lines", f"{rows + 1:,} lines", f"limit of {rows:,}")


def test_a_table_at_the_line_limit_is_read(tmp_path):
    lines = [f"{i},{i % 7}" for i in range(50)]
    path = write_file(tmp_path, "t.csv", "x_m,y_m\n" + "\n".join(lines) + "\n")
    assert len(read_table(path, max_lines=51).rows) == 50
    refused(lambda: read_table(path, max_lines=50), "t.csv", "51 lines", "limit of 50")


@pytest.mark.parametrize("quoted", [True, False])
def test_a_cell_over_the_csv_field_limit_names_the_file_and_line(tmp_path, quoted):
    """A field over 131 kB was the csv module's own error (an internal error)."""
    cell = "7" * 200_000
    text = f"x_m,y_m\n0,0\n1,{chr(34) + cell + chr(34) if quoted else cell + 'x'}\n2,0\n"
    path = write_file(tmp_path, "wide.csv", text)
    msg = refused(lambda: im.import_xy(path), "wide.csv", "line 3")
    assert len(msg) < 300, msg
    msg = refused(lambda: qsslap.load_track(write_file(tmp_path, "t.csv", "# closed: false\nkind,length_m,radius_m\n"
                                                  f"straight,{chr(34) + cell + chr(34) if quoted else cell + 'x'},\n")),
                  "t.csv", "line 3")
    assert len(msg) < 300, msg


# ----------------------------------------------------------------------------- the fuzz test

cell = st.one_of(st.sampled_from(["0", "1.5", "-2e3", "nan", "", "x", '"', '"1,2"', "#"]),
                 st.integers(0, 300_000).map(lambda n: "7" * n),
                 st.integers(131_000, 140_000).map(lambda n: '"' + "7" * n + '"'))


table_text = st.tuples(st.lists(st.lists(cell, min_size=1, max_size=3), min_size=1, max_size=12),
                       st.sampled_from(["\n", "\r\n", "\r", "\x0c", "\u2028"]))


@settings(max_examples=examples(60), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(table=table_text, max_lines=st.integers(1, 14))
def test_fuzz_table_sizes_and_cells(tmp_path, table, max_lines):
    """Random line counts against a line limit, line ends of every kind, cells up to 300 kB (quoted or not):
    a table of at most the limit's lines, or one short line naming the file."""
    rows, end = table
    text = "x_m,y_m" + end + end.join(",".join(r) for r in rows) + end
    path = tmp_path / "t.csv"
    path.write_text(text, encoding="utf-8", newline="")
    with deadline():
        try:
            t = read_table(path, max_lines=max_lines)
        except InputError as exc:
            msg = str(exc)
            assert "\n" not in msg and len(msg) < 300 and msg.startswith(str(path)), msg[:400]
            if len(text.splitlines()) > max_lines:
                assert "lines" in msg, msg
            return
        assert len(text.splitlines()) <= max_lines
        for i in range(len(t.names)):
            try:
                t.column(i, t.names[i])
            except InputError as exc:
                assert "\n" not in str(exc) and len(str(exc)) < 300
