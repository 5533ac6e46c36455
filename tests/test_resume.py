"""Resume after a cut flight: a flight cut short in the simulator (its battery failsafe sends
it home) is resumed from the last reached item or from a telemetry log; the rest is planned
without what was done, and flying it completes the flown coverage (1.0 over both flights)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from plan_survey import load_terrain
from plan_survey.cli import main
from plan_survey.io.inspect import read_mission_file
from plan_survey.mavlink.defs import M
from plan_survey.mission.coverage.flown import flown_certificate
from plan_survey.mission.types import Mission
from plan_survey.models import Camera, Multirotor
from plan_survey.pipeline import choose_certifier
from plan_survey.sim.fleet_runner import simulate_plan, tracks_for_certificate
from terrain_files import box_m, collection, feature, point, polygon, write

ARGS = ["--fov", "90", "--min-alt", "20", "--max-alt", "40", "--v-hor", "8", "--quiet"]


def _mission(path, terrain, uav_id=1):
    mf = read_mission_file(path)
    hx, hy = terrain.home_xy_m
    lon, lat = terrain.frame.to_wgs84(hx, hy)
    return Mission(uav_id, list(mf.items), float(lat), float(lon),
                   terrain.home_ground_amsl_m, "multirotor", 8.0, 8.0)


@pytest.fixture(scope="module")
def cut(tmp_path_factory):
    d = tmp_path_factory.mktemp("resume")
    path = write(d, collection(feature(polygon(box_m(0, 0, 300, 200)), role="area"),
                               feature(point(-10, -10), role="home")))
    out = d / "plan"
    assert main([str(path), "--out", str(out), *ARGS]) == 0
    terrain = load_terrain(path)
    mission = _mission(out / "uav-1.plan", terrain)
    # the battery lasts 120 s: the failsafe brings it home half way
    short = Multirotor(v_hor_m_s=8.0, endurance_s=120.0)
    r = simulate_plan([mission], terrain, short, speedup=1e6)
    tr = r.tracks[0]
    assert tr.battery_failsafe_t_s is not None and not r.all_waypoints_reached
    navs = [k for k, it in enumerate(mission.items) if it.command == M.MAV_CMD_NAV_WAYPOINT]
    last = max(k for k, *_ in tr.reached if k in navs)
    return d, path, out, terrain, r, last


def _fly_and_cover(terrain, out2, first_result):
    report = json.loads((out2 / "report.json").read_text())
    mission = _mission(out2 / report["uavs"][0]["files"][0], terrain)
    r2 = simulate_plan([mission], terrain, Multirotor(v_hor_m_s=8.0), speedup=1e6)
    tracks = tracks_for_certificate(first_result) + tracks_for_certificate(r2)
    cert = flown_certificate(tracks, terrain, Camera(fov_deg=90.0),
                             choose_certifier(terrain), min_alt_m=18.0, spacing_m=0.5)
    return report, cert


def test_resume_from_the_last_reached_item_completes_coverage(cut):
    d, path, out, terrain, r, last = cut
    out2 = d / "rest"
    assert main(["resume", str(out), "--done-until", str(last), "--out", str(out2),
                 "--quiet"]) == 0
    report, cert = _fly_and_cover(terrain, out2, r)
    res = report["resume"]
    done, planned = set(res["done_vantage_indices"]), set(res["planned_vantage_indices"])
    first = json.loads((out / "report.json").read_text())
    assert done and planned and not done & planned
    assert done | planned == set(range(first["vantage_point_count"]))
    assert res["union_certified"] and report["coverage_fraction"] == 1.0
    # nothing done is visited again: the rest's waypoints keep δ off every done point
    rest = read_mission_file(out2 / "uav-1.waypoints")
    geo = json.loads((out / "plan.geojson").read_text())
    vp = {f["properties"]["index"]: f["geometry"]["coordinates"] for f in geo["features"]
          if f["properties"].get("role") == "vantage"}
    xy = np.array([terrain.frame.to_local(it.lon_deg, it.lat_deg) for it in rest.items
                   if it.command == M.MAV_CMD_NAV_WAYPOINT], float)
    for k in done:
        p = np.array(terrain.frame.to_local(*vp[k]), float)
        assert np.hypot(*(xy - p).T).min() > 2.0
    assert len(xy) < len([it for it in read_mission_file(out / "uav-1.waypoints").items
                          if it.command == M.MAV_CMD_NAV_WAYPOINT])
    assert cert.fraction_seen == 1.0 and cert.certified


def test_resume_from_a_telemetry_log(cut, tmp_path):
    from pymavlink.dialects.v20 import common as mavlink2
    d, path, out, terrain, r, last = cut
    tr = r.tracks[0]
    log = tmp_path / "flight.tlog"
    with open(log, "wb") as f:
        mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        for t, (x, y, z) in zip(tr.t_s[::4], tr.xyz_m[::4]):
            lon, lat = terrain.frame.to_wgs84(x, y)
            msg = mav.global_position_int_encode(int(t * 1000), int(round(float(lat) * 1e7)),
                                                 int(round(float(lon) * 1e7)),
                                                 int(round(z * 1000)), 0, 0, 0, 0, 0)
            f.write(int(t * 1e6).to_bytes(8, "big") + msg.pack(mav))
    out2 = tmp_path / "rest"
    assert main(["resume", str(out), "--from-log", str(log), "--out", str(out2),
                 "--quiet"]) == 0
    report, cert = _fly_and_cover(terrain, out2, r)
    assert report["resume"]["done_vantage_indices"]
    assert cert.fraction_seen == 1.0


def test_resume_bad_input_is_exit_2(cut, capsys):
    d, path, out, terrain, r, last = cut
    assert main(["resume", str(out), "--done-until", "9999"]) == 2
    assert main(["resume", str(d / "nope"), "--done-until", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--done-until" in err[0] and "report.json" in err[1]


def test_resume_of_a_rectangle_plan_keeps_its_yaw_capture_and_flavour(tmp_path):
    """A flat rectangle plan (yaw 30°, ArduPilot) cut after its second vantage waypoint: the
    union is certified with the rectangles (not as cones), and the rest is written for the
    same autopilot with one capture per planned point, each waypoint facing 30°. Oracle: the
    rectangles of every point (plan.geojson, at the flown altitudes) cover the area, drawn
    here with shapely from the camera's fields of view."""
    import math

    from shapely import affinity
    from shapely.geometry import box
    from shapely.ops import unary_union

    from plan_survey.models import catalogue_camera

    path = write(tmp_path, collection(feature(polygon(box_m(0, 0, 160, 110)), role="area")))
    out, out2 = tmp_path / "plan", tmp_path / "rest"
    assert main([str(path), "--out", str(out), "--camera", "phantom-4-rtk", "--gsd-cm", "1.5",
                 "--footprint", "rectangle", "--yaw", "30", "--flavour", "ardupilot",
                 "--planner", "etsp", "--quiet"]) == 0
    first = json.loads((out / "report.json").read_text())
    assert first["autopilot_flavour"] == "ardupilot"
    items = json.loads((out / "uav-1.plan").read_text())["mission"]["items"]
    shots = [k for k, it in enumerate(items) if it["command"] == M.MAV_CMD_IMAGE_START_CAPTURE]
    assert len(shots) == first["vantage_point_count"] >= 3
    assert main(["resume", str(out), "--done-until", str(shots[1]), "--out", str(out2),
                 "--quiet"]) == 0
    report = json.loads((out2 / "report.json").read_text())
    res = report["resume"]
    assert len(res["done_vantage_indices"]) == 2 and res["union_certified"]
    assert report["certificate_method"] == first["certificate_method"] == \
        "exact-rectangle-union"
    assert report["certificate_delta_robust_m"] == first["certificate_delta_robust_m"]
    assert report["camera"]["footprint_model"] == "rectangle"
    assert report["autopilot_flavour"] == "ardupilot"
    doc = json.loads((out2 / "uav-1.plan").read_text())
    assert doc["mission"]["firmwareType"] == 3          # MAV_AUTOPILOT_ARDUPILOTMEGA
    rest = doc["mission"]["items"]
    shots2 = [k for k, it in enumerate(rest) if it["command"] == M.MAV_CMD_IMAGE_START_CAPTURE]
    assert len(shots2) == len(res["planned_vantage_indices"])
    for k in shots2:
        assert rest[k - 1]["command"] == M.MAV_CMD_NAV_WAYPOINT
        assert rest[k - 1]["params"][3] == pytest.approx(30.0)
    # the oracle: every point's rectangle at its flown altitude, yawed 30° clockwise
    terrain = load_terrain(path)
    cam = catalogue_camera("phantom-4-rtk")
    geo = json.loads((out / "plan.geojson").read_text())
    rects = []
    for f in geo["features"]:
        if f["properties"].get("role") != "vantage":
            continue
        assert f["properties"]["yaw_deg"] == pytest.approx(30.0)
        x, y = terrain.frame.to_local(*f["geometry"]["coordinates"][:2])
        h = f["properties"]["alt_m"]
        w = 2 * h * math.tan(math.radians(cam.hfov_deg) / 2)
        ln = 2 * h * math.tan(math.radians(cam.vfov_deg) / 2)
        rects.append(affinity.rotate(box(x - w / 2, y - ln / 2, x + w / 2, y + ln / 2),
                                     -30.0, origin=(x, y)))
    assert terrain.region.difference(unary_union(rects)).area < 1e-6
