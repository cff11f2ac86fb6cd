"""The MAVLink log protocol (devguide 'Onboard Log Download'), as PX4 serves its ULog files.

- LOG_REQUEST_LIST (start, end) -> one LOG_ENTRY per log id in that range: id, num_logs,
  last_log_num, time_utc (the file's modification time, s), size (bytes); with no logs one
  LOG_ENTRY with num_logs 0 (what MAVProxy prints as "No logs"). Ids are 1..n, oldest first,
  over the files of the log folder (fcc/logger.py names them so they sort by age).
- LOG_REQUEST_DATA (id, ofs, count) -> LOG_DATA of up to 90 bytes each from ``ofs`` on, for
  ``count`` bytes or to the end of the file; a request that starts at the end of the file gets
  one LOG_DATA with count 0. Not after the last chunk: MAVProxy takes a count-0 message as the
  end whatever it is missing (a download with a lost chunk finished with a hole of zeros), while
  on a short last chunk it first asks again for what it lost. Requests
  for the log being sent queue behind the running one -- MAVProxy asks for up to 20 missing
  ranges at once, where PX4 serves only the last -- and a request for another log replaces
  them. An unknown id gets the count-0 LOG_DATA at once. The log being written in flight can be
  downloaded too: its size is taken at the request.
- LOG_REQUEST_END stops the transfer; LOG_ERASE deletes every log but the one being written.

Sending runs at wall-clock speed whatever the lockstep pacing (DESIGN.md 'Time'): a burst
answers the request at once, the rest goes out from the 50 Hz ticker at LOG_MSGS_PER_MS on the
endpoint's clock (180 kB/s of file), so the loop is never held up for long. Faster, MAVProxy
(Python, one message at a time) fell behind and its socket dropped a quarter of the messages.
"""
from __future__ import annotations

import os
from collections import deque

from pymavlink.dialects.v20 import common as mavlink

CHUNK = 90
LOG_MSGS_PER_MS = 2.0
LOG_BURST = 64


class _Transfer:
    """One log being sent: its bytes, the range being sent (``end`` None between ranges) and the
    ranges asked for after it."""
    __slots__ = ("log_id", "data", "ofs", "start", "end", "ranges", "credit", "last_us", "ep")

    def __init__(self, log_id, data, ep):
        self.log_id, self.data, self.ep = log_id, data, ep
        self.ofs, self.start, self.end, self.ranges = 0, 0, None, deque()
        self.credit, self.last_us = float(LOG_BURST), ep.now_us()

    def ask(self, ofs: int, count: int) -> None:
        end = min(len(self.data), ofs + count)
        self.ranges.append((min(ofs, end), end))


class LogTransferService:
    """Serves the ``*.ulg`` files of ``log_dir``; ``writing()`` is the path of the log open now (or None)."""

    def __init__(self, log_dir: str, router, writing=lambda: None):
        self.log_dir = log_dir
        self.router = router
        self.writing = writing
        self.transfer: _Transfer | None = None

    def register(self) -> None:
        r = self.router
        r.register("LOG_REQUEST_LIST", self._list)
        r.register("LOG_REQUEST_DATA", self._data)
        r.register("LOG_REQUEST_END", self._end)
        r.register("LOG_ERASE", self._erase)
        r.add_ticker(self.tick)

    def logs(self) -> list[str]:
        """The log files, oldest first: id k is logs()[k - 1]."""
        try:
            names = sorted(n for n in os.listdir(self.log_dir) if n.endswith(".ulg"))
        except FileNotFoundError:
            return []
        return [os.path.join(self.log_dir, n) for n in names]

    def _list(self, msg, ep) -> None:
        logs = self.logs()
        if not logs:
            ep.send(mavlink.MAVLink_log_entry_message(0, 0, 0, 0, 0))
            return
        n = len(logs)
        for log_id in range(max(1, msg.start), min(n, msg.end) + 1):
            st = os.stat(logs[log_id - 1])
            ep.send(mavlink.MAVLink_log_entry_message(log_id, n, n, int(st.st_mtime), st.st_size))

    def _data(self, msg, ep) -> None:
        logs = self.logs()
        if not 1 <= msg.id <= len(logs):
            ep.send(mavlink.MAVLink_log_data_message(msg.id, msg.ofs, 0, bytes(CHUNK)))
            return
        job = self.transfer
        if job is None or job.log_id != msg.id or job.ep is not ep:
            with open(logs[msg.id - 1], "rb") as f:
                job = self.transfer = _Transfer(msg.id, f.read(), ep)
        job.ask(msg.ofs, msg.count)
        self.tick(0)

    def tick(self, now_us: int) -> None:
        job = self.transfer
        if job is None:
            return
        t = job.ep.now_us()
        job.credit = min(job.credit + (t - job.last_us) * LOG_MSGS_PER_MS * 1e-3, LOG_BURST)
        job.last_us = t
        while job.credit >= 1.0:
            if job.end is None:                      # between ranges: the next one, or done
                if not job.ranges:
                    self.transfer = None
                    return
                job.ofs, job.end = job.ranges.popleft()
                job.start = job.ofs
            if job.ofs < job.end:
                chunk = job.data[job.ofs: min(job.ofs + CHUNK, job.end)]
                job.ep.send(mavlink.MAVLink_log_data_message(job.log_id, job.ofs, len(chunk),
                                                             chunk.ljust(CHUNK, b"\0")))
                job.ofs += len(chunk)
            else:                                    # the range is sent; one asked at the end of the file: say so
                if job.start == job.end == len(job.data):
                    job.ep.send(mavlink.MAVLink_log_data_message(job.log_id, job.end, 0, bytes(CHUNK)))
                job.end = None
            job.credit -= 1.0

    def _end(self, msg, ep) -> None:
        self.transfer = None

    def _erase(self, msg, ep) -> None:
        self.transfer = None
        writing = self.writing()
        for path in self.logs():
            if path != writing:
                os.remove(path)
