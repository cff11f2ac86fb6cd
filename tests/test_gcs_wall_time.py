"""The ground-station link answers in wall time, however the lockstep is paced.

At speed 1 a real ground station's messages are served as they arrive
(fcc/services/router.py, Router.serve), not once per 50 Hz GCS tick of
simulated time: a 500-item mission upload, which the tick-bound design took
10 s of FCC time for (one MISSION_REQUEST per tick), takes a fraction of a
second. Streams run at the rate asked, up to the loop's 250 Hz, measured
on the FCC's own clock (ATTITUDE.time_boot_ms); faster is refused.
"""
import pytest
from pymavlink.dialects.v20 import common as C

from conftest import inst, mavlink_client
from vocab import ports
from test_mission_protocol import GOOD, upload



def _fcc_ms(conn) -> int:
    m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=10)
    assert m is not None, "no ATTITUDE"
    return m.time_boot_ms


@pytest.fixture
def gcs_at_speed_1(sitl_factory):
    n = inst(90)
    sitl_factory(n, speed=1.0)
    conn = mavlink_client(n, ports.gcs, sysid=250)
    assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=60), "no heartbeat"
    yield conn
    conn.close()


def test_a_500_item_upload_is_not_paced_by_the_50_hz_gcs_task(gcs_at_speed_1):
    conn = gcs_at_speed_1
    items = [GOOD[0]] + [C.MAVLink_mission_item_int_message(1, 1, seq, 6, 16, 0, 1, 0, 0, 0, float("nan"),
                                                            473977420 + seq, 85455940, 10.0, 0)
                         for seq in range(1, 500)]
    before = _fcc_ms(conn)
    assert upload(conn, items) == C.MAV_MISSION_ACCEPTED
    after = _fcc_ms(conn)
    assert after - before < 2000        # tick-bound: 500 requests at 50 Hz = 10 000 ms


def test_attitude_at_200_hz_and_faster_than_the_loop_refused(sitl_factory):
    """A scripted ground station on the simulated clock, so the rate is the
    scheduler's, not what a loaded host lets a wall-clock link keep (under a
    busy loop a wall-clock 200 Hz stream lost ticks: 172 Hz on the FCC's clock)."""
    from gcs_tools.simgcs import SimClockGcs
    n = inst(91)
    sitl_factory(n, gcs_on_sim_clock=True)
    gcs = SimClockGcs(n)
    stamps, absorb = [], gcs._absorb

    def count(msg):
        if msg.get_type() == "ATTITUDE":
            stamps.append(msg.time_boot_ms)
        absorb(msg)
    gcs._absorb = count
    try:
        gcs.wait_heartbeat()
        assert gcs.command_ok(C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_ATTITUDE, 5000) == C.MAV_RESULT_ACCEPTED
        gcs.hold(0.5)
        stamps.clear()
        gcs.hold(2.0)
        rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000)
        assert rate == pytest.approx(200, rel=0.01)
        assert gcs.command_ok(C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_ATTITUDE, 1000) == C.MAV_RESULT_DENIED
    finally:
        gcs.close()
