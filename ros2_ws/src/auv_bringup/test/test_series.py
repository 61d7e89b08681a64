"""StepTable: rows by step in chunks, NaN where none arrived."""

import numpy as np
import pytest

from auv_bringup.series import StepTable


def test_rows_come_back_by_step_across_chunks_with_gaps_as_nan():
    t = StepTable(2, chunk=4)
    for k in (0, 1, 3, 4, 9):
        t.put(k, (k, -k))
    got = t.rows(0, 11)
    assert got.shape == (12, 2)
    for k in range(12):
        if k in (0, 1, 3, 4, 9):
            assert got[k].tolist() == [k, -k]
        else:
            assert np.isnan(got[k]).all()
    assert t.count == 10 and t.row(9).tolist() == [9, -9] and t.row(2) is None
    assert t.row(100) is None and t.rows(5, 4).shape == (0, 2)
    assert t.rows(8, 10)[:, 0].tolist()[1] == 9


def test_memory_grows_a_chunk_at_a_time_eight_bytes_per_float():
    t = StepTable(4, chunk=100)
    t.put(0, (1, 2, 3, 4))
    assert t.nbytes == 100 * 4 * 8
    t.put(250, (1, 2, 3, 4))
    assert t.nbytes == 3 * 100 * 4 * 8


def test_a_negative_step_is_refused():
    with pytest.raises(IndexError):
        StepTable(1).put(-1, (0.0,))
