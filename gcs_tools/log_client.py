"""The ground-station side of the MAVLink log protocol (devguide 'Onboard Log Download').

On a :class:`gcs_tools.link.Link`:

- ``entries()``: LOG_REQUEST_LIST (all ids) -> the LOG_ENTRY of each log, until ``num_logs`` of
  them arrived (the list is asked for again, at most ``retries`` times, while some are missing);
  an empty list when the vehicle has none.
- ``download(log_id, path)``: LOG_REQUEST_DATA for the whole log, the LOG_DATA written where
  their ``ofs`` says; when the data stop with holes (UDP lost some) each hole is asked for again,
  as MAVProxy does; done when every byte up to the size LOG_ENTRY gave, or up to a count-0
  LOG_DATA, is in. Then LOG_REQUEST_END. The file is written to ``path`` only when whole.
- ``erase()``: LOG_ERASE (no answer in the protocol).
"""
from __future__ import annotations

import os

from gcs_tools.errors import GcsError
from gcs_tools.link import mavlink as C

LOG_MESSAGES = ("LOG_ENTRY", "LOG_DATA")
ALL = 0xFFFF
TO_END = 0xFFFFFFFF


class LogDownloadError(GcsError):
    """The vehicle has no such log, or stopped sending it."""


class LogClient:
    def __init__(self, link, timeout_s: float = 1.5, retries: int = 5):
        self.link = link
        self.timeout_s = timeout_s
        self.retries = retries

    @property
    def _target(self):
        return self.link.target_system, self.link.target_component

    def entries(self) -> list:
        """The LOG_ENTRY of every log on the vehicle, by id."""
        self.link.flush(LOG_MESSAGES)
        found, total = {}, None
        for _ in range(self.retries + 1):
            self.link.send(C.MAVLink_log_request_list_message(*self._target, 0, ALL))
            while (m := self.link.recv("LOG_ENTRY", self.timeout_s)) is not None:
                total = m.num_logs
                if m.num_logs:
                    found[m.id] = m
                if len(found) >= total:
                    return [found[k] for k in sorted(found)]
        if total is None:
            raise LogDownloadError(f"no LOG_ENTRY within {self.timeout_s:g} s ({self.retries} retries)")
        raise LogDownloadError(f"the vehicle lists {total} logs, {len(found)} arrived")

    def download(self, log_id: int, path: str, size: int | None = None) -> int:
        """Log ``log_id`` into ``path``; its size in bytes."""
        if size is None:
            entry = next((e for e in self.entries() if e.id == log_id), None)
            if entry is None:
                raise LogDownloadError(f"the vehicle has no log {log_id}")
            size = entry.size
        self.link.flush(LOG_MESSAGES)
        chunks, end, received = {}, size, 0
        self._ask(log_id, 0, TO_END)
        for _ in range(self.retries + 1):
            while (m := self.link.recv("LOG_DATA", self.timeout_s, lambda d: d.id == log_id)) is not None:
                if m.count == 0:
                    end = min(end, m.ofs)
                elif m.ofs not in chunks:      # chunks never overlap: each request starts where one ends
                    chunks[m.ofs] = bytes(m.data[:m.count])
                    received += m.count
                if received >= end and not self._holes(chunks, end):
                    return self._finish(chunks, end, path)
            for ofs, count in self._holes(chunks, end):
                self._ask(log_id, ofs, count)
        raise LogDownloadError(f"log {log_id}: {len(self._holes(chunks, end))} ranges still missing after "
                               f"{self.retries} retries")

    def erase(self) -> None:
        self.link.send(C.MAVLink_log_erase_message(*self._target))

    def _ask(self, log_id: int, ofs: int, count: int) -> None:
        self.link.send(C.MAVLink_log_request_data_message(*self._target, log_id, ofs, count))

    @staticmethod
    def _holes(chunks: dict, end: int) -> list:
        """The (ofs, count) ranges below ``end`` no chunk covers."""
        holes, at = [], 0
        for ofs in sorted(chunks):
            if ofs > at:
                holes.append((at, ofs - at))
            at = max(at, ofs + len(chunks[ofs]))
        if at < end:
            holes.append((at, end - at))
        return holes

    def _finish(self, chunks: dict, end: int, path: str) -> int:
        self.link.send(C.MAVLink_log_request_end_message(*self._target))
        data = b"".join(chunks[k] for k in sorted(chunks))[:end]
        tmp = path + ".part"
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
        return len(data)
