"""The simulator's seams on their own: guidance objects fly a leg / an RTL and say when it is
done, without a vehicle; the mission executor sequences items for a stand-in host.

Oracles: the acceptance sphere (3-D distance computed here), the ground, home, and the
MAVLink meaning of DO_JUMP's repeat count (common.xml: "Repeat count").
"""
from __future__ import annotations

import math

import pytest

from plan_survey.mavlink.defs import M, WireItem
from plan_survey.models import FixedWing, Multirotor
from plan_survey.sim.dynamics import State
from plan_survey.sim.executor import ACTIVE, COMPLETE, MissionExecutor
from plan_survey.sim.frames import TangentPlaneFrame
from plan_survey.sim.guidance import (DONE, LANDED, FixedWingGuidance, Land, MultirotorGuidance,
                                      NavState, Rtl, Takeoff, guidance_for)

DT = 0.05
GROUND_M = 100.0


def flat(x, y):
    return GROUND_M


def test_guidance_for_picks_the_kind():
    assert isinstance(guidance_for(Multirotor(), State(), flat), MultirotorGuidance)
    assert isinstance(guidance_for(FixedWing(speed_m_s=15.0, turn_radius_m=25.0), State(),
                                   flat), FixedWingGuidance)


@pytest.mark.parametrize("target", [(60.0, 0.0, 130.0), (-30.0, 45.0, 120.0)])
def test_multirotor_leg_arrival_is_inside_the_acceptance_sphere(target):
    g = MultirotorGuidance(Multirotor(v_hor_m_s=8.0), State(0.0, 0.0, 120.0), flat)
    nav = NavState(3, M.MAV_CMD_NAV_WAYPOINT, target_m=target, accept_m=0.5,
                   from_xy_m=(0.0, 0.0))
    for _ in range(2000):
        prev = (g.state.x, g.state.y, g.state.z)
        arrival = g.fly_leg(nav, DT)
        assert g.state.ground_speed <= 8.0 + 1e-9
        if arrival is not None:
            break
    assert arrival is not None
    x, y, z = arrival.at_m
    assert math.dist((x, y, z), target) <= 0.5 + 1e-9
    # the arrival point lies on this step's segment
    cur = (g.state.x, g.state.y, g.state.z)
    assert 0.0 <= arrival.frac <= 1.0
    assert math.dist(prev, (x, y, z)) + math.dist((x, y, z), cur) == pytest.approx(
        math.dist(prev, cur), abs=1e-9)


def test_fixed_wing_rtl_climbs_returns_and_lands_over_home():
    g = FixedWingGuidance(FixedWing(speed_m_s=15.0, turn_radius_m=25.0),
                          State(400.0, 300.0, 140.0, heading=1.0), flat)
    g.sub = Rtl(150.0)
    kinds, result = set(), None
    for _ in range(20000):
        result = g.fly_sub(DT, (0.0, 0.0))
        kinds.add(type(g.sub).__name__)
        if result is not None:
            break
    assert result == LANDED
    assert kinds == {"Rtl", "Land"}       # the RTL became a landing over home
    s = g.state
    assert s.z == GROUND_M and (s.vx, s.vy, s.vz) == (0.0, 0.0, 0.0)
    # it spirals down on an orbit over home of radius max(1.2 turn radius, 20 m)
    assert math.hypot(s.x, s.y) <= 1.2 * 25.0 + 5.0


def test_multirotor_takeoff_is_done_at_its_altitude_and_lands_straight_down():
    g = MultirotorGuidance(Multirotor(), State(5.0, 5.0, GROUND_M), flat)
    g.sub = Takeoff(GROUND_M + 20.0)
    while g.fly_sub(DT, (0.0, 0.0)) != DONE:
        pass
    assert g.state.z >= GROUND_M + 19.5 and math.hypot(g.state.x - 5, g.state.y - 5) < 1e-9
    g.sub = Land(5.0, 5.0)
    while g.fly_sub(DT, (0.0, 0.0)) != LANDED:
        pass
    assert g.state.z == GROUND_M and math.hypot(g.state.x - 5, g.state.y - 5) < 1e-9


class _Host:
    """The least a MissionExecutor needs (executor.ExecutorHost)."""

    def __init__(self, items):
        self.frame = TangentPlaneFrame(150.0, -33.0)
        self.guidance = MultirotorGuidance(Multirotor(), State(0.0, 0.0, GROUND_M), flat)
        self.home_amsl = GROUND_M
        self.sim_t = 0.0
        self.default_acceptance_m = 2.0
        self.camera = None
        self.first_seq = 0
        self.items = items
        self.reached: list[int] = []
        self.completed = 0

    @property
    def state(self):
        return self.guidance.state

    def ground(self, x, y):
        return GROUND_M

    def mission_items(self):
        return self.items

    def send_mission_current(self):
        pass

    def on_item_reached(self, seq):
        self.reached.append(seq)

    def on_mission_complete(self):
        self.completed += 1

    def _start_rtl(self):
        self.guidance.sub = Rtl(self.state.z)

    def _run_sub(self, dt):
        return self.guidance.fly_sub(dt, (0.0, 0.0)) is not None


def _wp(seq, frame, dx, dy):
    lon, lat = frame.to_wgs84(dx, dy)
    return WireItem(seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 1,
                    0.0, 1.0, 0.0, math.nan, int(round(lat * 1e7)), int(round(lon * 1e7)),
                    20.0)


@pytest.mark.parametrize("repeat", [0, 1, 2])
def test_executor_do_jump_repeats_the_stated_number_of_times(repeat):
    frame = TangentPlaneFrame(150.0, -33.0)
    items = [_wp(0, frame, 30.0, 0.0), _wp(1, frame, 30.0, 30.0),
             WireItem(2, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_JUMP, 0, 1, 0.0, float(repeat),
                      0.0, 0.0, 0, 0, 0.0),
             _wp(3, frame, 0.0, 30.0)]
    host = _Host(items)
    ex = MissionExecutor(host)
    ex.on_new_mission()
    ex.resume()
    assert ex.mission_state == ACTIVE and ex.nav.seq == 0
    for k in range(20000):
        host.sim_t = (k + 1) * DT
        if not ex.flying:
            break
        ex.fly(DT)
    assert host.reached == [0, 1] * (repeat + 1) + [3]
    assert ex.mission_state == COMPLETE and host.completed == 1


def test_a_nav_land_paused_and_resumed_still_lands_at_its_point():
    """Pausing (HOLD) during a mission's NAV_LAND and switching back to the mission starts
    the landing again (it once hovered there for ever)."""
    from plan_survey.mavlink.defs import PX4
    from plan_survey.sim.vehicle import HOLD, MISSION, SimVehicle

    lat0, lon0 = -33.7, 150.3
    veh = SimVehicle(1, Multirotor(), flavour=PX4, home_lat_deg=lat0, home_lon_deg=lon0,
                     home_amsl_m=GROUND_M)
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    lon1, lat1 = (float(v) for v in veh.frame.to_wgs84(80.0, 0.0))

    def item(seq, cmd, lat, lon, z):
        return WireItem(seq, rel, cmd, 0, 1, 0.0, 0.0, 0.0, math.nan, int(round(lat * 1e7)),
                        int(round(lon * 1e7)), z)
    veh.server.plans[0] = [item(0, M.MAV_CMD_NAV_TAKEOFF, lat0, lon0, 20.0),
                           item(1, M.MAV_CMD_NAV_WAYPOINT, lat1, lon1, 20.0),
                           item(2, M.MAV_CMD_NAV_LAND, lat1, lon1, 0.0)]
    veh._on_new_mission()
    assert veh._arm(True, False) == M.MAV_RESULT_ACCEPTED
    assert veh._mission_start(None) == M.MAV_RESULT_ACCEPTED
    t, paused = 0.0, False
    for _ in range(20000):
        t += DT
        veh.step(DT, t)
        if veh.current_seq == 2 and not paused and veh.state.z < GROUND_M + 15.0:
            paused = True
            assert veh._enter(HOLD) == M.MAV_RESULT_ACCEPTED
            for _ in range(40):
                t += DT
                veh.step(DT, t)
            assert veh._enter(MISSION) == M.MAV_RESULT_ACCEPTED
        if paused and veh.landed:
            break
    assert paused and veh.landed
    s = veh.state
    assert s.z == GROUND_M and math.hypot(s.x - 80.0, s.y) < 1.0
    assert 2 in [r[0] for r in veh.reached]
