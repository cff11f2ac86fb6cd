"""The ULog writer (vocab/ulog.py) read back by pyulog, PX4's own reader: header, info, formats,
parameters (initial and changed), data field by field, logged strings, and files cut anywhere."""
from __future__ import annotations

import math
import os

import pytest
from pyulog import ULog

from vocab.ulog import ULogWriter

TOPICS = {"vehicle_attitude": [("double", "roll"), ("double", "pitch"), ("float[4]", "q"), ("int32_t", "mode")],
          "battery_status": [("double", "voltage")]}


def write(path, n=1000, flush_every_us=500_000):
    w = ULogWriter(str(path), 1000, TOPICS, info={"sys_name": "pysitl", "sim_seed": 5, "k": 1.5},
                   params={"MC_ROLL_P": 6.5, "SYS_AUTOSTART": 4001}, flush_every_us=flush_every_us)
    for k in range(n):
        t = 1000 + 4000 * k
        w.data("vehicle_attitude", t, (0.001 * k, -0.5 * k, 1.0, 0.0, 0.0, k / 8, k % 3))
        if k % 10 == 0:
            w.data("battery_status", t, (12.6 - 1e-3 * k,))
        if k == 500:
            w.text(4, t, "Low battery")
            w.param("MC_ROLL_P", 7.25)
        w.tick(t)
    return w


def test_pyulog_reads_every_field_as_written(tmp_path):
    w = write(tmp_path / "a.ulg")
    w.close()
    log = ULog(str(tmp_path / "a.ulg"))
    assert not log.file_corruption
    assert log.start_timestamp == 1000
    assert log.msg_info_dict == {"sys_name": "pysitl", "sim_seed": 5, "k": 1.5}
    assert log.initial_parameters == {"MC_ROLL_P": 6.5, "SYS_AUTOSTART": 4001}
    assert log.changed_parameters == [(2001000, "MC_ROLL_P", 7.25)]
    assert [(m.log_level_str(), m.timestamp, m.message) for m in log.logged_messages] == [
        ("WARNING", 2001000, "Low battery")]
    att = log.get_dataset("vehicle_attitude").data
    assert len(att["timestamp"]) == 1000
    k = 777
    assert (att["timestamp"][k], att["roll"][k], att["pitch"][k], att["mode"][k]) == (1000 + 4000 * k, 0.777,
                                                                                       -388.5, 0)
    assert [att[f"q[{i}]"][k] for i in range(4)] == [1.0, 0.0, 0.0, k / 8]
    bat = log.get_dataset("battery_status").data
    assert len(bat["voltage"]) == 100 and bat["voltage"][50] == pytest.approx(12.1)


def test_a_file_cut_anywhere_reads_up_to_its_last_whole_message(tmp_path):
    write(tmp_path / "a.ulg").close()
    data = (tmp_path / "a.ulg").read_bytes()
    counts = []
    for cut in (len(data) // 3, len(data) // 3 + 5, len(data) - 1):
        (tmp_path / "cut.ulg").write_bytes(data[:cut])
        att = ULog(str(tmp_path / "cut.ulg")).get_dataset("vehicle_attitude").data
        counts.append(len(att["timestamp"]))
        assert list(att["timestamp"]) == [1000 + 4000 * k for k in range(len(att["timestamp"]))]
    assert counts[0] > 300 and counts[1] >= counts[0] and counts[2] >= 998


def test_what_is_on_disk_before_close_is_all_but_the_last_flush_period(tmp_path):
    """Never closed (the writer killed): the file holds the samples up to the last flush, at most
    flush_every_us of log time before the last sample."""
    w = write(tmp_path / "a.ulg", n=1000, flush_every_us=500_000)
    on_disk = ULog(str(tmp_path / "a.ulg")).get_dataset("vehicle_attitude").data["timestamp"]
    assert 1000 + 4000 * 999 - on_disk[-1] <= 500_000
    assert os.path.getsize(tmp_path / "a.ulg") == w.bytes_written
    w.close()


def test_info_strings_are_sized_to_their_value_and_nan_survives(tmp_path):
    w = ULogWriter(str(tmp_path / "b.ulg"), 0, {"t": [("double", "x")]}, info={"ver_sw": "0.1.0+47af95a"})
    w.data("t", 10, (math.nan,))
    w.close()
    log = ULog(str(tmp_path / "b.ulg"))
    assert log.msg_info_dict["ver_sw"] == "0.1.0+47af95a"
    assert math.isnan(log.get_dataset("t").data["x"][0])
