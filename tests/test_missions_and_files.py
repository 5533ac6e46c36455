"""Mission items and their files, checked against pymavlink's own WPL loader and the
QGroundControl plan format."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from pymavlink import mavutil, mavwp
from shapely.geometry import box

from plan_survey.io.inspect import read_plan_document
from plan_survey.io.qgc_plan import plan_document
from plan_survey.io.wpl import parse_wpl, wpl_text
from plan_survey.mavlink import enums as mav
from plan_survey.mission.items import build_mission
from plan_survey.mission.tours.registry import plan_etsp_waypoints, rest_to_rest_time_s
from plan_survey.models import FixedWing, Limits, Multirotor
from plan_survey.terrain.frame import LocalFrame
from plan_survey.terrain.model import Terrain


def _terrain(ground_amsl_m=0.0):
    frame = LocalFrame.for_lonlat_bounds(150.30, -33.72, 150.32, -33.70)
    x0, y0 = frame.to_local(150.31, -33.71)
    area = box(float(x0), float(y0), float(x0) + 300, float(y0) + 200)
    return Terrain(source="test", frame=frame, areas=[area],
                   home_xy_m=(float(x0) - 10, float(y0) - 10), ground_amsl_m=ground_amsl_m)


def _tour(terrain, n=7, seed=3, limits=Limits()):
    rng = np.random.default_rng(seed)
    (minx, miny, maxx, maxy) = terrain.areas[0].bounds
    pts = np.column_stack([rng.uniform(minx, maxx, n), rng.uniform(miny, maxy, n),
                           rng.uniform(30, 60, n)])
    home = np.array([*terrain.home_xy_m, 30.0])
    return pts, plan_etsp_waypoints(pts, home, Multirotor(), limits)


def test_mission_layout_takeoff_waypoints_rtl():
    terrain = _terrain()
    pts, tour = _tour(terrain, limits=Limits(delta_m=1.5))
    # the camera items are tested in test_camera_items.py
    m = build_mission(tour, terrain, Multirotor(), Limits(delta_m=1.5), capture="none")
    cmds = [it.command for it in m.items]
    assert cmds[0] == mav.MAV_CMD_NAV_TAKEOFF and cmds[-1] == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH
    assert cmds[1:-1] == [mav.MAV_CMD_NAV_WAYPOINT] * len(pts)
    assert [it.seq for it in m.items] == list(range(len(m.items)))
    wps = m.items[1:-1]
    assert all(it.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT for it in wps)
    assert all(it.param2 == 1.5 for it in wps)  # acceptance radius δ
    # each waypoint projects back onto its vantage point (independent inverse transform)
    x, y = terrain.frame.to_local([it.lon_deg for it in wps], [it.lat_deg for it in wps])
    back = np.column_stack([x, y, [it.z_m for it in wps]])
    np.testing.assert_allclose(back, pts[list(tour.order)], atol=1e-6)


def test_relative_altitude_is_above_home_not_amsl():
    terrain = _terrain(ground_amsl_m=950.0)
    pts, tour = _tour(terrain)
    m = build_mission(tour, terrain, Multirotor(), Limits())
    assert m.home_amsl_m == 950.0
    assert max(it.z_m for it in m.items) < 100  # relative, flat ground: z == AGL


def test_tour_visits_every_point_once_and_length_is_polyline():
    terrain = _terrain()
    pts, tour = _tour(terrain, n=25)
    assert sorted(tour.order) == list(range(25))
    seg = np.linalg.norm(np.diff(tour.path_m, axis=0), axis=1).sum()
    assert tour.length_m == pytest.approx(seg)
    np.testing.assert_allclose(tour.path_m[0], tour.path_m[-1])


@pytest.mark.parametrize("length, v, a", [(1.0, 5.0, 2.0), (100.0, 5.0, 2.0), (12.5, 5.0, 2.0)])
def test_rest_to_rest_closed_form_matches_integration(length, v, a):
    # integrate a bang-coast-bang profile numerically as the oracle
    dt, x, s, t = 1e-5, 0.0, 0.0, 0.0
    while x < length and t < 1e3:
        brake = s * s / (2 * a) >= length - x
        s = max(s - a * dt, 1e-3) if brake else min(s + a * dt, v)
        x += s * dt
        t += dt
    assert rest_to_rest_time_s(length, v, a) == pytest.approx(t, rel=5e-3)


def test_wpl_loads_in_pymavlink_with_same_items(tmp_path):
    terrain = _terrain(ground_amsl_m=120.0)
    _, tour = _tour(terrain)
    m = build_mission(tour, terrain, FixedWing(turn_radius_m=40), Limits())
    path = tmp_path / "uav-1.waypoints"
    path.write_text(wpl_text(m))
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(m.items) + 1  # + home line
    home = loader.wp(0)
    # line 0: over home at the take-off altitude, in the mission's frame (never the ground)
    assert home.x == pytest.approx(m.home_lat_deg) and home.y == pytest.approx(m.home_lon_deg)
    assert (home.frame, home.z) == (m.items[0].frame, pytest.approx(m.items[0].z_m))
    for it in m.items:
        w = loader.wp(it.seq + 1)
        assert (w.command, w.frame) == (it.command, it.frame)
        assert w.x == pytest.approx(it.lat_deg, abs=1e-12)
        assert w.y == pytest.approx(it.lon_deg, abs=1e-12)
        assert w.z == pytest.approx(it.z_m)
        for ours, theirs in zip((it.param1, it.param2, it.param3, it.param4),
                                (w.param1, w.param2, w.param3, w.param4)):
            assert (math.isnan(ours) and math.isnan(theirs)) or ours == pytest.approx(theirs)
    # and our own reader gives back the very items
    _, parsed = parse_wpl(path.read_text())
    assert [(p.command, p.lat_deg, p.z_m) for p in parsed] == \
        [(i.command, i.lat_deg, i.z_m) for i in m.items]


def test_plan_document_has_the_documented_keys_and_round_trips():
    terrain = _terrain()
    _, tour = _tour(terrain)
    m = build_mission(tour, terrain, Multirotor(), Limits())
    doc = json.loads(json.dumps(plan_document(m, fence_polygons=[[(-33.7, 150.3), (-33.71, 150.3),
                                                                   (-33.71, 150.31)]])))
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    mission = doc["mission"]
    for key in ("version", "firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed",
                "plannedHomePosition", "items"):
        assert key in mission
    assert mission["plannedHomePosition"] == pytest.approx([m.home_lat_deg, m.home_lon_deg, 0.0])
    for item in mission["items"]:
        assert item["type"] == "SimpleItem" and len(item["params"]) == 7
        assert {"command", "frame", "autoContinue", "doJumpId"} <= set(item)
    assert doc["geoFence"]["polygons"][0]["inclusion"] is False
    assert set(doc["rallyPoints"]) == {"version", "points"}
    back = read_plan_document(doc).items
    assert [(b.command, b.frame, b.lat_deg) for b in back] == \
        [(i.command, i.frame, i.lat_deg) for i in m.items]


def test_pymavlink_can_send_our_items_as_mission_item_int():
    """Every item encodes into a MAVLink 2 MISSION_ITEM_INT and decodes to the same values."""
    terrain = _terrain()
    _, tour = _tour(terrain)
    m = build_mission(tour, terrain, Multirotor(), Limits())
    mavlink = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    for it in m.items:
        msg = mavlink.mission_item_int_encode(
            1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue, it.param1,
            it.param2, it.param3, it.param4, int(round(it.lat_deg * 1e7)),
            int(round(it.lon_deg * 1e7)), it.z_m)
        decoded = mavlink.decode(bytearray(msg.pack(mavlink)))
        assert decoded.command == it.command and decoded.seq == it.seq
        assert decoded.x == int(round(it.lat_deg * 1e7))
