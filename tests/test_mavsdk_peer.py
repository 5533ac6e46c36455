"""MAVSDK (4.x, the ctypes binding from PyPI) as an independent peer, over loopback UDP.

* MAVSDK as ground station: MissionRaw uploads to our simulator and downloads it back.
* MAVSDK as vehicle: MissionRawServer receives our client's upload item for item (and our
  client's verifying download succeeds against it).
* MissionRaw imports the .plan and .waypoints files our writers produce.
"""
from __future__ import annotations

import math
import socket
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem as RawItem  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402

from plan_survey.mavlink.link import connect  # noqa: E402
from plan_survey.mavlink.defs import (WireItem, items_match,  # noqa: E402
                                         wire_items_from_mission)
from simhelpers import make_mission, make_terrain, sim_world, stored_matches  # noqa: E402

TERRAIN = make_terrain()
PTS = [(40, 0), (40, 40), (0, 40), (-30, 10)]


def _to_raw(w: WireItem) -> RawItem:
    return RawItem(seq=w.seq, frame=w.frame, command=w.command, current=w.current,
                   autocontinue=w.autocontinue, param1=w.param1, param2=w.param2,
                   param3=w.param3, param4=w.param4, x=w.x, y=w.y, z=w.z, mission_type=0)


def _from_raw(r) -> WireItem:
    return WireItem(r.seq, r.frame, r.command, r.current, r.autocontinue, r.param1, r.param2,
                    r.param3, r.param4, r.x, r.y, r.z, r.mission_type)


def _gcs(port: int):
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    assert int(m.add_any_connection(f"udpout://127.0.0.1:{port}")) == 0
    system = m.first_autopilot(5.0)
    assert system is not None, "MAVSDK saw no autopilot heartbeat from the simulator"
    return m, system


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_mavsdk_gcs_uploads_to_sim_and_downloads(flavour):
    mission = make_mission(TERRAIN, PTS, speed_m_s=5.0)
    wire = wire_items_from_mission(mission, flavour)
    with sim_world(flavour=flavour) as w:
        m, system = _gcs(w.ports[0])
        mr = MissionRaw(system)
        mr.upload_mission([_to_raw(x) for x in wire])
        assert stored_matches(w.vehicles[0], mission)
        got = [_from_raw(r) for r in mr.download_mission()]
        mr.destroy()
        m.destroy()
    assert len(got) == len(wire)
    for a, b in zip(wire, got):
        if flavour == "ardupilot" and a.seq == 0:
            continue   # the vehicle's own home
        assert items_match(a, b) is None


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_mavsdk_vehicle_receives_our_upload_item_for_item():
    port = _free_udp_port()
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    assert int(m.add_any_connection(f"udpin://127.0.0.1:{port}")) == 0
    server = MissionRawServer(m.server_component())
    received = []
    server.subscribe_incoming_mission(lambda result, plan, *a: received.append((result, plan)))
    mission = make_mission(TERRAIN, PTS, speed_m_s=5.0)
    try:
        with connect(f"udpout:127.0.0.1:{port}", timeout_s=5) as link:
            res = link.upload_mission(mission)
        deadline = time.monotonic() + 3
        while not received and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        server.destroy()
        m.destroy()
    assert res.ok and res.verified
    assert received, "MissionRawServer reported no incoming mission"
    result, plan = received[-1]
    assert int(result) == 1  # MissionRawServerResult.SUCCESS
    sent = wire_items_from_mission(mission, link.flavour)
    got = [_from_raw(r) for r in plan.mission_items]
    assert len(got) == len(sent)
    for a, b in zip(sent, got):
        assert items_match(a, b) is None


def test_mavsdk_imports_our_plan_and_waypoints_files(tmp_path):
    from plan_survey.io.qgc_plan import write_plan
    from plan_survey.io.wpl import write_wpl

    mission = make_mission(TERRAIN, PTS, speed_m_s=5.0)
    plan_path, wpl_path = tmp_path / "uav-1.plan", tmp_path / "uav-1.waypoints"
    write_plan(mission, plan_path)
    write_wpl(mission, wpl_path)
    with sim_world() as w:
        m, system = _gcs(w.ports[0])
        mr = MissionRaw(system)
        qgc = mr.import_qgroundcontrol_mission(str(plan_path)).mission_items
        mp = mr.import_mission_planner_mission(str(wpl_path)).mission_items
        mr.destroy()
        m.destroy()
    cmds = [it.command for it in mission.items]
    for imported in (qgc, mp):
        got = [r.command for r in imported]
        # a Mission Planner file carries home at index 0; MAVSDK may keep or drop it
        assert got[-len(cmds):] == cmds, (got, cmds)
        tail = imported[-len(cmds):]
        for it, r in zip(mission.items, tail):
            if it.command == 16:
                assert abs(r.x - round(it.lat_deg * 1e7)) <= 2
                assert abs(r.y - round(it.lon_deg * 1e7)) <= 2
                assert math.isclose(r.z, it.z_m, abs_tol=1e-3)
