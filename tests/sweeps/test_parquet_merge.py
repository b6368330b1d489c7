"""A Parquet sweep's part files are merged into its table a window of setups at a time (memory
bounded however many setups): the table is the rows of every part in setup order, each setup once
(a retried setup's latest row that is not an environment error), its columns of one type each."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from qsslap.sweeps import read_table, store
from qsslap.sweeps.store import ENVIRONMENT, ParquetStore


def _row(i, t, err=""):
    return {"setup": i, "mass_kg": 200.0 + i, "lap_time_s": t, "gear_shifts": i % 3, "warnings": "", "error": err}


def test_interleaved_parts_merge_in_setup_order_each_setup_once(tmp_path, monkeypatch):
    monkeypatch.setattr(store, "MERGE_WINDOW", 4)  # several windows over 23 setups
    out = tmp_path / "s.parquet"
    st = ParquetStore(out)
    evens = [i for i in range(23) if i % 2 == 0]
    odds = [i for i in range(23) if i % 2]
    st.write([_row(i, 10.0 + i) for i in evens[:5]])  # a first run: some of the even setups
    st.write([_row(i, 10.0 + i, ENVIRONMENT + "fmu missing") if i == 7 else _row(i, 10.0 + i) for i in odds])
    st2 = ParquetStore(out)  # a resumed run: the rest, and setup 7 again (an environment error is retried)
    assert 7 not in st2.done() and 3 in st2.done()
    st2.write([_row(i, 10.0 + i) for i in evens[5:]] + [_row(7, 17.5)])
    st2.finish()
    assert not (tmp_path / "s.parquet.parts").exists()
    f = pq.ParquetFile(out)
    assert f.metadata.num_row_groups == 6  # one per window of 4 setups
    t = f.read().to_pandas()
    assert t["setup"].tolist() == list(range(23))
    want = [17.5 if i == 7 else 10.0 + i for i in range(23)]
    assert t["lap_time_s"].tolist() == want and t["mass_kg"].tolist() == [200.0 + i for i in range(23)]
    assert (t["error"] == "").all()
    assert read_table(out)["setup"].tolist() == list(range(23))


def test_a_column_whole_in_one_part_and_null_or_float_in_another_is_float(tmp_path, monkeypatch):
    monkeypatch.setattr(store, "MERGE_WINDOW", 2)
    out = tmp_path / "s.parquet"
    st = ParquetStore(out)
    st.write([_row(0, 1.0), _row(1, 2.0)])
    st.write([dict(_row(2, np.nan, "cannot move"), gear_shifts=None), dict(_row(3, 4.0), gear_shifts=2.5)])
    st.finish()
    t = pq.read_table(out)
    assert str(t.schema.field("gear_shifts").type) == "double"
    got = t.column("gear_shifts").to_pylist()
    assert got[:2] == [0.0, 1.0] and got[3] == 2.5 and (got[2] is None or np.isnan(got[2]))
    assert t.column("error").to_pylist() == ["", "", "cannot move", ""]


@pytest.mark.parametrize("window", [1, 3, 1000])
def test_the_merged_table_does_not_depend_on_the_window(tmp_path, monkeypatch, window):
    monkeypatch.setattr(store, "MERGE_WINDOW", window)
    out = tmp_path / "s.parquet"
    st = ParquetStore(out)
    rng = np.random.default_rng(0)
    order = rng.permutation(40)
    for k in range(0, 40, 7):
        st.write([_row(int(i), float(i) / 3.0) for i in sorted(order[k:k + 7])])
    st.finish()
    t = pq.read_table(out).to_pandas()
    assert t["setup"].tolist() == list(range(40))
    assert t["lap_time_s"].tolist() == [i / 3.0 for i in range(40)]
