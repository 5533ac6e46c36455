"""Point-mass dynamics of the simulated vehicles (pure functions of the state; no I/O).

Frame: local metric, x east, y north, z up, metres (z is AMSL). Time step ``dt_s`` in
simulated seconds. Plain floats rather than numpy: one vehicle's step is a few dozen
scalar operations, where numpy's per-call overhead would dominate.

Multirotor (models.Multirotor): horizontal and vertical channels are independent, each
with a speed limit and an acceleration limit. The horizontal speed command is shaped so
that the vehicle can brake to ``pass_speed`` at the target (v ≤ √(v_pass² + 2·a·d)), i.e.
it slows for corners and stops at the last point, as a real position controller does.
Given the leg's start (``from_xy``), it tracks the leg line as a mission controller does
(pure pursuit of a carrot one second ahead on the line), so it arrives aligned with the
leg instead of chasing the waypoint from wherever the last corner left it;
:func:`corner_speed_m_s` is the speed at which a corner can be turned within the
waypoint's acceptance radius.

Fixed-wing (models.FixedWing): constant speed, yaw rate at most ω_max = v/ρ (ρ the minimum
turn radius), climb rate at most v_ver. Pure-pursuit steering, with one rule that guarantees
every target is eventually reached: if the target lies inside the turning circle on the side
we would turn to, fly straight until it leaves that circle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

GRAVITY_M_S2 = 9.80665


@dataclass
class State:
    """Point-mass state: position (m, local frame, z AMSL), velocity (m/s), heading."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    #: heading, radians clockwise from north (the MAVLink/aviation convention)
    heading: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw_rate: float = 0.0
    #: fixed wing: the target for which we fly straight to gain room (see FixedWingDynamics)
    extend_for: Optional[tuple] = None

    @property
    def ground_speed(self) -> float:
        return math.hypot(self.vx, self.vy)


def corner_speed_m_s(turn_rad: float, accept_m: float, a_m_s2: float) -> float:
    """Highest speed at which a point mass with lateral acceleration ≤ a turns a corner of
    ``turn_rad`` between two legs without leaving a sphere of ``accept_m`` around the corner.

    The turning arc of radius R = v²/a tangent to both legs passes R·(sec(θ/2) − 1) from
    the corner, so v = √(a·r / (sec(θ/2) − 1)); infinite for a straight continuation and
    0 for a reversal.
    """
    half = 0.5 * abs(turn_rad)
    if half >= 0.5 * math.pi - 1e-9:
        return 0.0
    # sec(h) − 1 = 2·sin²(h/2)/cos(h), without the cancellation of 1/cos(h) − 1 near 0
    sag = 2.0 * math.sin(0.5 * half) ** 2 / math.cos(half)
    if sag <= 0.0:
        return math.inf
    return math.sqrt(a_m_s2 * max(accept_m, 0.0) / sag)


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class MultirotorDynamics:
    """Speed/acceleration-limited point mass (see module docstring)."""

    def __init__(self, v_hor_m_s: float, a_hor_m_s2: float, v_ver_m_s: float,
                 a_ver_m_s2: float):
        self.v_hor = v_hor_m_s
        self.a_hor = a_hor_m_s2
        self.v_ver = v_ver_m_s
        self.a_ver = a_ver_m_s2

    def max_speed(self) -> float:
        return self.v_hor

    #: look-ahead of the line-tracking carrot, seconds of flight (at least 1 m)
    LOOKAHEAD_S = 1.0

    def step(self, s: State, tx: float, ty: float, tz: float, speed_m_s: float,
             pass_speed_m_s: float, dt_s: float,
             from_xy: Optional[tuple[float, float]] = None,
             pass_before_m: float = 0.0) -> None:
        """Advance ``s`` by ``dt_s`` towards target (tx, ty, tz); with ``from_xy`` (the leg's
        start) along the line from there to the target. The pass speed is reached
        ``pass_before_m`` before the target (where a corner arc begins)."""
        # horizontal channel
        dx, dy = tx - s.x, ty - s.y
        d = math.hypot(dx, dy)
        v_cmd = min(speed_m_s, self.v_hor)
        if d > 1e-6:
            v_pass = min(pass_speed_m_s, v_cmd)
            brake_d = max(d - pass_before_m, 0.0)
            v_des = min(v_cmd, math.sqrt(v_pass * v_pass + 2.0 * self.a_hor * brake_d),
                        d / dt_s)
            ux, uy = dx / d, dy / d
            ahead = max(1.0, self.LOOKAHEAD_S * s.ground_speed)
            if from_xy is not None and d > ahead:
                lx, ly = tx - from_xy[0], ty - from_xy[1]
                leg = math.hypot(lx, ly)
                if leg > 1e-6:
                    lx, ly = lx / leg, ly / leg
                    along = (s.x - from_xy[0]) * lx + (s.y - from_xy[1]) * ly
                    c = min(max(along, 0.0) + ahead, leg)
                    cx, cy = from_xy[0] + c * lx - s.x, from_xy[1] + c * ly - s.y
                    cd = math.hypot(cx, cy)
                    if cd > 1e-6:
                        ux, uy = cx / cd, cy / cd
            self._apply(s, ux * v_des, uy * v_des, tz, dt_s)
        else:
            self._apply(s, 0.0, 0.0, tz, dt_s)

    def arc_step(self, s: State, cx: float, cy: float, radius_m: float, ccw: bool,
                 speed_m_s: float, tz: float, dt_s: float) -> None:
        """Advance ``s`` along the circle of ``radius_m`` about (cx, cy), counter-clockwise
        if ``ccw``, at ``speed_m_s`` (a corner arc; the radius must be ≥ v²/a_hor)."""
        rx, ry = s.x - cx, s.y - cy
        rr = math.hypot(rx, ry)
        if rr < 1e-6:
            self._apply(s, s.vx, s.vy, tz, dt_s)
            return
        ux, uy = rx / rr, ry / rr
        tx_, ty_ = (-uy, ux) if ccw else (uy, -ux)
        v = min(speed_m_s, self.v_hor)
        corr = (radius_m - rr) * 1.0        # 1/s: back onto the circle
        self._apply(s, v * tx_ + corr * ux, v * ty_ + corr * uy, tz, dt_s)

    def _apply(self, s: State, vdx: float, vdy: float, tz: float, dt_s: float) -> None:
        """Accelerate towards the desired horizontal velocity (vdx, vdy) and the altitude tz
        within the limits, then integrate one step."""
        dvx, dvy = vdx - s.vx, vdy - s.vy
        dv = math.hypot(dvx, dvy)
        lim = self.a_hor * dt_s
        if dv > lim:
            dvx, dvy = dvx * lim / dv, dvy * lim / dv
        ax, ay = dvx / dt_s, dvy / dt_s
        s.vx += dvx
        s.vy += dvy
        # vertical channel
        dz = tz - s.z
        vz_des = math.copysign(min(self.v_ver, math.sqrt(2.0 * self.a_ver * abs(dz)),
                                   abs(dz) / dt_s), dz)
        dvz = max(-self.a_ver * dt_s, min(self.a_ver * dt_s, vz_des - s.vz))
        s.vz += dvz
        s.x += s.vx * dt_s
        s.y += s.vy * dt_s
        s.z += s.vz * dt_s
        # attitude from the commanded acceleration (small-angle multirotor tilt)
        gs = s.ground_speed
        if gs > 0.3:
            new_heading = math.atan2(s.vx, s.vy)
            s.yaw_rate = _wrap_pi(new_heading - s.heading) / dt_s
            s.heading = new_heading
        else:
            s.yaw_rate = 0.0
        ch, sh = math.cos(s.heading), math.sin(s.heading)
        a_fwd = ax * sh + ay * ch
        a_right = ax * ch - ay * sh
        s.pitch = -math.atan2(a_fwd, GRAVITY_M_S2)
        s.roll = math.atan2(a_right, GRAVITY_M_S2)


class FixedWingDynamics:
    """Constant-speed, turn-rate-limited point mass (see module docstring)."""

    def __init__(self, speed_m_s: float, min_turn_radius_m: float, v_ver_m_s: float):
        self.v_nominal = speed_m_s
        self.omega_max = speed_m_s / min_turn_radius_m
        self.v_ver = v_ver_m_s
        #: heading-error gain (1/s) of the pure-pursuit law below saturation
        self.k_heading = 2.0

    def max_speed(self) -> float:
        return self.v_nominal

    def turn_radius(self, speed_m_s: float) -> float:
        return speed_m_s / self.omega_max

    def _fly(self, s: State, desired_heading: float, omega_cap: float, tz: float,
             speed_m_s: float, dt_s: float, omega_ff: float = 0.0) -> None:
        err = _wrap_pi(desired_heading - s.heading)
        omega = max(-omega_cap, min(omega_cap, omega_ff + self.k_heading * err))
        s.heading = (s.heading + omega * dt_s) % (2.0 * math.pi)
        s.yaw_rate = omega
        s.vx = speed_m_s * math.sin(s.heading)
        s.vy = speed_m_s * math.cos(s.heading)
        dz = tz - s.z
        s.vz = max(-self.v_ver, min(self.v_ver, 1.0 * dz))  # first-order altitude hold
        if abs(s.vz * dt_s) > abs(dz):
            s.vz = dz / dt_s
        s.x += s.vx * dt_s
        s.y += s.vy * dt_s
        s.z += s.vz * dt_s
        s.roll = math.atan2(speed_m_s * omega, GRAVITY_M_S2)  # coordinated turn
        s.pitch = math.atan2(s.vz, max(speed_m_s, 1e-3))

    def step(self, s: State, tx: float, ty: float, tz: float, speed_m_s: float,
             pass_speed_m_s: float, dt_s: float) -> None:
        """Steer towards (tx, ty), climbing/descending to tz, at constant speed."""
        v = speed_m_s
        r = self.turn_radius(v)
        dx, dy = tx - s.x, ty - s.y
        bearing = math.atan2(dx, dy)
        err = _wrap_pi(bearing - s.heading)
        omega_cap = self.omega_max
        # centre of the turning circle on the side of the turn (heading clockwise from north:
        # the right normal is (cos h, -sin h))
        side = 1.0 if err > 0 else -1.0   # +1: turn right (clockwise)
        cx = s.x + side * r * math.cos(s.heading)
        cy = s.y - side * r * math.sin(s.heading)
        d = math.hypot(dx, dy)
        if s.extend_for == (tx, ty):
            # extending: straight on until the target is 2.2 ρ away; from there it lies
            # outside both turning circles and a max-rate turn then a straight line reach it
            if d >= 2.2 * r:
                s.extend_for = None
            else:
                omega_cap = 0.0
        elif math.hypot(tx - cx, ty - cy) < r * 0.999 and abs(err) > 1e-3:
            s.extend_for = (tx, ty)   # unreachable by turning now
            omega_cap = 0.0
        self._fly(s, bearing, omega_cap, tz, v, dt_s)

    def orbit(self, s: State, cx: float, cy: float, radius_m: float, tz: float,
              speed_m_s: float, dt_s: float) -> None:
        """Circle (cx, cy) clockwise at ``radius_m`` (≥ the turn radius), going to tz."""
        rx, ry = s.x - cx, s.y - cy
        rr = math.hypot(rx, ry)
        if rr < 1e-6:
            rx, ry, rr = 1.0, 0.0, 1.0
        ux, uy = rx / rr, ry / rr
        tx_, ty_ = uy, -ux  # clockwise tangent (east-north frame)
        corr = 1.5 * (radius_m - rr) / max(radius_m, 1e-6)
        hx, hy = tx_ + corr * ux, ty_ + corr * uy
        # feed-forward of the circle's own turn rate v/R removes the steady radius error
        self._fly(s, math.atan2(hx, hy), self.omega_max, tz, speed_m_s, dt_s,
                  omega_ff=speed_m_s / max(radius_m, 1e-6))
