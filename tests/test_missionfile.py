"""Mission files (gcs_tools/missionfile.py): QGC WPL 110 and QGC .plan.

No SITL: round trips of both formats, the home-row rule, every error path
(with its line number), and the bundled missions/ (load, agree with their
generator byte for byte, pass the FCC's upload validation).
"""
from __future__ import annotations

import json
import math

import pytest
from pymavlink import mavwp

from gcs_tools import example_missions, missionfile
from gcs_tools.missionfile import Home, MissionFileError, float32
from vocab.mission_items import MissionItem

C = missionfile.mavlink
NAN = math.nan
HOME = Home(473977420, 85455940, 488.0)
REL, GLOBAL, MISSION, LOCAL = 3, 0, 2, 1


def same(a, b) -> bool:
    """Item lists equal, NaN included (repr writes NaN as nan on both sides)."""
    return repr(list(a)) == repr(list(b))


def numbered(items) -> list:
    return [MissionItem(**{**i.as_dict(), "seq": n}) for n, i in enumerate(items)]


# A mission touching every case: NaN yaw, 'here' takeoff, negative and
# sub-degree coordinates, a non-float32 altitude, LOCAL_NED (x/y in m x 1e4),
# a DO_ item in frame MISSION, a DO_JUMP, autocontinue 0.
ITEMS = numbered([
    MissionItem(0, REL, C.MAV_CMD_NAV_TAKEOFF, param4=NAN, z=10.0),
    MissionItem(0, REL, C.MAV_CMD_NAV_WAYPOINT, 2.0, 0.5, 0.0, NAN, x=473977421, y=85455949, z=float32(10.1)),
    MissionItem(0, GLOBAL, C.MAV_CMD_NAV_WAYPOINT, param4=90.0, x=-338567890, y=-1512150000, z=500.0),
    MissionItem(0, LOCAL, C.MAV_CMD_NAV_WAYPOINT, x=-123456, y=7, z=-5.0),
    MissionItem(0, MISSION, C.MAV_CMD_DO_CHANGE_SPEED, 1.0, 5.0, -1.0),
    MissionItem(0, MISSION, C.MAV_CMD_DO_JUMP, 1.0, 2.0),
    MissionItem(0, REL, C.MAV_CMD_NAV_LOITER_TIME, 3.0, 0.0, 0.0, NAN, x=1, y=-1, z=2.0, autocontinue=0),
    MissionItem(0, MISSION, C.MAV_CMD_NAV_RETURN_TO_LAUNCH),
])


def wpl(*rows: str) -> str:
    return "\n".join(["QGC WPL 110", *rows]) + "\n"


def row(*cols) -> str:
    return "\t".join(str(c) for c in cols)


def write_text(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(tmp_path, name: str, text: str) -> MissionFileError:
    path = write_text(tmp_path, name, text)
    with pytest.raises(MissionFileError) as info:
        missionfile.read(path)
    return info.value


# -- round trips --

@pytest.mark.parametrize("ext", [".waypoints", ".plan", ".txt"])
@pytest.mark.parametrize("home", [HOME, None])
def test_round_trip_is_exact(tmp_path, ext, home):
    path = tmp_path / f"m{ext}"
    missionfile.write(path, ITEMS, home)
    plan = missionfile.read(path)
    assert same(plan.items, ITEMS)
    assert plan.home == home


def test_values_are_read_as_the_float32_the_wire_carries(tmp_path):
    """A file's 10.1 is what a download gives back; written back as '10.1'."""
    path = write_text(tmp_path, "a.waypoints", wpl(row(0, 0, 3, 16, 0.1, 0, 0, 0, 47.5, 8.5, 10.1, 1)))
    item = missionfile.read(path).items[0]
    assert item.z == float32(10.1) != 10.1 and item.param1 == float32(0.1)
    assert "\t0.1\t" in missionfile.format_wpl([item]) and "\t10.1\t" in missionfile.format_wpl([item])


def test_coordinates_are_degE7_exact(tmp_path):
    path = write_text(tmp_path, "a.waypoints", wpl(row(0, 0, 3, 16, 0, 0, 0, 0, "-0.0000001", "179.9999999", 5, 1),
                                                   row(1, 0, 3, 16, 0, 0, 0, 0, "47.39774205", "8.5455940", 5, 1)))
    items = missionfile.read(path).items
    assert (items[0].x, items[0].y) == (-1, 1799999999)
    assert (items[1].x, items[1].y) == (473977420, 85455940)   # 8 decimals round to degE7 (half to even)
    assert "\t-0.0000001\t179.9999999\t" in missionfile.format_wpl(items)


def test_pymavlink_reads_our_waypoints_file(tmp_path):
    path = tmp_path / "m.waypoints"
    missionfile.write(path, ITEMS, HOME)
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    assert loader.count() == len(ITEMS) + 1                     # + the home row
    assert (loader.wp(0).frame, loader.wp(0).command) == (GLOBAL, C.MAV_CMD_NAV_WAYPOINT)
    assert loader.wp(2).x == pytest.approx(47.3977421)


def test_plan_written_the_way_qgc_reads_it(tmp_path):
    """doJumpId numbers items from 1 (home is 0), DO_JUMP param1 names one,
    NaN is null, plannedHomePosition is [lat, lon, alt]."""
    doc = json.loads(missionfile.format_plan(ITEMS, HOME))
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and doc["mission"]["version"] == 2
    items = doc["mission"]["items"]
    assert [i["doJumpId"] for i in items] == list(range(1, len(ITEMS) + 1))
    assert items[5]["command"] == C.MAV_CMD_DO_JUMP and items[5]["params"][0] == 2   # item 1 has doJumpId 2
    assert items[0]["params"][3] is None
    assert doc["mission"]["plannedHomePosition"] == [47.397742, 8.545594, 488.0]


def test_plan_from_qgc(tmp_path):
    """QGC's extra keys are ignored; DO_JUMP resolves through doJumpId."""
    qgc = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl", "mission": {
        "firmwareType": 12, "version": 2, "plannedHomePosition": [47.3977419, 8.5455938, 488.1],
        "items": [
            {"AMSLAltAboveTerrain": None, "Altitude": 10, "AltitudeMode": 1, "autoContinue": True, "command": 22,
             "doJumpId": 1, "frame": 3, "params": [0, 0, 0, None, 47.3977419, 8.5455938, 10], "type": "SimpleItem"},
            {"autoContinue": True, "command": 16, "doJumpId": 2, "frame": 3,
             "params": [0, 0, 0, None, 47.398, 8.546, 10], "type": "SimpleItem"},
            {"autoContinue": True, "command": 177, "doJumpId": 3, "frame": 2,
             "params": [2, 3, 0, 0, None, None, None], "type": "SimpleItem"}]}}
    plan = missionfile.read(write_text(tmp_path, "q.plan", json.dumps(qgc)))
    assert [i.seq for i in plan.items] == [0, 1, 2]
    assert plan.items[2].param1 == 1.0 and plan.items[2].param2 == 3.0          # jump to item 1
    assert (plan.items[2].x, plan.items[2].y) == (0, 0) and math.isnan(plan.items[2].z)
    assert plan.home == Home(473977419, 85455938, float32(488.1))


# -- the home row --

def test_home_row_is_stripped_and_returned(tmp_path):
    """Mission Planner's shape: CURRENT 1 on the home row; DO_JUMP targets count rows."""
    path = write_text(tmp_path, "h.waypoints", wpl(
        row(0, 1, 0, 16, 0, 0, 0, 0, "47.3977420", "8.5455940", 488, 1),
        row(1, 0, 3, 22, 0, 0, 0, 0, 0, 0, 10, 1),
        row(2, 0, 3, 16, 0, 0, 0, 0, "47.3980000", "8.5460000", 10, 1),
        row(3, 0, 2, 177, 2, 1, 0, 0, 0, 0, 0, 1)))
    plan = missionfile.read(path)
    assert plan.home == HOME
    assert [(i.seq, i.command) for i in plan.items] == [(0, 22), (1, 16), (2, 177)]
    assert plan.items[2].param1 == 1.0                          # row 2 = item 1


@pytest.mark.parametrize("current, command", [(0, 16), (1, 0)])
def test_other_home_row_shapes(tmp_path, current, command):
    """ArduPilot autotest writes CURRENT 0; older Mission Planner command 0."""
    path = write_text(tmp_path, "h.waypoints", wpl(row(0, current, 0, command, 0, 0, 0, 0, "-35.3632621",
                                                       "149.1652374", 584.09, 1),
                                                   row(1, 0, 3, 22, 0, 0, 0, 0, 0, 0, 10, 1)))
    plan = missionfile.read(path)
    assert plan.home == Home(-353632621, 1491652374, float32(584.09))
    assert [i.command for i in plan.items] == [22]


def test_file_without_home_row(tmp_path):
    """Row 0 a takeoff in frame 3 (MAVProxy on PX4, hand-written): every row
    is an item and DO_JUMP targets are item indices already."""
    path = write_text(tmp_path, "n.waypoints", wpl(
        row(0, 1, 3, 22, 0, 0, 0, 0, 0, 0, 10, 1),
        row(1, 0, 3, 16, 0, 0, 0, 0, "47.3980000", "8.5460000", 10, 1),
        row(2, 0, 2, 177, 1, 1, 0, 0, 0, 0, 0, 1)))
    plan = missionfile.read(path)
    assert plan.home is None
    assert [i.command for i in plan.items] == [22, 16, 177] and plan.items[2].param1 == 1.0


def test_relative_frame_waypoint_at_row_0_is_an_item(tmp_path):
    path = write_text(tmp_path, "n.waypoints", wpl(row(0, 0, 3, 16, 0, 0, 0, 0, "47.39", "8.54", 10, 1)))
    plan = missionfile.read(path)
    assert plan.home is None and len(plan.items) == 1


def test_zero_home_row_means_no_home(tmp_path):
    """What ``write`` puts there when the home is unknown."""
    text = missionfile.format_wpl(ITEMS[:1])
    assert text.splitlines()[1].split("\t")[:4] == ["0", "1", "0", "16"]
    plan = missionfile.parse_wpl(text)
    assert plan.home is None and same(plan.items, ITEMS[:1])


def test_comments_blank_lines_and_spaces(tmp_path):
    path = write_text(tmp_path, "c.waypoints", "QGC WPL 110\n# home\n0 1 0 16 0 0 0 0 47.3977420 8.5455940 488 1\n"
                                               "\n   \n# takeoff\n1  0  3  22  0 0 0 0  0 0  10  1\n")
    plan = missionfile.read(path)
    assert plan.home == HOME and [i.command for i in plan.items] == [22]


# -- errors, with file and line --

@pytest.mark.parametrize("text, line, words", [
    ("", 1, "first line must be 'QGC WPL 110'"),
    ("QGC WPL 100\n", 1, "found 'QGC WPL 100'"),
    ("QGC WPL 110\n# c\n\n0\t0\t3\t16\t0\t0\t0\t0\t47\t8\t10\n", 4, "expected 12 tab-separated columns"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t47\t8\t10\t1\t9\n", 2, "found 13"),
    ("QGC WPL 110\n0\t0\t3\tsixteen\t0\t0\t0\t0\t47\t8\t10\t1\n", 2, "COMMAND: 'sixteen' is not an integer"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t47,3\t8\t10\t1\n", 2, "LAT: '47,3' is not a number"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t47\t8\tten\t1\n", 2, "ALT: 'ten' is not a number"),
    ("QGC WPL 110\n0\t0\t300\t16\t0\t0\t0\t0\t47\t8\t10\t1\n", 2, "FRAME: '300' is out of range 0..255"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\tinf\t8\t10\t1\n", 2, "LAT: 'inf' does not fit MISSION_ITEM_INT"),
    ("QGC WPL 110\n0\t0\t3\t16\t1e39\t0\t0\t0\t47\t8\t10\t1\n", 2, "P1: '1e39' is out of float32 range"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t300\t8\t10\t1\n", 2, "does not fit MISSION_ITEM_INT"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t47\t8\t10\t1\n2\t0\t3\t16\t0\t0\t0\t0\t47\t8\t10\t1\n", 3,
     "INDEX 2, expected 1"),
])
def test_wpl_errors_name_file_and_line(tmp_path, text, line, words):
    err = error_of(tmp_path, "bad.waypoints", text)
    assert err.line == line and words in err.message, str(err)
    assert str(err).startswith(f"{tmp_path / 'bad.waypoints'}:{line}: ")


def item_json(**override) -> dict:
    item = {"autoContinue": True, "command": 16, "doJumpId": 1, "frame": 3,
            "params": [0, 0, 0, None, 47.39, 8.54, 10], "type": "SimpleItem"}
    item.update(override)
    return item


def plan_text(items=None, **mission) -> str:
    body = {"items": [item_json()] if items is None else items, **mission}
    return json.dumps({"fileType": "Plan", "version": 1, "mission": body}, indent=4)


ITEM = '"autoContinue"'      # in the first item of plan_text(): its line is that of the item's "{"


def opening_line(text: str, marker: str) -> int:
    """The line of the last "{" before ``marker``: where the object holding it starts."""
    brace = text.rindex("{", 0, text.index(marker))
    return text.count("\n", 0, brace) + 1


@pytest.mark.parametrize("text, line, words", [
    ('{"fileType": "Plan",\n "mission": {\n  "items": [}\n}', 3, "not valid JSON"),
    (json.dumps({"fileType": "Mission"}), 1, "'fileType' must be \"Plan\""),
    ("[1, 2]", 1, "'fileType' must be \"Plan\""),
    (json.dumps({"fileType": "Plan"}), 1, "plan: 'mission' missing or not an object"),
    (json.dumps({"fileType": "Plan", "mission": {"items": {}}}), 1, "'items' missing or not a list"),
    (plan_text([3]), None, "mission item 0 is not an object"),
    (plan_text([item_json(type="ComplexItem", complexItemType="survey")]), ITEM,
     "mission item 0 is a ComplexItem (survey): not supported"),
    (plan_text([item_json(type="Waypoint")]), ITEM, "unknown item type 'Waypoint'"),
    (plan_text([item_json(params=[0, 0, 0, 0, 47, 8])]), ITEM, "'params' must be 7 numbers or null"),
    (plan_text([item_json(params=[0, "0", 0, 0, 47, 8, 10])]), ITEM, "'params' must be 7 numbers or null"),
    (plan_text([item_json(command=True)]), ITEM, "'command' missing or not an integer"),
    (plan_text([item_json(command=70000)]), ITEM, "mission item 0 command: 70000 is out of range 0..65535"),
    (plan_text([item_json(params=[0, 0, 0, 10**400, 47, 8, 10])]), ITEM, "is out of float32 range"),
    (plan_text([item_json(frame=None)]), ITEM, "'frame' missing or not an integer"),
    (plan_text([item_json(autoContinue=1)]), ITEM, "'autoContinue' missing or not true or false"),
    (plan_text([item_json(doJumpId="one")]), ITEM, "'doJumpId' missing or not an integer"),
    (plan_text([item_json(params=[0, 0, 0, 0, 300, 8, 10])]), ITEM, "does not fit MISSION_ITEM_INT"),
    (plan_text([item_json(), item_json(command=177, doJumpId=2, frame=2, params=[7, 1, 0, 0, 0, 0, 0])]),
     '"command": 177', "DO_JUMP to doJumpId 7: no item has that doJumpId"),
    (plan_text(plannedHomePosition=[47.0, 8.0]), '"items"', "'plannedHomePosition' must be [lat, lon, alt]"),
])
def test_plan_errors_name_file_and_line(tmp_path, text, line, words):
    line = opening_line(text, line) if isinstance(line, str) else line
    err = error_of(tmp_path, "bad.plan", text)
    assert err.line == line and words in err.message, str(err)


def test_plan_item_line_numbers_point_at_the_item(tmp_path):
    """The line the item's "{" is on, however the file is laid out."""
    items = [item_json(doJumpId=n) for n in range(1, 4)] + [item_json(type="ComplexItem")]
    text = plan_text(items)
    err = error_of(tmp_path, "bad.plan", text)
    assert err.line == opening_line(text, '"ComplexItem"') > opening_line(text, ITEM)
    compact = json.dumps(json.loads(text))
    assert error_of(tmp_path, "one_line.plan", compact).line == 1


def test_file_errors(tmp_path):
    missing = tmp_path / "nope.waypoints"
    with pytest.raises(MissionFileError, match=r"nope\.waypoints: no such file"):
        missionfile.read(missing)
    binary = tmp_path / "bin.plan"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(MissionFileError, match="not a text file"):
        missionfile.read(binary)
    with pytest.raises(MissionFileError, match=r"m\.kml: unknown mission file type"):
        missionfile.write(tmp_path / "m.kml", ITEMS)
    with pytest.raises(MissionFileError, match=r"no_dir"):
        missionfile.write(tmp_path / "no_dir" / "m.plan", ITEMS)
    assert isinstance(MissionFileError("f", "x"), ValueError)


# -- the bundled missions --

@pytest.mark.parametrize("name", sorted(example_missions.MISSIONS))
def test_bundled_missions_are_up_to_date(name):
    """Both files hold what the generator makes, byte for byte
    (regenerate: python -m gcs_tools.example_missions)."""
    items = example_missions.MISSIONS[name]()
    for path in example_missions.paths(name):
        with open(path) as f:
            assert f.read() == missionfile.formatter(path)(items, example_missions.HOME), f"{path} is stale"
        plan = missionfile.read(path)
        assert same(plan.items, items) and plan.home == example_missions.HOME


@pytest.mark.parametrize("name", sorted(example_missions.MISSIONS))
def test_bundled_missions_pass_the_fcc_upload_checks(name):
    from fcc.mission import validate
    for path in example_missions.paths(name):
        items = missionfile.read(path).items
        verdicts = [validate.validate(item, len(items)) for item in items]
        assert verdicts == [validate.ACCEPTED] * len(items), (path, verdicts)


def test_bundled_mission_shapes():
    """What the issue asks of each: commands in order, the numbers that matter."""
    cmd = C
    square = example_missions.square()
    assert [i.command for i in square] == [cmd.MAV_CMD_NAV_TAKEOFF, cmd.MAV_CMD_DO_CHANGE_SPEED,
                                           *[cmd.MAV_CMD_NAV_WAYPOINT] * 5, cmd.MAV_CMD_NAV_LAND]
    assert (square[2].x, square[2].y) == (square[6].x, square[6].y)     # back to the start corner
    survey = example_missions.survey()
    assert sum(i.command == cmd.MAV_CMD_NAV_WAYPOINT for i in survey) == 10
    assert survey[-1].command == cmd.MAV_CMD_NAV_RETURN_TO_LAUNCH and {i.z for i in survey[2:-1]} == {15.0}
    jump = example_missions.jump_mission()
    do_jump = next(i for i in jump if i.command == cmd.MAV_CMD_DO_JUMP)
    assert jump[int(do_jump.param1)].command == cmd.MAV_CMD_NAV_WAYPOINT and do_jump.param2 == 2.0
    grips = [i.param2 for i in example_missions.pick_and_place() if i.command == cmd.MAV_CMD_DO_GRIPPER]
    assert grips == [cmd.GRIPPER_ACTION_GRAB, cmd.GRIPPER_ACTION_RELEASE]
    speeds = {i.param2 for name, m in example_missions.MISSIONS.items() for i in m()
              if i.command == cmd.MAV_CMD_DO_CHANGE_SPEED and name != "identification"}
    assert speeds == {5.0}
    ident = example_missions.identification()
    assert [int(i.param1) for i in ident if i.command == cmd.MAV_CMD_USER_1] == [1, 2, 3, 4]   # roll, pitch, yaw, thrust
    assert {i.param2 for i in ident if i.command == cmd.MAV_CMD_DO_CHANGE_SPEED} == {3.0, 6.0, 9.0, 5.0}
