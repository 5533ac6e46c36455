"""Several launch points (``role: home`` features, issue 15): a strip too long for one
battery from either end is flown in sorties from both ends, each sortie written with its
own home, within the usable endurance by the independent whole-flight timing of its written
items, and the simulator, flying each sortie from its own home, sees the whole area."""
from __future__ import annotations

import json
import math

import pytest

from plan_survey import load_terrain
from plan_survey.cli import main
from plan_survey.io.wpl import parse_wpl
from plan_survey.mission.flight_time import mission_flight_time
from plan_survey.mission.types import Mission
from plan_survey.models import Multirotor
from terrain_files import box_m, collection, feature, point, polygon, write

ENDURANCE_MIN = 4.0
USABLE_S = ENDURANCE_MIN * 60 * 0.8


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    d = tmp_path_factory.mktemp("launch")
    two = write(d, collection(feature(polygon(box_m(0, 0, 800, 120)), role="area"),
                              feature(point(-10, 60), role="home"),
                              feature(point(810, 60), role="home")), name="two.geojson")
    one = write(d, collection(feature(polygon(box_m(0, 0, 800, 120)), role="area"),
                              feature(point(-10, 60), role="home")), name="one.geojson")
    return one, two


def _cli(path, out, *extra):
    return main([str(path), "--out", str(out), "--fov", "90", "--min-alt", "20",
                 "--max-alt", "40", "--v-hor", "8", "--endurance-min", str(ENDURANCE_MIN),
                 "--swap-min", "1", *extra])


def test_one_launch_point_cannot_reach_the_far_end(strip, tmp_path, capsys):
    one, _ = strip
    assert _cli(one, tmp_path / "o", "--quiet") == 3
    assert "vantage point" in capsys.readouterr().err


def test_sorties_fly_from_both_launch_points_within_endurance(strip, tmp_path, capsys):
    _, two = strip
    out = tmp_path / "out"
    assert _cli(two, out, "--uavs", "2", "--fleet", "partition", "--simulate",
                "--speedup", "1000") == 0
    summary = capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    terrain = load_terrain(two)
    launches = terrain.launches_xy_m
    assert len(launches) == 2
    sorties = report["sorties"]
    assert {s["home"] for s in sorties} == {1, 2}
    # each aircraft stays at one launch point, stated in the schedule
    at = {e["uav"]: e["home"] for e in report["fleet"]["uav_launch_points"]}
    assert sorted(at.values()) == [1, 2]
    for s in sorties:
        assert at[s["uav"]] == s["home"]
    assert [p["home"] for p in report["fleet"]["launch_points"]] == [1, 2]
    visited = sorted(v for s in sorties for v in s["vantage_indices"])
    assert visited == list(range(report["vantage_point_count"]))
    vehicle = Multirotor(v_hor_m_s=8.0)
    for s in sorties:
        home, items = parse_wpl((out / s["files"][1]).read_text())
        # the written home is the sortie's launch point
        hx, hy = launches[s["home"] - 1]
        x, y = terrain.frame.to_local(home.lon_deg, home.lat_deg)
        assert math.hypot(x - hx, y - hy) < 0.5, (s, x, y)
        # and the flight from its written legs, timed by the closed forms, fits
        lon, lat = terrain.frame.to_wgs84(hx, hy)
        mission = Mission(uav_id=s["uav"], items=items, home_lat_deg=float(lat),
                          home_lon_deg=float(lon), home_amsl_m=0.0, vehicle_kind="multirotor",
                          cruise_speed_m_s=8.0, hover_speed_m_s=8.0)
        ft = mission_flight_time(mission, terrain, vehicle)
        assert ft.total_s <= USABLE_S + 1e-6
        assert ft.total_s == pytest.approx(s["duration_s"], abs=0.01)
    flown = report["flown"]
    assert flown["coverage_fraction"] == 1.0 and flown["coverage_certified"]
    assert flown["waypoints_reached"] == flown["waypoints_total"]
    assert flown["battery_min_fraction"] >= 0.2 - 0.02
    assert flown["battery_failsafes"] == 0
    # each sortie flown from its own home within 10 % of its planned whole flight (the
    # simulator flies round r = every UAV's r-th sortie, in the schedule's order)
    rounds = [s for r in sorted({s["index"] for s in sorties}) for s in sorties
              if s["index"] == r]
    assert len(flown["sorties_flown"]) == len(rounds)
    for s, f in zip(rounds, flown["sorties_flown"]):
        assert f["uav"] == s["uav"]
        assert abs(f["flown_s"] - s["duration_s"]) <= 0.10 * f["flown_s"], (s, f)
    assert "from home 1" in summary and "from home 2" in summary
    assert "from home 2" in (out / "plan.html").read_text()


@pytest.mark.slow
def test_fixed_wing_sorties_from_two_launch_points(tmp_path):
    from plan_survey import plan_survey
    from plan_survey.models import Camera, FixedWing, Limits

    path = write(tmp_path, collection(feature(polygon(box_m(0, 0, 1200, 1000)), role="area"),
                                      feature(point(-10, -10), role="home"),
                                      feature(point(1210, 1010), role="home")))
    terrain = load_terrain(path)
    plane = FixedWing(speed_m_s=15.0, turn_radius_m=25.0, endurance_s=300.0,
                      reserve_fraction=0.2)
    plan = plan_survey(terrain, camera=Camera(fov_deg=90.0), vehicle=plane,
                       limits=Limits(altitude_m=60.0))   # one altitude: no descent
    assert plan.path_safety.certified
    assert {s.home for s in plan.fleet.sorties} == {1, 2}
    visited = sorted(v for s in plan.fleet.sorties for v in s.vantage_indices)
    assert visited == list(range(len(plan.vantage)))
    for s in plan.fleet.sorties:
        m = plan.missions[s.tour]
        hx, hy = terrain.launches_xy_m[s.home - 1]
        x, y = terrain.frame.to_local(m.home_lon_deg, m.home_lat_deg)
        assert math.hypot(x - hx, y - hy) < 0.5
        assert mission_flight_time(m, terrain, plane).total_s <= plane.usable_endurance_s
