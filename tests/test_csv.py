"""``write_csv`` (the time-series files): the bytes ``np.savetxt`` writes, for any data."""

import io

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from armbench.studies import outputs
from armbench.studies.outputs import write_csv


def _savetxt(header, data) -> bytes:
    b = io.BytesIO()
    np.savetxt(b, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    return b.getvalue()


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 9), st.integers(1, 5)),
              elements=st.floats(allow_nan=True, allow_infinity=True, width=64)),
       st.integers(1, 4))
def test_write_csv_writes_what_savetxt_writes(tmp_path_factory, data, chunk):
    path = tmp_path_factory.mktemp("csv") / "x.csv"
    header = [f"c{j}" for j in range(data.shape[1])]
    old = outputs.CSV_CHUNK
    outputs.CSV_CHUNK = chunk            # rows split over several chunks, and not
    try:
        write_csv(path, header, data)
    finally:
        outputs.CSV_CHUNK = old
    assert path.read_bytes() == _savetxt(header, data)


def test_write_csv_keeps_signed_zeros_extremes_and_ten_digits(tmp_path):
    data = np.array([[-0.0, 5e-324, 1.7976931348623157e308, 0.1 + 0.2, -1 / 3]])
    header = ["a", "b", "c", "d", "e"]
    write_csv(tmp_path / "x.csv", header, data)
    text = (tmp_path / "x.csv").read_text()
    assert text == "a,b,c,d,e\n-0,4.940656458e-324,1.797693135e+308,0.3,-0.3333333333\n"
    assert text.encode() == _savetxt(header, data)
