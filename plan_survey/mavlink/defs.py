"""MAVLink definitions shared by the mission client (mavlink/link.py) and the simulator.

Everything here is pure: the dialect module (MAVLink 2, ``ardupilotmega`` which is a superset
of ``common``), flavour-specific custom modes, result-code names, the wire form of a mission
item (``WireItem``, as in MISSION_ITEM_INT: lat/lon as int32 degE7) and the comparison used
to verify a download against an upload.

We import the v20 dialect module directly instead of relying on pymavlink's process-global
``mavutil.mavlink`` (which depends on the MAVLINK20 environment variable at import time), so
signing always works and nothing global is changed.
"""
from __future__ import annotations

import hashlib
import hmac
import math
from dataclasses import dataclass, replace
from typing import Iterable, Optional, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

M = mavlink2


class MAVLink(M.MAVLink):
    """pymavlink's MAVLink 2 codec with the incoming signature check done in the order of
    the MAVLink 2 signing spec: signature first, timestamp second.

    pymavlink 2.4.50's ``check_signature`` stores the stream's timestamp *before* it
    compares the signature, so anyone on the link can send packets signed with a wrong key,
    claiming the peer's (link id, sysid, compid) with a timestamp near 2⁴⁸, and every
    genuine packet afterwards looks old: signing jammed until restart. Here a stream's
    timestamp, and our own, only advance on a packet whose signature verified; a replayed
    genuine packet (timestamp not newer than its stream's) and a new stream more than one
    minute behind our clock are still refused.
    """

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        sig = self.signing
        if sig.secret_key is None or len(msgbuf) < 13:
            return False
        digest = hashlib.sha256(bytes(sig.secret_key) + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            return False
        tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = sig.stream_timestamps.get(stream)
        if last is not None:
            if timestamp <= last:
                return False          # replay or reordered: old timestamp
        elif timestamp + 6000 * 1000 < sig.timestamp:
            return False              # a new stream more than a minute behind us
        sig.stream_timestamps[stream] = timestamp
        sig.timestamp = max(sig.timestamp, timestamp)
        return True

# --- flavours -----------------------------------------------------------------------------
PX4 = "px4"
ARDUPILOT = "ardupilot"
GENERIC = "generic"
FLAVOURS = (PX4, ARDUPILOT)

AUTOPILOT_OF_FLAVOUR = {PX4: M.MAV_AUTOPILOT_PX4, ARDUPILOT: M.MAV_AUTOPILOT_ARDUPILOTMEGA}


def flavour_of_autopilot(autopilot: int) -> str:
    """HEARTBEAT.autopilot -> ``px4`` / ``ardupilot`` / ``generic`` (treated like PX4)."""
    if autopilot == M.MAV_AUTOPILOT_PX4:
        return PX4
    if autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT
    return GENERIC


# PX4 custom_mode = (main_mode << 16) | (sub_mode << 24)  (px4_custom_mode.h)
PX4_MAIN_MANUAL, PX4_MAIN_ALTCTL, PX4_MAIN_POSCTL, PX4_MAIN_AUTO = 1, 2, 3, 4
PX4_SUB_READY, PX4_SUB_TAKEOFF, PX4_SUB_LOITER, PX4_SUB_MISSION = 1, 2, 3, 4
PX4_SUB_RTL, PX4_SUB_LAND = 5, 6


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def px4_split_mode(custom_mode: int) -> tuple[int, int]:
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


PX4_AUTO_MISSION = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_MISSION)
PX4_AUTO_LOITER = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LOITER)
PX4_AUTO_TAKEOFF = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_TAKEOFF)
PX4_AUTO_RTL = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_RTL)
PX4_AUTO_LAND = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LAND)
PX4_POSCTL = px4_custom_mode(PX4_MAIN_POSCTL)

# ArduPilot mode numbers (Copter / Plane)
COPTER_MODES = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
                "LAND": 9, "BRAKE": 17}
PLANE_MODES = {"MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "FBWA": 5, "AUTO": 10, "RTL": 11,
               "LOITER": 12, "TAKEOFF": 13, "GUIDED": 15}


def ardupilot_modes(is_plane: bool) -> dict:
    return PLANE_MODES if is_plane else COPTER_MODES


# --- commands and frames ------------------------------------------------------------------
GLOBAL_FRAMES = {
    M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
AMSL_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT}
RELATIVE_FRAMES = {M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
TERRAIN_FRAMES = {M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}

NAV_COMMANDS_WITH_POSITION = {
    M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_UNLIM, M.MAV_CMD_NAV_LOITER_TURNS,
    M.MAV_CMD_NAV_LOITER_TIME, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_TAKEOFF,
    M.MAV_CMD_NAV_LOITER_TO_ALT,
}
#: NAV commands the simulator flies (others are rejected as MAV_MISSION_UNSUPPORTED)
SIM_NAV_COMMANDS = NAV_COMMANDS_WITH_POSITION | {M.MAV_CMD_NAV_RETURN_TO_LAUNCH}


#: largest altitude magnitude (m) an ArduPilot Location holds (int32 cm in 24 bits is
#: ±83 km): AP_Mission rejects a mission item at or above it with MAV_MISSION_INVALID_PARAM7
LOCATION_ALT_MAX_M = 83_000.0


def is_nav_command(command: int) -> bool:
    """MAV_CMD_NAV_* are below 100 (MAV_CMD_NAV_LAST = 95); DO_/CONDITION_ above."""
    return command < 100


def mission_result_name(code: int) -> str:
    e = M.enums["MAV_MISSION_RESULT"]
    return e[code].name if code in e else f"MAV_MISSION_RESULT {code}"


def mav_result_name(code: int) -> str:
    e = M.enums["MAV_RESULT"]
    return e[code].name if code in e else f"MAV_RESULT {code}"


def command_name(code: int) -> str:
    e = M.enums["MAV_CMD"]
    return e[code].name if code in e else f"MAV_CMD {code}"


# --- wire items ---------------------------------------------------------------------------
@dataclass(frozen=True)
class WireItem:
    """A mission item exactly as carried by MISSION_ITEM_INT.

    ``x``/``y`` are int32: degE7 for global frames, metres·1e4 for local frames, raw for
    MAV_FRAME_MISSION. ``z`` is a float32 on the wire (rounding is tolerated when comparing).
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    @classmethod
    def from_msg(cls, msg) -> "WireItem":
        """From a MISSION_ITEM_INT or the deprecated float MISSION_ITEM message."""
        if msg.get_type() == "MISSION_ITEM":
            if msg.frame in GLOBAL_FRAMES:
                x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
            elif msg.frame == M.MAV_FRAME_MISSION:
                x, y = int(round(msg.x)), int(round(msg.y))
            else:
                x, y = int(round(msg.x * 1e4)), int(round(msg.y * 1e4))
        else:
            x, y = int(msg.x), int(msg.y)
        return cls(int(msg.seq), int(msg.frame), int(msg.command), int(msg.current),
                   int(msg.autocontinue), float(msg.param1), float(msg.param2),
                   float(msg.param3), float(msg.param4), x, y, float(msg.z),
                   int(getattr(msg, "mission_type", 0) or 0))

    def to_msg(self, mav, target_system: int, target_component: int):
        """A MISSION_ITEM_INT message object (``mav`` is a pymavlink MAVLink instance)."""
        return mav.mission_item_int_encode(
            target_system, target_component, self.seq, self.frame, self.command,
            self.current, self.autocontinue, self.param1, self.param2, self.param3,
            self.param4, self.x, self.y, self.z, self.mission_type)

    def with_seq(self, seq: int) -> "WireItem":
        return replace(self, seq=seq)

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7


def _f32(v: float) -> float:
    import struct
    return struct.unpack("<f", struct.pack("<f", v))[0]


def floats_match(a: float, b: float, *, rel: float = 1e-6, abs_: float = 1e-4) -> bool:
    """Equal after float32 rounding (NaN equals NaN: e.g. param4 yaw 'unchanged')."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    a32, b32 = _f32(a), _f32(b)
    return abs(a32 - b32) <= max(abs_, rel * max(abs(a32), abs(b32)))


def items_match(sent: WireItem, got: WireItem) -> Optional[str]:
    """None if ``got`` equals ``sent`` up to float rounding, else the first difference.

    ``current`` is not compared: autopilots report their own current item on download.
    lat/lon int32 degE7 may differ by 1 unit (1 cm) when a peer stored them as floats.
    """
    for name in ("seq", "frame", "command", "autocontinue", "mission_type"):
        if getattr(sent, name) != getattr(got, name):
            return f"{name} {getattr(got, name)} != {getattr(sent, name)}"
    for name in ("param1", "param2", "param3", "param4", "z"):
        if not floats_match(getattr(sent, name), getattr(got, name)):
            return f"{name} {getattr(got, name)!r} != {getattr(sent, name)!r}"
    for name in ("x", "y"):
        if abs(getattr(sent, name) - getattr(got, name)) > 1:
            return f"{name} {getattr(got, name)} != {getattr(sent, name)}"
    return None


def wire_items_from_mission(mission, flavour: str) -> list[WireItem]:
    """The items to send to a vehicle of ``flavour`` for ``mission`` (types.Mission).

    ArduPilot: a home item is inserted at seq 0 (NAV_WAYPOINT, MAV_FRAME_GLOBAL, AMSL home)
    and the mission's items follow from seq 1. PX4 (and generic): items as given, except that
    DO_/CONDITION_ commands are sent in MAV_FRAME_MISSION, the only frame PX4 accepts for
    them. Lat/lon degrees become int32 degE7 for global frames.
    """
    out: list[WireItem] = []
    if flavour == ARDUPILOT:
        out.append(WireItem(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0,
                            0.0, int(round(mission.home_lat_deg * 1e7)),
                            int(round(mission.home_lon_deg * 1e7)), float(mission.home_amsl_m)))
    for k, it in enumerate(mission.items):
        frame = int(it.frame)
        if flavour != ARDUPILOT and not is_nav_command(int(it.command)):
            frame = M.MAV_FRAME_MISSION
        if frame in GLOBAL_FRAMES:
            x, y = int(round(it.lat_deg * 1e7)), int(round(it.lon_deg * 1e7))
        elif frame == M.MAV_FRAME_MISSION:
            x, y = int(round(it.lat_deg)), int(round(it.lon_deg))
        else:
            x, y = int(round(it.lat_deg * 1e4)), int(round(it.lon_deg * 1e4))
        out.append(WireItem(len(out), frame, int(it.command), int(it.current),
                            int(it.autocontinue), float(it.param1), float(it.param2),
                            float(it.param3), float(it.param4), x, y, float(it.z_m)))
    if out:
        # exactly one item flagged current: the first real one (ArduPilot: after home)
        first = 1 if flavour == ARDUPILOT and len(out) > 1 else 0
        out = [replace(w, current=1 if w.seq == first else 0) for w in out]
    return out


def compare_downloads(sent: Sequence[WireItem], got: Sequence[WireItem],
                      flavour: str) -> Optional[str]:
    """None if the downloaded list equals the uploaded one, else a one-line reason.

    ArduPilot reports its *own* home as item 0 on download (AP_Mission reads item 0 from
    the AHRS home, not from storage), so item 0 is only checked to be a NAV_WAYPOINT.
    """
    if len(sent) != len(got):
        return f"downloaded {len(got)} items, uploaded {len(sent)}"
    for s, g in zip(sent, got):
        if flavour == ARDUPILOT and s.seq == 0:
            if g.command != M.MAV_CMD_NAV_WAYPOINT:
                return f"item 0 (home) has command {g.command}"
            continue
        why = items_match(s, g)
        if why is not None:
            return f"item {s.seq}: {why}"
    return None


def _single_packet(data: bytes) -> bool:
    """The datagram is exactly one MAVLink 2 packet (header, payload, CRC, signature)."""
    return (len(data) >= 12 and data[0] == M.PROTOCOL_MARKER_V2
            and len(data) == 12 + data[1] + (M.MAVLINK_SIGNATURE_BLOCK_LEN
                                             if data[2] & M.MAVLINK_IFLAG_SIGNED else 0))


def iter_msgs(mav, data: bytes) -> Iterable:
    """Parse one UDP datagram with ``mav`` (a pymavlink MAVLink); yields messages.

    The parser buffer is reset afterwards: MAVLink packets never span datagrams, so a
    datagram of garbage cannot swallow the next good packet.
    """
    if _single_packet(data):
        # the usual case (one packet per datagram): pymavlink's decode (CRC, signature) on
        # the whole datagram, without its byte-by-byte stream parser (mission transfer's
        # hot path)
        try:
            m = mav.decode(bytearray(data))
        except Exception as exc:   # bad CRC or signature: what the stream parser reports
            yield M.MAVLink_bad_data(bytearray(data), str(exc))
            return
        mav.total_packets_received += 1
        yield m
        return
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:  # robust_parsing is on; anything else is garbage too
        msgs = []
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = M.HEADER_LEN_V1 + 2
    for m in msgs:
        yield m
