"""The simulator's battery (the planner's time model): BATTERY_STATUS and SYS_STATUS report
the remaining share over real loopback MAVLink in both flavours, a mission flown past its
endurance triggers the low-battery RTL, and a plan of sorties is flown as its schedule
with full coverage and the battery above the reserve."""
from __future__ import annotations

import json
import math
import time

import pytest

from plan_survey.cli import main
from plan_survey.mavlink.link import connect
from plan_survey.models import Multirotor
from plan_survey.sim.fleet_runner import simulate_plan
from simhelpers import make_mission, make_terrain, sim_world
from terrain_files import box_m, collection, feature, point, polygon, write

TERRAIN = make_terrain()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_battery_telemetry_drains_in_flight(flavour):
    mc = Multirotor(v_hor_m_s=8.0, endurance_s=600.0)
    mission = make_mission(TERRAIN, [(200, 0), (200, 200), (0, 200)], alt_m=30.0)
    with sim_world(flavour=flavour, vehicle=mc, speedup=100) as w:
        with connect(w.url(0), timeout_s=3) as link:
            link.upload_mission(mission)
            tel = link.telemetry
            deadline = time.monotonic() + 5
            while (tel.battery is None or tel.sys_status is None) and \
                    time.monotonic() < deadline:
                link.pump(0.05)
            assert tel.battery.battery_remaining == 100
            assert tel.sys_status.battery_remaining == 100
            link.start()
            deadline = time.monotonic() + 10
            sim = w.vehicles[0]
            while sim.sim_t < 60.0 and time.monotonic() < deadline:
                link.pump(0.05)
            link.pump(0.3)
            t_sim = sim.sim_t
            b, s = tel.battery.battery_remaining, tel.sys_status.battery_remaining
            # one airborne second drains 1/600; telemetry is at most a second or two old
            expect = 100 * (1 - t_sim / 600.0)
            assert 0 < b < 100 and abs(b - expect) <= 2.5, (b, expect)
            assert abs(s - b) <= 1
            assert tel.battery.time_remaining > 0


def test_a_mission_flown_past_its_endurance_triggers_rtl():
    mc = Multirotor(v_hor_m_s=8.0, endurance_s=90.0)
    pts = [(300, 0), (300, 300), (0, 300), (-300, 300)]
    mission = make_mission(TERRAIN, pts, alt_m=30.0)
    r = simulate_plan([mission], TERRAIN, mc, speedup=1e6)
    tr = r.tracks[0]
    assert tr.battery_failsafe_t_s is not None
    # at 10 % left: 81 airborne seconds (take-off included) after the start
    assert tr.battery_failsafe_t_s - tr.start_t_s == pytest.approx(0.9 * 90.0, abs=1.0)
    assert not r.all_waypoints_reached            # it gave up the mission
    hx, hy = TERRAIN.home_xy_m
    assert math.hypot(tr.xyz_m[-1, 0] - hx, tr.xyz_m[-1, 1] - hy) < 1.0
    assert abs(tr.alt_agl_m[-1]) < 0.1 and tr.landed_t_s is not None


def test_without_an_endurance_the_battery_stays_full():
    mc = Multirotor(v_hor_m_s=8.0)
    r = simulate_plan([make_mission(TERRAIN, [(100, 0)], alt_m=20.0)], TERRAIN, mc,
                      speedup=1e6)
    assert r.tracks[0].battery_min_fraction == 1.0
    assert r.tracks[0].battery_failsafe_t_s is None


def test_schedule_of_sorties_is_flown_with_full_coverage(tmp_path):
    path = write(tmp_path, collection(feature(polygon(box_m(0, 0, 300, 200)), role="area"),
                                      feature(point(-10, -10), role="home")))
    out = tmp_path / "out"
    rc = main([str(path), "--out", str(out), "--fov", "90", "--min-alt", "20", "--max-alt",
               "40", "--v-hor", "8", "--endurance-min", "3", "--swap-min", "1", "--simulate",
               "--speedup", "1000", "--quiet"])
    assert rc == 0
    report = json.loads((out / "report.json").read_text())
    flown = report["flown"]
    assert len(report["sorties"]) > 1
    assert flown["coverage_fraction"] == 1.0 and flown["coverage_certified"]
    assert flown["waypoints_reached"] == flown["waypoints_total"]
    assert len(flown["sorties_flown"]) == len(report["sorties"])
    # never into the reserve (20 %), and no failsafe
    assert flown["battery_min_fraction"] >= 0.2 - 0.02
    assert flown["battery_failsafes"] == 0


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["holed-area.geojson", "two-areas-600x600.geojson",
                                  "urban-block.geojson"])
def test_examples_split_at_five_minutes_never_fly_into_the_reserve(name, tmp_path):
    out = tmp_path / "out"
    assert main([str(EXAMPLES / name), "--out", str(out), "--endurance-min", "5",
                 "--simulate", "--speedup", "1000", "--quiet"]) == 0
    report = json.loads((out / "report.json").read_text())
    flown = report["flown"]
    if name == "urban-block.geojson":
        # photos taken within δ of vantage points certified by line of sight at the points
        # themselves: 99 % seen, not 100 %, until that certificate is δ-robust (issue 14,
        # item 5; tests/test_sim_camera.py holds the strict expected failure)
        assert flown["coverage_fraction"] >= 0.99
    else:
        assert flown["coverage_fraction"] == 1.0
    assert flown["battery_min_fraction"] >= 0.2, flown.get("sorties_flown")
    assert flown["battery_failsafes"] == 0
    # each sortie's planned whole flight within 10 % of its flown time (the simulator flies
    # round r = every UAV's r-th sortie, in the schedule's order); a plan that fits one
    # flight is flown as without an endurance (tests/test_flight_time.py checks that one)
    sorties = report["sorties"]
    rounds = [s for r in sorted({s["index"] for s in sorties}) for s in sorties
              if s["index"] == r]
    if len(sorties) == 1:
        return
    assert len(flown["sorties_flown"]) == len(rounds)
    for s, f in zip(rounds, flown["sorties_flown"]):
        assert f["uav"] == s["uav"]
        assert abs(f["flown_s"] - s["duration_s"]) <= 0.10 * f["flown_s"], (s, f)


@pytest.mark.slow
def test_katoomba_at_five_minutes_names_the_point_out_of_reach(tmp_path, capsys):
    """Its far corner is ~965 m from home: out, back, the climb to 115 m and the descent
    take more than the 4 minutes (less the model margin) a 5-minute battery leaves."""
    out = tmp_path / "out"
    assert main([str(EXAMPLES / "katoomba-700x900.geojson"), "--out", str(out),
                 "--endurance-min", "5", "--quiet"]) == 3
    assert "vantage point" in capsys.readouterr().err
    assert not out.exists()
