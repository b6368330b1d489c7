"""The fuzz tests of the track CSV reader (hypothesis): random lines of tokens, random magnitudes in segment
and station files, random bytes.  Each file is a Track whose mesh is sane (finite curvature within the
limit, increasing positions) or a one-line InputError, within the deadline."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import qsslap
from qsslap.model import limits
from qsslap_vehicle.errors import InputError
from tests.helpers import deadline, examples

SEG = "# closed: false\nkind,length_m,radius_m\n"
STA = "# closed: false\ns_m,curvature_1pm\n"

TOKENS = ["kind", "length_m", "radius_m", "s_m", "curvature_1pm", "x_m", "y_m", "straight", "left", "right",
          "", " ", "nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-0", "1", "-1", "9.125", "75",
          "1e5", "2e9", "abc", "\u00e9", '"', "#", "# closed: true", "# closed: maybe", "# name: x"]
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.integers(-10**12, 10**12).map(str), st.sampled_from(TOKENS))
line = st.lists(numbers, min_size=0, max_size=5).map(",".join)
header = st.sampled_from(["kind,length_m,radius_m", "s_m,curvature_1pm", "s_m,curvature_1pm,x_m,y_m",
                          "kind,length_m", "x,y", ""])
csv_text = st.builds(lambda d, h, rows: "\n".join(d + [h] + rows) + "\n",
                     st.lists(st.sampled_from(["# closed: true", "# closed: false", "# name: fuzz", "#", ""]),
                              max_size=3),
                     header, st.lists(line, max_size=30))


def _read_or_refuse(path):
    """The reader's contract on any file: a Track (whose mesh is sane) or a one-line InputError."""
    with deadline():
        try:
            track = qsslap.load_track(path)
        except InputError as exc:
            assert "\n" not in str(exc)
            return
        ds = max(0.5, track.length / 20_000)
        mesh = track.mesh(ds)
        assert np.all(np.isfinite(mesh.curvature_1pm)) and np.all(np.diff(mesh.s_m) > 0)
        assert np.max(np.abs(mesh.curvature_1pm)) <= limits.MAX_CURVATURE_1PM


SETTINGS = settings(max_examples=examples(150), deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(text=csv_text)
def test_fuzz_track_csv_lines(tmp_path, text):
    p = tmp_path / "fuzz.csv"
    p.write_text(text, encoding="utf-8")
    _read_or_refuse(p)


wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, -1.0, 1e-300, 1e-4, 0.49, 1e5 + 1, 1e6 + 1, 2e9, 1e300]))
plausible = st.floats(min_value=0.5, max_value=5000.0)
magnitude = st.one_of(plausible, plausible, plausible, plausible, wild)         # mostly plausible
segment_row = st.tuples(st.sampled_from(["straight", "left", "right"]), magnitude,
                        st.one_of(st.none(), magnitude))
segment_csv = st.lists(segment_row, min_size=1, max_size=8).map(
    lambda rows: SEG + "".join(f"{k},{L!r},{'' if r is None or k == 'straight' else repr(r)}\n" for k, L, r in rows))
curvature = st.one_of(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), wild)
station_csv = st.lists(st.tuples(magnitude, curvature), min_size=1, max_size=8).map(
    lambda rows: STA + "0,0\n" + "".join(f"{s!r},{k!r}\n" for s, k in zip(np.cumsum([r[0] for r in rows]).tolist(),
                                                                           [r[1] for r in rows])))


@SETTINGS
@given(text=st.one_of(segment_csv, station_csv))
def test_fuzz_track_csv_numbers(tmp_path, text):
    p = tmp_path / "fuzz.csv"
    p.write_text(text, encoding="utf-8")
    _read_or_refuse(p)


@SETTINGS
@given(data=st.binary(max_size=400), prefix=st.sampled_from([b"", b"kind,length_m,radius_m\n",
                                                             b"s_m,curvature_1pm\n"]))
def test_fuzz_track_csv_bytes(tmp_path, data, prefix):
    p = tmp_path / "fuzz.csv"
    p.write_bytes(prefix + data)
    _read_or_refuse(p)
