"""Whole-flight time of a written mission (take-off, legs, return, landing): the closed forms
against the numerical velocity profile, and the planned time against the simulator flying
the same mission over loopback MAVLink (within 10 %)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from plan_survey import load_terrain, plan_survey
from plan_survey.cli import main
from plan_survey.mission.flight_time import (corner_pass_speed_m_s, leg_time_s,
                                             mission_flight_time)
from plan_survey.mission.tours.multirotor.velocity import rest_to_rest_time_s, speed_profile
from plan_survey.models import Camera, FixedWing, Limits, Multirotor
from plan_survey.sim.fleet_runner import simulate_plan
from terrain_files import box_m, collection, feature, point, polygon, write

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize("L,v0,v1", [(3.0, 0, 0), (40.0, 0, 0), (40.0, 4.0, 2.0),
                                     (200.0, 8.0, 0.0), (5.0, 3.0, 6.0), (12.0, 7.0, 7.0)])
def test_leg_closed_form_equals_the_numerical_profile(L, v0, v1):
    """The closed form against speed_profile on a densely sampled straight line with the
    same end speeds (forward–backward passes, an independent computation)."""
    vmax, a = 8.0, 2.0
    path = np.column_stack([np.linspace(0, L, 4001), np.zeros(4001), np.zeros(4001)])
    prof = speed_profile(path, limits4=(vmax, a, 3.0, 1.0), v_start_m_s=v0, v_end_m_s=v1)
    assert leg_time_s(L, v0, v1, vmax, a) == pytest.approx(prof.time_s, rel=2e-3)
    if v0 == v1 == 0:
        assert leg_time_s(L, 0, 0, vmax, a) == pytest.approx(rest_to_rest_time_s(L, vmax, a))


@pytest.mark.parametrize("turn_deg", [10.0, 45.0, 90.0, 135.0])
def test_corner_arc_stays_inside_its_share_of_the_acceptance_sphere(turn_deg):
    a, acc = 2.0, 1.0
    turn = math.radians(turn_deg)
    v = corner_pass_speed_m_s(turn, acc, 50.0, 50.0, a, 10.0)
    r = v * v / (0.8 * a)
    half = turn / 2
    # the arc at the waypoint: R·(sec − 1) from it (the lateral bound uses a_hor itself)
    assert v * v / a * (1 / math.cos(half) - 1) <= 0.5 * acc + 1e-9
    assert r * math.tan(half) <= 25.0 + 1e-9
    assert corner_pass_speed_m_s(math.pi, acc, 50, 50, a, 10.0) == 0.0


def _box_terrain(tmp_path, w, h):
    return load_terrain(write(tmp_path, collection(
        feature(polygon(box_m(0, 0, w, h)), role="area"), feature(point(-10, -10), role="home"))))


def _planned_vs_flown(plan, vehicle):
    r = simulate_plan(plan.missions, plan.terrain, vehicle, speedup=1e6, fleet=plan.fleet)
    out = []
    for mission, per in zip(plan.missions, r.per_uav_time_s):
        out.append((mission_flight_time(mission, plan.terrain, vehicle).total_s, per))
    return out


def _assert_within_10_percent(pairs):
    for planned, flown in pairs:
        assert math.isfinite(flown)
        assert abs(planned - flown) <= 0.10 * flown, (planned, flown)


def test_multirotor_whole_flight_matches_the_simulator(tmp_path):
    terrain = _box_terrain(tmp_path, 260, 180)
    vehicle = Multirotor(v_hor_m_s=8.0)
    plan = plan_survey(terrain, camera=Camera(fov_deg=90.0), vehicle=vehicle,
                       limits=Limits(min_alt_m=20.0, max_alt_m=40.0), uavs=2,
                       fleet="partition")
    pairs = _planned_vs_flown(plan, vehicle)
    _assert_within_10_percent(pairs)
    # the tour alone leaves out take-off and landing: the whole flight is longer
    assert all(p > t.time_s for (p, _), t in zip(pairs, plan.tours))


def test_fixed_wing_whole_flight_matches_the_simulator(tmp_path):
    terrain = _box_terrain(tmp_path, 600, 500)
    plane = FixedWing(speed_m_s=15.0, turn_radius_m=25.0)
    plan = plan_survey(terrain, camera=Camera(fov_deg=90.0), vehicle=plane,
                       limits=Limits(min_alt_m=30.0, max_alt_m=60.0))
    _assert_within_10_percent(_planned_vs_flown(plan, plane))


def test_holed_example_whole_flight_matches_the_simulator():
    vehicle = Multirotor()
    plan = plan_survey(load_terrain(EXAMPLES / "holed-area.geojson"), vehicle=vehicle)
    _assert_within_10_percent(_planned_vs_flown(plan, vehicle))


@pytest.mark.slow
@pytest.mark.parametrize("name,vehicle", [
    ("katoomba-700x900.geojson", Multirotor()), ("katoomba-700x900.geojson", FixedWing()),
    ("two-areas-600x600.geojson", Multirotor()), ("urban-block.geojson", Multirotor()),
    ("holed-area.geojson", FixedWing())])
def test_examples_whole_flight_matches_the_simulator(name, vehicle):
    plan = plan_survey(load_terrain(EXAMPLES / name), vehicle=vehicle)
    _assert_within_10_percent(_planned_vs_flown(plan, vehicle))


@pytest.mark.slow
def test_dem_example_whole_flight_matches_the_simulator():
    vehicle = Multirotor()
    plan = plan_survey(load_terrain(EXAMPLES / "mountain-jacksboro.geojson",
                                    dem_path=EXAMPLES / "jacksboro-dem.tif"), vehicle=vehicle)
    if max(len(m.items) for m in plan.missions) > 2000:
        pytest.skip("its mission has more items than the simulator stores (2,000)")
    _assert_within_10_percent(_planned_vs_flown(plan, vehicle))


def test_report_has_the_whole_flight_beside_the_tour_time(tmp_path):
    path = write(tmp_path, collection(feature(polygon(box_m(0, 0, 200, 150)), role="area"),
                                      feature(point(-10, -10), role="home")))
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out), "--fov", "90", "--max-alt", "40",
                 "--quiet"]) == 0
    uav = json.loads((out / "report.json").read_text())["uavs"][0]
    assert uav["flight_time_s"] > uav["mission_time_s"] > 0
