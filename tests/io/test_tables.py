"""qsslap.io.tables: the one delimited-table reader of the track importers and track files."""

from __future__ import annotations

import pytest

from qsslap.io.tables import is_number, parse_float, read_table
from qsslap_vehicle.errors import InputError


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
