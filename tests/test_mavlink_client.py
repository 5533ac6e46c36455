"""Mission client against the simulator over real loopback UDP sockets.

Oracles: the vehicle's own stored list (a different code path from the client's download),
expected values computed here from the Mission (degE7 rounding, ArduPilot home at seq 0),
and MAVLink result names from pymavlink's enum table.
"""
from __future__ import annotations

import os
import random
import socket
import threading
import time

import pytest

from plan_survey.errors import InputError, LinkError
from plan_survey.mavlink.link import (MavlinkLink, connect, load_signing_key, parse_url,
                                           upload_missions)
from plan_survey.mavlink.defs import M, mission_result_name
from plan_survey.sim.mission_server import Fault
from plan_survey.sim.proxy import LossyProxy
from simhelpers import (HOME_AMSL, LAT0, LON0, RawGCS, make_mission, make_terrain, sim_world,
                        stored_matches)

FLAVOURS = ["px4", "ardupilot"]
TERRAIN = make_terrain()
PTS = [(40, 0), (40, 40), (0, 40), (-30, 10), (-10, -20)]


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_upload_is_stored_and_verified(flavour):
    mission = make_mission(TERRAIN, PTS, speed_m_s=6.0)
    with sim_world(flavour=flavour) as w:
        with connect(w.url(0), timeout_s=3) as link:
            assert link.flavour == flavour
            res = link.upload_mission(mission)
            got = link.download_items()
        veh = w.vehicles[0]
        assert res.ok and res.verified and res.ack == "MAV_MISSION_ACCEPTED"
        assert stored_matches(veh, mission)
        extra = 1 if flavour == "ardupilot" else 0
        assert len(got) == len(mission.items) + extra == res.items_sent
        if flavour == "ardupilot":   # home at seq 0, real items from seq 1
            assert got[0].command == M.MAV_CMD_NAV_WAYPOINT
            assert abs(got[0].x - round(LAT0 * 1e7)) <= 1 and abs(got[0].z - HOME_AMSL) < 1e-3
        assert got[extra].command == M.MAV_CMD_NAV_TAKEOFF
        # PX4 takes DO_ commands only in MAV_FRAME_MISSION
        dos = [g for g in got if g.command == M.MAV_CMD_DO_CHANGE_SPEED]
        assert len(dos) == 1 and dos[0].frame == M.MAV_FRAME_MISSION and dos[0].param2 == 6.0


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_lossy_link_never_false_success(flavour):
    """20 % loss, duplicates and reordering both ways: success only with the right mission."""
    mission = make_mission(TERRAIN, PTS)
    outcomes = {}

    def one(seed):
        with sim_world(flavour=flavour, speedup=5) as w:
            veh = w.vehicles[0]
            with LossyProxy(w.ports[0], drop=0.2, duplicate=0.1, reorder=0.1, seed=seed) as px:
                try:
                    with connect(px.url, timeout_s=5) as link:
                        res = link.upload_mission(mission)
                    outcomes[seed] = ("ok", res.ok and stored_matches(veh, mission))
                except LinkError as exc:
                    outcomes[seed] = ("error", str(exc))

    threads = [threading.Thread(target=one, args=(s,)) for s in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(outcomes) == 6
    for seed, (kind, detail) in outcomes.items():
        if kind == "ok":
            assert detail is True, f"seed {seed}: reported success but mission differs"
        else:
            assert "retries" in detail or "rejected" in detail, detail
    assert sum(k == "ok" for k, _ in outcomes.values()) >= 4


def test_duplicates_give_invalid_sequence_which_is_tolerated():
    """ArduPilot answers a duplicated item with INVALID_SEQUENCE; the upload must go on."""
    mission = make_mission(TERRAIN, PTS * 3)
    with sim_world(flavour="ardupilot") as w:
        with LossyProxy(w.ports[0], drop=0.0, duplicate=0.6, reorder=0.0, seed=3) as px:
            with connect(px.url, timeout_s=3) as link:
                res = link.upload_mission(mission)
        assert res.ok and stored_matches(w.vehicles[0], mission)


NACK_CODES = [c for c in M.enums["MAV_MISSION_RESULT"]
              if c not in (M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_INVALID_SEQUENCE,
                           M.MAV_MISSION_RESULT_ENUM_END)]


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_every_nack_code_is_named_and_old_mission_kept(flavour):
    old = make_mission(TERRAIN, PTS[:2])
    new = make_mission(TERRAIN, PTS)
    with sim_world(flavour=flavour) as w:
        veh = w.vehicles[0]
        with connect(w.url(0), timeout_s=3) as link:
            link.upload_mission(old)
            for k, code in enumerate(NACK_CODES):
                # at the MISSION_COUNT for half the codes, at item 2 for the others
                veh.server.fault = Fault(code, at_seq=None if k % 2 else 2)
                with pytest.raises(LinkError) as ei:
                    link.upload_mission(new)
                assert mission_result_name(code) in str(ei.value)
                assert stored_matches(veh, old)
            veh.server.fault = None
            assert link.upload_mission(new).ok and stored_matches(veh, new)


def test_no_space_from_capacity():
    with sim_world(max_items=4) as w:
        with connect(w.url(0), timeout_s=3) as link:
            with pytest.raises(LinkError, match="MAV_MISSION_NO_SPACE"):
                link.upload_mission(make_mission(TERRAIN, PTS))


def test_unsupported_frame_px4_terrain_frame():
    m = make_mission(TERRAIN, PTS)
    items = list(m.items)
    from dataclasses import replace
    items[2] = replace(items[2], frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
    m2 = replace(m, items=items)
    with sim_world(flavour="px4") as w, connect(w.url(0), timeout_s=3) as link:
        with pytest.raises(LinkError, match="MAV_MISSION_UNSUPPORTED_FRAME"):
            link.upload_mission(m2)
    with sim_world(flavour="ardupilot") as w, connect(w.url(0), timeout_s=3) as link:
        assert link.upload_mission(m2).ok  # ArduPilot flies terrain-relative frames


def test_no_heartbeat_times_out():
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    port = silent.getsockname()[1]
    try:
        t0 = time.monotonic()
        with pytest.raises(LinkError, match="no heartbeat"):
            connect(f"udpout:127.0.0.1:{port}", timeout_s=1.0)
        assert time.monotonic() - t0 < 2.0
    finally:
        silent.close()


@pytest.mark.parametrize("url", ["", "udpout:127.0.0.1", "udpout::14550", "foo:1.2.3.4:5",
                                 "udpout:127.0.0.1:99999", "udpout:127.0.0.1:port",
                                 "127.0.0.1:14550", "tcp:host"])
def test_malformed_url(url):
    with pytest.raises(LinkError, match="malformed"):
        MavlinkLink(url)


def test_url_forms():
    assert parse_url("udpout://127.0.0.1:14541") == ("udpout:127.0.0.1:14541", "udpout")
    assert parse_url("udp::14550") == ("udpin:0.0.0.0:14550", "udpin")
    assert parse_url("/dev/ttyACM0,57600")[1] == "serial"


def test_port_in_use():
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    port = taken.getsockname()[1]
    try:
        with pytest.raises(LinkError, match="already in use"):
            MavlinkLink(f"udpin:127.0.0.1:{port}")
    finally:
        taken.close()


def test_signing(tmp_path):
    key = os.urandom(32)
    kf = tmp_path / "key.bin"
    kf.write_bytes(key)
    mission = make_mission(TERRAIN, PTS)
    with sim_world(signing_key=key) as w:
        veh = w.vehicles[0]
        # unsigned: the vehicle drops everything we send, so no upload can succeed
        with pytest.raises(LinkError):
            with connect(w.url(0), timeout_s=1.5) as link:
                link.upload_mission(mission)
        assert veh.bad_packets > 0 and veh.server.mission == []
        # wrong key: we cannot verify the vehicle's packets -> no heartbeat
        with pytest.raises(LinkError, match="no heartbeat"):
            connect(w.url(0), timeout_s=1.0, signing_key=os.urandom(32))
        # right key, from the file
        res = upload_missions([w.url(0)], [mission], signing_key_path=kf)
        assert res[0].ok and stored_matches(veh, mission)


def test_signing_key_file_checked(tmp_path):
    bad = tmp_path / "short.key"
    bad.write_bytes(b"123")
    with pytest.raises(InputError, match="32 bytes"):
        load_signing_key(bad)
    hexkey = tmp_path / "hex.key"
    hexkey.write_text("ab" * 32 + "\n")
    assert load_signing_key(hexkey) == bytes([0xAB]) * 32


def test_random_bytes_crash_nothing():
    mission = make_mission(TERRAIN, PTS)
    rng = random.Random(7)
    with sim_world() as w:
        junk = RawGCS(w.ports[0])
        with connect(w.url(0), timeout_s=3) as link:
            client_addr = link.conn.port.getsockname()
            for _ in range(300):
                data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
                if rng.random() < 0.3:
                    data = b"\xfd" + data  # looks like the start of a MAVLink 2 frame
                junk.send_raw(data)
                junk.sock.sendto(data, ("127.0.0.1", client_addr[1]))
            res = link.upload_mission(mission)
        junk.close()
        assert res.ok and stored_matches(w.vehicles[0], mission)


@pytest.mark.parametrize("flavour,code", [("px4", M.MAV_MISSION_ERROR),
                                          ("ardupilot", M.MAV_MISSION_DENIED)])
def test_second_ground_station_refused_mid_upload(flavour, code):
    mission = make_mission(TERRAIN, PTS)
    with sim_world(flavour=flavour) as w:
        gcs_a = RawGCS(w.ports[0], sysid=250, compid=191)
        gcs_a.send(gcs_a.mav.mission_count_encode(1, 1, 5, 0))
        req = gcs_a.recv(lambda m: m.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT"))
        assert req is not None and req.seq == 0
        # old MISSION_REQUEST from ArduPilot, MISSION_REQUEST_INT from PX4
        assert req.get_type() == ("MISSION_REQUEST" if flavour == "ardupilot"
                                  else "MISSION_REQUEST_INT")
        with connect(w.url(0), timeout_s=3) as link:
            with pytest.raises(LinkError, match=mission_result_name(code)):
                link.upload_mission(mission)
        gcs_a.close()


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_clear_set_current_and_requests(flavour):
    mission = make_mission(TERRAIN, PTS)
    with sim_world(flavour=flavour) as w:
        veh = w.vehicles[0]
        with connect(w.url(0), timeout_s=3) as link:
            link.upload_mission(mission)
            link.set_current(3)
            assert veh.current_seq == 3
            mc = link.wait(lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == 3, 2.0)
            assert mc is not None
            with pytest.raises(LinkError, match="DENIED"):
                link.set_current(99)
            home = link.request_message(M.MAVLINK_MSG_ID_HOME_POSITION)
            assert abs(home.latitude - round(LAT0 * 1e7)) <= 1
            assert abs(home.longitude - round(LON0 * 1e7)) <= 1
            ver = link.request_message(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            link.clear()
            left = link.download_items()
            assert len(left) == (1 if flavour == "ardupilot" else 0)


def test_upload_missions_concurrently_and_errors():
    missions = [make_mission(TERRAIN, PTS[: k + 2], uav_id=k + 1) for k in range(3)]
    with sim_world(3) as w:
        urls = [w.url(k) for k in range(3)]
        res = upload_missions(urls, missions)
        assert [r.ok for r in res] == [True] * 3
        assert [r.sysid for r in res] == [1, 2, 3]
        for v, m in zip(w.vehicles, missions):
            assert stored_matches(v, m)
        with pytest.raises(InputError):
            upload_missions(urls[:2], missions)
        bad = [urls[0], "udpout:127.0.0.1", urls[2]]
        with pytest.raises(LinkError, match="uav-2") as ei:
            upload_missions(bad, missions)
        assert [r.ok for r in ei.value.results] == [True, False, True]


@pytest.mark.slow
def test_hundred_seeded_lossy_uploads():
    """MAVSDK's transfer-suite condition: 20 % loss with duplicates and reordering, 100 seeded
    uploads (25 vehicles at a time): each succeeds with the right mission or fails clearly."""
    from plan_survey.models import Multirotor
    from plan_survey.sim.vehicle import SimVehicle
    from plan_survey.sim.world import SimWorld

    mission = make_mission(TERRAIN, PTS)
    outcomes = {}
    for rnd in range(4):
        w = SimWorld(speedup=1.0)
        for k in range(25):
            w.add_vehicle(SimVehicle(k + 1, Multirotor(), flavour=FLAVOURS[k % 2],
                                     home_lat_deg=LAT0, home_lon_deg=LON0,
                                     home_amsl_m=HOME_AMSL))
        w.start()
        proxies = [LossyProxy(w.ports[k], drop=0.2, duplicate=0.1, reorder=0.1,
                              seed=rnd * 25 + k).start() for k in range(25)]

        def one(k, seed):
            try:
                with connect(proxies[k].url, timeout_s=5) as link:
                    res = link.upload_mission(mission)
                outcomes[seed] = ("ok", res.ok and stored_matches(w.vehicles[k], mission))
            except LinkError as exc:
                outcomes[seed] = ("error", str(exc))

        threads = [threading.Thread(target=one, args=(k, rnd * 25 + k)) for k in range(25)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        for p in proxies:
            p.stop()
        w.stop()
    assert len(outcomes) == 100
    for seed, (kind, detail) in outcomes.items():
        if kind == "ok":
            assert detail is True, f"seed {seed}: false success"
        else:
            assert "retries" in detail, detail
    assert sum(k == "ok" for k, _ in outcomes.values()) >= 90


def test_silent_vehicle_upload_fails_after_the_retries(monkeypatch):
    """A vehicle that heartbeats but never answers the mission protocol: LinkError after
    MAX_RETRIES resends of MISSION_COUNT (timeouts shortened to keep the test fast)."""
    import plan_survey.mavlink.link as mc

    monkeypatch.setattr(mc, "DEFAULT_TIMEOUT_S", 0.1)
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    vehicle.settimeout(0.05)
    mav = M.MAVLink(None, srcSystem=7, srcComponent=1)
    counts = []
    stop = threading.Event()

    def run():
        peer = None
        while not stop.is_set():
            try:
                data, peer = vehicle.recvfrom(4096)
                for m in mav.parse_buffer(data) or []:
                    if m.get_type() == "MISSION_COUNT":
                        counts.append(time.monotonic())
            except socket.timeout:
                pass
            if peer:
                vehicle.sendto(mav.heartbeat_encode(2, 12, 0, 0, 3).pack(mav), peer)

    th = threading.Thread(target=run)
    th.start()
    try:
        with connect(f"udpout:127.0.0.1:{vehicle.getsockname()[1]}", timeout_s=2) as link:
            assert link.target_system == 7 and link.flavour == "px4"
            with pytest.raises(LinkError, match="no MISSION_REQUEST after MISSION_COUNT "
                                                "after 5 retries"):
                link.upload_mission(make_mission(TERRAIN, PTS))
    finally:
        stop.set()
        th.join()
        vehicle.close()
    # 1 + 5 retries per attempt, 2 attempts
    assert len(counts) == 2 * (1 + mc.MAX_RETRIES)


def test_deprecated_float_mission_item_is_stored_as_int():
    """ArduPilot accepts the deprecated float MISSION_ITEM too; degrees become degE7."""
    with sim_world(flavour="ardupilot") as w:
        gcs = RawGCS(w.ports[0])
        gcs.send(gcs.mav.mission_count_encode(1, 1, 2, 0))
        for seq in range(2):
            req = gcs.recv(lambda m: m.get_type() == "MISSION_REQUEST" and m.seq == seq)
            assert req is not None
            gcs.send(gcs.mav.mission_item_encode(1, 1, seq, 3, 16, 0, 1, 0, 2.0, 0, 0,
                                                 LAT0 + 0.001, LON0 - 0.002, 30.0))
        ack = gcs.recv(lambda m: m.get_type() == "MISSION_ACK")
        assert ack.type == M.MAV_MISSION_ACCEPTED
        stored = w.vehicles[0].server.mission[1]
        import struct

        def f32(v):  # MISSION_ITEM carries float32 degrees: ~1e-6 deg (cm) resolution
            return struct.unpack("<f", struct.pack("<f", v))[0]

        assert stored.x == round(f32(LAT0 + 0.001) * 1e7)
        assert stored.y == round(f32(LON0 - 0.002) * 1e7)
        gcs.close()
