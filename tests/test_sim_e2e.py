"""Plan → upload → download equals → fly → every vantage point's δ-neighbourhood reached,
flown coverage 1.0; shared loops keep c1; the CLI's --upload/--simulate paths and exit 4.

All traffic is real UDP on loopback between our client and the built-in simulator.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from plan_survey import load_terrain, plan_survey
from plan_survey.cli import main
from plan_survey.mavlink.defs import M
from plan_survey.models import Camera, FixedWing, Limits, Multirotor
from plan_survey.sim.fleet_runner import simulate_plan
from simhelpers import sim_world
from terrain_files import box_m, collection, feature, point, polygon, write

CAMERA = Camera(fov_deg=90.0)
LIMITS = Limits(min_alt_m=20.0, max_alt_m=40.0)
VEHICLE = Multirotor(v_hor_m_s=8.0, a_hor_m_s2=2.0, v_ver_m_s=3.0, a_ver_m_s2=1.0)


@pytest.fixture(scope="module")
def terrain_path(tmp_path_factory):
    d = tmp_path_factory.mktemp("e2e")
    return write(d, collection(feature(polygon(box_m(0, 0, 260, 180)), role="area"),
                               feature(point(-10, -10), role="home")))


def _vantage_reached(plan, result):
    t = plan.terrain
    pts = plan.vantage.points_m
    amsl = pts[:, 2] + t.ground_amsl(pts[:, 0], pts[:, 1])
    target = np.column_stack([pts[:, :2], amsl])
    flown = np.vstack([tr.xyz_m for tr in result.tracks])
    d = np.array([np.linalg.norm(flown - p, axis=1).min() for p in target])
    return d


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_plan_upload_fly_reaches_every_vantage_point(terrain_path, flavour):
    terrain = load_terrain(terrain_path)
    plan = plan_survey(terrain, camera=CAMERA, vehicle=VEHICLE, limits=LIMITS)
    assert plan.certificate.certified
    r = simulate_plan(plan.missions, terrain, VEHICLE, flavour=flavour, speedup=200,
                      fleet=plan.fleet)
    assert all(u.ok and u.verified for u in r.uploads)
    d = _vantage_reached(plan, r)
    assert d.max() <= LIMITS.delta_m + 1e-6, d.max()


def test_cli_simulate_writes_flown_coverage(terrain_path, tmp_path):
    out = tmp_path / "out"
    rc = main([str(terrain_path), "--out", str(out), "--fov", "90", "--min-alt", "20",
               "--max-alt", "40", "--uavs", "3", "--simulate", "--speedup", "200", "--quiet"])
    assert rc == 0
    flown = json.loads((out / "report.json").read_text())["flown"]
    assert flown["coverage_fraction"] == 1.0 and flown["coverage_certified"]
    assert flown["waypoints_reached"] == flown["waypoints_total"]
    assert flown["min_separation_m"] >= Limits().separation_m
    assert all(flown["uploads_verified"])


@pytest.mark.slow
def test_shared_loop_three_uavs_keep_c1(terrain_path):
    terrain = load_terrain(terrain_path)
    plan = plan_survey(terrain, camera=CAMERA, vehicle=VEHICLE, limits=LIMITS, uavs=3,
                       fleet="shared-loop")
    r = simulate_plan(plan.missions, terrain, VEHICLE, speedup=200, fleet=plan.fleet)
    assert r.min_separation_m >= LIMITS.separation_m
    assert _vantage_reached(plan, r).max() <= LIMITS.delta_m + 1e-6


def _planned_time_at_s(tour, w) -> float:
    """Planned time (s) at the path sample nearest to waypoint w."""
    path, t = tour.path_m, tour.notes["path_t_s"]
    return float(t[np.argmin(np.linalg.norm(path[:, :2] - [w.x_m, w.y_m], axis=1))])


def test_flown_lap_takes_about_the_planned_time(terrain_path):
    """The simulator flies the mission items (NAV_WAYPOINTs sampled along the Bézier
    curves, DO_CHANGE_SPEED from the velocity profile) close to the planned profile: from
    the first to the last survey waypoint it takes at most 1.35x the planned time (1.13x
    when written; 1.65x before the simulator tracked legs and turned corners on arcs and
    before vantage waypoints left δ/4 of tracking margin, when it circled back for 0.2 m
    acceptance spheres it had overshot)."""
    terrain = load_terrain(terrain_path)
    plan = plan_survey(terrain, camera=CAMERA, vehicle=VEHICLE, limits=LIMITS)
    r = simulate_plan(plan.missions, terrain, VEHICLE, speedup=1e6, fleet=plan.fleet)
    tour, mission, track = plan.tours[0], plan.missions[0], r.tracks[0]
    nav = [i for i, it in enumerate(mission.items) if it.command == M.MAV_CMD_NAV_WAYPOINT]
    reached = {k: t for k, t, *_ in track.reached}
    assert all(k in reached for k in nav)
    planned = (_planned_time_at_s(tour, tour.waypoints[-1])
               - _planned_time_at_s(tour, tour.waypoints[0]))
    flown = reached[nav[-1]] - reached[nav[0]]
    assert planned > 60.0
    assert planned * 0.95 <= flown <= 1.35 * planned, (flown, planned)


def test_fixed_wing_flies_its_dubins_tour_in_about_the_planned_time(tmp_path):
    """A fixed wing follows the sampled Dubins tour (pure pursuit along the waypoint
    polyline, waypoints done at their finish line as ArduPilot Plane does) instead of
    circling back for each 2 m acceptance circle it overshoots: 14x the planned time on the
    Katoomba example before, now within 20 % of the planned tour, with nearly every
    waypoint passed within its acceptance radius (checked on the flown track)."""
    path = write(tmp_path, collection(feature(polygon(box_m(0, 0, 600, 500)), role="area"),
                                      feature(point(-10, -10), role="home")))
    terrain = load_terrain(path)
    plane = FixedWing(speed_m_s=15.0, turn_radius_m=25.0)
    plan = plan_survey(terrain, camera=CAMERA, vehicle=plane,
                       limits=Limits(min_alt_m=30.0, max_alt_m=60.0))
    r = simulate_plan(plan.missions, terrain, plane, speedup=1e6, fleet=plan.fleet)
    mission, track = plan.missions[0], r.tracks[0]
    nav = [i for i, it in enumerate(mission.items) if it.command == M.MAV_CMD_NAV_WAYPOINT]
    reached = {k: t for k, t, *_ in track.reached}
    flown = reached[nav[-1]] - reached[nav[0]]
    planned = plan.tours[0].time_s
    assert 0.8 * planned <= flown <= 1.2 * planned, (flown, planned)
    passed = [w.reached for w in r.waypoints if w.item_index in nav]
    assert sum(passed) >= 0.97 * len(passed)


def test_tours_from_one_launch_point_are_launched_in_turn(tmp_path):
    """One UAV per area, both from one home: launched together, two fixed wings climbed out
    on top of each other and stayed 1.5 m apart into their survey phase. The runner launches
    them launch_interval_s apart and they keep c1 (and more) throughout."""
    from plan_survey.sim.fleet_runner import launch_interval_s
    path = write(tmp_path, collection(
        feature(polygon(box_m(0, 0, 300, 250)), role="area"),
        feature(polygon(box_m(0, 400, 300, 650)), role="area"),
        feature(point(-10, 320), role="home")))
    terrain = load_terrain(path)
    plane = FixedWing(speed_m_s=15.0, turn_radius_m=25.0)
    lim = Limits(min_alt_m=30.0, max_alt_m=60.0)
    plan = plan_survey(terrain, camera=CAMERA, vehicle=plane, limits=lim, uavs=2)
    assert plan.fleet.mode != "shared-loop" and len(plan.missions) == 2
    r = simulate_plan(plan.missions, terrain, plane, speedup=1e6, fleet=plan.fleet)
    starts = sorted(tr.start_t_s for tr in r.tracks)
    gap = launch_interval_s(plan.missions[0], plane)
    assert gap > 0 and starts[1] - starts[0] >= gap - 0.1
    assert r.min_separation_m >= lim.separation_m
    assert r.min_separation_airborne_m >= lim.separation_m


def test_cli_upload_to_two_vehicles_and_link_failure(terrain_path, tmp_path, capsys):
    with sim_world(2, flavour="ardupilot") as w:
        urls = f"{w.url(0)},{w.url(1)}"
        rc = main([str(terrain_path), "--out", str(tmp_path / "a"), "--fov", "90",
                   "--min-alt", "20", "--max-alt", "40", "--uavs", "2", "--upload", urls,
                   "--quiet"])
        assert rc == 0
        for k, v in enumerate(w.vehicles):
            doc = json.loads((tmp_path / "a" / f"uav-{k + 1}.plan").read_text())
            planned = [it for it in doc["mission"]["items"] if it["command"] == 16]
            stored = [it for it in v.server.mission[1:] if it.command == M.MAV_CMD_NAV_WAYPOINT]
            assert len(stored) == len(planned) > 0
            for p, s in zip(planned, stored):
                assert abs(s.x - round(p["params"][4] * 1e7)) <= 1
                assert abs(s.y - round(p["params"][5] * 1e7)) <= 1
        capsys.readouterr()
        rc = main([str(terrain_path), "--out", str(tmp_path / "b"), "--fov", "90",
                   "--min-alt", "20", "--max-alt", "40", "--uavs", "2",
                   "--upload", f"{w.url(0)},udpout:127.0.0.1", "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 4
        assert len(err) == 1 and "uav-2" in err[0] and "malformed" in err[0]
