"""The fast HIL framing is byte-identical to pymavlink and survives bad input."""
import os
import random

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from vocab.hil_codec import HIL_ACTUATOR_CONTROLS, HIL_SENSOR, StreamParser  # noqa: E402


class _Sink:
    def write(self, data):
        pass


def _mav():
    return mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=51)


def test_encode_matches_pymavlink_bytes():
    mav = _mav()
    ref = mav.hil_sensor_encode(123456, 0.1, -0.2, -9.8, 0.01, 0.02, -0.03, 0.21, 0.01, 0.43,
                                955.9, 0.0, 488.0, 15.0, 0x1fff, 0).pack(mav)
    ours = HIL_SENSOR.encode(ref[4], 1, 51, 123456, 0.1, -0.2, -9.8, 0.01, 0.02, -0.03, 0.21, 0.01, 0.43,
                             955.9, 0.0, 488.0, 15.0, 0x1fff, 0)
    assert ours == ref
    controls = [0.5, 0.25, 0.0, 1.0] + [0.0] * 12
    ref = mav.hil_actuator_controls_encode(42, controls, 129, 1).pack(mav)
    assert HIL_ACTUATOR_CONTROLS.encode(ref[4], 1, 51, 42, controls, 129, 1) == ref


def test_decode_matches_pymavlink_fields_and_falls_back_for_other_types():
    mav = _mav()
    frames = [
        mav.hil_gps_encode(5, 3, 473977420, 85455940, 488000, 10, 15, 12, 1, -2, 3, 9000, 12).pack(mav),
        mav.heartbeat_encode(2, 0, 0, 0, 0).pack(mav),
        mav.hil_actuator_controls_encode(9, [0.1] * 16, 129, 1).pack(mav),
    ]
    msgs = StreamParser().parse(b"".join(frames))
    assert [m.get_type() for m in msgs] == ["HIL_GPS", "HEARTBEAT", "HIL_ACTUATOR_CONTROLS"]
    gps, act = msgs[0], msgs[2]
    assert (gps.lat, gps.lon, gps.alt, gps.vn, gps.ve, gps.vd, gps.satellites_visible) == \
        (473977420, 85455940, 488000, 1, -2, 3, 12)
    assert act.mode == 129 and act.flags == 1 and len(act.controls) == 16
    assert abs(act.controls[15] - 0.1) < 1e-7 and act.get_srcSystem() == 1


def test_split_frames_corrupt_crc_and_garbage_are_handled():
    good = [HIL_SENSOR.encode(i, 1, 51, i, *([0.5] * 13), 0x3f, 0) for i in range(50)]
    stream = bytearray()
    rng = random.Random(1)
    expected = []
    for i, frame in enumerate(good):
        stream += bytes(rng.randrange(256) for _ in range(rng.randrange(5)))  # line noise
        if i % 7 == 3:
            bad = bytearray(frame)
            bad[20] ^= 0xFF          # corrupt the payload: CRC must reject it
            stream += bad
        else:
            stream += frame
            expected.append(i)
    parser = StreamParser()
    got = []
    pos = 0
    while pos < len(stream):                 # arbitrary recv() boundaries
        k = rng.randrange(1, 90)
        got += [m.time_usec for m in parser.parse(bytes(stream[pos:pos + k])) if m.get_type() == "HIL_SENSOR"]
        pos += k
    assert got == expected
    assert parser.bad_frames >= 7


def test_a_non_finite_sensor_group_is_dropped_and_counted_the_tick_still_runs():
    """A broken simulator's NaN gyro or inf pressure: that group's topic is not
    published (it goes stale for the health monitor), the others are, and
    the sample is still a tick of the loop."""
    import math

    from fcc.links.hil import SimLink
    from fcc.topics import Bus, SensorBaro, SensorImu, SensorMag
    bus = Bus()
    link = SimLink(bus)
    mav = _mav()
    frame = mav.hil_sensor_encode(4000, 0.1, -0.2, -9.8, 0.01, math.nan, -0.03, 0.21, 0.01, 0.43,
                                  955.9, 0.0, 488.0, 15.0, 0x1fff, 0).pack(mav)
    msgs = list(StreamParser().parse(frame))
    assert link._handle(msgs[0]) is True
    assert bus.get(SensorImu) is None and bus.get(SensorMag).t_us == 4000 and bus.get(SensorBaro) is not None
    assert link.bad_samples == 1
    frame = mav.hil_sensor_encode(8000, 0.1, -0.2, -9.8, 0.01, 0.02, -0.03, 0.21, 0.01, 0.43,
                                  math.inf, 0.0, 488.0, 15.0, 0x1fff, 0).pack(mav)
    assert link._handle(list(StreamParser().parse(frame))[0]) is True
    assert bus.get(SensorImu).t_us == 8000 and bus.get(SensorBaro).t_us == 4000
    assert link.bad_samples == 2 and link.ticks == 2
