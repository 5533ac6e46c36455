"""Missions that take the pictures: gimbal first, one capture at each vantage point.

Every example is planned once; its missions are written for PX4 and for ArduPilot, read back
from the files (.plan through our reader and MAVSDK, .waypoints through pymavlink's mavwp),
and checked against the vantage set itself: each vantage point's position (from the
VantageSet, through the terrain's frame) has exactly one IMAGE_START_CAPTURE right after the
NAV_WAYPOINT at it, and the flavour's gimbal command comes before the first waypoint.
"""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp
from pymavlink.dialects.v20 import common

from plan_survey.io.geojson_in import load_terrain
from plan_survey.io.inspect import read_plan_document
from plan_survey.io.report import write_plan
from plan_survey.io.wpl import parse_wpl
from plan_survey.mission.items import build_missions
from plan_survey.models import Camera, FixedWing, Limits
from plan_survey.pipeline import plan_survey

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
THESIS_LIMITS = Limits(min_alt_m=4, max_alt_m=25, separation_m=1, clearance_m=0.5,
                       delta_m=0.25)
CASES = {
    "holed-area": ("holed-area", dict(camera=Camera(fov_deg=90))),
    "holed-area-2-uavs": ("holed-area", dict(camera=Camera(fov_deg=90), uavs=2,
                                             fleet="partition")),
    "holed-area-fixed-wing": ("holed-area", dict(camera=Camera(fov_deg=90),
                                                 vehicle=FixedWing(), planner="auto")),
    "katoomba": ("katoomba-700x900", {}),
    "two-areas": ("two-areas-600x600", {}),
    "thesis-occlusion": ("thesis-occlusion-20x20", dict(camera=Camera(fov_deg=90),
                                                        limits=THESIS_LIMITS,
                                                        method="colouring")),
    "urban-block": ("urban-block", {}),
    "mountain": ("mountain-jacksboro", dict(camera=Camera(fov_deg=90), alt_frame="amsl")),
}
SLOW = {"urban-block", "mountain", "holed-area-fixed-wing"}
GIMBAL = {"px4": common.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
          "ardupilot": common.MAV_CMD_DO_MOUNT_CONTROL}
_PLANS: dict = {}


def _plan(case: str):
    if case not in _PLANS:
        name, kw = CASES[case]
        dem = EXAMPLES / "jacksboro-dem.tif" if name == "mountain-jacksboro" else None
        terrain = load_terrain(str(EXAMPLES / f"{name}.geojson"), dem_path=dem)
        kw = {"planner": "etsp", **kw}
        _PLANS[case] = plan_survey(terrain, **kw)
    return _PLANS[case]


def _for_flavour(plan, flavour):
    missions = build_missions(plan.fleet.tours, plan.terrain, plan.vehicle, plan.limits,
                              alt_frame=plan.missions[0].alt_frame, flavour=flavour)
    return replace(plan, missions=missions)


def _check_capture_layout(items, vantage_lonlat, flavour, delta_m):
    """(indices of the vantage points photographed, in order); asserts the layout."""
    cmds = [it.command for it in items]
    gimbal = [k for k, c in enumerate(cmds) if c in GIMBAL.values()]
    assert len(gimbal) == 1 and cmds[gimbal[0]] == GIMBAL[flavour]
    first_wp = cmds.index(common.MAV_CMD_NAV_WAYPOINT)
    assert gimbal[0] < first_wp
    g = items[gimbal[0]]
    assert g.param1 == -90.0                           # pitch straight down
    if flavour == "ardupilot":
        assert g.z_m == common.MAV_MOUNT_MODE_MAVLINK_TARGETING
    shots = [k for k, c in enumerate(cmds) if c == common.MAV_CMD_IMAGE_START_CAPTURE]
    photographed = []
    for n, k in enumerate(shots):
        cap, wp = items[k], items[k - 1]
        assert wp.command == common.MAV_CMD_NAV_WAYPOINT   # right after its waypoint
        assert (cap.param3, cap.param4) == (1.0, float(n + 1))   # single shot, seq from 1
        d = np.hypot((vantage_lonlat[:, 0] - wp.lon_deg) * math.cos(math.radians(wp.lat_deg)),
                     vantage_lonlat[:, 1] - wp.lat_deg) * 111_320.0
        i = int(np.argmin(d))
        # at the vantage point (a fixed wing's waypoint may sit within δ of it, on its pass)
        assert d[i] <= delta_m + 0.01, f"capture {n + 1} is {d[i]:.2f} m from a vantage point"
        photographed.append(i)
    assert not any(c in (common.MAV_CMD_VIDEO_START_CAPTURE, common.MAV_CMD_VIDEO_STOP_CAPTURE)
                   for c in cmds)
    return photographed


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c
                                  for c in CASES])
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_written_missions_hold_one_capture_per_vantage_point(case, flavour, tmp_path):
    plan = _for_flavour(_plan(case), flavour)
    out = tmp_path / "out"
    write_plan(plan, out)
    v = plan.vantage
    lon, lat = plan.terrain.frame.to_wgs84(v.xy_m[:, 0], v.xy_m[:, 1])
    vantage_lonlat = np.column_stack([lon, lat])
    report = json.loads((out / "report.json").read_text())
    shared = plan.fleet.mode == "shared-loop" and len(plan.missions) > 1
    all_photographed = []
    for m in plan.missions:
        doc = json.loads((out / f"uav-{m.uav_id}.plan").read_text())
        assert doc["mission"]["firmwareType"] == (common.MAV_AUTOPILOT_ARDUPILOTMEGA
                                                  if flavour == "ardupilot"
                                                  else common.MAV_AUTOPILOT_PX4)
        from_plan = _check_capture_layout(read_plan_document(doc).items, vantage_lonlat,
                                          flavour, plan.limits.delta_m)
        _, wpl_items = parse_wpl((out / f"uav-{m.uav_id}.waypoints").read_text())
        assert _check_capture_layout(wpl_items, vantage_lonlat, flavour, plan.limits.delta_m) == from_plan
        assert len(set(from_plan)) == len(from_plan)        # no vantage point twice
        all_photographed.append(from_plan)
        # pymavlink's own loader reads the .waypoints (home + every item)
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(out / f"uav-{m.uav_id}.waypoints")) == len(m.items) + 1
        got = [loader.wp(k).command for k in range(1, loader.count())]
        assert got == [it.command for it in m.items]
    if shared:
        for p in all_photographed:
            assert sorted(p) == list(range(len(v)))
    else:
        flat = sorted(i for p in all_photographed for i in p)
        assert flat == list(range(len(v)))          # each vantage point exactly once
    n_photos = sum(len(p) for p in all_photographed)
    assert report["capture"]["photo_count"] == n_photos
    assert [u["photo_count"] for u in report["uavs"]] == [len(p) for p in all_photographed]
    geo = json.loads((out / "plan.geojson").read_text())
    triggers = [f for f in geo["features"] if f["properties"]["role"] == "trigger"]
    assert len(triggers) == n_photos
    html = (out / "plan.html").read_text()
    assert f'<dd id="photo-count">{n_photos}' in html


def test_path_certificate_and_inspect_ignore_the_camera_items(tmp_path):
    """The camera items are not positions: the certificate checks the same legs with and
    without them, and inspect's path length is the same."""
    from plan_survey.io.inspect import read_mission_file, mission_stats
    from plan_survey.mission.safety.certificate import certify_paths

    plan = _plan("holed-area")
    bare = build_missions(plan.fleet.tours, plan.terrain, plan.vehicle, plan.limits,
                          capture="none")
    with_cam = plan.missions
    assert len(with_cam[0].items) == len(bare[0].items) + len(plan.vantage) + 1
    a = certify_paths(with_cam, plan.terrain, plan.vehicle, plan.limits)
    b = certify_paths(bare, plan.terrain, plan.vehicle, plan.limits)
    assert a.certified and a.legs_checked == b.legs_checked
    assert a.min_clearance_m == b.min_clearance_m
    write_plan(plan, tmp_path / "cam")
    write_plan(replace(plan, missions=bare), tmp_path / "bare")
    s_cam = mission_stats(read_mission_file(str(tmp_path / "cam" / "uav-1.plan")))
    s_bare = mission_stats(read_mission_file(str(tmp_path / "bare" / "uav-1.plan")))
    assert s_cam["path_length_m"] == s_bare["path_length_m"]
    assert s_cam["photo_count"] == len(plan.vantage) and s_bare["photo_count"] == 0
    assert s_cam["gimbal_command"] and not s_bare["gimbal_command"]
    assert len(s_cam["trigger_points"]) == len(plan.vantage)


def test_video_mode_starts_at_the_first_vantage_point_and_stops_after_the_last():
    plan = _plan("holed-area")
    (m,) = build_missions(plan.fleet.tours, plan.terrain, plan.vehicle, plan.limits,
                          capture="video")
    cmds = [it.command for it in m.items]
    assert common.MAV_CMD_IMAGE_START_CAPTURE not in cmds
    start = cmds.index(common.MAV_CMD_VIDEO_START_CAPTURE)
    stop = cmds.index(common.MAV_CMD_VIDEO_STOP_CAPTURE)
    wps = [k for k, c in enumerate(cmds) if c == common.MAV_CMD_NAV_WAYPOINT]
    vantage_wps = [k for k, w in zip(wps, plan.fleet.tours[0].waypoints)
                   if w.vantage_index is not None]
    assert start == vantage_wps[0] + 1 and stop > vantage_wps[-1] and stop < len(cmds) - 1
    assert cmds.count(common.MAV_CMD_VIDEO_START_CAPTURE) == 1
    assert cmds.index(common.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW) < start


def test_mavsdk_imports_the_plan_with_its_camera_items(tmp_path):
    mavsdk = pytest.importorskip("mavsdk")  # noqa: F841
    from mavsdk.plugins.mission_raw import MissionRaw
    from test_mavsdk_peer import _gcs
    from simhelpers import sim_world

    plan = _plan("holed-area")
    write_plan(plan, tmp_path / "out")
    with sim_world() as w:
        m, system = _gcs(w.ports[0])
        mr = MissionRaw(system)
        qgc = mr.import_qgroundcontrol_mission(str(tmp_path / "out" / "uav-1.plan"))
        mr.destroy()
        m.destroy()
    cmds = [it.command for it in plan.missions[0].items]
    got = [r.command for r in qgc.mission_items]
    assert got[-len(cmds):] == cmds
    assert got.count(common.MAV_CMD_IMAGE_START_CAPTURE) == len(plan.vantage)
