"""A bounded in-memory table of samples: the newest ``max_rows`` rows of doubles.

The FCC's columnar log (fcc_log.npz) and the simulator's truth.npz are
written from memory when a run ends; the ULogs they sit beside are
streamed to disk as the run goes and hold everything. Kept whole, the
memory copies grew without bound in a long session (about 40 KB per
simulated second between them: gigabytes in a day of ``sitl run``). A
window keeps the newest ``max_rows`` (a flight's worth, by default
an hour) in chunks of flat ``array('d')``: memory stays within one chunk of
the bound, and a flat array is one object the garbage collector never
visits (fcc/logger.py's reason to pack rows).
"""
from __future__ import annotations

from array import array

import numpy as np

CHUNK_ROWS = 4096


class SampleWindow:
    def __init__(self, width: int, max_rows: int, chunk_rows: int = CHUNK_ROWS):
        if width < 1 or max_rows < 1:
            raise ValueError("a sample window needs a width and a length of at least 1")
        self.width = width
        self.chunk_values = min(chunk_rows, max_rows) * width
        self.max_chunks = -(-max_rows * width // self.chunk_values) + 1     # the newest max_rows always kept
        self.max_rows = max_rows
        self._chunks = [array("d")]
        self.dropped = 0                # rows dropped from the front

    def append(self, packed: bytes) -> None:
        """One row, as ``width`` little-endian doubles (struct-packed)."""
        last = self._chunks[-1]
        if len(last) >= self.chunk_values:
            last = array("d")
            self._chunks.append(last)
            if len(self._chunks) > self.max_chunks:
                self.dropped += len(self._chunks.pop(0)) // self.width
        last.frombytes(packed)

    def __len__(self) -> int:
        return sum(len(c) for c in self._chunks) // self.width

    def __bool__(self) -> bool:
        return bool(self._chunks[-1]) or len(self._chunks) > 1

    def to_numpy(self) -> np.ndarray:
        """The newest ``max_rows`` rows (or all there are) as an (n, width) array."""
        data = np.concatenate([np.frombuffer(c, dtype=float) for c in self._chunks]).reshape(-1, self.width)
        return data[-self.max_rows:]
