"""A file written as it grows (the flight logs, the truth log, the tlogs).

Writers append to ``buf``; ``flush`` hands it to the operating system in one ``os.write`` on an
unbuffered descriptor, so once flushed it survives a ``kill -9`` of the writer (not a power cut:
no fsync) and a reader sees everything up to the last flush.
"""
from __future__ import annotations

import os


class StreamFile:
    def __init__(self, path: str):
        self.path = path
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.buf = bytearray()
        self.bytes_written = 0

    def flush(self) -> None:
        data = memoryview(bytes(self.buf))
        self.buf.clear()
        self.bytes_written += len(data)
        while data:
            data = data[os.write(self._fd, data):]

    def close(self) -> None:
        if self._fd is not None:
            self.flush()
            os.close(self._fd)
            self._fd = None
