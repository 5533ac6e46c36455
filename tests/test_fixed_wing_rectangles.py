"""Rectangle footprints on a fixed wing: the camera faces the heading, so every vantage point
is passed on the footprints' heading (or its reverse), straight for a lead either side, and
the certificate allows a yaw error (the footprint shrunk to fit every turned copy).

Oracles: shapely's own rotation of the boxes (affinity.rotate) for the yaw-tolerant size; the
pure-Python Dubins closed forms (``dubins.path_length``) for the compiled leg lengths with
leads; the flown photos in the simulator (each at the heading the aircraft had when it took
it, certified with the camera as it is, no tolerance).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import example, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common
from shapely import affinity
from shapely.geometry import box

from plan_survey.cli import main
from plan_survey.models import FixedWing, Limits, catalogue_camera, yaw_tolerant_size
from plan_survey.mission.tours.fixedwing import _dtsp_kernels as K
from plan_survey.mission.tours.fixedwing import dubins
from plan_survey.mission.tours.fixedwing.planners import _leg_geometry, pass_heading_errors_deg
from plan_survey.mission.types import PlannerStatus, Tour, TourWaypoint
from plan_survey.pipeline import pass_heading_rad, plan_survey

from terrain_files import box_m, collection, feature, polygon, write


@settings(max_examples=60, deadline=None)
@given(w=st.floats(1.0, 300.0), h=st.floats(1.0, 300.0), tol=st.floats(0.0, 20.0))
@example(w=82.08, h=54.72, tol=3.0)
@example(w=100.0, h=5.0, tol=10.0)        # thin: the uniform scaling branch
def test_yaw_tolerant_size_fits_every_turned_copy_and_no_larger(w, h, tol):
    iw, ih = yaw_tolerant_size(w, h, tol)
    outer = box(-w / 2, -h / 2, w / 2, h / 2).buffer(1e-9 * max(w, h))
    for psi in np.linspace(-tol, tol, 41):
        inner = affinity.rotate(box(-iw / 2, -ih / 2, iw / 2, ih / 2), psi, origin=(0, 0))
        assert outer.covers(inner)
    if tol > 0:
        # tight under uniform growth: 0.1 % larger, some turned copy sticks out
        bw, bh = 1.001 * iw, 1.001 * ih
        assert any(not outer.covers(affinity.rotate(box(-bw / 2, -bh / 2, bw / 2, bh / 2), psi,
                                                    origin=(0, 0)))
                   for psi in np.linspace(-tol, tol, 401))
    else:
        assert (iw, ih) == (w, h)


poses = st.tuples(st.floats(-300, 300), st.floats(-300, 300), st.floats(0, 2 * math.pi))


@settings(max_examples=200, deadline=None)
@given(a=poses, b=poses, la=st.sampled_from([0.0, 5.0, 40.0]), lb=st.sampled_from([0.0, 40.0]),
       rho=st.floats(5.0, 80.0))
@example(a=(0.0, 0.0, 0.0), b=(30.0, 0.0, 0.0), la=40.0, lb=40.0, rho=20.0)   # in line, short
def test_leg_with_leads_is_the_closed_form_and_reads_backwards(a, b, la, lb, rho):
    geo = np.array([rho, la, lb])
    got = K.leg_matrix(0, np.array([a]), 1, np.array([b]), geo)[0, 0]
    plain = dubins.path_length(a, b, rho)
    if plain <= math.hypot(b[0] - a[0], b[1] - a[1]) + 1e-6 * max(1.0, plain) or la == lb == 0:
        want = plain
    else:
        a2 = (a[0] + la * math.cos(a[2]), a[1] + la * math.sin(a[2]), a[2])
        b2 = (b[0] - lb * math.cos(b[2]), b[1] - lb * math.sin(b[2]), b[2])
        want = la + lb + dubins.path_length(a2, b2, rho)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-6)
    assert got >= plain - 1e-6
    # the same leg flown backwards, headings flipped (the local search's flip rule)
    fb = (b[0], b[1], (b[2] + math.pi) % (2 * math.pi))
    fa = (a[0], a[1], (a[2] + math.pi) % (2 * math.pi))
    back = K.leg_matrix(1, np.array([fb]), 0, np.array([fa]), geo)[0, 0]
    assert back == pytest.approx(got, rel=1e-7, abs=1e-5)
    # the flown geometry: the samples' polyline is as long, and leaves and enters straight
    samp, _, _, length, _ = _leg_geometry(np.array(a), np.array(b), rho, rho / 50.0, la, lb)
    assert length == pytest.approx(got, rel=1e-9, abs=1e-6)
    poly = np.vstack([samp[:, :2], [b[:2]]])
    assert np.hypot(*np.diff(poly, axis=0).T).sum() == pytest.approx(got, rel=2e-3, abs=1e-3)
    if want != plain:
        sp = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poly, axis=0).T))])
        out = samp[sp[:-1] < la - 1e-9, 2]
        assert np.all(np.abs(np.remainder(out - a[2] + math.pi, 2 * math.pi) - math.pi) < 1e-9)
        if lb > 0:
            into = poly[-1] - poly[-2]
            assert abs(math.remainder(math.atan2(into[1], into[0]) - b[2], 2 * math.pi)) < 1e-6


def _terrain_file(tmp_path, w=500.0, h=360.0):
    return str(write(tmp_path, collection(feature(polygon(box_m(0, 0, w, h))))))


def _plan(tmp_path, **kw):
    from plan_survey.io.geojson_in import load_terrain
    terrain = load_terrain(_terrain_file(tmp_path))
    cam = catalogue_camera("phantom-4-rtk")
    return plan_survey(terrain, camera=cam, vehicle=FixedWing(turn_radius_m=30.0),
                       limits=Limits(altitude_m=cam.height_for_gsd_m(1.5)),
                       footprint="rectangle", **kw)


def test_every_vantage_point_is_passed_straight_on_the_footprint_heading(tmp_path):
    plan = _plan(tmp_path)
    heading = pass_heading_rad(plan.vantage)
    assert plan.camera.yaw_tolerance_deg == 3.0
    assert plan.certificate.certified and plan.certificate.method.endswith("-yaw±3°")
    # the certificate holds for the footprint turned ±3°: the turned copies' union still
    # covers the area (an independent shapely union, the whole camera, no tolerance)
    whole = plan.camera.model_copy(update={"yaw_tolerance_deg": 0.0})
    for turn in (-3.0, 3.0):
        rects = []
        for (x, y), alt, yaw in zip(plan.vantage.xy_m, plan.vantage.alt_m, plan.vantage.yaw_deg):
            w, l = whole.footprint_size_m(alt)
            rects.append(affinity.rotate(box(x - w / 2, y - l / 2, x + w / 2, y + l / 2),
                                         -(yaw + turn), origin=(x, y)))
        assert shapely.union_all(rects).covers(plan.terrain.region.buffer(-1e-6))
    tour = plan.fleet.tours[0]
    lead = tour.notes["pass_lead_m"]
    assert lead == pytest.approx(30.0)
    path = tour.path_m[:, :2]
    seg = np.diff(path, axis=0)
    seg_len = np.hypot(*seg.T)
    s = np.concatenate([[0.0], np.cumsum(seg_len)])
    pts = plan.vantage.xy_m
    for k, wp in enumerate(w for w in tour.waypoints if w.vantage_index is not None):
        at = int(np.argmin(np.hypot(path[:, 0] - wp.x_m, path[:, 1] - wp.y_m)))
        assert math.hypot(*(path[at] - (wp.x_m, wp.y_m))) < 1e-6
        assert math.hypot(*(path[at] - pts[wp.vantage_index])) <= 0.5 * plan.limits.delta_m + 1e-6
        # the path within the lead before and after the pass runs on the pass heading
        # (to 0.5°: poses in line may sit up to δ/2 apart across, joined by a flat S-curve)
        near = (s >= s[at] - lead + 1e-6) & (s <= s[at] + lead - 1e-6)
        idx = np.flatnonzero(near[:-1] & near[1:] & (seg_len > 1e-9))
        ang = np.arctan2(seg[idx, 1], seg[idx, 0])
        off = np.abs(np.remainder(ang - heading + math.pi / 2, math.pi) - math.pi / 2)
        assert len(idx) and off.max() < math.radians(0.5)
    # fixed wings are not commanded a yaw: param4 NaN at every vantage waypoint
    items = plan.missions[0].items
    shots = [k for k, it in enumerate(items) if it.command == common.MAV_CMD_IMAGE_START_CAPTURE]
    assert len(shots) == len(plan.vantage)
    assert all(items[k - 1].command == common.MAV_CMD_NAV_WAYPOINT and
               math.isnan(items[k - 1].param4) for k in shots)


def test_planners_that_cannot_hold_the_heading_are_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([_terrain_file(tmp_path), "--out", str(out), "--quiet", "--camera",
                 "phantom-4-rtk", "--footprint", "rectangle", "--vehicle", "fixed-wing",
                 "--planner", "csa"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--planner" in err[0] and "'best'" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("flags", [
    ["--camera", "phantom-4-rtk", "--yaw-tolerance", "3"],                      # cone
    ["--camera", "phantom-4-rtk", "--footprint", "rectangle", "--yaw-tolerance", "25"],
    ["--camera", "phantom-4-rtk", "--footprint", "rectangle", "--yaw-tolerance", "nan"],
])
def test_bad_yaw_tolerance_exits_2(tmp_path, capsys, flags):
    out = tmp_path / "out"
    assert main([_terrain_file(tmp_path), "--out", str(out), "--quiet", *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--yaw-tolerance" in err[0] and not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_fixed_wing_rectangles_fly_to_full_photo_coverage(tmp_path, flavour):
    """In the simulator: one photo per vantage point, each within the tolerance of the
    planned yaw at the heading flown, and the photos' rectangles at those headings (the
    whole camera) cover the area."""
    out = tmp_path / "out"
    assert main([_terrain_file(tmp_path), "--out", str(out), "--quiet", "--camera",
                 "phantom-4-rtk", "--gsd-cm", "1.5", "--footprint", "rectangle",
                 "--vehicle", "fixed-wing", "--turn-radius", "30", "--flavour", flavour,
                 "--simulate", "--speedup", "200"]) == 0
    report = json.loads((out / "report.json").read_text())
    flown = report["flown"]
    assert report["camera"]["yaw_tolerance_deg"] == 3.0
    assert flown["camera_image_captured_received"] == report["vantage_point_count"]
    assert flown["nadir_photos"] == report["vantage_point_count"]
    assert flown["photo_yaw_error_deg_max"] <= 3.0
    assert flown["coverage_fraction"] == 1.0 and flown["coverage_method"] == \
        "exact-rectangle-union"


def test_a_multirotor_rectangle_plan_keeps_no_tolerance(tmp_path):
    from plan_survey.io.geojson_in import load_terrain
    from plan_survey.models import Multirotor
    terrain = load_terrain(_terrain_file(tmp_path, 200.0, 150.0))
    cam = catalogue_camera("phantom-4-rtk")
    plan = plan_survey(terrain, camera=cam, vehicle=Multirotor(), planner="etsp",
                       limits=Limits(altitude_m=50.0), footprint="rectangle")
    assert plan.camera.yaw_tolerance_deg == 0.0
    assert plan.certificate.method == "exact-rectangle-union"


def _tour(xy, vantage):
    wps = [TourWaypoint(x_m=float(x), y_m=float(y), alt_m=50.0,
                        vantage_index=k if k in vantage else None) for k, (x, y) in enumerate(xy)]
    return Tour(path_m=np.array([[x, y, 50.0] for x, y in xy]), waypoints=wps,
                order=list(vantage), length_m=0.0, time_s=0.0, planner="test",
                status=PlannerStatus.EXACT)


@pytest.mark.parametrize("turn_deg", [0.0, 2.0, 10.0, 120.0])
def test_pass_heading_errors_measure_the_written_legs_within_the_lead(turn_deg):
    """A pass along east (heading 0) whose lead-out turns by ``turn_deg`` after 10 m: the
    error is the turn when it happens within the lead (30 m), nothing when beyond it (60 m),
    inf when the legs reverse; flown westwards it is the same pass (modulo π)."""
    t = math.radians(turn_deg)
    for at, seen in ((10.0, True), (60.0, False)):
        xy = [(-40.0, 0.0), (0.0, 0.0), (at, 0.0),
              (at + 40.0 * math.cos(t), 40.0 * math.sin(t))]
        for pts in (xy, [(-x, -y) for x, y in xy]):
            err = pass_heading_errors_deg(_tour(pts, {1}), 0.0, 30.0)[1]
            if not seen:
                assert err == pytest.approx(0.0, abs=1e-9)
            elif turn_deg > 90:
                assert err == math.inf
            else:
                assert err == pytest.approx(turn_deg, abs=1e-9)


def test_a_pass_turned_off_the_heading_is_refused(tmp_path, monkeypatch):
    """The written passes are checked after the repair: a planner whose passes are 10° off
    the footprint heading gives PassHeadingNotHeld (exit 3), nothing written."""
    from plan_survey import pipeline
    from plan_survey.errors import PassHeadingNotHeld
    real = pipeline.pass_heading_rad
    monkeypatch.setattr(pipeline, "_on_footprint_heading",
                        lambda plan_one, vantage, vehicle: (
                            lambda p, h, v, lim, **kw: plan_one(
                                p, h, v, lim, pass_heading_rad=real(vantage) + math.radians(10),
                                lead_m=vehicle.min_turn_radius_m, **kw)))
    with pytest.raises(PassHeadingNotHeld, match="10.0° off the footprint heading"):
        _plan(tmp_path)


@settings(max_examples=40, deadline=None)
@given(heading=st.floats(0.0, 2 * math.pi), lanes=st.lists(st.integers(1, 6), min_size=1,
                                                            max_size=6))
def test_lane_order_is_a_serpentine_over_the_lanes(heading, lanes):
    """Lanes 70 m apart across the heading (points jittered by < 1 m across, 40 m apart
    along, in a shuffled input order): the order is a permutation that takes the lanes in
    turn, along the heading in the first, against it in the next, and so on."""
    from plan_survey.mission.tours.fixedwing.planners import lane_order
    u = np.array([math.cos(heading), math.sin(heading)])
    v = np.array([-math.sin(heading), math.cos(heading)])
    rng = np.random.default_rng(len(lanes))
    pts, lane_of = [], []
    for k, count in enumerate(lanes):
        for j in range(count):
            pts.append(40.0 * j * u + (70.0 * k + rng.uniform(-0.5, 0.5)) * v)
            lane_of.append(k)
    perm = rng.permutation(len(pts))
    pts, lane_of = np.array(pts)[perm], np.array(lane_of)[perm]
    order = lane_order(pts, heading)
    assert sorted(order) == list(range(len(pts)))
    assert list(lane_of[order]) == sorted(lane_of)
    for k in range(len(lanes)):
        along = [pts[i] @ u for i in order if lane_of[i] == k]
        assert along == sorted(along, reverse=bool(k % 2))


@settings(max_examples=50, deadline=None)
@given(yaw=st.floats(0.0, 359.0), errors=st.lists(st.floats(-20.0, 20.0), min_size=1,
                                                   max_size=8),
       flips=st.lists(st.booleans(), min_size=8, max_size=8))
def test_photo_yaw_error_is_the_largest_turn_modulo_180(yaw, errors, flips):
    """Photos at the planned yaw plus an error, some turned by 180° on top (the same
    rectangle): the reported error is the largest |error| (to the 4 decimals it keeps)."""
    from plan_survey.sim.fleet_runner import photo_yaw_error_deg
    photos = [(yaw + e + (180.0 if f else 0.0)) % 360.0 for e, f in zip(errors, flips)]
    got = photo_yaw_error_deg(np.array(photos), np.full(3, yaw))
    assert got == pytest.approx(max(abs(e) for e in errors), abs=1e-4)
    assert photo_yaw_error_deg(np.empty(0), np.full(3, yaw)) is None
