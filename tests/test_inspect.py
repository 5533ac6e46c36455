"""``plan-survey inspect``: our files, other tools' files, and malformed files."""
from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from plan_survey import Camera, load_terrain, plan_survey, write_plan
from plan_survey.cli import main
from plan_survey.io.inspect import mission_stats, read_mission_file, run_inspect
from plan_survey.mavlink import enums as mav

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    terrain = load_terrain(REPO / "examples" / "holed-area.geojson")
    plan = plan_survey(terrain, camera=Camera(fov_deg=90), uavs=2, fleet="partition")
    write_plan(plan, out)
    return plan, out


def _haversine_m(lat1, lon1, lat2, lon2, r=6_371_008.8):
    p1, p2 = math.radians(lat1), math.radians(lat2)
    a = (math.sin((p2 - p1) / 2) ** 2
         + math.cos(p1) * math.cos(p2) * math.sin(math.radians(lon2 - lon1) / 2) ** 2)
    return 2 * r * math.asin(math.sqrt(a))


def _expected_path_m(mission) -> float:
    """Home → every NAV_WAYPOINT and the take-off point → home (RTL), on a sphere."""
    pts = [(mission.home_lat_deg, mission.home_lon_deg)]
    pts += [(it.lat_deg, it.lon_deg) for it in mission.items
            if it.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_TAKEOFF)]
    pts.append(pts[0])
    return sum(_haversine_m(*a, *b) for a, b in zip(pts, pts[1:]))


def test_our_plan_and_waypoints_files_summarise_the_same_mission(written, capsys):
    plan, out = written
    for m in plan.missions:
        a = mission_stats(read_mission_file(out / f"uav-{m.uav_id}.plan"))
        b = mission_stats(read_mission_file(out / f"uav-{m.uav_id}.waypoints"))
        assert a["item_count"] == b["item_count"] == len(m.items)
        want = Counter(it.command for it in m.items)
        assert a["waypoint_count"] == want[mav.MAV_CMD_NAV_WAYPOINT]
        assert sum(a["items_by_command"].values()) == len(m.items)
        assert a["items_by_command"]["NAV_TAKEOFF"] == want[mav.MAV_CMD_NAV_TAKEOFF]
        assert a["items_by_command"] == b["items_by_command"]
        # path length against a sphere (0.5 % covers sphere vs ellipsoid)
        assert a["path_length_m"] == pytest.approx(_expected_path_m(m), rel=5e-3)
        assert a["path_length_m"] == pytest.approx(b["path_length_m"], rel=1e-9)
        assert a["returns_to_launch"]
        # altitudes in the mission's own frame, relative to home
        zs = [it.z_m for it in m.items if it.command == mav.MAV_CMD_NAV_WAYPOINT]
        alt = a["altitude_m"]["GLOBAL_RELATIVE_ALT_INT"]
        assert alt["reference"] == "relative to home"
        assert alt["min_m"] <= min(zs) and alt["max_m"] == pytest.approx(max(zs))
        assert a["home"]["lat_deg"] == pytest.approx(m.home_lat_deg)
        assert b["home"]["lon_deg"] == pytest.approx(m.home_lon_deg)
    assert run_inspect([str(out / "uav-1.plan"), str(out / "uav-2.waypoints")]) == 0
    text = capsys.readouterr().out
    assert "uav-1.plan: QGroundControl plan" in text and "uav-2.waypoints: QGC WPL 110" in text
    assert "NAV_WAYPOINT" in text and "path length" in text and "relative to home" in text


def test_json_output(written, capsys):
    _, out = written
    assert run_inspect([str(out / "uav-1.plan"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "QGroundControl plan" and doc["waypoint_count"] > 0
    assert run_inspect([str(out / "uav-1.plan"), str(out / "uav-2.plan"), "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)) == 2


def _simple(cmd, lat, lon, alt, frame=3, jump=1):
    return {"type": "SimpleItem", "command": cmd, "frame": frame, "autoContinue": True,
            "doJumpId": jump, "params": [0, 0, 0, None, lat, lon, alt]}


def _qgc_plan_with_complex_items() -> dict:
    """A plan as QGroundControl writes one: take-off, a survey (with its generated items
    saved), a structure scan (nothing saved), RTL."""
    survey_items = [_simple(16, -33.70 + 0.001 * k, 150.30, 60, jump=2 + k) for k in range(4)]
    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {
            "version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15,
            "hoverSpeed": 5, "plannedHomePosition": [-33.7010, 150.3000, 950.0],
            "items": [
                _simple(22, 0, 0, 50),
                {"type": "ComplexItem", "complexItemType": "survey", "version": 5,
                 "angle": 0, "TransectStyleComplexItem": {"Items": survey_items,
                                                          "CameraCalc": {"version": 1}},
                 "polygon": [[-33.70, 150.30], [-33.70, 150.301], [-33.697, 150.301]]},
                {"type": "ComplexItem", "complexItemType": "StructureScan", "version": 3,
                 "polygon": [[-33.70, 150.30], [-33.70, 150.301], [-33.697, 150.301]]},
                _simple(20, 0, 0, 0, frame=2, jump=7),
            ]}}


def test_qgc_complex_items_are_reported_not_rejected(tmp_path, capsys):
    path = tmp_path / "qgc-survey.plan"
    path.write_text(json.dumps(_qgc_plan_with_complex_items(), indent=4))
    assert run_inspect([str(path)]) == 0
    text = capsys.readouterr().out
    assert "'survey' with 4 saved items (counted above)" in text
    assert "'StructureScan'" in text and "not saved in the file" in text
    stats = mission_stats(read_mission_file(path))
    assert stats["item_count"] == 6 and stats["waypoint_count"] == 4
    # take-off at lat/lon 0, 0 means "here": the path is home → 4 survey points → home
    pts = [(-33.7010, 150.30)] + [(-33.70 + 0.001 * k, 150.30) for k in range(4)] + \
        [(-33.7010, 150.30)]
    want = sum(_haversine_m(*a, *b) for a, b in zip(pts, pts[1:]))
    assert stats["path_length_m"] == pytest.approx(want, rel=5e-3)
    assert stats["altitude_m"]["GLOBAL_RELATIVE_ALT"]["max_m"] == 60


def test_foreign_wpl_with_spaces_and_a_loiter(tmp_path):
    """Mission Planner-style file: space separated, home line AMSL, a loiter and a land."""
    lines = ["QGC WPL 110",
             "0 1 0 16 0 0 0 0 -35.363261 149.165230 584.0 1",
             "1 0 3 22 15 0 0 0 0 0 20 1",
             "2 0 3 16 0 0 0 0 -35.361 149.165 40 1",
             "3 0 3 17 0 0 0 0 -35.362 149.163 45 1",
             "4 0 3 21 0 0 0 0 -35.363261 149.165230 0 1"]
    path = tmp_path / "mp.waypoints"
    path.write_text("\n".join(lines) + "\n")
    stats = mission_stats(read_mission_file(path))
    assert stats["items_by_command"] == {"NAV_TAKEOFF": 1, "NAV_WAYPOINT": 1,
                                         "NAV_LOITER_UNLIM": 1, "NAV_LAND": 1}
    assert stats["home"]["alt_amsl_m"] == 584.0 and not stats["returns_to_launch"]
    pts = [(-35.363261, 149.165230), (-35.361, 149.165), (-35.362, 149.163),
           (-35.363261, 149.165230)]
    want = sum(_haversine_m(*a, *b) for a, b in zip(pts, pts[1:]))
    assert stats["path_length_m"] == pytest.approx(want, rel=5e-3)


def _plan_doc(**mission_changes):
    doc = _qgc_plan_with_complex_items()
    doc["mission"].update(mission_changes)
    return json.dumps(doc)


GOOD_WPL = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-33.7\t150.3\t900\t1\n"
MALFORMED = {
    "bad-json.plan": ('{"fileType": "Plan", "mission": {"items": [}', "not valid JSON"),
    "not-a-plan.plan": ('{"fileType": "GeoJSON", "mission": {}}', "fileType is 'GeoJSON'"),
    "no-mission.plan": ('{"fileType": "Plan", "version": 1}', "missing key 'mission'"),
    "no-items.plan": ('{"fileType": "Plan", "mission": {"version": 2}}',
                      "missing key 'mission.items'"),
    "short-params.plan": (
        '{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": 16, '
        '"frame": 3, "params": [0, 0, 0, 0, -33.7, 150.3]}]}}',
        "mission item 0: 'params' must be a list of 7 numbers, got 6"),
    "no-command.plan": (
        '{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "frame": 3, '
        '"params": [0, 0, 0, 0, -33.7, 150.3, 10]}]}}', "mission item 0: missing key 'command'"),
    "odd-type.plan": ('{"fileType": "Plan", "mission": {"items": [{"type": "Fancy"}]}}',
                      "unknown type 'Fancy'"),
    "lon-out.plan": (_plan_doc(items=[_simple(16, -33.7, 250.3, 50)]),
                     "item 0 (NAV_WAYPOINT): longitude 250.3 is out of range"),
    "home-out.plan": (_plan_doc(plannedHomePosition=[-95.0, 150.3, 0]),
                      "home: latitude -95.0 is out of range"),
    "header.waypoints": ("QGC WPL 120\n", "line 1: unsupported version '120'"),
    "not-wpl.waypoints": ("hello\nworld\n", "line 1: not a QGC WPL file"),
    "fields.waypoints": (GOOD_WPL + "1\t0\t3\t16\t0\t0\t0\t0\t-33.7\t150.3\t30\n",
                         "line 3: 11 fields, expected 12"),
    "lat-out.waypoints": (GOOD_WPL + "1\t0\t3\t16\t0\t0\t0\t0\t-133.7\t150.3\t30\t1\n",
                          "item 0 (NAV_WAYPOINT): latitude -133.7 is out of range"),
    "number.waypoints": (GOOD_WPL + "1\t0\t3\t16\t0\t0\t0\t0\tnorth\t150.3\t30\t1\n",
                         "line 3:"),
    "empty.plan": ("", "empty file"),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_file_exit_2_with_one_clear_line(tmp_path, capsys, name):
    text, problem = MALFORMED[name]
    path = tmp_path / name
    path.write_text(text)
    assert main(["inspect", str(path)]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert str(path) in lines[0] and problem in lines[0], lines[0]


def test_missing_and_binary_files(tmp_path, capsys):
    assert main(["inspect", str(tmp_path / "nope.plan")]) == 2
    assert "nope.plan: no such file" in capsys.readouterr().err
    blob = tmp_path / "blob.plan"
    blob.write_bytes(bytes(range(256)) * 4)
    assert main(["inspect", str(blob)]) == 2
    err = capsys.readouterr().err
    assert "blob.plan: not a text file" in err and len(err.strip().splitlines()) == 1


def test_one_bad_file_among_good_ones_still_fails(written, tmp_path, capsys):
    _, out = written
    bad = tmp_path / "bad.plan"
    bad.write_text("{")
    assert main(["inspect", str(out / "uav-1.plan"), str(bad)]) == 2
    cap = capsys.readouterr()
    assert "uav-1.plan: QGroundControl plan" in cap.out and "bad.plan: not valid JSON" in cap.err


def test_inspect_reads_what_pymavlink_reads(written):
    """Independent reader: pymavlink's own WPL loader sees the same items."""
    from pymavlink import mavwp

    _, out = written
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(out / "uav-1.waypoints"))
    mf = read_mission_file(out / "uav-1.waypoints")
    assert n == len(mf.items) + 1
    lat = np.array([loader.wp(k + 1).x for k in range(len(mf.items))])
    np.testing.assert_allclose(lat, [it.lat_deg for it in mf.items])
