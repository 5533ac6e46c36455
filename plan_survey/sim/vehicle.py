"""One simulated autopilot: its MAVLink face — flight modes, commands, telemetry, signing.

The vehicle is three objects along the seams of an autopilot: this MAVLink face
(:class:`SimVehicle`: datagrams, commands, modes, telemetry, heartbeat, signing, battery),
the mission executor that owns item sequencing (sim/executor.py: the current item, DO_
items, jumps, when an item is reached) and the per-kind guidance that flies one physics
step of what it is told and says "reached" / "done" / "landed" (sim/guidance.py:
:class:`~.guidance.MultirotorGuidance`, :class:`~.guidance.FixedWingGuidance`, over the
point-mass dynamics of sim/dynamics.py).

The vehicle is driven by :class:`plan_survey.sim.world.SimWorld`, which owns the sockets and
the clock: it calls :meth:`SimVehicle.handle_datagram` for every UDP datagram received on
the vehicle's port, :meth:`step` every physics step (simulated seconds) and :meth:`poll` once
per loop (telemetry, protocol timers).

Units and frames: internal state in the simulator's local frame (x east, y north, metres;
z AMSL metres). Telemetry rates are in simulated time, capped at ``max_wall_rate_hz`` per
stream in wall time so that a high speed-up does not flood the link (the flown track is
recorded internally at every physics step and does not depend on telemetry).

Flavour behaviour modelled (documented simplifications in docs/mavlink.md):

* HEARTBEAT.autopilot is MAV_AUTOPILOT_PX4 or MAV_AUTOPILOT_ARDUPILOTMEGA; custom_mode is
  PX4's (main << 16 | sub << 24) or ArduPilot's Copter/Plane mode number.
* PX4: arming is allowed in any mode on the ground; MISSION_START (or AUTO.MISSION) while
  armed flies the mission. ArduPilot: arming is refused in AUTO (ArduPilot's default);
  MISSION_START requires armed and switches to AUTO. Both disarm 2 s after landing.
* ArduPilot's mission seq 0 is home; execution starts at seq 1.
* A waypoint is reached when the 3-D distance is within its acceptance radius (param2, or
  the vehicle default if 0); hold time param1 is honoured; DO_CHANGE_SPEED sets the cruise
  speed (capped at v_hor for a multirotor); DO_JUMP is honoured; the gimbal and camera items
  (DO_GIMBAL_MANAGER_PITCHYAW, DO_MOUNT_CONTROL, IMAGE_START_CAPTURE, VIDEO_START/STOP_CAPTURE)
  go to the vehicle's MAVLink camera (sim/camera.py, component 100); other DO_ commands are
  accepted and have no effect.
* RTL: fly home at max(current altitude, home + ``rtl_min_alt_m``) then land (a fixed-wing
  spirals down over home at its turn radius and "lands" on touching the ground).
"""
from __future__ import annotations

import math
import time
from typing import Callable, Optional

from ..mavlink.defs import (ARDUPILOT, M, MAVLink, PX4, PX4_AUTO_LAND, PX4_AUTO_LOITER,
                            PX4_AUTO_MISSION, PX4_AUTO_RTL, PX4_AUTO_TAKEOFF, PX4_POSCTL,
                            LOCATION_ALT_MAX_M, WireItem, iter_msgs, px4_custom_mode)
from .camera import CAMERA_COMMANDS, CAMERA_COMPONENT_ID, CAMERA_MESSAGES, GIMBAL_COMMANDS, \
    SimCamera
from .dynamics import State
from .executor import MissionExecutor, change_speed
# MISSION_CURRENT's mission states, re-exported (the executor's)
from .executor import ACTIVE, COMPLETE, MISSION_STATE_UNKNOWN, NO_MISSION  # noqa: F401
from .executor import NOT_STARTED, PAUSED  # noqa: F401
from .frames import TangentPlaneFrame
from .guidance import FLYING, LANDED, Land, Rtl, Takeoff, guidance_for
from .mission_server import Fault, MissionServer

# internal flight modes
MANUAL, HOLD, GUIDED, TAKEOFF, MISSION, RTL, LAND = (
    "manual", "hold", "guided", "takeoff", "mission", "rtl", "land")

_PX4_MODE_OF = {PX4_POSCTL: MANUAL, px4_custom_mode(2): MANUAL, px4_custom_mode(1): MANUAL,
                PX4_AUTO_LOITER: HOLD, PX4_AUTO_MISSION: MISSION, PX4_AUTO_RTL: RTL,
                PX4_AUTO_LAND: LAND, PX4_AUTO_TAKEOFF: TAKEOFF}
_PX4_CUSTOM_OF = {MANUAL: PX4_POSCTL, HOLD: PX4_AUTO_LOITER, GUIDED: PX4_AUTO_LOITER,
                  MISSION: PX4_AUTO_MISSION, RTL: PX4_AUTO_RTL, LAND: PX4_AUTO_LAND,
                  TAKEOFF: PX4_AUTO_TAKEOFF}
_COPTER_MODE_OF = {0: MANUAL, 2: MANUAL, 3: MISSION, 4: GUIDED, 5: HOLD, 6: RTL, 9: LAND,
                   17: HOLD}
_COPTER_CUSTOM_OF = {MANUAL: 0, HOLD: 5, GUIDED: 4, TAKEOFF: 4, MISSION: 3, RTL: 6, LAND: 9}
_PLANE_MODE_OF = {0: MANUAL, 2: MANUAL, 5: MANUAL, 1: HOLD, 12: HOLD, 10: MISSION, 11: RTL,
                  13: TAKEOFF, 15: GUIDED}
_PLANE_CUSTOM_OF = {MANUAL: 0, HOLD: 12, GUIDED: 15, TAKEOFF: 13, MISSION: 10, RTL: 11,
                    LAND: 11}

_VERSION = {PX4: (1, 14, 3), ARDUPILOT: (4, 5, 7)}

#: COMMAND_LONG parameters (0-based) each handled command reads, and those of them where
#: NaN means "default / unchanged" (MAVLink common.xml); a read parameter that is ±inf, or
#: NaN elsewhere, is MAV_RESULT_DENIED. Unread (reserved) parameters may be anything:
#: MAVSDK and QGC send NaN or 0 there.
_COMMAND_PARAMS = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: ((0, 1), (1,)),
    M.MAV_CMD_NAV_TAKEOFF: ((3, 6), (3, 6)),             # yaw, altitude
    M.MAV_CMD_MISSION_START: ((0, 1), (0, 1)),
    M.MAV_CMD_DO_SET_MODE: ((0, 1, 2), (2,)),
    M.MAV_CMD_DO_SET_MISSION_CURRENT: ((0,), ()),
    M.MAV_CMD_DO_CHANGE_SPEED: ((0, 1, 2), (0, 2)),
    M.MAV_CMD_REQUEST_MESSAGE: ((0,), ()),
    M.MAV_CMD_SET_MESSAGE_INTERVAL: ((0, 1), ()),
}

class SimVehicle:
    """A point-mass autopilot speaking MAVLink 2 (see module docstring).

    ``vehicle`` is a models.Multirotor or models.FixedWing. ``frame`` converts lon/lat to the
    local frame (default: a tangent plane at home). ``ground_amsl(x, y)`` gives the ground
    elevation (default: flat at ``home_amsl_m``). ``signing_key`` (32 bytes) makes the
    vehicle sign what it sends and drop every unsigned or badly signed packet.
    """

    def __init__(self, sysid: int, vehicle, *, flavour: str = PX4, home_lat_deg: float,
                 home_lon_deg: float, home_amsl_m: float = 0.0, frame=None,
                 ground_amsl: Optional[Callable[[float, float], float]] = None,
                 signing_key: Optional[bytes] = None, max_items: int = 2000,
                 fault: Optional[Fault] = None, default_acceptance_m: Optional[float] = None,
                 rtl_min_alt_m: float = 10.0, max_wall_rate_hz: float = 50.0,
                 record_track: bool = True, camera=None):
        if flavour not in (PX4, ARDUPILOT):
            raise ValueError(f"unknown flavour {flavour!r}")
        self.sysid = sysid
        self.compid = 1
        self.flavour = flavour
        self.vehicle = vehicle
        self.is_plane = getattr(vehicle, "kind", "multirotor") == "fixed-wing"
        self.default_acceptance_m = default_acceptance_m or (10.0 if self.is_plane else 2.0)
        self.frame = frame if frame is not None else TangentPlaneFrame(home_lon_deg,
                                                                       home_lat_deg)
        self._ground = ground_amsl
        self.home_amsl = float(home_amsl_m)
        self.rtl_min_alt_m = rtl_min_alt_m
        hx, hy = self.frame.to_local(home_lon_deg, home_lat_deg)
        self.home_xy = (float(hx), float(hy))
        self.home_latlon = (float(home_lat_deg), float(home_lon_deg))
        #: how the airframe flies (sim/guidance.py): owns the state, the dynamics, the
        #: cruise speed, the hold point and the take-off / RTL / land sub-behaviour
        self.guidance = guidance_for(vehicle, State(self.home_xy[0], self.home_xy[1],
                                                    self.ground(*self.home_xy)), self.ground)
        self.armed = False
        self.landed = True
        self.mode = MANUAL   # PX4 POSCTL, ArduPilot STABILIZE/MANUAL at boot
        self.landed_since = None
        self.sim_t = 0.0
        #: item sequencing of the stored mission (sim/executor.py)
        self.executor = MissionExecutor(self)
        # MAVLink
        self.mav = MAVLink(None, srcSystem=sysid, srcComponent=self.compid)
        self.mav.robust_parsing = True
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ValueError("signing key must be 32 bytes")
            self.mav.signing.secret_key = bytes(signing_key)
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = int((max(time.time(), 1420070400) - 1420070400)
                                             * 100_000)
        self.sendto: Callable[[bytes, tuple], None] = lambda data, addr: None
        self.partners: dict[tuple, float] = {}
        self.server = MissionServer(self.mav, flavour, self._send, self.home_item,
                                    self._on_new_mission, self.statustext, max_items=max_items,
                                    fault=fault)
        self.max_wall_rate_hz = max_wall_rate_hz
        self.streams = {  # msg id -> [interval sim s, next due sim s, last wall]
            M.MAVLINK_MSG_ID_HEARTBEAT: [1.0, 0.0, 0.0],
            M.MAVLINK_MSG_ID_SYS_STATUS: [1.0, 0.0, 0.0],
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: [0.2, 0.0, 0.0],
            M.MAVLINK_MSG_ID_ATTITUDE: [0.2, 0.0, 0.0],
            M.MAVLINK_MSG_ID_MISSION_CURRENT: [1.0, 0.0, 0.0],
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: [1.0, 0.0, 0.0],
            M.MAVLINK_MSG_ID_HOME_POSITION: [5.0, 0.0, 0.0],
            M.MAVLINK_MSG_ID_BATTERY_STATUS: [1.0, 0.0, 0.0],
        }
        # battery: the planner's time-based model (docs/endurance.md): every airborne second
        # drains 1/endurance, climbing ones climb_power_ratio times that
        self.endurance_s = getattr(vehicle, "endurance_s", None)
        self.climb_power_ratio = float(getattr(vehicle, "climb_power_ratio", 1.0))
        self.battery_used_s = 0.0
        #: remaining fraction at which the vehicle returns home by itself (ArduPilot
        #: BATT_LOW_* -> RTL, PX4 COM_LOW_BAT_ACT): None disables the failsafe
        self.battery_failsafe_fraction: Optional[float] = 0.10
        self.battery_failsafe_t: Optional[float] = None
        self.battery_min_fraction = 1.0
        self._last_hb_wall = 0.0
        self.bad_packets = 0
        # analysis records (sim time)
        self.record_track = record_track
        self.track: list[tuple] = []          # (t_s, x_m, y_m, z_amsl_m)
        self.reached: list[tuple] = []        # (seq, t_s, x_m, y_m, z_amsl_m)
        self.events: list[tuple] = []         # (t_s, text)
        #: (t_s, x_m, y_m, z_m, ground_m) whenever the vehicle was pushed below the ground
        self.terrain_contacts: list[tuple] = []
        self.start_t: Optional[float] = None
        #: harness breakpoint: freeze the simulated clock when this seq is reached, so that a
        #: ground station can react (e.g. switch to hold) with zero simulated latency
        self.break_on_reach: Optional[int] = None
        self.break_hit = False
        self.landed_t: Optional[float] = None
        #: the MAVLink camera component (``camera``: a models.Camera for its description)
        self.camera = SimCamera(self, camera)

    # ================================================================== delegated state
    @property
    def state(self) -> State:
        """The point-mass state (local frame; the guidance's)."""
        return self.guidance.state

    @state.setter
    def state(self, value: State) -> None:
        self.guidance.state = value

    @property
    def dyn(self):
        """The point-mass dynamics (sim/dynamics.py)."""
        return self.guidance.dyn

    @property
    def cruise_speed(self) -> float:
        """Commanded horizontal speed (m/s): DO_CHANGE_SPEED sets it."""
        return self.guidance.cruise_speed

    @cruise_speed.setter
    def cruise_speed(self, value: float) -> None:
        self.guidance.cruise_speed = value

    @property
    def current_seq(self) -> int:
        return self.executor.current_seq

    @current_seq.setter
    def current_seq(self, value: int) -> None:
        self.executor.current_seq = value

    @property
    def mission_state(self) -> int:
        """MISSION_CURRENT's MISSION_STATE (the executor's)."""
        return self.executor.mission_state

    @mission_state.setter
    def mission_state(self, value: int) -> None:
        self.executor.mission_state = value

    # ================================================================== battery
    @property
    def battery_remaining_fraction(self) -> float:
        """Share of a full battery left (1.0 when the endurance is unlimited)."""
        if self.endurance_s is None:
            return 1.0
        return max(0.0, 1.0 - self.battery_used_s / float(self.endurance_s))

    def swap_battery(self) -> None:
        """A full battery (on the ground, between two sorties)."""
        self.battery_used_s = 0.0
        self.battery_failsafe_t = None
        self._log("battery swapped")

    def _drain(self, dt: float) -> None:
        if self.endurance_s is None or self.landed or not self.armed:
            return
        climbing = self.state.vz > 0.1
        self.battery_used_s += dt * (self.climb_power_ratio if climbing else 1.0)
        rem = self.battery_remaining_fraction
        self.battery_min_fraction = min(self.battery_min_fraction, rem)
        if (self.battery_failsafe_fraction is not None and self.battery_failsafe_t is None
                and rem <= self.battery_failsafe_fraction and self.mode not in (RTL, LAND)):
            self.battery_failsafe_t = self.sim_t
            self.statustext(f"Battery failsafe: {100 * rem:.0f}% left, RTL",
                            M.MAV_SEVERITY_CRITICAL)
            self._log("battery failsafe: RTL")
            self._enter(RTL)

    # ================================================================== basics
    def ground(self, x: float, y: float) -> float:
        return self.home_amsl if self._ground is None else float(self._ground(x, y))

    def home_item(self) -> WireItem:
        lat, lon = self.home_latlon
        return WireItem(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
                        int(round(lat * 1e7)), int(round(lon * 1e7)), float(self.home_amsl))

    @property
    def first_seq(self) -> int:
        return 1 if self.flavour == ARDUPILOT else 0

    def custom_mode(self) -> int:
        if self.flavour == PX4:
            return _PX4_CUSTOM_OF[self.mode]
        table = _PLANE_CUSTOM_OF if self.is_plane else _COPTER_CUSTOM_OF
        return table[self.mode]

    def _log(self, text: str) -> None:
        self.events.append((self.sim_t, text))

    # ================================================================== I/O
    def _send(self, msg, addr=None) -> None:
        sig = self.mav.signing
        if sig.sign_outgoing:
            # signing timestamps follow the wall clock (10 µs units since 2015), as an
            # autopilot's do, instead of drifting ahead by one unit per packet
            sig.timestamp = max(sig.timestamp, int((time.time() - 1420070400) * 100_000))
        try:
            buf = msg.pack(self.mav)
        except Exception:
            return
        self.mav.seq = (self.mav.seq + 1) % 256
        if addr is not None:
            self.sendto(buf, addr)
            return
        for a in list(self.partners):
            self.sendto(buf, a)

    def send_as_camera(self, msg, addr=None) -> None:
        """Send ``msg`` from the camera component (same system id, component 100)."""
        own = self.mav.srcComponent
        self.mav.srcComponent = CAMERA_COMPONENT_ID
        try:
            self._send(msg, addr)
        finally:
            self.mav.srcComponent = own

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        self._send(self.mav.statustext_encode(severity, text.encode()[:50]))

    def handle_datagram(self, data: bytes, addr, wall_now: float) -> None:
        for msg in iter_msgs(self.mav, data):
            if msg.get_type() == "BAD_DATA":
                self.bad_packets += 1
                continue
            if msg.get_srcSystem() == self.sysid:
                continue
            new_partner = addr not in self.partners
            self.partners[addr] = wall_now
            if new_partner:   # greet at once, whatever the clock (it may be frozen)
                self._send(self._heartbeat_msg(), addr)
            try:
                self._dispatch(msg, addr, wall_now)
            except Exception as exc:  # a malformed but well-framed message must not kill us
                self._log(f"error handling {msg.get_type()}: {exc!r}")

    def _for_me(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        return ts in (0, self.sysid)

    def _dispatch(self, msg, addr, wall_now) -> None:
        t = msg.get_type()
        if not self._for_me(msg):
            return
        if t.startswith("MISSION_") and t != "MISSION_SET_CURRENT":
            self.server.handle(msg, addr, wall_now)
        elif t in ("COMMAND_LONG", "COMMAND_INT") and self._for_camera(msg):
            p = [msg.param1, msg.param2, msg.param3, msg.param4,
                 *((msg.param5, msg.param6, msg.param7) if t == "COMMAND_LONG"
                   else (msg.x, msg.y, msg.z))]
            self._camera_command(msg, p, addr)
        elif t == "COMMAND_LONG":
            self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                        msg.param5, msg.param6, msg.param7], msg, addr,
                          frame=None)
        elif t == "COMMAND_INT":
            self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                        msg.x, msg.y, msg.z], msg, addr, frame=msg.frame)
        elif t == "SET_MODE":
            ok = self._set_mode_custom(msg.base_mode, msg.custom_mode)
            self._ack(M.MAVLINK_MSG_ID_SET_MODE,
                      M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED, msg, addr)
        elif t == "MISSION_SET_CURRENT":
            self._set_current(int(msg.seq))

    def _for_camera(self, msg) -> bool:
        """A command for the camera component: addressed to it, or broadcast (component 0)
        and one only a camera handles."""
        tc = getattr(msg, "target_component", 0)
        if tc == CAMERA_COMPONENT_ID:
            return True
        if tc != 0:
            return False
        return msg.command in CAMERA_COMMANDS or (
            msg.command == M.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) in CAMERA_MESSAGES)

    def _camera_command(self, msg, p, addr) -> None:
        try:
            result, after = self.camera.command(int(msg.command), [float(v) for v in p],
                                                defer=True)
        except (ValueError, OverflowError, TypeError) as exc:
            self._log(f"camera command {msg.command} denied: {exc}")
            result, after = M.MAV_RESULT_DENIED, None
        self.send_as_camera(self.mav.command_ack_encode(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()), addr)
        if after is not None:
            reply = self.camera.message(after)
            if reply is not None:
                self.send_as_camera(reply, addr)
        pending, self.camera.pending = self.camera.pending, []
        for m in pending:   # CAMERA_IMAGE_CAPTURED to every ground station
            self.send_as_camera(m)

    def _ack(self, command: int, result: int, msg, addr) -> None:
        self._send(self.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                               msg.get_srcComponent()), addr)

    # ================================================================== commands
    def _command(self, cmd: int, p: list, msg, addr, frame) -> None:
        """Every COMMAND_LONG/COMMAND_INT gets one COMMAND_ACK: a parameter the command reads
        that is ±inf, or NaN where NaN means nothing, is MAV_RESULT_DENIED (as is anything
        the handler cannot use), never silence."""
        try:
            result, after = self._command_result(cmd, p)
        except (ValueError, OverflowError, TypeError) as exc:
            self._log(f"command {cmd} denied: {exc}")
            result, after = M.MAV_RESULT_DENIED, None
        self._ack(cmd, result, msg, addr)
        if after is not None:
            self._send_message(after)
        if cmd in (M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_COMPONENT_ARM_DISARM) and \
                result == M.MAV_RESULT_ACCEPTED:
            self._send_message(M.MAVLINK_MSG_ID_HEARTBEAT)

    def _command_result(self, cmd: int, p: list) -> tuple[int, Optional[int]]:
        """(MAV_RESULT, message id to send after the ack or None)."""
        A, D, U = M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED, M.MAV_RESULT_UNSUPPORTED
        result = U
        after = None
        used = _COMMAND_PARAMS.get(cmd)
        if used is not None:
            reads, nan_ok = used
            for k in reads:
                v = float(p[k])
                if math.isinf(v) or (math.isnan(v) and k not in nan_ok):
                    return D, None
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            # param1 exactly 1 (arm) or 0 (disarm), param2 21196 forces (MAVLink common.xml)
            if p[0] not in (0.0, 1.0):
                return D, None
            result = self._arm(p[0] == 1.0, abs(p[1] - 21196) < 0.5)
        elif cmd == M.MAV_CMD_NAV_TAKEOFF:
            result = self._takeoff_cmd(p[6])
        elif cmd == M.MAV_CMD_MISSION_START:
            result = self._mission_start(int(p[0]) if p[0] > 0 else None)
        elif cmd == M.MAV_CMD_DO_SET_MODE:
            if self.flavour == PX4:
                sub = 0 if math.isnan(p[2]) else int(p[2])
                ok = self._set_mode_custom(int(p[0]), px4_custom_mode(int(p[1]), sub))
            else:
                ok = self._set_mode_custom(int(p[0]), int(p[1]))
            result = A if ok else D
        elif cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = self._enter(RTL) if not self.landed else D
        elif cmd == M.MAV_CMD_NAV_LAND:
            result = self._enter(LAND) if not self.landed else D
        elif cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = A if self._set_current(int(p[0])) else D
        elif cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            self._change_speed(p[1])
            result = A
        elif cmd == M.MAV_CMD_REQUEST_MESSAGE:
            mid = int(p[0])
            if mid in self.streams or mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                result, after = A, mid
            else:
                result = U
        elif cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, after = A, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        elif cmd == M.MAV_CMD_GET_HOME_POSITION:
            result, after = A, M.MAVLINK_MSG_ID_HOME_POSITION
        elif cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, us = int(p[0]), p[1]
            if mid in self.streams:
                if us > 0:
                    self.streams[mid][0] = us / 1e6
                elif us < 0:
                    self.streams[mid][0] = math.inf
                result = A
            else:
                result = U
        elif cmd == M.MAV_CMD_DO_SET_HOME:
            result = A
        elif cmd in GIMBAL_COMMANDS:   # the autopilot's gimbal manager / mount
            result, _ = self.camera.command(cmd, [float(v) for v in p])
        return result, after

    def _arm(self, arm: bool, force: bool) -> int:
        if arm:
            if self.armed:
                return M.MAV_RESULT_ACCEPTED
            if self.flavour == ARDUPILOT and self.mode in (MISSION, RTL, LAND):
                self.statustext("Arm: Mode not armable", M.MAV_SEVERITY_CRITICAL)
                return M.MAV_RESULT_FAILED
            self.armed = True
            self.landed_since = None
            self._log("armed")
            return M.MAV_RESULT_ACCEPTED
        if not self.armed:
            return M.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            return M.MAV_RESULT_DENIED
        self._disarm("commanded")
        return M.MAV_RESULT_ACCEPTED

    def _disarm(self, why: str) -> None:
        self.armed = False
        self._log(f"disarmed ({why})")

    def _set_mode_custom(self, base_mode: int, custom: int) -> bool:
        if not base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return False
        if self.flavour == PX4:
            mode = _PX4_MODE_OF.get(custom)
        else:
            mode = (_PLANE_MODE_OF if self.is_plane else _COPTER_MODE_OF).get(custom)
        if mode is None:
            return False
        return self._enter(mode) == M.MAV_RESULT_ACCEPTED

    def _enter(self, mode: str) -> int:
        """Switch flight mode; returns a MAV_RESULT."""
        if mode == MISSION:
            if len(self.server.mission) <= self.first_seq:
                self.statustext("No mission available", M.MAV_SEVERITY_CRITICAL)
                return M.MAV_RESULT_FAILED
            self.mode = MISSION
            self.guidance.sub = None
            self.executor.resume()
            return M.MAV_RESULT_ACCEPTED
        self.guidance.sub = None
        self.guidance.hold_xyz = None
        if self.mode == MISSION:
            self.executor.pause()
        self.mode = mode
        if mode == RTL:
            self._start_rtl()
        elif mode == LAND:
            self.guidance.sub = self.guidance.land_sub(self.state.x, self.state.y,
                                                       from_mission=False)
        return M.MAV_RESULT_ACCEPTED

    def _takeoff_cmd(self, alt: float) -> int:
        if not self.armed or not self.landed:
            return M.MAV_RESULT_DENIED
        if self.flavour == ARDUPILOT and self.mode != GUIDED and not self.is_plane:
            return M.MAV_RESULT_FAILED
        if not math.isnan(alt) and abs(alt) >= LOCATION_ALT_MAX_M:
            return M.MAV_RESULT_DENIED               # ArduPilot's bound (±inf included)
        if math.isnan(alt):
            tz = self.home_amsl + 2.5                # PX4 MIS_TAKEOFF_ALT default
        elif self.flavour == PX4:
            tz = float(alt)                          # PX4: param7 is AMSL
        else:
            tz = self.home_amsl + float(alt)         # ArduPilot: relative to home
        self.mode = TAKEOFF if self.flavour == PX4 or self.is_plane else GUIDED
        self.guidance.sub = Takeoff(tz)
        self.landed = False
        return M.MAV_RESULT_ACCEPTED

    def _mission_start(self, first: Optional[int]) -> int:
        if len(self.server.mission) <= self.first_seq:
            return M.MAV_RESULT_FAILED
        if self.flavour == ARDUPILOT and not self.armed:
            self.statustext("Mission start: not armed", M.MAV_SEVERITY_WARNING)
            return M.MAV_RESULT_FAILED
        self.executor.restart(first)
        r = self._enter(MISSION)
        if r == M.MAV_RESULT_ACCEPTED and self.start_t is None:
            self.start_t = self.sim_t
        return r

    def _set_current(self, seq: int) -> bool:
        n = len(self.server.mission)
        if not (self.first_seq <= seq < n):
            self.statustext(f"Set current: seq {seq} not in mission", M.MAV_SEVERITY_WARNING)
            return False
        self.executor.set_current(seq, active=self.mode == MISSION)
        self._send_message(M.MAVLINK_MSG_ID_MISSION_CURRENT)
        return True

    def _change_speed(self, speed: float) -> None:
        change_speed(self.guidance, speed)

    def _on_new_mission(self) -> None:
        self.executor.on_new_mission()
        if self.mode == MISSION:
            self.mode = HOLD
            self.executor.nav = None

    # ================================================================== mission execution
    # (item sequencing is sim/executor.py's; these are what it tells the vehicle)
    def mission_items(self) -> list:
        return self.server.mission

    def send_mission_current(self) -> None:
        self._send_message(M.MAVLINK_MSG_ID_MISSION_CURRENT)

    def on_item_reached(self, seq: int) -> None:
        s = self.state
        self.reached.append((seq, self.sim_t, s.x, s.y, s.z))
        self._send(self.mav.mission_item_reached_encode(seq))
        if self.break_on_reach is not None and seq == self.break_on_reach:
            self.break_hit = True  # the world freezes its clock at this very step

    def on_mission_complete(self) -> None:
        self._log("mission complete")
        self._send_message(M.MAVLINK_MSG_ID_MISSION_CURRENT)
        if self.mode == MISSION and not self.landed:
            self.guidance.hold_xyz = (self.state.x, self.state.y, self.state.z)

    def _start_rtl(self) -> None:
        z = max(self.state.z, self.home_amsl + self.rtl_min_alt_m)
        self.guidance.sub = Rtl(z)

    # ================================================================== physics
    def step(self, dt: float, sim_t: float) -> None:
        self.sim_t = sim_t
        s = self.state
        if not self.armed:
            if not self.landed:   # disarmed in the air: falls (only on forced disarm)
                s.vz = -5.0
            else:
                s.vx = s.vy = s.vz = 0.0
                self._record()
                return
        if self.landed:
            s.vx = s.vy = s.vz = 0.0
            if self.armed and self.mode == MISSION and self.executor.flying:
                self.landed = False           # AUTO on the ground, armed: take off
            elif isinstance(self.guidance.sub, Takeoff):
                self.landed = False
            else:
                if self.armed and self.landed_since is not None and \
                        sim_t - self.landed_since >= 2.0:
                    self._disarm("auto-disarm after landing")
                self._record()
                return
        self._fly(dt)
        self._drain(dt)
        g = self.ground(s.x, s.y)
        if s.z < g - 1e-6:
            # flew into the ground (a plan below the terrain): recorded, then held on it
            self.terrain_contacts.append((sim_t, s.x, s.y, s.z, g))
        if s.z <= g:
            s.z = g
            if s.vz < 0:
                s.vz = 0.0
        self._record()

    def _record(self) -> None:
        if self.record_track:
            s = self.state
            self.track.append((self.sim_t, s.x, s.y, s.z))

    def _touchdown(self) -> None:
        self.landed = True
        self.landed_since = self.sim_t
        self.landed_t = self.sim_t
        self._log("landed")

    def _run_sub(self, dt) -> bool:
        """Takeoff / RTL / land sub-behaviours; True when finished."""
        result = self.guidance.fly_sub(dt, self.home_xy)
        if result == LANDED:
            self._touchdown()
        return result is not FLYING

    def _fly(self, dt: float) -> None:
        if self.mode == MISSION and self.executor.flying:
            self.executor.fly(dt)
            return
        g = self.guidance
        if g.sub is not None:
            if self._run_sub(dt):
                takeoff = isinstance(g.sub, Takeoff)
                g.sub = None
                if takeoff:
                    self.mode = HOLD if self.flavour == PX4 or self.is_plane else GUIDED
                    g.hold_xyz = None
            return
        g.hold(dt)


    # ================================================================== telemetry
    #: a ground station not heard from for this long (wall s) gets no more telemetry
    PARTNER_TIMEOUT_S = 5.0

    def poll(self, sim_t: float, wall_now: float) -> None:
        self.server.poll(wall_now)
        if self.partners:
            stale = [a for a, t in self.partners.items()
                     if wall_now - t > self.PARTNER_TIMEOUT_S]
            for a in stale:   # GCSs send heartbeats at 1 Hz; a silent one has gone
                del self.partners[a]
        if not self.partners:
            return
        min_wall = 1.0 / self.max_wall_rate_hz
        for mid, st in self.streams.items():
            if sim_t >= st[1] and wall_now - st[2] >= min_wall:
                st[1] = sim_t + st[0]
                st[2] = wall_now
                self._send_message(mid)
                if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
                    self._last_hb_wall = wall_now
        if wall_now - self._last_hb_wall >= 1.0:   # keep the link alive when paused
            self._last_hb_wall = wall_now
            self._send_message(M.MAVLINK_MSG_ID_HEARTBEAT)
        if wall_now - getattr(self, "_last_camera_hb_wall", 0.0) >= 1.0:
            self._last_camera_hb_wall = wall_now
            self.send_as_camera(self.camera.heartbeat_msg())

    def _heartbeat_msg(self):
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.mode in (MISSION, RTL, LAND, TAKEOFF, HOLD):
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        mtype = M.MAV_TYPE_FIXED_WING if self.is_plane else M.MAV_TYPE_QUADROTOR
        ap = M.MAV_AUTOPILOT_PX4 if self.flavour == PX4 else M.MAV_AUTOPILOT_ARDUPILOTMEGA
        status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(mtype, ap, base, self.custom_mode(), status, 3)

    def _send_message(self, mid: int) -> None:
        s = self.state
        mav = self.mav
        t_ms = int(self.sim_t * 1000) & 0xFFFFFFFF
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            msg = self._heartbeat_msg()
        elif mid == M.MAVLINK_MSG_ID_SYS_STATUS:
            # present = enabled: gyro, accel, mag, baro, airspeed, GPS, motors, AHRS and the
            # pre-arm checks; healthy: those and the geofence bit, which ArduPilot sets
            # whenever no fence is breached (no fence is enforced here, so none is present:
            # a clear health bit made MAVProxy report a breach)
            present = (0x3F | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_AHRS
                       | M.MAV_SYS_STATUS_PREARM_CHECK)
            health = present | M.MAV_SYS_STATUS_GEOFENCE
            rem = self.battery_remaining_fraction
            msg = mav.sys_status_encode(present, present, health, 200,
                                        int(14000 + 2800 * rem), -1, int(round(100 * rem)),
                                        0, 0, 0, 0, 0, 0)
        elif mid == M.MAVLINK_MSG_ID_BATTERY_STATUS:
            rem = self.battery_remaining_fraction
            left = (-1 if self.endurance_s is None else
                    int(max(0.0, float(self.endurance_s) - self.battery_used_s)))
            cell = int(3500 + 700 * rem)   # 4S LiPo, mV per cell, linear in the charge
            msg = mav.battery_status_encode(
                0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767,
                [cell] * 4 + [65535] * 6, -1, -1, -1, int(round(100 * rem)), left,
                M.MAV_BATTERY_CHARGE_STATE_OK if rem > 0.2 else
                M.MAV_BATTERY_CHARGE_STATE_LOW if rem > 0.1 else
                M.MAV_BATTERY_CHARGE_STATE_CRITICAL)
        elif mid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lon, lat = self.frame.to_wgs84(s.x, s.y)
            hdg = int(round(math.degrees(s.heading) * 100)) % 36000
            msg = mav.global_position_int_encode(
                t_ms, int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)),
                int(round(s.z * 1000)), int(round((s.z - self.home_amsl) * 1000)),
                int(round(s.vy * 100)), int(round(s.vx * 100)), int(round(-s.vz * 100)), hdg)
        elif mid == M.MAVLINK_MSG_ID_ATTITUDE:
            yaw = (s.heading + math.pi) % (2 * math.pi) - math.pi
            msg = mav.attitude_encode(t_ms, s.roll, s.pitch, yaw, 0.0, 0.0, s.yaw_rate)
        elif mid == M.MAVLINK_MSG_ID_MISSION_CURRENT:
            n = len(self.server.mission)
            msg = mav.mission_current_encode(self.current_seq if n else 0, n,
                                             self.mission_state,
                                             1 if self.mode == MISSION else 0)
        elif mid == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            if self.landed:
                ls = M.MAV_LANDED_STATE_ON_GROUND
            elif isinstance(self.guidance.sub, Takeoff):
                ls = M.MAV_LANDED_STATE_TAKEOFF
            elif isinstance(self.guidance.sub, Land):
                ls = M.MAV_LANDED_STATE_LANDING
            else:
                ls = M.MAV_LANDED_STATE_IN_AIR
            msg = mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, ls)
        elif mid == M.MAVLINK_MSG_ID_HOME_POSITION:
            lat, lon = self.home_latlon
            msg = mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                           int(round(self.home_amsl * 1000)), 0.0, 0.0, 0.0,
                                           [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                           int(self.sim_t * 1e6))
        elif mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            major, minor, patch = _VERSION[self.flavour]
            ver = (major << 24) | (minor << 16) | (patch << 8) | 255
            caps = (M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
                    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
            msg = mav.autopilot_version_encode(caps, ver, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                               0, 0, self.sysid)
        else:
            return
        self._send(msg)
