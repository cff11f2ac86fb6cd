"""gcs_tools' mission client against a scripted fake vehicle (no SITL).

The fake speaks just enough of the mission protocol, with the faults the
devguide's client must survive: a lost MISSION_COUNT, legacy
MISSION_REQUEST, a NACK, silence. Port ports.gcs(69) (instance 69).
"""
from __future__ import annotations

import threading
import time

import pytest
from pymavlink import mavutil

from conftest import inst
from gcs_tools.link import Link, default_url
from gcs_tools.mission_client import MissionClient, MissionError
from vocab import ports
from vocab.mission_items import MissionItem

C = mavutil.mavlink
INSTANCE = inst(69)
ITEMS = [MissionItem(0, 3, C.MAV_CMD_NAV_TAKEOFF, z=10.0),
         MissionItem(1, 3, C.MAV_CMD_NAV_WAYPOINT, x=473977420, y=85455940, z=10.0),
         MissionItem(2, 2, C.MAV_CMD_NAV_RETURN_TO_LAUNCH)]


class FakeVehicle(threading.Thread):
    """Heartbeats, and mission uploads with scripted faults: ``drop_counts``
    MISSION_COUNTs ignored, requests as legacy MISSION_REQUEST, ``nack`` =
    (seq, result) answered to that item, ``silent`` = never answers."""

    def __init__(self, drop_counts=0, nack=None, silent=False):
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{ports.gcs(INSTANCE)}", source_system=1,
                                               source_component=1)
        self.drop_counts, self.nack, self.silent = drop_counts, nack, silent
        self.counts_seen = 0
        self.items = []
        self.count = 0
        self.done = threading.Event()

    def run(self):
        next_hb = 0.0
        while not self.done.is_set():
            if time.monotonic() >= next_hb:
                self.conn.mav.heartbeat_send(C.MAV_TYPE_QUADROTOR, C.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
                next_hb = time.monotonic() + 0.2
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is not None and not self.silent:
                self.handle(msg)

    def handle(self, msg):
        kind, mav = msg.get_type(), self.conn.mav
        if kind == "MISSION_COUNT":
            self.counts_seen += 1
            if self.counts_seen > self.drop_counts:
                self.count, self.items = msg.count, []
                mav.mission_request_send(255, 190, 0, 0)
        elif kind == "MISSION_ITEM_INT" and msg.seq == len(self.items):
            self.items.append(MissionItem.from_msg(msg))
            mav.statustext_send(C.MAV_SEVERITY_INFO, f"got item {msg.seq}".encode())
            if self.nack is not None and self.nack[0] == msg.seq:
                mav.mission_ack_send(255, 190, self.nack[1], 0)
            elif len(self.items) < self.count:
                mav.mission_request_send(255, 190, len(self.items), 0)
            else:
                mav.mission_ack_send(255, 190, C.MAV_MISSION_ACCEPTED, 0)

    def stop(self):
        self.done.set()
        self.join()
        self.conn.close()


@pytest.fixture
def vehicle_and_link(request):
    fake = FakeVehicle(**getattr(request, "param", {}))
    fake.start()
    link = Link.connect(default_url(INSTANCE), timeout_s=5.0)
    yield fake, link
    link.close()
    fake.stop()


@pytest.mark.parametrize("vehicle_and_link", [{"drop_counts": 2}], indirect=True)
def test_upload_resends_count_and_answers_legacy_requests(vehicle_and_link):
    fake, link = vehicle_and_link
    MissionClient(link, timeout_s=0.2).upload(ITEMS)
    assert fake.counts_seen == 3
    assert fake.items == ITEMS


@pytest.mark.parametrize("vehicle_and_link", [{}], indirect=True)
def test_messages_the_upload_did_not_want_stay_in_the_backlog(vehicle_and_link):
    fake, link = vehicle_and_link
    MissionClient(link).upload(ITEMS)
    texts = [m.text for m in link.take("STATUSTEXT")]
    assert texts == ["got item 0", "got item 1", "got item 2"]


@pytest.mark.parametrize("vehicle_and_link", [{"nack": (1, C.MAV_MISSION_INVALID_PARAM5_X)}], indirect=True)
def test_nack_names_the_item_and_the_result(vehicle_and_link):
    _, link = vehicle_and_link
    with pytest.raises(MissionError, match=r"item 1 \(NAV_WAYPOINT\) refused, MAV_MISSION_INVALID_PARAM5_X"):
        MissionClient(link).upload(ITEMS)


@pytest.mark.parametrize("vehicle_and_link", [{"silent": True}], indirect=True)
def test_silent_vehicle_gives_up_after_the_retries(vehicle_and_link):
    fake, link = vehicle_and_link
    client = MissionClient(link, timeout_s=0.05, retries=5)
    start = time.monotonic()
    with pytest.raises(MissionError, match="MISSION_COUNT: no answer after 5 retries"):
        client.upload(ITEMS)
    assert 0.3 <= time.monotonic() - start < 5.0                     # 6 sends x 0.05 s, slack for a loaded machine
    with pytest.raises(MissionError, match="download: MISSION_REQUEST_LIST: no answer"):
        client.download()
