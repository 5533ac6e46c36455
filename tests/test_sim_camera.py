"""The simulator's MAVLink camera (component 100) and the flown coverage from its photos.

Protocol tests talk to the simulator over loopback UDP with a bare ground station; the
flight tests fly real plans and count the CAMERA_IMAGE_CAPTURED messages our ground station
received, and check the photo positions against the vantage points themselves.
"""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from plan_survey.cli import main
from plan_survey.io.geojson_in import load_terrain
from plan_survey.mission.items import build_missions
from plan_survey.models import Camera, catalogue_camera
from plan_survey.pipeline import plan_survey
from plan_survey.sim.fleet_runner import simulate_and_certify
from simhelpers import HOME_AMSL, LAT0, LON0, RawGCS, sim_world

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CAM = common.MAV_COMP_ID_CAMERA


def _command(gcs, cmd, *p, component=CAM):
    p = list(p) + [0.0] * (7 - len(p))
    gcs.send(gcs.mav.command_long_encode(1, component, cmd, 0, *p))
    return gcs.recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)


def test_camera_component_answers_the_camera_protocol():
    cam = catalogue_camera("phantom-4-rtk")
    with sim_world(speedup=1.0, camera=cam) as w:
        gcs = RawGCS(w.ports[0])
        try:
            gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))
            hb = gcs.recv(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == CAM)
            assert hb is not None and hb.type == common.MAV_TYPE_CAMERA
            assert hb.autopilot == common.MAV_AUTOPILOT_INVALID
            ack = _command(gcs, common.MAV_CMD_REQUEST_MESSAGE,
                           common.MAVLINK_MSG_ID_CAMERA_INFORMATION)
            assert ack.result == common.MAV_RESULT_ACCEPTED and ack.get_srcComponent() == CAM
            info = gcs.recv(lambda m: m.get_type() == "CAMERA_INFORMATION")
            assert info is not None and info.get_srcComponent() == CAM
            assert (info.focal_length, info.sensor_size_h, info.sensor_size_v) == \
                pytest.approx((8.8, 13.2, 8.8))
            assert (info.resolution_h, info.resolution_v) == (5472, 3648)
            assert info.flags & common.CAMERA_CAP_FLAGS_CAPTURE_IMAGE
            # a single shot on the ground at home: the picture is where the vehicle is
            ack = _command(gcs, common.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1, 1)
            assert ack.result == common.MAV_RESULT_ACCEPTED
            img = gcs.recv(lambda m: m.get_type() == "CAMERA_IMAGE_CAPTURED")
            assert img is not None and img.get_srcComponent() == CAM
            assert (img.image_index, img.capture_result) == (0, 1)
            assert abs(img.lat - round(LAT0 * 1e7)) <= 2 and abs(img.lon - round(LON0 * 1e7)) <= 2
            assert img.alt == pytest.approx(HOME_AMSL * 1000, abs=2) and abs(img.relative_alt) <= 2
            assert math.isclose(sum(q * q for q in img.q), 1.0, rel_tol=1e-5)
            # the same sequence number again (a retransmission) takes no second picture
            _command(gcs, common.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1, 1)
            _command(gcs, common.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1, 2)
            img = gcs.recv(lambda m: m.get_type() == "CAMERA_IMAGE_CAPTURED")
            assert img.image_index == 1
            assert len(w.vehicles[0].camera.captures) == 2
            # an autopilot command to component 1 is still the autopilot's
            ack = _command(gcs, common.MAV_CMD_REQUEST_MESSAGE,
                           common.MAVLINK_MSG_ID_CAMERA_INFORMATION, component=1)
            assert ack.get_srcComponent() == 1
            assert ack.result == common.MAV_RESULT_UNSUPPORTED
        finally:
            gcs.close()


_PLANS: dict = {}


def _plan(name: str, **kw):
    key = (name, tuple(sorted(kw.items())))
    if key not in _PLANS:
        terrain = load_terrain(str(EXAMPLES / f"{name}.geojson"))
        _PLANS[key] = plan_survey(terrain, **{"planner": "etsp", **kw})
    return _PLANS[key]


def _check_flight(plan, flavour, speedup=200.0):
    flown = simulate_and_certify(plan, flavour=flavour, speedup=speedup)
    n = len(plan.vantage) * (len(plan.missions) if plan.fleet.mode == "shared-loop" else 1)
    # the messages our ground station received over UDP, and the photos the cameras took
    assert flown["camera_image_captured_received"] == n
    assert flown["photos_taken"] == n and flown["nadir_photos"] == n
    assert flown["coverage_basis"] == "photos"
    assert flown["coverage_fraction"] == 1.0 and flown["coverage_certified"]
    return flown


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_one_photo_per_vantage_point_and_capture_coverage_1(flavour):
    plan = _plan("holed-area", camera=Camera(fov_deg=90))
    plan = replace(plan, missions=build_missions(plan.fleet.tours, plan.terrain, plan.vehicle,
                                                 plan.limits, flavour=flavour))
    _check_flight(plan, flavour)


def test_photos_are_taken_within_delta_of_their_vantage_points():
    """Independent of the certifier: each photo's 3-D position against the vantage points."""
    from plan_survey.sim.fleet_runner import simulate_plan

    plan = _plan("holed-area", camera=Camera(fov_deg=90))
    r = simulate_plan(plan.missions, plan.terrain, plan.vehicle, speedup=200, fleet=plan.fleet)
    caps = [c for tr in r.tracks for c in tr.captures]
    pts = plan.vantage.points_m
    target = np.column_stack([pts[:, :2], pts[:, 2] + plan.terrain.ground_amsl(pts[:, 0],
                                                                               pts[:, 1])])
    nearest = []
    for c in caps:
        d = np.linalg.norm(target - np.array([c.x_m, c.y_m, c.z_amsl_m]), axis=1)
        nearest.append(int(np.argmin(d)))
        assert d.min() <= plan.limits.delta_m + 1e-6
        assert c.gimbal_pitch_deg == -90.0
    assert sorted(nearest) == list(range(len(pts)))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["katoomba-700x900", "two-areas-600x600"])
def test_capture_coverage_on_more_examples(name):
    _check_flight(_plan(name), "px4")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["urban-block"])
def test_capture_coverage_with_obstacles(name):
    """The δ-robust line-of-sight certificate (issue 14 item 5): photos taken where the
    aircraft reaches each vantage point's δ-sphere see the whole area."""
    from plan_survey.models import Limits
    # one altitude (60 m): free altitudes plan the same way at several times the cost
    plan = plan_survey(load_terrain(str(EXAMPLES / f"{name}.geojson")), planner="etsp",
                       limits=Limits(robust_los=True, altitude_m=60.0))
    assert plan.certificate.delta_robust_m == plan.limits.delta_m
    _check_flight(plan, "px4")


def test_cli_with_obstacles_warns_instead_of_exit_3_when_every_photo_was_taken(tmp_path,
                                                                               capsys):
    from terrain_files import box_m, collection, feature, point, polygon, write
    src = write(tmp_path, collection(
        feature(polygon(box_m(0, 0, 120, 90)), role="area"),
        feature(polygon(box_m(50, 30, 70, 60)), role="obstacle", height_m=25.0),
        feature(point(-10, -10), role="home")))
    out = tmp_path / "out"
    code = main([str(src), "--fov", "90", "--max-alt", "60", "--planner", "etsp",
                 "--simulate", "--speedup", "200", "--out", str(out)])
    err = capsys.readouterr().err
    flown = json.loads((out / "report.json").read_text())["flown"]
    assert code == 0
    assert flown["nadir_photos"] == flown["camera_image_captured_received"] > 0
    if flown["coverage_certified"]:
        assert "warning: flown coverage" not in err
    else:
        assert "warning: flown coverage" in err


def test_rectangular_camera_flight_reports_its_photos():
    plan = _plan("holed-area", camera=catalogue_camera("zenmuse-p1-24mm"),
                 uavs=2, fleet="shared-loop")
    _check_flight(plan, "px4")


def test_mission_without_capture_items_covers_nothing():
    plan = _plan("holed-area", camera=Camera(fov_deg=90))
    stripped = [replace(m, items=[replace(it, seq=k) for k, it in enumerate(
        [it for it in m.items if it.command != common.MAV_CMD_IMAGE_START_CAPTURE])])
        for m in plan.missions]
    flown = simulate_and_certify(replace(plan, missions=stripped), speedup=200)
    assert flown["photos_taken"] == 0 and flown["camera_image_captured_received"] == 0
    assert flown["coverage_fraction"] == 0.0 and not flown["coverage_certified"]
    assert flown["track_coverage_fraction"] == 1.0      # it flew there, it took no picture


def test_cli_simulate_without_captures_exits_3(tmp_path, capsys):
    out = tmp_path / "out"
    code = main([str(EXAMPLES / "holed-area.geojson"), "--fov", "90", "--planner", "etsp",
                 "--capture", "none", "--simulate", "--speedup", "200", "--out", str(out),
                 "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert "flown coverage not certified" in err and "0 photo" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_cli_simulate_with_photos_reports_both_coverages(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([str(EXAMPLES / "holed-area.geojson"), "--fov", "90", "--planner", "etsp",
                 "--simulate", "--speedup", "200", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    flown = report["flown"]
    assert flown["coverage_fraction"] == 1.0 and flown["track_coverage_fraction"] == 1.0
    assert f"from {report['vantage_point_count']} photos" in text


def test_video_mode_coverage_comes_from_the_recorded_part_of_the_track():
    plan = _plan("holed-area", camera=Camera(fov_deg=90))
    video = build_missions(plan.fleet.tours, plan.terrain, plan.vehicle, plan.limits,
                           capture="video")
    flown = simulate_and_certify(replace(plan, missions=video), speedup=200)
    assert flown["photos_taken"] == 0 and flown["coverage_basis"] == "video"
    # recording runs from the first vantage point to the last: every footprint is filmed
    assert flown["coverage_fraction"] == 1.0
