"""The point-mass autopilot simulator: dynamics against closed forms, flights end to end over
loopback UDP (both flavours), commands, telemetry, shared-loop separation, CLI.

Independent oracles: closed-form travel times, geometry of the commanded waypoints (the
distance from the recorded track to each waypoint is computed here, not by the runner),
pymavlink's own decoding of the vehicle's telemetry.
"""
from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plan_survey.mavlink.link import connect
from plan_survey.mavlink.defs import M, PX4_AUTO_MISSION
from plan_survey.mission.types import FleetPlan, LoopSlot, Tour
from plan_survey.models import Limits, Multirotor
from plan_survey.sim.cli import run_sim
from plan_survey.sim.dynamics import FixedWingDynamics, MultirotorDynamics, State
from plan_survey.sim.fleet_runner import simulate_plan
from plan_survey.sim.proxy import LossyProxy
from simhelpers import (HOME_AMSL, RawGCS, fixed_wing, latlon_of, make_mission,
                        make_terrain, sim_world)

TERRAIN = make_terrain()
MC = Multirotor(v_hor_m_s=8.0, a_hor_m_s2=2.0, v_ver_m_s=3.0, a_ver_m_s2=1.0)


# ------------------------------------------------------------------ dynamics, closed forms
def _rest_to_rest_time(L, v, a, dt=0.005):
    dyn = MultirotorDynamics(v, a, 3.0, 1.0)
    s = State()
    t = 0.0
    while not (abs(s.x - L) < 0.02 and s.ground_speed < 0.05):
        dyn.step(s, L, 0.0, 0.0, v, 0.0, dt)
        t += dt
        assert t < 10 * (L / v + v / a)
    return t


@pytest.mark.parametrize("L", [16.0, 100.0])
def test_multirotor_straight_leg_matches_closed_form(L):
    v, a = 10.0, 2.0
    expected = 2 * math.sqrt(L / a) if L <= v * v / a else L / v + v / a
    assert _rest_to_rest_time(L, v, a) == pytest.approx(expected, rel=0.03)


@settings(max_examples=30, deadline=None)
@given(tx=st.floats(-200, 200), ty=st.floats(-200, 200), tz=st.floats(-30, 30),
       v=st.floats(1, 15), a=st.floats(0.5, 4))
def test_multirotor_respects_limits(tx, ty, tz, v, a):
    dyn = MultirotorDynamics(v, a, 2.0, 1.0)
    s = State()
    dt = 0.05
    for _ in range(200):
        vx, vy, vz = s.vx, s.vy, s.vz
        dyn.step(s, tx, ty, tz, 100.0, 0.0, dt)
        assert s.ground_speed <= v + 1e-9
        assert abs(s.vz) <= 2.0 + 1e-9
        assert math.hypot(s.vx - vx, s.vy - vy) <= a * dt + 1e-9
        assert abs(s.vz - vz) <= 1.0 * dt + 1e-9


@settings(max_examples=30, deadline=None)
@given(tx=st.floats(-150, 150), ty=st.floats(-150, 150), h0=st.floats(0, 2 * math.pi))
def test_fixed_wing_constant_speed_bounded_turn_rate_and_reaches(tx, ty, h0):
    v, rho = 15.0, 30.0
    dyn = FixedWingDynamics(v, rho, 3.0)
    s = State(heading=h0)
    dt = 0.05
    for k in range(4000):
        h = s.heading
        dyn.step(s, tx, ty, 0.0, v, 0.0, dt)
        dh = (s.heading - h + math.pi) % (2 * math.pi) - math.pi
        assert abs(dh) <= v / rho * dt + 1e-9
        assert s.ground_speed == pytest.approx(v)
        if math.hypot(s.x - tx, s.y - ty) <= 2.0:
            break
    else:
        pytest.fail("fixed wing never reached its target")


def test_fixed_wing_orbit_period():
    v, rho, R = 15.0, 30.0, 50.0
    dyn = FixedWingDynamics(v, rho, 3.0)
    s = State(x=R, y=0.0, heading=math.pi)     # on the circle, heading south (clockwise)
    dt = 0.02
    for _ in range(3000):   # settle
        dyn.orbit(s, 0.0, 0.0, R, 0.0, v, dt)
    ang0 = math.atan2(s.y, s.x)
    total, t, prev = 0.0, 0.0, ang0
    while total < 2 * math.pi:
        dyn.orbit(s, 0.0, 0.0, R, 0.0, v, dt)
        ang = math.atan2(s.y, s.x)
        total += abs((ang - prev + math.pi) % (2 * math.pi) - math.pi)
        prev = ang
        t += dt
    assert math.hypot(s.x, s.y) == pytest.approx(R, rel=0.02)
    assert t == pytest.approx(2 * math.pi * R / v, rel=0.02)


# ------------------------------------------------------------------ flights end to end
PTS = [(60, 0), (60, 60), (0, 60), (-40, 20), (-20, -40)]


def _targets(mission, terrain):
    out = []
    for k, it in enumerate(mission.items):
        if it.command == M.MAV_CMD_NAV_WAYPOINT:
            x, y = terrain.frame.to_local(it.lon_deg, it.lat_deg)
            out.append((k, np.array([float(x), float(y), mission.home_amsl_m + it.z_m]),
                        it.param2))
    return out


def _check_all_reached(result, missions, terrain, home_tol_m=1.0):
    for tr, mis in zip(result.tracks, missions):
        for k, p, acc in _targets(mis, terrain):
            d = np.linalg.norm(tr.xyz_m - p, axis=1).min()
            assert d <= acc + 1e-6, f"uav {mis.uav_id} item {k}: closest {d:.2f} m > {acc}"
        # landed at home (a fixed wing on its landing circle over home), on the ground
        hx, hy = terrain.home_xy_m
        assert math.hypot(tr.xyz_m[-1, 0] - hx, tr.xyz_m[-1, 1] - hy) < home_tol_m
        assert abs(tr.alt_agl_m[-1]) < 0.1
        assert tr.landed_t_s is not None
    assert result.all_waypoints_reached


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_fly_multirotor_mission(flavour):
    missions = [make_mission(TERRAIN, PTS, accept_m=1.5)]
    r = simulate_plan(missions, TERRAIN, MC, flavour=flavour, speedup=100)
    assert r.uploads[0].ok and r.uploads[0].verified
    _check_all_reached(r, missions, TERRAIN)
    # a lower bound from the geometry: path length at v_hor plus climb and descent
    pts = np.array([[0, 0]] + PTS + [[0, 0]], float)
    length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert r.mission_time_s > length / MC.v_hor_m_s + 2 * 25.0 / MC.v_ver_m_s
    assert r.mission_time_s < 4 * (length / MC.v_hor_m_s + 2 * 25.0 / MC.v_ver_m_s)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_fly_fixed_wing_mission(flavour):
    fw = fixed_wing()
    missions = [make_mission(TERRAIN, [(150, 0), (150, 150), (-100, 100)], accept_m=5.0,
                             vehicle_kind="fixed-wing")]
    r = simulate_plan(missions, TERRAIN, fw, flavour=flavour, speedup=100)
    circle = max(1.2 * fw.min_turn_radius_m, 20.0)   # the simulator's landing circle
    _check_all_reached(r, missions, TERRAIN, home_tol_m=circle * 1.3)
    tr = r.tracks[0]
    v = np.linalg.norm(np.diff(tr.xyz_m[:, :2], axis=0), axis=1) / np.diff(tr.t_s)
    airborne = tr.alt_agl_m[1:] > 1.0
    assert np.allclose(v[airborne], fw.speed_m_s, rtol=1e-6)   # constant speed


def test_do_change_speed_is_honoured():
    missions = [make_mission(TERRAIN, [(150, 0), (150, 100)], speed_m_s=4.0)]
    r = simulate_plan(missions, TERRAIN, MC, speedup=100)
    tr = r.tracks[0]
    v = np.linalg.norm(np.diff(tr.xyz_m[:, :2], axis=0), axis=1) / np.diff(tr.t_s)
    t0, t1 = tr.survey_window_s
    survey = (tr.t_s[1:] >= t0) & (tr.t_s[1:] <= t1)
    assert v[survey].max() <= 4.0 + 1e-6
    assert v[survey].max() >= 3.9


def _loop_fleet(m: int, n_vertices: int = 12, radius: float = 60.0, alt: float = 25.0):
    """m rotated copies of a regular polygon loop, deployed for a synchronised start."""
    verts = [(radius * math.cos(2 * math.pi * j / n_vertices),
              radius * math.sin(2 * math.pi * j / n_vertices)) for j in range(n_vertices)]
    missions, tours = [], []
    for k in range(m):
        s = k * n_vertices // m
        loop = verts[s:] + verts[:s] + [verts[s]]
        missions.append(make_mission(TERRAIN, loop, uav_id=k + 1, alt_m=alt, accept_m=2.0))
        tours.append(Tour(path_m=np.zeros((2, 3)), waypoints=[], order=[], length_m=0.0,
                          time_s=0.0, planner="test-loop",
                          loop_slot=LoopSlot(deploy_rank=k, hold_at_waypoint_index=0)))
    return missions, FleetPlan(tours=tours, mode="shared-loop",
                               start_offsets_s=[0.0] * m)


@pytest.mark.parametrize("m,flavour", [(2, "px4"), (4, "ardupilot")])
def test_shared_loop_keeps_separation(m, flavour):
    c1 = Limits().separation_m
    missions, fleet = _loop_fleet(m)
    r = simulate_plan(missions, TERRAIN, MC, flavour=flavour, speedup=100, fleet=fleet)
    _check_all_reached(r, missions, TERRAIN)
    assert r.sync_start_t_s is not None
    # independent recomputation over the common survey phase
    t = r.tracks[0].t_s
    start = r.sync_start_t_s
    end = min(tr.survey_window_s[1] for tr in r.tracks)
    win = (t >= start) & (t <= end)
    own = min(np.linalg.norm(a.xyz_m[win] - b.xyz_m[win], axis=1).min()
              for i, a in enumerate(r.tracks) for b in r.tracks[i + 1:])
    assert own >= c1
    assert r.min_separation_m >= c1
    assert r.min_separation_m <= own + 1e-9
    assert all(t > 0 for t in r.per_uav_time_s)          # every UAV started and landed
    assert r.mission_time_s >= max(r.per_uav_time_s)
    # evenly spaced: chord between neighbours on the loop, up to start-up transients
    chord = 2 * 60.0 * math.sin(math.pi / m)
    assert own > 0.5 * chord


# ------------------------------------------------------------------ commands and telemetry
def _wait_for(link, pred, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        link.pump(0.05)
        if pred():
            return True
    return False


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_takeoff_rtl_and_landed_states(flavour):
    with sim_world(flavour=flavour, vehicle=MC, speedup=100) as w:
        veh = w.vehicles[0]
        with connect(w.url(0), timeout_s=3) as link:
            tel = link.telemetry
            if flavour == "ardupilot":
                link.set_mode("GUIDED")
                alt = 15.0                                   # relative to home
            else:
                alt = HOME_AMSL + 15.0                       # PX4: AMSL
            link.arm()
            assert _wait_for(link, lambda: tel.armed, 2)
            link.command_ok(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, alt)
            assert _wait_for(link, lambda: tel.position is not None
                             and tel.position.relative_alt > 14_000
                             and tel.landed_state == M.MAV_LANDED_STATE_IN_AIR, 10)
            link.rtl()
            assert _wait_for(link, lambda: tel.landed_state == M.MAV_LANDED_STATE_ON_GROUND
                             and not tel.armed, 15)
            assert abs(veh.state.z - HOME_AMSL) < 0.1


@pytest.mark.parametrize("flavour,plane,auto", [("px4", False, PX4_AUTO_MISSION),
                                                ("ardupilot", False, 3),
                                                ("ardupilot", True, 10)])
def test_heartbeat_flavour_and_auto_mode(flavour, plane, auto):
    veh_model = fixed_wing() if plane else MC
    with sim_world(flavour=flavour, vehicle=veh_model, speedup=20) as w:
        with connect(w.url(0), timeout_s=3) as link:
            hb = link.telemetry.heartbeat
            assert hb.autopilot == (M.MAV_AUTOPILOT_PX4 if flavour == "px4"
                                    else M.MAV_AUTOPILOT_ARDUPILOTMEGA)
            assert hb.type == (M.MAV_TYPE_FIXED_WING if plane else M.MAV_TYPE_QUADROTOR)
            link.upload_mission(make_mission(TERRAIN, PTS))
            if flavour == "ardupilot":
                link.set_mode("AUTO")
                # ArduPilot refuses to arm in AUTO
                assert link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
            link.start()
            assert _wait_for(link, lambda: link.telemetry.heartbeat.custom_mode == auto
                             and link.telemetry.armed, 3)
            seen = set()
            _wait_for(link, lambda: False, 0.3)
            link._queue.clear()
            deadline = time.monotonic() + 3
            need = {"HEARTBEAT", "SYS_STATUS", "GLOBAL_POSITION_INT", "ATTITUDE",
                    "MISSION_CURRENT", "HOME_POSITION", "EXTENDED_SYS_STATE",
                    "MISSION_ITEM_REACHED"}
            while time.monotonic() < deadline and not need <= seen:
                m = link.wait(lambda m: True, 0.1)
                if m is not None:
                    seen.add(m.get_type())
            assert need <= seen, need - seen


def test_set_mode_message_and_unknown_command_acked():
    with sim_world(flavour="px4") as w:
        gcs = RawGCS(w.ports[0])
        gcs.send(gcs.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                         (4 << 16) | (3 << 24)))
        ack = gcs.recv(lambda m: m.get_type() == "COMMAND_ACK")
        assert ack.command == M.MAVLINK_MSG_ID_SET_MODE and ack.result == M.MAV_RESULT_ACCEPTED
        gcs.send(gcs.mav.command_long_encode(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0))
        ack = gcs.recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 31000)
        assert ack.result == M.MAV_RESULT_UNSUPPORTED
        gcs.close()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_out_of_sequence_item_per_flavour(flavour):
    with sim_world(flavour=flavour) as w:
        gcs = RawGCS(w.ports[0])
        gcs.send(gcs.mav.mission_count_encode(1, 1, 3, 0))
        assert gcs.recv(lambda m: m.get_type().startswith("MISSION_REQUEST")).seq == 0
        lat, lon = latlon_of(TERRAIN, 10, 10)
        item = gcs.mav.mission_item_int_encode(1, 1, 2, 6, 16, 0, 1, 0, 0, 0, 0,
                                               round(lat * 1e7), round(lon * 1e7), 10.0)
        gcs.send(item)   # seq 2 while 0 is expected
        reply = gcs.recv(lambda m: m.get_type() in ("MISSION_ACK", "MISSION_REQUEST",
                                                    "MISSION_REQUEST_INT"), 1.0)
        if flavour == "ardupilot":
            assert reply.get_type() == "MISSION_ACK"
            assert reply.type == M.MAV_MISSION_INVALID_SEQUENCE
        else:   # PX4: dropped silently; the expected item is re-requested after the timeout
            assert reply.get_type() == "MISSION_REQUEST_INT" and reply.seq == 0
        gcs.close()


def test_clock_speedup():
    with sim_world(speedup=20) as w:
        t0, s0 = time.monotonic(), w.sim_t
        time.sleep(1.0)
        rate = (w.sim_t - s0) / (time.monotonic() - t0)
        assert rate == pytest.approx(20, rel=0.2)


def test_proxy_drops_the_stated_fraction():
    import threading
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(0.5)
    got = []

    def drain():
        try:
            while True:
                got.append(sink.recvfrom(100)[0])
        except socket.timeout:
            pass

    reader = threading.Thread(target=drain)
    reader.start()
    with LossyProxy(sink.getsockname()[1], drop=0.2, duplicate=0.1, reorder=0.1,
                    seed=1) as px:
        src = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(2000):
            src.sendto(b"x%d" % i, ("127.0.0.1", px.port))
            if i % 50 == 0:
                time.sleep(0.002)
        reader.join()
        src.close()
    sink.close()
    st_ = px.stats
    assert st_["in"] == 2000
    assert len(got) == 2000 - st_["dropped"] + st_["duplicated"]
    assert abs(st_["dropped"] / 2000 - 0.2) < 0.04
    assert len(set(got)) == 2000 - st_["dropped"]          # duplicates are exact copies
    seq = [int(g[1:]) for g in got]
    assert any(b < a for a, b in zip(seq, seq[1:]))        # some were overtaken


# ------------------------------------------------------------------ CLI
def test_cli_prints_urls_and_vehicles_answer(capsys):
    rc = run_sim(["--uavs", "3", "--base-port", "0", "--duration", "0.3",
                  "--flavour", "ardupilot"])
    assert rc == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip()]
    assert len(lines) == 3
    for k, ln in enumerate(lines):
        assert ln.startswith(f"uav-{k + 1} sysid={k + 1} ardupilot")
        assert ln.split()[-1].startswith("udpout:127.0.0.1:")


def test_cli_port_in_use_exits_4(capsys):
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        rc = run_sim(["--uavs", "1", "--base-port", str(taken.getsockname()[1]),
                      "--duration", "0.1"])
    finally:
        taken.close()
    assert rc == 4
    assert "in use" in capsys.readouterr().err


def test_terrain_contact_is_recorded_over_a_ridge():
    """A DEM ridge 50 m high between home and the waypoint: a 20 m relative-altitude mission
    flies into it (recorded), a 70 m one clears it; AGL in the tracks follows the DEM."""
    from dataclasses import replace

    hx, hy = TERRAIN.home_xy_m

    def ridge(x, y):
        x = np.asarray(x, float)
        return HOME_AMSL + 50.0 * np.exp(-(((x - hx - 100.0) / 20.0) ** 2))

    hilly = replace(TERRAIN, elevation=ridge)
    low = simulate_plan([make_mission(TERRAIN, [(200, 0)], alt_m=20.0)], hilly, MC, speedup=100)
    high = simulate_plan([make_mission(TERRAIN, [(200, 0)], alt_m=70.0)], hilly, MC,
                         speedup=100)
    assert low.tracks[0].terrain_contacts > 0 and low.to_report()["terrain_contacts"] > 0
    assert high.tracks[0].terrain_contacts == 0
    tr = high.tracks[0]
    expected_agl = tr.xyz_m[:, 2] - ridge(tr.xyz_m[:, 0], tr.xyz_m[:, 1])
    assert np.allclose(tr.alt_agl_m, expected_agl)
    assert tr.alt_agl_m.min() >= -1e-6


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_position_telemetry_at_a_held_waypoint(flavour):
    """While holding at a waypoint, GLOBAL_POSITION_INT reports that waypoint: checked with a
    haversine distance (independent of the simulator's and the planner's projections)."""
    from dataclasses import replace

    mission = make_mission(TERRAIN, [(80, -50)], alt_m=30.0, accept_m=1.0)
    items = list(mission.items)
    items[1] = replace(items[1], param1=60.0)        # hold 60 s at the waypoint
    mission = replace(mission, items=items)
    wp = items[1]
    with sim_world(flavour=flavour, vehicle=MC, speedup=50) as w:
        with connect(w.url(0), timeout_s=3) as link:
            link.upload_mission(mission)
            link.start()
            target_seq = 1 + (1 if flavour == "ardupilot" else 0)
            tel = link.telemetry

            def holding():   # current item is the waypoint and the vehicle is at rest
                p, mc = tel.position, tel.mission_current
                return (mc is not None and mc.seq == target_seq and p is not None
                        and p.relative_alt > 25_000 and math.hypot(p.vx, p.vy) < 5)  # cm/s

            since = [None]

            def held_for_a_while():   # at rest for 0.3 s wall = 15 simulated s
                if not holding():
                    since[0] = None
                    return False
                since[0] = since[0] or time.monotonic()
                return time.monotonic() - since[0] >= 0.3

            assert _wait_for(link, held_for_a_while, 10)
            link.pump(0.3)
            pos = link.telemetry.position
            assert _hav(pos, wp) <= 1.0 + 0.05
            assert pos.relative_alt / 1000.0 == pytest.approx(30.0, abs=1.0)
            assert pos.alt / 1000.0 == pytest.approx(HOME_AMSL + 30.0, abs=1.0)


def _hav(pos, item) -> float:
    r = 6371008.8
    la1, lo1 = math.radians(pos.lat / 1e7), math.radians(pos.lon / 1e7)
    la2, lo2 = math.radians(item.lat_deg), math.radians(item.lon_deg)
    a = (math.sin((la2 - la1) / 2) ** 2
         + math.cos(la1) * math.cos(la2) * math.sin((lo2 - lo1) / 2) ** 2)
    return 2 * r * math.asin(math.sqrt(a))


@pytest.mark.parametrize("accept_m", [0.5, 2.0])
def test_corners_are_turned_once_and_sharper_ones_take_longer(accept_m):
    """Corner arcs (docs/mavlink.md): a leg of 100 m, a turn of θ, a leg of 60 m. Every
    corner is turned without going back for the waypoint (flown distance within 3 % of the
    two legs), and a sharper turn never takes less time than a gentler one."""
    times = []
    for theta_deg in (20, 45, 60, 80, 89, 100, 135):
        th = math.radians(theta_deg)
        pts = [(0.0, 0.0), (100.0, 0.0), (100.0 + 60.0 * math.cos(th), 60.0 * math.sin(th))]
        mission = make_mission(TERRAIN, pts, accept_m=accept_m)
        r = simulate_plan([mission], TERRAIN, MC, speedup=1e6)
        tr = r.tracks[0]
        t_at = {k: t for k, t, *_ in tr.reached}
        first, last = 1, 3               # the NAV_WAYPOINTs at (0, 0) and at the leg's end
        assert all(w.reached for w in r.waypoints), theta_deg
        sel = (tr.t_s >= t_at[first]) & (tr.t_s <= t_at[last])
        flown = float(np.linalg.norm(np.diff(tr.xyz_m[sel, :2], axis=0), axis=1).sum())
        assert flown <= 1.03 * 160.0, (theta_deg, flown)
        times.append(t_at[last] - t_at[first])
    assert all(b >= a - 0.05 for a, b in zip(times, times[1:])), times


def test_corner_speed_closed_form():
    """v = √(a·r / (sec(θ/2) − 1)): the arc of radius v²/a tangent to both legs passes r
    from the corner (checked geometrically); finite and positive for any turn below 180°,
    including turns so small that 1/cos(θ/2) rounds to 1."""
    from plan_survey.sim.dynamics import corner_speed_m_s
    a, r = 2.0, 0.5
    for th in (0.1, 0.5, 1.0, 2.0, 3.0):
        v = corner_speed_m_s(th, r, a)
        radius = v * v / a
        # centre on the bisector at radius / cos(θ/2)... from the corner (interior angle π − θ)
        gap = radius / math.cos(th / 2) - radius
        assert math.isclose(gap, r, rel_tol=1e-9)
    assert corner_speed_m_s(1.49e-8, r, a) > 1e6
    assert corner_speed_m_s(0.0, r, a) == math.inf
    assert corner_speed_m_s(math.pi, r, a) == 0.0
