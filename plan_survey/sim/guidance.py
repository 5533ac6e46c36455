"""Guidance of the simulated vehicles: how each kind of airframe flies what it is told.

The mission executor (sim/executor.py) and the flight modes (sim/vehicle.py) say *what* to
fly — a leg to a waypoint (:class:`NavState`), a take-off, a return to launch or a landing
(:class:`Takeoff`, :class:`Rtl`, :class:`Land`), a hold; a guidance object flies one physics
step of it through the point-mass dynamics (sim/dynamics.py) and returns what happened
("reached", "done", "landed") instead of calling back into the vehicle:

* :class:`MultirotorGuidance`: legs tracked along the line from the last waypoint, corners
  cut on an arc inside the acceptance sphere at the corner speed, a missed waypoint flown
  back to at rest; holds in place; take-off and landing straight up and down.
* :class:`FixedWingGuidance`: pure pursuit of a carrot along the waypoint polyline, a
  waypoint done at its finish line; holds on an orbit; take-off climbing on its heading,
  RTL spiralling down over home, NAV_LAND as a straight glide to the touchdown point.

Units: local frame metres (x east, y north, z AMSL), seconds, radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Union

from ..mavlink.defs import M
from .dynamics import FixedWingDynamics, MultirotorDynamics, State, corner_speed_m_s


# ====================================================================== what is flown
@dataclass(frozen=True)
class CornerArc:
    """A multirotor's corner arc: centre, radius, turning direction and the unit vector of
    the next leg (the arc ends when the velocity is along it)."""

    cx_m: float
    cy_m: float
    radius_m: float
    ccw: bool
    wx: float
    wy: float


def _corner(target_m, ox: float, oy: float, nxt) -> tuple[float, float, float]:
    """At the waypoint ``target_m`` between the leg from (ox, oy) and the next waypoint:
    (incoming leg m, outgoing leg m, cosine of the turn; 1 when a leg has no length)."""
    tx, ty = target_m[0], target_m[1]
    ax, ay = tx - ox, ty - oy
    bx, by = nxt[0] - tx, nxt[1] - ty
    na, nb = math.hypot(ax, ay), math.hypot(bx, by)
    return na, nb, ((ax * bx + ay * by) / (na * nb) if na > 1e-6 and nb > 1e-6 else 1.0)


@dataclass
class NavState:
    """The NAV item being flown (set up by the executor's ``begin_item``)."""

    seq: int
    cmd: int
    #: where the item is: x, y (m, local) and z AMSL (m)
    target_m: tuple = (0.0, 0.0, 0.0)
    #: acceptance radius (m): 3-D distance at which a waypoint is reached (take-off: the
    #: altitude margin); 0 for RTL / NAV_LAND
    accept_m: float = 0.0
    hold_s: float = 0.0
    unlimited: bool = False
    #: reached (then holding until ``hold_until_s``, or for ever when ``unlimited``)
    reached: bool = False
    hold_until_s: Optional[float] = None
    #: start of the leg line tracked to the target (None: fly straight at the target)
    from_xy_m: Optional[tuple] = None
    #: fixed wing: the next waypoint, the polyline the carrot continues on
    path_next_m: Optional[tuple] = None
    #: speed (m/s) at which the waypoint is passed (0: stop there)
    pass_m_s: float = 0.0
    #: multirotor: the next waypoint and the turn angle (rad) of the corner cut on an arc
    next_m: Optional[tuple] = None
    turn_rad: float = 0.0
    #: multirotor: on the corner arc (``arc`` None once heading along the next leg)
    turning: bool = False
    no_turn: bool = False
    arc: Optional[CornerArc] = None
    arc_speed_m_s: float = 0.0
    #: distance to the target at the last step while turning (m)
    turn_d_m: float = math.inf
    #: fixed wing: least horizontal distance to the target so far (m)
    closest_h_m: float = math.inf


@dataclass
class Takeoff:
    """Climb where the vehicle is to ``z_amsl_m``."""

    z_amsl_m: float


@dataclass
class Rtl:
    """Return to launch: climb to ``z_amsl_m`` ("climb"), fly home ("return"), then land."""

    z_amsl_m: float
    phase: str = "climb"


@dataclass
class Land:
    """Land at (x_m, y_m); ``glide_from`` (x, y, z): a fixed wing's straight glide line."""

    x_m: float
    y_m: float
    glide_from: Optional[tuple] = None


SubBehaviour = Union[Takeoff, Rtl, Land]

#: what :meth:`Guidance.fly_sub` returns: still flying, finished (take-off altitude reached),
#: or touched down (the state is on the ground, at rest)
FLYING, DONE, LANDED = None, "done", "landed"


@dataclass(frozen=True)
class Arrival:
    """A waypoint reached in this step: ``at_m`` (x, y, z) the point of closest approach
    and ``frac`` its fraction of the step, or ``at_m`` None (done at the finish line)."""

    frac: float
    at_m: Optional[tuple]


# ====================================================================== helpers
def _arc_radius_m(v_m_s: float, a_hor_m_s2: float) -> float:
    """Corner arc radius at speed v: 80 % of a_hor for the centripetal part leaves some to
    hold the circle."""
    return v_m_s * v_m_s / (0.8 * a_hor_m_s2)


def _closest_approach(a, b, p) -> tuple[float, float]:
    """(least distance from p to the segment a→b, its parameter t in [0, 1] along a→b)."""
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    apx, apy, apz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    den = abx * abx + aby * aby + abz * abz
    t = 0.0 if den <= 0.0 else max(0.0, min(1.0, (apx * abx + apy * aby + apz * abz) / den))
    return (math.sqrt((apx - t * abx) ** 2 + (apy - t * aby) ** 2 + (apz - t * abz) ** 2), t)


def _past_finish_line(s: State, nav: NavState) -> bool:
    """Beyond the line through the target perpendicular to the leg from ``nav.from_xy_m``."""
    tx, ty, _ = nav.target_m
    ax, ay = nav.from_xy_m
    return (tx - s.x) * (tx - ax) + (ty - s.y) * (ty - ay) <= 0.0


# ====================================================================== guidance
class Guidance:
    """What both kinds share: the state flown, the cruise speed, the current hold point and
    sub-behaviour. ``ground(x, y)`` gives the ground elevation (m AMSL)."""

    #: a multirotor faces a waypoint's yaw (param4) there (no yaw dynamics)
    faces_waypoint_yaw = False
    dyn: Union[MultirotorDynamics, FixedWingDynamics]

    def __init__(self, state: State, ground: Callable[[float, float], float]):
        self.state = state
        self.ground = ground
        self.cruise_speed = self.dyn.max_speed()
        #: where :meth:`hold` holds (None: where the vehicle is when it starts holding)
        self.hold_xyz: Optional[tuple] = None
        #: the take-off / RTL / land sub-behaviour in force (None: none)
        self.sub: Optional[SubBehaviour] = None

    # ------------------------------------------------------------------ per kind
    def set_cruise_speed(self, speed_m_s: float) -> None:
        raise NotImplementedError

    def takeoff_step(self, tx: float, ty: float, tz: float, dt: float) -> None:
        """Climb towards tz (a multirotor above (tx, ty), a fixed wing on its heading)."""
        raise NotImplementedError

    def hold(self, dt: float) -> None:
        raise NotImplementedError

    def begin_takeoff(self, tx: float, ty: float) -> None:
        """A mission's NAV_TAKEOFF towards (tx, ty) begins."""

    def leg_slack_m(self) -> float:
        """How far (m) beyond the last waypoint's acceptance radius the vehicle may be for
        the next leg to start there."""
        raise NotImplementedError

    def tracks_leg(self, cmd: int) -> bool:
        """A NAV item ``cmd`` is flown along the line from the last waypoint."""
        raise NotImplementedError

    def plan_pass(self, nav: NavState, ox: float, oy: float, nxt: Optional[tuple]) -> None:
        """Set the pass speed (and corner or polyline) of a waypoint with a next one."""
        raise NotImplementedError

    def land_sub(self, x: float, y: float, from_mission: bool) -> Land:
        """The landing at (x, y): by command (straight down / spiral) or a NAV_LAND item."""
        return Land(x, y)

    def fly_leg(self, nav: NavState, dt: float) -> Optional[Arrival]:
        """One step towards the waypoint ``nav``; an :class:`Arrival` when it is reached."""
        raise NotImplementedError

    def _climb_step(self, z: float, dt: float) -> None:
        raise NotImplementedError

    def _return_step(self, hx: float, hy: float, z: float, dt: float) -> bool:
        raise NotImplementedError

    def _land_step(self, sub: Land, g: float, dt: float) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------------ shared
    def _goto(self, tx, ty, tz, pass_speed, dt, from_xy=None, pass_before_m=0.0) -> None:
        if from_xy is None:   # FixedWingDynamics.step takes no leg (planes: _leg_step)
            self.dyn.step(self.state, tx, ty, tz, self.cruise_speed, pass_speed, dt)
        else:
            self.dyn.step(self.state, tx, ty, tz, self.cruise_speed, pass_speed, dt,
                          from_xy=from_xy, pass_before_m=pass_before_m)

    def fly_takeoff_item(self, nav: NavState, dt: float) -> bool:
        """One step of a mission's NAV_TAKEOFF; True when its altitude is reached."""
        tx, ty, tz = nav.target_m
        self.takeoff_step(tx, ty, tz, dt)
        return self.state.z >= tz - nav.accept_m

    def fly_sub(self, dt: float, home_xy: tuple) -> Optional[str]:
        """One step of :attr:`sub`: FLYING, DONE (take-off altitude reached) or LANDED
        (touched down: the state is on the ground at rest; an RTL becomes a :class:`Land`
        over home when it arrives there)."""
        sub = self.sub
        s = self.state
        if isinstance(sub, Takeoff):
            self.takeoff_step(s.x, s.y, sub.z_amsl_m, dt)
            return DONE if s.z >= sub.z_amsl_m - 0.5 else FLYING
        if isinstance(sub, Rtl):
            hx, hy = home_xy
            if sub.phase == "climb":
                self._climb_step(sub.z_amsl_m, dt)
                if s.z >= sub.z_amsl_m - 0.5:
                    sub.phase = "return"
                return FLYING
            if sub.phase == "return":
                if self._return_step(hx, hy, sub.z_amsl_m, dt):
                    sub.phase = "descend"
                return FLYING
            sub = self.sub = Land(hx, hy)
        if isinstance(sub, Land):
            g = self.ground(sub.x_m, sub.y_m)
            if sub.glide_from is not None:
                return self._glide_step(sub, g, dt)
            self._land_step(sub, g, dt)
            if s.z <= self.ground(s.x, s.y) + 0.05:
                self._touch_ground()
                return LANDED
            return FLYING
        return DONE

    def _glide_step(self, sub: Land, g: float, dt: float) -> Optional[str]:
        raise NotImplementedError

    def _touch_ground(self) -> None:
        s = self.state
        s.z = self.ground(s.x, s.y)
        s.vx = s.vy = s.vz = 0.0


class MultirotorGuidance(Guidance):
    faces_waypoint_yaw = True

    def __init__(self, vehicle, state: State, ground):
        self.dyn = MultirotorDynamics(vehicle.v_hor_m_s, vehicle.a_hor_m_s2,
                                      vehicle.v_ver_m_s, vehicle.a_ver_m_s2)
        super().__init__(state, ground)

    def set_cruise_speed(self, speed_m_s: float) -> None:
        self.cruise_speed = min(speed_m_s, self.dyn.max_speed())

    def takeoff_step(self, tx, ty, tz, dt) -> None:
        self._goto(tx, ty, tz, 0.0, dt)

    def hold(self, dt) -> None:
        s = self.state
        if self.hold_xyz is None:
            self.hold_xyz = (s.x, s.y, s.z)
        hx, hy, hz = self.hold_xyz
        self._goto(hx, hy, hz, 0.0, dt)

    def _climb_step(self, z, dt) -> None:
        s = self.state
        self._goto(s.x, s.y, z, 0.0, dt)

    def _return_step(self, hx, hy, z, dt) -> bool:
        s = self.state
        self._goto(hx, hy, z, 0.0, dt)
        return math.hypot(s.x - hx, s.y - hy) <= 0.5 and s.ground_speed < 0.3

    def _land_step(self, sub: Land, g: float, dt: float) -> None:
        s = self.state
        if math.hypot(s.x - sub.x_m, s.y - sub.y_m) > 0.5:
            self._goto(sub.x_m, sub.y_m, s.z, 0.0, dt)   # go above, then descend
        else:
            self._goto(sub.x_m, sub.y_m, g - 1.0, 0.0, dt)

    def leg_slack_m(self) -> float:
        return 5.0

    def tracks_leg(self, cmd: int) -> bool:
        return True

    def plan_pass(self, nav: NavState, ox, oy, nxt) -> None:
        na, nb, cos_t = _corner(nav.target_m, ox, oy, nxt)
        if na <= 1e-6 or nb <= 1e-6:
            # a repeated waypoint or a climb on the spot: the turn is unknown, stop
            nav.pass_m_s = 0.0
            return
        # turn the corner inside the acceptance sphere
        turn = math.acos(max(-1.0, min(1.0, cos_t)))
        # the arc (radius v²/(0.8·a_hor), see _corner_turn) must also fit on half of the
        # shorter leg, or it overshoots the next waypoint
        fit = math.inf
        if turn > 1e-3:
            fit = math.sqrt(0.8 * self.dyn.a_hor * 0.5 * min(na, nb) / math.tan(0.5 * turn))
        nav.pass_m_s = min(self.cruise_speed, fit, corner_speed_m_s(
            turn, 0.5 * nav.accept_m, self.dyn.a_hor))
        if nb > 1e-6 and 1e-3 < turn < 0.5 * math.pi:
            nav.next_m, nav.turn_rad = nxt, turn

    def fly_leg(self, nav: NavState, dt: float) -> Optional[Arrival]:
        s = self.state
        tx, ty, tz = nav.target_m
        x0, y0, z0 = s.x, s.y, s.z
        if self._corner_turn(nav):
            # on the arc into the next leg, then along that leg
            nx, ny, nz = nav.next_m
            arc = nav.arc
            if arc is not None:
                gs = s.ground_speed
                if gs > 1e-6 and (s.vx * arc.wx + s.vy * arc.wy) / gs >= math.cos(0.02):
                    nav.arc = None      # heading along the next leg: arc done
                else:
                    # this waypoint's altitude until it is reached: climbing early for the
                    # next one could leave a small acceptance sphere
                    self.dyn.arc_step(s, arc.cx_m, arc.cy_m, arc.radius_m, arc.ccw,
                                      nav.arc_speed_m_s, tz, dt)
            if nav.arc is None:
                self._goto(nx, ny, tz, nav.pass_m_s, dt, (tx, ty))
        else:
            lead = 0.0
            if nav.next_m is not None:     # slow to the corner speed where the arc begins
                lead = (_arc_radius_m(nav.pass_m_s, self.dyn.a_hor)
                        * math.tan(0.5 * nav.turn_rad))
            self._goto(tx, ty, tz, nav.pass_m_s, dt, nav.from_xy_m, lead)
        # closest approach during the step, not only at its end: at 10 m/s a step of
        # 0.05 s is 0.5 m, more than a 0.2 m acceptance sphere flown through
        d, frac = _closest_approach((x0, y0, z0), (s.x, s.y, s.z), (tx, ty, tz))
        if nav.turning and d > nav.accept_m:
            # the arc must pass the corner within the acceptance radius; once it moves away
            # without doing so, go back for the waypoint itself
            now = math.sqrt((s.x - tx) ** 2 + (s.y - ty) ** 2 + (s.z - tz) ** 2)
            if now > nav.turn_d_m + 1e-9:
                self._go_back(nav)
            nav.turn_d_m = now
        elif not nav.no_turn and nav.from_xy_m is not None and d > nav.accept_m \
                and _past_finish_line(s, nav):
            self._go_back(nav)             # past the waypoint without reaching it
        if d <= nav.accept_m:
            return Arrival(frac, (x0 + frac * (s.x - x0), y0 + frac * (s.y - y0),
                                  z0 + frac * (s.z - z0)))
        return None

    @staticmethod
    def _go_back(nav: NavState) -> None:
        """A missed waypoint is flown to at rest: braking to a pass speed above zero could
        leave the vehicle circling it at a turn radius wider than its acceptance sphere."""
        nav.turning, nav.no_turn = False, True
        nav.pass_m_s = 0.0
        nav.next_m = None
        nav.from_xy_m = None

    def _corner_turn(self, nav: NavState) -> bool:
        """On a waypoint with a next leg: start the corner arc (radius v²/(0.8·a_hor) at the
        corner speed v = ``nav.pass_m_s``, tangent to both legs) at R·tan(θ/2) before the
        corner, as a mission controller cuts corners; the corner speed keeps that arc
        inside the acceptance sphere. True while on it."""
        if nav.turning:
            return True
        if nav.next_m is None or nav.no_turn or nav.from_xy_m is None:
            return False
        s = self.state
        tx, ty, _ = nav.target_m
        ax, ay = nav.from_xy_m
        lx, ly = tx - ax, ty - ay
        leg = math.hypot(lx, ly)
        if leg <= 1e-6:
            return False
        ux, uy = lx / leg, ly / leg
        remaining = (tx - s.x) * ux + (ty - s.y) * uy
        # the arc is planned for the corner speed, to which the vehicle has braked where the
        # arc begins (``pass_before_m`` in fly_leg); its radius from the current speed would
        # start it at cruise speed, far too early, for turns above ~44°
        v = nav.pass_m_s
        radius = _arc_radius_m(v, self.dyn.a_hor)
        if v > 0.0 and remaining <= radius * math.tan(0.5 * nav.turn_rad):
            nav.turning = True
            nx, ny, _ = nav.next_m
            wx, wy = nx - tx, ny - ty
            wn = math.hypot(wx, wy)
            wx, wy = wx / wn, wy / wn
            ccw = ux * wy - uy * wx > 0.0
            nl = (-uy, ux) if ccw else (uy, -ux)     # unit normal towards the centre
            nav.arc = CornerArc(s.x + radius * nl[0], s.y + radius * nl[1], radius, ccw,
                                wx, wy)
            nav.arc_speed_m_s = v
        return nav.turning


class FixedWingGuidance(Guidance):
    def __init__(self, vehicle, state: State, ground):
        # the aircraft can turn 1/0.8 tighter than the planner's radius: the margin a path
        # follower needs to hold a turn planned at the minimum radius
        self.dyn = FixedWingDynamics(vehicle.speed_m_s, 0.8 * vehicle.min_turn_radius_m,
                                     vehicle.v_ver_m_s)
        super().__init__(state, ground)

    def set_cruise_speed(self, speed_m_s: float) -> None:
        self.cruise_speed = speed_m_s

    def _orbit_radius_m(self) -> float:
        return max(1.2 * self.dyn.turn_radius(self.cruise_speed), 20.0)

    def takeoff_step(self, tx, ty, tz, dt) -> None:
        s = self.state
        self.dyn._fly(s, s.heading, 0.0, tz, self.cruise_speed, dt)

    def hold(self, dt) -> None:
        s = self.state
        if self.hold_xyz is None:
            self.hold_xyz = (s.x, s.y, s.z)
        hx, hy, hz = self.hold_xyz
        self.dyn.orbit(s, hx, hy, self._orbit_radius_m(), hz, self.cruise_speed, dt)

    def begin_takeoff(self, tx, ty) -> None:
        s = self.state
        if s.z <= self.ground(s.x, s.y) + 0.5 and math.hypot(tx - s.x, ty - s.y) > 1.0:
            # launched towards the take-off item's position (PX4's climb-out line; an
            # ArduPilot crew launches on the heading the plan states)
            s.heading = math.atan2(tx - s.x, ty - s.y) % (2 * math.pi)

    def _climb_step(self, z, dt) -> None:
        s = self.state
        self.dyn._fly(s, s.heading, self.dyn.omega_max, z, self.cruise_speed, dt)

    def _return_step(self, hx, hy, z, dt) -> bool:
        s = self.state
        self.dyn.step(s, hx, hy, z, self.cruise_speed, 0.0, dt)
        return math.hypot(s.x - hx, s.y - hy) <= self._orbit_radius_m()

    def _land_step(self, sub: Land, g: float, dt: float) -> None:
        self.dyn.orbit(self.state, sub.x_m, sub.y_m, self._orbit_radius_m(), g - 1.0,
                       self.cruise_speed, dt)

    def land_sub(self, x: float, y: float, from_mission: bool) -> Land:
        s = self.state
        # a NAV_LAND item: a straight glide from here to the touchdown point
        return Land(x, y, (s.x, s.y, s.z) if from_mission else None)

    def _glide_step(self, sub: Land, g: float, dt: float) -> Optional[str]:
        s = self.state
        x0, y0, z0 = sub.glide_from
        d0 = max(math.hypot(sub.x_m - x0, sub.y_m - y0), 1e-6)
        d = math.hypot(sub.x_m - s.x, sub.y_m - s.y)
        ahead = (sub.x_m - s.x) * (sub.x_m - x0) + (sub.y_m - s.y) * (sub.y_m - y0)
        if d <= 1.0 or ahead <= 0.0 or s.z <= self.ground(s.x, s.y) + 0.05:
            self._touch_ground()
            return LANDED
        # the glide line's altitude one second ahead (the altitude hold lags by ~1 s)
        lead = max(0.0, d - self.cruise_speed * 1.0)
        self.dyn.step(s, sub.x_m, sub.y_m, g + (z0 - g) * lead / d0, self.cruise_speed,
                      0.0, dt)
        return FLYING

    def leg_slack_m(self) -> float:
        return max(5.0, self.dyn.turn_radius(self.cruise_speed))

    def tracks_leg(self, cmd: int) -> bool:
        return cmd == M.MAV_CMD_NAV_WAYPOINT

    def plan_pass(self, nav: NavState, ox, oy, nxt) -> None:
        na, nb, cos_t = _corner(nav.target_m, ox, oy, nxt)
        nav.path_next_m = nxt
        nav.pass_m_s = self.cruise_speed * max(0.0, cos_t)

    def fly_leg(self, nav: NavState, dt: float) -> Optional[Arrival]:
        s = self.state
        tx, ty, tz = nav.target_m
        x0, y0, z0 = s.x, s.y, s.z
        passed = False
        if nav.from_xy_m is not None:
            passed = self._leg_step(nav, dt)
        else:
            self._goto(tx, ty, tz, nav.pass_m_s, dt)
        d, frac = _closest_approach((x0, y0, z0), (s.x, s.y, s.z), (tx, ty, tz))
        if d <= nav.accept_m:
            return Arrival(frac, (x0 + frac * (s.x - x0), y0 + frac * (s.y - y0),
                                  z0 + frac * (s.z - z0)))
        return Arrival(frac, None) if passed else None

    def _carrot_heading(self, nav: NavState) -> float:
        """Heading (rad, clockwise from north) to a carrot a quarter turn radius (≥ 5 m)
        ahead along the polyline from the leg's start through the target to the next
        waypoint (pure pursuit: with the aircraft able to turn tighter than the planned
        radius, it tracks the sampled Dubins arcs instead of overshooting each waypoint and
        circling back)."""
        s = self.state
        ax, ay = nav.from_xy_m
        tx, ty, _ = nav.target_m
        lx, ly = tx - ax, ty - ay
        leg = math.hypot(lx, ly)
        ux, uy = lx / leg, ly / leg
        along = (s.x - ax) * ux + (s.y - ay) * uy
        ahead = max(5.0, 0.25 * self.dyn.turn_radius(self.cruise_speed))
        c = max(along, 0.0) + ahead
        if c <= leg or nav.path_next_m is None:
            c = min(c, leg)
            cx, cy = ax + c * ux, ay + c * uy
        else:
            nx, ny, _ = nav.path_next_m
            wx, wy = nx - tx, ny - ty
            wl = math.hypot(wx, wy)
            e = min(c - leg, wl)
            cx, cy = (tx + e * wx / wl, ty + e * wy / wl) if wl > 1e-9 else (tx, ty)
        return math.atan2(cx - s.x, cy - s.y)

    def _leg_step(self, nav: NavState, dt: float) -> bool:
        """One step of path following along the waypoint polyline; True when the waypoint
        is done — its finish line crossed (ArduPilot Plane; PX4's switch distance does the
        same), or, after coming within a turn radius, moving away again (a very short or
        reversed leg can leave it circling the target without crossing that line). The
        miss distance is the fleet runner's to measure, independently."""
        s = self.state
        tx, ty, tz = nav.target_m
        self.dyn._fly(s, self._carrot_heading(nav), self.dyn.omega_max, tz,
                      self.cruise_speed, dt)
        d_h = math.hypot(tx - s.x, ty - s.y)
        closest = nav.closest_h_m
        nav.closest_h_m = min(closest, d_h)
        receding = closest <= self.dyn.turn_radius(self.cruise_speed) and d_h > closest + 0.5
        return _past_finish_line(s, nav) or receding


def guidance_for(vehicle, state: State, ground) -> Guidance:
    """The guidance of ``vehicle`` (models.Multirotor or models.FixedWing)."""
    if getattr(vehicle, "kind", "multirotor") == "fixed-wing":
        return FixedWingGuidance(vehicle, state, ground)
    return MultirotorGuidance(vehicle, state, ground)
