"""The simulated autopilot's mission executor: which item is current, and what it asks.

:class:`MissionExecutor` owns the item sequencing of the stored mission: the current seq and
MISSION_CURRENT's mission state, DO_ items run at once until the next NAV item (speed
changes, DO_JUMP with its repeat counts, the camera and gimbal items handed to the camera
at the point where the waypoint before them was reached), the NAV item set up as a
:class:`~.guidance.NavState` (target, acceptance radius, hold, the leg line and the pass
speed), and each physics step of it flown through the vehicle's guidance
(sim/guidance.py), which says when the item is reached.

What it needs from the vehicle is the narrow :class:`ExecutorHost` interface: the state,
frame and ground, the stored items, the camera, and four notifications
(MISSION_CURRENT, item reached, mission complete, RTL / landing sub-behaviours).
"""
from __future__ import annotations

import math
from typing import Optional, Protocol

from ..mavlink.defs import (AMSL_FRAMES, GLOBAL_FRAMES, M, RELATIVE_FRAMES, TERRAIN_FRAMES,
                            WireItem, is_nav_command)
from .camera import CAMERA_COMMANDS, GIMBAL_COMMANDS
from .dynamics import State
from .guidance import Guidance, NavState

MISSION_STATE_UNKNOWN, NO_MISSION, NOT_STARTED, ACTIVE, PAUSED, COMPLETE = 0, 1, 2, 3, 4, 5


class ExecutorHost(Protocol):
    """What the executor reads from and tells the vehicle (sim/vehicle.py SimVehicle)."""

    state: State
    frame: object
    home_amsl: float
    sim_t: float
    default_acceptance_m: float
    camera: object
    first_seq: int
    guidance: Guidance

    def ground(self, x: float, y: float) -> float: ...
    def mission_items(self) -> list: ...
    def send_mission_current(self) -> None: ...
    def on_item_reached(self, seq: int) -> None: ...
    def on_mission_complete(self) -> None: ...
    def _start_rtl(self) -> None: ...
    def _run_sub(self, dt: float) -> bool: ...


class MissionExecutor:
    """Item sequencing of one vehicle's mission (see the module docstring)."""

    def __init__(self, host: ExecutorHost):
        self.host = host
        self.current_seq = host.first_seq
        self.mission_state = NO_MISSION
        #: the NAV item being flown (None: none)
        self.nav: Optional[NavState] = None
        #: DO_JUMP seq -> repeats left
        self.jumps: dict[int, int] = {}
        #: (x, y, acceptance radius) of the last waypoint begun: the next leg starts there
        self.leg_start: Optional[tuple[float, float, float]] = None
        #: (seq, t_s, x, y, z) where the last item was reached (within the physics step)
        self.last_reached: Optional[tuple] = None

    @property
    def guidance(self) -> Guidance:
        return self.host.guidance

    # ------------------------------------------------------------------ sequencing
    def on_new_mission(self) -> None:
        """A mission was stored (upload or clear): back to its first item."""
        self.current_seq = self.host.first_seq
        self.jumps = {}
        n = len(self.host.mission_items())
        self.mission_state = NOT_STARTED if n > self.host.first_seq else NO_MISSION

    def restart(self, first: Optional[int]) -> None:
        """MISSION_START: from ``first`` if it is in the mission, from the top after a
        completed mission; jump counters reset."""
        n = len(self.host.mission_items())
        if first is not None and self.host.first_seq <= first < n:
            self.current_seq = first
        if self.mission_state == COMPLETE:
            self.current_seq = self.host.first_seq
        self.mission_state = NOT_STARTED
        self.jumps = {}

    def resume(self) -> None:
        """The vehicle entered mission mode: begin the current item unless paused in it."""
        if self.mission_state in (NOT_STARTED, COMPLETE, NO_MISSION):
            self.begin_item(self.current_seq)
        self.mission_state = ACTIVE

    def pause(self) -> None:
        """The vehicle left mission mode."""
        if self.mission_state == ACTIVE:
            self.mission_state = PAUSED

    def set_current(self, seq: int, active: bool) -> None:
        """MISSION_SET_CURRENT (``seq`` checked by the caller); ``active``: flying the
        mission now."""
        self.current_seq = seq
        if active and self.mission_state == ACTIVE:
            self.begin_item(seq)
        elif self.mission_state == COMPLETE:
            self.mission_state = NOT_STARTED

    @property
    def flying(self) -> bool:
        """A NAV item of an active mission is being flown."""
        return self.mission_state == ACTIVE and self.nav is not None

    def target_of(self, it: WireItem) -> tuple[float, float, float]:
        h = self.host
        s = h.state
        if it.frame in GLOBAL_FRAMES and (it.x != 0 or it.y != 0):
            x, y = h.frame.to_local(it.y / 1e7, it.x / 1e7)
            x, y = float(x), float(y)
        else:
            x, y = s.x, s.y
        if it.frame in AMSL_FRAMES:
            z = it.z
        elif it.frame in RELATIVE_FRAMES:
            z = h.home_amsl + it.z
        elif it.frame in TERRAIN_FRAMES:
            z = h.ground(x, y) + it.z
        else:
            z = s.z
        return x, y, z

    def next_position(self, seq: int) -> Optional[tuple]:
        """The next NAV_WAYPOINT's position after ``seq``, None if another NAV item (or
        none) comes first."""
        for it in self.host.mission_items()[seq + 1:]:
            if it.command == M.MAV_CMD_NAV_WAYPOINT:
                return self.target_of(it)
            if is_nav_command(it.command):
                return None
        return None

    def begin_item(self, seq: int) -> None:
        """Make ``seq`` the current item; runs DO_ items at once until a NAV item."""
        h = self.host
        g = self.guidance
        items = h.mission_items()
        guard = 0
        while True:
            guard += 1
            if seq >= len(items) or guard > 10 * len(items) + 10:
                self.mission_complete()
                return
            it = items[seq]
            self.current_seq = seq
            cmd = it.command
            if is_nav_command(cmd):
                break
            if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
                change_speed(g, it.param2)
                seq += 1
            elif cmd in CAMERA_COMMANDS or cmd in GIMBAL_COMMANDS:
                # executed at the instant the item before it was reached (a waypoint's
                # capture is taken where the waypoint was reached, inside the step)
                last = self.last_reached
                after_wp = last is not None and last[0] == seq - 1
                at = last[1:] if after_wp else None
                # a waypoint's yaw (param4): the multirotor faces it there (no yaw dynamics)
                prev = items[seq - 1] if seq > 0 else None
                heading = (math.radians(prev.param4) if after_wp and prev is not None
                           and prev.command == M.MAV_CMD_NAV_WAYPOINT
                           and g.faces_waypoint_yaw and math.isfinite(prev.param4)
                           else None)
                h.camera.command(cmd, [it.param1, it.param2, it.param3, it.param4,
                                       float(it.x), float(it.y), it.z], position=at,
                                 heading_rad=heading)
                seq += 1
            elif cmd == M.MAV_CMD_DO_JUMP:
                target, repeat = int(it.param1), int(it.param2)
                left = self.jumps.get(seq, repeat)
                if left != 0 and h.first_seq <= target < len(items):
                    self.jumps[seq] = left - 1 if left > 0 else left
                    seq = target
                else:
                    seq += 1
            else:
                seq += 1  # accepted, no effect in the simulator
        s = h.state
        nav = NavState(seq, it.command)
        tx, ty, tz = self.target_of(it)
        if it.command == M.MAV_CMD_NAV_TAKEOFF:
            g.begin_takeoff(tx, ty)
            tx, ty = s.x, s.y
            nav.accept_m = 1.0
        elif it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            h._start_rtl()
        elif it.command == M.MAV_CMD_NAV_LAND:
            g.sub = g.land_sub(tx, ty, from_mission=True)
        else:
            nav.accept_m = it.param2 if it.param2 > 0 else h.default_acceptance_m
            hold = it.param1 if it.command in (M.MAV_CMD_NAV_WAYPOINT,
                                               M.MAV_CMD_NAV_LOITER_TIME) else 0.0
            if it.command == M.MAV_CMD_NAV_LOITER_TURNS:
                r = max(abs(it.param3), 5.0)
                hold = abs(it.param1) * 2 * math.pi * r / max(g.cruise_speed, 0.1)
            nav.hold_s = max(0.0, hold)
            nav.unlimited = it.command == M.MAV_CMD_NAV_LOITER_UNLIM
            nav.target_m = (tx, ty, tz)
            nxt = self.next_position(seq)
            # the leg flown: from the last waypoint begun (the vehicle tracks the line), or
            # from where the vehicle is when it is far from that one (a jump, a set-current)
            prev = self.leg_start
            near = prev[2] + g.leg_slack_m() if prev is not None else 0.0
            if prev is not None and math.hypot(s.x - prev[0], s.y - prev[1]) > near:
                prev = None   # not coming from there (a jump, a resume after a hold)
            ox, oy = (prev[0], prev[1]) if prev is not None else (s.x, s.y)
            if prev is not None and math.hypot(tx - ox, ty - oy) > 1e-6 and \
                    g.tracks_leg(it.command):
                nav.from_xy_m = (ox, oy)
            if nxt is None or nav.hold_s > 0 or nav.unlimited:
                nav.pass_m_s = 0.0
            else:
                g.plan_pass(nav, ox, oy, nxt)
        nav.target_m = (tx, ty, tz)
        self.leg_start = (tx, ty, nav.accept_m)   # x, y, acceptance radius
        self.nav = nav
        h.send_mission_current()

    def item_reached(self, seq: int, at: Optional[tuple] = None) -> None:
        """``at`` (t_s, x, y, z): where within the step the item was reached (default: now)."""
        h = self.host
        s = h.state
        self.last_reached = (seq, *(at if at is not None else (h.sim_t, s.x, s.y, s.z)))
        h.on_item_reached(seq)

    def advance(self) -> None:
        self.nav = None
        self.begin_item(self.current_seq + 1)

    def mission_complete(self) -> None:
        self.mission_state = COMPLETE
        self.nav = None
        self.current_seq = max(self.host.first_seq, len(self.host.mission_items()) - 1)
        self.host.on_mission_complete()

    # ------------------------------------------------------------------ flying
    def fly(self, dt: float) -> None:
        """One physics step of the current NAV item (call only while :attr:`flying`)."""
        h = self.host
        g = self.guidance
        nav = self.nav
        cmd = nav.cmd
        if cmd in (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_LAND):
            if g.sub is None:   # resumed after a pause: the item's behaviour starts again
                if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                    h._start_rtl()
                else:
                    tx, ty, _ = nav.target_m
                    g.sub = g.land_sub(tx, ty, from_mission=True)
            if h._run_sub(dt):
                g.sub = None
                self.item_reached(nav.seq)
                self.advance()
            return
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            if g.fly_takeoff_item(nav, dt):
                self.item_reached(nav.seq)
                self.advance()
            return
        if not nav.reached:
            arrival = g.fly_leg(nav, dt)
            if arrival is not None:
                nav.reached = True
                nav.hold_until_s = h.sim_t + nav.hold_s
                if not nav.unlimited and nav.hold_s <= 0:
                    at = None
                    if arrival.at_m is not None:   # the instant of the closest approach
                        at = (h.sim_t - dt * (1.0 - arrival.frac), *arrival.at_m)
                    self.item_reached(nav.seq, at)
                    self.advance()
            return
        g.hold_xyz = nav.target_m
        g.hold(dt)
        if not nav.unlimited and h.sim_t >= nav.hold_until_s:
            g.hold_xyz = None
            self.item_reached(nav.seq)
            self.advance()


def change_speed(g: Guidance, speed: float) -> None:
    """DO_CHANGE_SPEED (item or command): a positive finite speed becomes the cruise speed."""
    if speed is None or not math.isfinite(speed) or speed <= 0:
        return
    g.set_cruise_speed(speed)
