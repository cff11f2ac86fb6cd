"""The in-memory copies of a long session stay bounded (vocab/sample_window.py)."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from vocab.sample_window import SampleWindow

ROW = struct.Struct("<3d")


def test_keeps_the_newest_rows_exactly_and_memory_within_one_chunk_of_the_bound():
    w = SampleWindow(3, max_rows=1000, chunk_rows=64)
    for k in range(10_000):
        w.append(ROW.pack(k, k * 0.5, -k))
    data = w.to_numpy()
    assert data.shape == (1000, 3)
    assert np.array_equal(data[:, 0], np.arange(9000, 10_000))
    assert np.array_equal(data[:, 1], np.arange(9000, 10_000) * 0.5)
    assert 1000 <= len(w) <= 1000 + 64 and w.dropped == 10_000 - len(w)


def test_a_short_run_is_kept_whole_and_an_empty_one_is_empty():
    w = SampleWindow(3, max_rows=1000, chunk_rows=64)
    assert not w and w.to_numpy().shape == (0, 3)
    for k in range(100):
        w.append(ROW.pack(k, 0, 0))
    assert w and np.array_equal(w.to_numpy()[:, 0], np.arange(100)) and w.dropped == 0


def test_bad_shape_refused():
    with pytest.raises(ValueError):
        SampleWindow(0, 10)
