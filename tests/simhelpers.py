"""Helpers for the MAVLink client / simulator tests: worlds, missions, raw ground stations."""
from __future__ import annotations

import math
import socket
import time
from contextlib import contextmanager

from shapely.geometry import box

from plan_survey.mavlink.defs import M
from plan_survey.mission.types import Mission, MissionItem
from plan_survey.models import FixedWing, Multirotor
from plan_survey.sim.vehicle import SimVehicle
from plan_survey.sim.world import SimWorld
from plan_survey.terrain.frame import LocalFrame
from plan_survey.terrain.model import Terrain

LAT0, LON0, HOME_AMSL = -33.71, 150.31, 420.0


def make_terrain(half_m: float = 300.0) -> Terrain:
    fr = LocalFrame.for_lonlat_bounds(LON0 - 0.02, LAT0 - 0.02, LON0 + 0.02, LAT0 + 0.02)
    hx, hy = (float(v) for v in fr.to_local(LON0, LAT0))
    return Terrain("test", fr, [box(hx - half_m, hy - half_m, hx + half_m, hy + half_m)],
                   (hx, hy), ground_amsl_m=HOME_AMSL)


def latlon_of(terrain: Terrain, dx_m: float, dy_m: float) -> tuple[float, float]:
    """lat, lon of the point (dx, dy) metres east/north of home, in the terrain frame."""
    hx, hy = terrain.home_xy_m
    lon, lat = terrain.frame.to_wgs84(hx + dx_m, hy + dy_m)
    return float(lat), float(lon)


def make_mission(terrain: Terrain, offsets_m, *, uav_id: int = 1, alt_m: float = 25.0,
                 accept_m: float = 2.0, speed_m_s: float | None = None,
                 vehicle_kind: str = "multirotor") -> Mission:
    """TAKEOFF, [DO_CHANGE_SPEED], one NAV_WAYPOINT per (dx, dy) offset, RTL."""
    items = [MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF,
                         param4=math.nan, lat_deg=LAT0, lon_deg=LON0, z_m=alt_m)]
    if speed_m_s is not None:
        items.append(MissionItem(len(items), M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED,
                                 param1=1.0, param2=speed_m_s, param3=-1.0))
    for dx, dy in offsets_m:
        lat, lon = latlon_of(terrain, dx, dy)
        items.append(MissionItem(len(items), M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 M.MAV_CMD_NAV_WAYPOINT, param2=accept_m, param4=math.nan,
                                 lat_deg=lat, lon_deg=lon, z_m=alt_m))
    items.append(MissionItem(len(items), M.MAV_FRAME_MISSION, M.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    return Mission(uav_id, items, LAT0, LON0, HOME_AMSL, vehicle_kind, 8.0, 8.0)


def expected_wire(mission: Mission, flavour: str) -> list[tuple]:
    """Independent oracle of what the vehicle must store: (command, frame, lat_e7, lon_e7, z)
    per item, with ArduPilot's home at seq 0."""
    out = []
    if flavour == "ardupilot":
        out.append((M.MAV_CMD_NAV_WAYPOINT, None, None, None, None))
    for it in mission.items:
        glob = it.command < 100
        out.append((it.command, it.frame if glob or flavour == "ardupilot" else 2,
                    round(it.lat_deg * 1e7) if glob else None,
                    round(it.lon_deg * 1e7) if glob else None, it.z_m if glob else None))
    return out


def stored_matches(vehicle: SimVehicle, mission: Mission) -> bool:
    exp = expected_wire(mission, vehicle.flavour)
    got = vehicle.server.mission
    if len(exp) != len(got):
        return False
    for e, g in zip(exp, got):
        if e[0] != g.command:
            return False
        if e[1] is not None and e[1] != g.frame:
            return False
        if e[2] is not None and (e[2] != g.x or e[3] != g.y or abs(e[4] - g.z) > 1e-3):
            return False
    return True


@contextmanager
def sim_world(n: int = 1, *, flavour: str = "px4", vehicle=None, speedup: float = 50.0,
              **vkw):
    vehicle = vehicle or Multirotor()
    w = SimWorld(speedup=speedup)
    for k in range(n):
        w.add_vehicle(SimVehicle(k + 1, vehicle, flavour=flavour, home_lat_deg=LAT0,
                                 home_lon_deg=LON0, home_amsl_m=HOME_AMSL, **vkw))
    w.start()
    try:
        yield w
    finally:
        w.stop()


class RawGCS:
    """A bare ground station on a UDP socket (for protocol tests the client would not do)."""

    def __init__(self, port: int, sysid: int = 250, compid: int = 191, key: bytes | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.dest = ("127.0.0.1", port)
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)

    def send(self, msg) -> None:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendto(buf, self.dest)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.dest)

    def recv(self, pred, timeout: float = 2.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                data, _ = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            msgs = self.mav.parse_buffer(data) or []
            self.mav.buf = bytearray()
            self.mav.buf_index = 0
            for m in msgs:
                if m.get_type() != "BAD_DATA" and pred(m):
                    return m
        return None

    def close(self) -> None:
        self.sock.close()


def fixed_wing() -> FixedWing:
    return FixedWing(speed_m_s=15.0, turn_radius_m=30.0, v_ver_m_s=3.0)
