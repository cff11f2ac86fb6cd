"""The MAVLink log protocol service (fcc/services/log_transfer.py) on a fake endpoint: the list,
a whole download, missing ranges asked for together, an unknown id, erase sparing the open log."""
from __future__ import annotations

from types import SimpleNamespace as NS

from fcc.services.log_transfer import CHUNK, LogTransferService


class Endpoint:
    def __init__(self):
        self.sent, self.t_us = [], 0

    def send(self, msg):
        self.sent.append(msg)

    def now_us(self):
        return self.t_us


class Router:
    def __init__(self):
        self.handlers, self.tickers = {}, []

    def register(self, name, handler):
        self.handlers[name] = handler

    def add_ticker(self, fn):
        self.tickers.append(fn)


def service(tmp_path, sizes=(1000, 2 * CHUNK), writing=None):
    for k, size in enumerate(sizes, 1):
        (tmp_path / f"{k:04d}.ulg").write_bytes(bytes((k + i) % 256 for i in range(size)))
    router = Router()
    svc = LogTransferService(str(tmp_path), router, writing=lambda: writing)
    svc.register()
    return svc, router.handlers, Endpoint()


def pump(svc, ep, seconds=1.0):
    for _ in range(int(seconds * 50)):
        ep.t_us += 20_000
        svc.tick(ep.t_us)


def file_from(messages, log_id):
    data = {}
    for m in messages:
        if m.get_type() == "LOG_DATA" and m.id == log_id and m.count:
            data[m.ofs] = bytes(m.data[:m.count])
    return b"".join(data[k] for k in sorted(data))


def test_the_list_names_every_log_oldest_first_with_its_size(tmp_path):
    svc, h, ep = service(tmp_path)
    h["LOG_REQUEST_LIST"](NS(start=0, end=0xFFFF), ep)
    assert [(m.id, m.num_logs, m.last_log_num, m.size) for m in ep.sent] == [(1, 2, 2, 1000), (2, 2, 2, 180)]


def test_no_logs_is_one_entry_with_num_logs_zero(tmp_path):
    svc, h, ep = service(tmp_path, sizes=())
    h["LOG_REQUEST_LIST"](NS(start=0, end=0xFFFF), ep)
    assert [(m.id, m.num_logs) for m in ep.sent] == [(0, 0)]


def test_a_download_is_the_file_and_a_request_at_its_end_a_count_zero_message(tmp_path):
    """No count-0 message after the last chunk (MAVProxy would take it as the end even with a
    chunk lost); a request that starts at the end gets one (how MAVProxy asks, after a last chunk
    of exactly 90 bytes, whether there is more)."""
    svc, h, ep = service(tmp_path)
    for log_id, size in ((1, 1000), (2, 180)):
        ep.sent.clear()
        h["LOG_REQUEST_DATA"](NS(id=log_id, ofs=0, count=0xFFFFFFFF), ep)
        pump(svc, ep)
        assert file_from(ep.sent, log_id) == (tmp_path / f"{log_id:04d}.ulg").read_bytes()
        assert all(m.count for m in ep.sent)
        ep.sent.clear()
        h["LOG_REQUEST_DATA"](NS(id=log_id, ofs=size, count=0xFFFFFFFF), ep)
        pump(svc, ep)
        assert [(m.ofs, m.count) for m in ep.sent] == [(size, 0)]


def test_missing_ranges_asked_for_together_are_all_sent(tmp_path):
    svc, h, ep = service(tmp_path)
    for ofs in (90, 450, 900):                  # what MAVProxy asks for after losses
        h["LOG_REQUEST_DATA"](NS(id=1, ofs=ofs, count=CHUNK), ep)
    pump(svc, ep)
    data = (tmp_path / "0001.ulg").read_bytes()
    assert sorted((m.ofs, bytes(m.data[:m.count])) for m in ep.sent) == [(k, data[k:k + CHUNK]) for k in (90, 450, 900)]


def test_an_unknown_log_gets_a_count_zero_answer_and_erase_spares_the_open_log(tmp_path):
    svc, h, ep = service(tmp_path, writing=str(tmp_path / "0002.ulg"))
    h["LOG_REQUEST_DATA"](NS(id=7, ofs=0, count=100), ep)
    assert [(m.id, m.count) for m in ep.sent] == [(7, 0)]
    h["LOG_ERASE"](NS(), ep)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0002.ulg"]


class LossyLink:
    """gcs_tools' LogClient talking to the service in process, every 7th LOG_DATA of the first
    pass lost on the way (UDP under load)."""

    target_system = target_component = 1

    def __init__(self, svc, handlers, ep):
        self.svc, self.handlers, self.ep, self.inbox, self.sent_data = svc, handlers, ep, [], 0
        ep.send = self._from_vehicle

    def _from_vehicle(self, msg):
        if msg.get_type() == "LOG_DATA":
            self.sent_data += 1
            if self.sent_data <= 12 and self.sent_data % 7 == 0:
                return
        self.inbox.append(msg)

    def send(self, msg):
        handler = self.handlers.get(msg.get_type())
        if handler is not None:
            handler(msg, self.ep)

    def recv(self, types, timeout_s, cond=None):
        types = (types,) if isinstance(types, str) else types
        for _ in range(10):
            for m in self.inbox:
                if m.get_type() in types and (cond is None or cond(m)):
                    self.inbox.remove(m)
                    return m
            self.ep.t_us += 20_000
            self.svc.tick(self.ep.t_us)
        return None

    def flush(self, types):
        self.inbox = [m for m in self.inbox if m.get_type() not in types]


def test_our_client_asks_again_for_what_was_lost_and_gets_the_file_whole(tmp_path):
    from gcs_tools.log_client import LogClient
    svc, h, ep = service(tmp_path, sizes=(2000,))
    link = LossyLink(svc, h, ep)
    out = tmp_path / "got.bin"
    assert LogClient(link).download(1, str(out)) == 2000
    assert out.read_bytes() == (tmp_path / "0001.ulg").read_bytes()
    assert link.sent_data > 23                        # 23 chunks, and the lost ones again
