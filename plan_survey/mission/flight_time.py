"""Planned time of a *written* mission, from its items alone: the whole flight.

A tour's ``time_s`` is the planner's estimate of the tour between the points above home
(take-off and landing are mission items, not tour). This module recomputes the time of
the flight an autopilot flies from the MAVLink items, independently of the planner:

* **take-off** — a multirotor climbs vertically from the ground to the NAV_TAKEOFF
  altitude, rest to rest (:func:`~.tours.multirotor.velocity.rest_to_rest_time_s` at
  v_ver, a_ver); a fixed wing climbs straight ahead at v_ver, covering airspeed × climb
  time over the ground towards the first waypoint, and if that run overshoots it turns
  back (a half turn at ρ) and flies the overshoot back;
* **every straight leg** between positional items (the legs of
  :func:`~.safety.certificate.mission_legs`, the same the path certificate checks), flown
  at the commanded speed (the vehicle's cruise speed until a DO_CHANGE_SPEED, which is
  capped at v_hor for a multirotor) with the closed form of a leg from speed v0 to v1 under
  an acceleration limit (:func:`leg_time_s`); the multirotor's speed at a waypoint is the
  corner speed of the modelled autopilot, which turns every corner inside its acceptance
  sphere (:func:`corner_pass_speed_m_s`), and zero at the last waypoint before the return.
  The vertical channel is limited separately and aims at each waypoint's altitude: a leg
  takes at least the rest-to-rest time of its |Δz| at v_ver, a_ver;
* **return and landing** — NAV_RETURN_TO_LAUNCH flies straight home at the altitude it
  has (climbing first to ``rtl_min_alt_m`` above home if lower), stops over home and
  descends to the ground rest to rest (multirotor); a fixed wing flies home at cruise speed
  and spirals down at v_ver on its loiter circle. A fixed wing's NAV_LAND (plan-survey's own
  fixed-wing missions end with one) is the straight glide from the last waypoint to the
  touchdown point, at cruise speed and at most v_ver down.

Frames: items are read back through the path certificate's leg builder (lat/lon → local
frame, altitude frame → AMSL), so a flight time and a path certificate describe the same
path. Units: seconds, metres, m/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..mavlink import enums as mav
from ..models import FixedWing, Multirotor

if TYPE_CHECKING:
    from ..terrain.model import Terrain
    from .types import Mission

#: the return climbs to at least this height above home first (the simulator's and
#: ArduPilot's RTL_ALT floor is higher by default; our missions return at survey altitude)
RTL_MIN_ALT_M = 10.0
#: modelled multirotor autopilot: a corner is cut on an arc that stays within this share of
#: the waypoint's acceptance radius, at this share of a_hor laterally
CORNER_ACCEPT_SHARE = 0.5
CORNER_LATERAL_SHARE = 0.8


@dataclass(frozen=True)
class FlightTime:
    """Phases of a planned flight (s): ``takeoff_s`` (ground to the take-off altitude),
    ``legs_s`` (every leg from there to the last waypoint), ``return_s`` (last waypoint to
    over home), ``landing_s`` (down to the ground); ``total_s`` their sum. ``climb_s`` is
    the part of the total spent climbing (take-off and legs whose vertical channel
    limits them), ``leg_times_s`` the time of each leg in order."""

    takeoff_s: float
    legs_s: float
    return_s: float
    landing_s: float
    climb_s: float = 0.0
    leg_times_s: tuple = field(default_factory=tuple)

    @property
    def total_s(self) -> float:
        return self.takeoff_s + self.legs_s + self.return_s + self.landing_s


def leg_time_s(length_m: float, v0_m_s: float, v1_m_s: float, v_max_m_s: float,
               a_m_s2: float) -> float:
    """Closed form: a straight leg of ``length_m`` entered at v0 and left at v1, speed at most
    v_max, acceleration and braking at most a (accelerate – coast – brake, s).

    The ends must be reachable (|v1² − v0²| ≤ 2·a·L); otherwise the end that cannot be met
    is relaxed (the leg is then flown at full acceleration or braking throughout). With
    v0 = v1 = 0 it is :func:`~.tours.multirotor.velocity.rest_to_rest_time_s`.
    """
    L, a = float(length_m), float(a_m_s2)
    if L <= 0.0:
        return 0.0
    vm = float(v_max_m_s)
    v0, v1 = min(float(v0_m_s), vm), min(float(v1_m_s), vm)
    if v1 * v1 > v0 * v0 + 2.0 * a * L:       # cannot speed up to v1 in time
        v1 = math.sqrt(v0 * v0 + 2.0 * a * L)
        return (v1 - v0) / a
    if v0 * v0 > v1 * v1 + 2.0 * a * L:       # cannot brake to v1 in time
        return (v0 - math.sqrt(v0 * v0 - 2.0 * a * L)) / a
    d_acc = (vm * vm - v0 * v0) / (2.0 * a)
    d_dec = (vm * vm - v1 * v1) / (2.0 * a)
    if d_acc + d_dec <= L:
        return (vm - v0) / a + (vm - v1) / a + (L - d_acc - d_dec) / vm
    vp = math.sqrt(0.5 * (2.0 * a * L + v0 * v0 + v1 * v1))   # peak of accelerate–brake
    return (vp - v0) / a + (vp - v1) / a


def corner_pass_speed_m_s(turn_rad: float, accept_m: float, leg_in_m: float,
                          leg_out_m: float, a_hor_m_s2: float, cruise_m_s: float) -> float:
    """Speed (m/s) at which the modelled multirotor autopilot passes a waypoint where its
    track turns by ``turn_rad`` (horizontal): its corner arc of radius
    R = v² / (CORNER_LATERAL_SHARE·a_hor), tangent to both legs, must pass within
    CORNER_ACCEPT_SHARE·accept of the waypoint (R·(sec(θ/2) − 1) ≤ that) and fit on half of
    the shorter leg (R·tan(θ/2) ≤ min(legs)/2). Straight on: cruise; a reversal: 0."""
    if leg_in_m <= 1e-6 or leg_out_m <= 1e-6:
        return 0.0
    half = 0.5 * abs(turn_rad)
    if half >= 0.5 * math.pi - 1e-9:
        return 0.0
    if half <= 1e-9:
        return cruise_m_s
    a_lat = CORNER_LATERAL_SHARE * a_hor_m_s2
    sag = 1.0 / math.cos(half) - 1.0
    v_sag = math.sqrt(a_hor_m_s2 * CORNER_ACCEPT_SHARE * max(accept_m, 0.0) / sag) \
        if sag > 0 else math.inf
    v_fit = math.sqrt(a_lat * 0.5 * min(leg_in_m, leg_out_m) / math.tan(half))
    return min(cruise_m_s, v_sag, v_fit)


def _turn_rad(a, b, c) -> float:
    u = np.asarray(b[:2], float) - np.asarray(a[:2], float)
    w = np.asarray(c[:2], float) - np.asarray(b[:2], float)
    nu, nw = float(np.hypot(*u)), float(np.hypot(*w))
    if nu <= 1e-9 or nw <= 1e-9:
        return math.pi
    cos_t = float(np.dot(u, w)) / (nu * nw)
    return math.acos(max(-1.0, min(1.0, cos_t)))


def mission_flight_time(mission: "Mission", terrain: "Terrain", vehicle,
                        *, default_acceptance_m: float = 2.0) -> FlightTime:
    """The planned whole-flight time of ``mission`` (see the module docstring)."""
    from .safety.certificate import mission_legs

    legs = mission_legs(mission, terrain, vehicle)
    items = {it.seq: it for it in mission.items}
    # commanded speed on the leg into each item: DO_CHANGE_SPEED items before it
    speed_into: dict[int, float] = {}
    if isinstance(vehicle, Multirotor):
        cruise = float(vehicle.v_hor_m_s)
    else:
        cruise = float(vehicle.cruise_speed_m_s)
    cur = cruise
    for it in mission.items:
        if it.command == mav.MAV_CMD_DO_CHANGE_SPEED and math.isfinite(it.param2) \
                and it.param2 > 0:
            cur = min(float(it.param2), cruise) if isinstance(vehicle, Multirotor) \
                else float(it.param2)
        speed_into[it.seq] = cur
    if isinstance(vehicle, FixedWing):
        return _fixed_wing_time(legs, items, speed_into, vehicle, terrain)
    return _multirotor_time(legs, items, speed_into, vehicle, default_acceptance_m)


def _multirotor_time(legs, items, speed_into, vehicle: Multirotor,
                     default_acceptance_m: float) -> FlightTime:
    from .tours.multirotor.velocity import rest_to_rest_time_s

    v_hor, a_hor = float(vehicle.v_hor_m_s), float(vehicle.a_hor_m_s2)
    v_ver, a_ver = float(vehicle.v_ver_m_s), float(vehicle.a_ver_m_s2)
    takeoff = [lg for lg in legs if lg.kind == "takeoff"]
    flown = [lg for lg in legs if lg.kind == "leg"]
    ret = [lg for lg in legs if lg.kind == "return"]
    land = [lg for lg in legs if lg.kind == "landing"]
    climb_s = 0.0
    t_takeoff = 0.0
    for lg in takeoff:
        dz = float(lg.b_m[2] - lg.a_m[2])
        t = rest_to_rest_time_s(abs(dz), v_ver, a_ver)
        t_takeoff += t
        climb_s += t if dz > 0 else 0.0
    n = len(flown)
    # waypoint pass speeds: the corner rule, then the acceleration limit both ways
    cap = np.zeros(n + 1)          # cap[k]: speed at the start of leg k (cap[0]: at rest)
    lens = [lg.length_2d_m for lg in flown]
    for k in range(n):
        it = items.get(flown[k].item_seq)
        v_c = speed_into.get(flown[k].item_seq, v_hor)
        if k + 1 < n:
            acc = it.param2 if it is not None and it.param2 > 0 else default_acceptance_m
            hold = it.param1 if it is not None else 0.0
            v_next = speed_into.get(flown[k + 1].item_seq, v_hor)
            turn = _turn_rad(flown[k].a_m, flown[k].b_m, flown[k + 1].b_m)
            cap[k + 1] = 0.0 if hold > 0 else min(v_next, corner_pass_speed_m_s(
                turn, acc, lens[k], lens[k + 1], a_hor, v_c))
        else:
            cap[k + 1] = 0.0                      # the return starts from a stop
    v = cap.copy()
    for k in range(n):                            # forward: accelerate at most a_hor
        v[k + 1] = min(v[k + 1], math.sqrt(v[k] ** 2 + 2.0 * a_hor * lens[k]))
    for k in range(n - 1, -1, -1):                # backward: brake at most a_hor
        v[k] = min(v[k], math.sqrt(v[k + 1] ** 2 + 2.0 * a_hor * lens[k]))
    times = []
    for k, lg in enumerate(flown):
        v_c = speed_into.get(lg.item_seq, v_hor)
        t_h = leg_time_s(lens[k], v[k], v[k + 1], v_c, a_hor)
        dz = abs(float(lg.b_m[2] - lg.a_m[2]))
        # the vertical channel aims at each waypoint's altitude: rest to rest per leg
        t_v = rest_to_rest_time_s(dz, v_ver, a_ver)
        if t_v > t_h and lg.b_m[2] > lg.a_m[2]:
            climb_s += t_v
        times.append(max(t_h, t_v))
        hold = getattr(items.get(lg.item_seq), "param1", 0.0) if lg.item_seq in items else 0.0
        if hold and hold > 0:
            times[-1] += float(hold)
    t_return = 0.0
    for lg in ret:
        dz = float(lg.b_m[2] - lg.a_m[2])
        t_return += max(rest_to_rest_time_s(lg.length_2d_m, v_hor, a_hor),
                        rest_to_rest_time_s(abs(dz), v_ver, a_ver))
    if ret:
        home_ground = float(land[0].b_m[2]) if land else float(ret[0].a_m[2])
        rise = home_ground + RTL_MIN_ALT_M - float(ret[0].a_m[2])
        if rise > 0:                              # RTL climbs first to its floor
            t_return += rest_to_rest_time_s(rise, v_ver, a_ver)
            climb_s += rest_to_rest_time_s(rise, v_ver, a_ver)
    t_land = 0.0
    for lg in land:
        drop = abs(float(lg.a_m[2] - lg.b_m[2]))
        if ret:
            drop = max(drop, RTL_MIN_ALT_M) if float(ret[0].a_m[2]) - float(lg.b_m[2]) \
                < RTL_MIN_ALT_M else drop
        t_land += rest_to_rest_time_s(drop, v_ver, a_ver)
    return FlightTime(takeoff_s=t_takeoff, legs_s=float(sum(times)), return_s=t_return,
                      landing_s=t_land, climb_s=climb_s, leg_times_s=tuple(times))


def _fixed_wing_time(legs, items, speed_into, vehicle: FixedWing, terrain) -> FlightTime:
    v = float(vehicle.cruise_speed_m_s)
    v_ver = float(vehicle.v_ver_m_s)
    rho = float(vehicle.min_turn_radius_m)
    takeoff = [lg for lg in legs if lg.kind == "takeoff"]
    flown = [lg for lg in legs if lg.kind == "leg"]
    ret = [lg for lg in legs if lg.kind == "return"]
    glide = [lg for lg in legs if lg.kind in ("approach", "landing")]
    climb_s = 0.0
    t_takeoff = 0.0
    for lg in takeoff:
        dz = float(lg.b_m[2] - lg.a_m[2])
        t_climb = max(dz, 0.0) / v_ver
        t_takeoff += t_climb
        climb_s += t_climb
        # the climb-out runs v·t straight ahead (towards the first waypoint, as the path
        # certificate assumes); beyond that waypoint the aircraft turns back (a half turn
        # at ρ) and flies the overshoot back
        run_m = v * t_climb
        to_first_m = float(np.hypot(*(flown[0].b_m[:2] - lg.a_m[:2]))) if flown else 0.0
        if run_m > to_first_m:
            t_takeoff += (run_m - to_first_m + math.pi * rho) / v
    times = []
    for k, lg in enumerate(flown):
        vk = speed_into.get(lg.item_seq, v)
        dz = abs(float(lg.b_m[2] - lg.a_m[2]))
        t = max(lg.length_2d_m / vk, dz / v_ver)
        if dz / v_ver > lg.length_2d_m / vk and lg.b_m[2] > lg.a_m[2]:
            climb_s += t
        times.append(t)
    t_return, t_land = 0.0, 0.0
    if ret:
        t_return = ret[0].length_2d_m / v
        # the descent over home on the loiter circle, at v_ver, to the ground
        hx, hy = ret[0].b_m[:2]
        ground = float(terrain.ground_amsl(hx, hy))
        t_land = max(float(ret[0].b_m[2]) - ground, 0.0) / v_ver
    for lg in glide:   # NAV_LAND: the straight glide to the touchdown point
        t_land += max(lg.length_2d_m / v, abs(float(lg.b_m[2] - lg.a_m[2])) / v_ver)
    return FlightTime(takeoff_s=t_takeoff, legs_s=float(sum(times)), return_s=t_return,
                      landing_s=t_land, climb_s=climb_s, leg_times_s=tuple(times))


def mission_flight_time_s(mission: "Mission", terrain: "Terrain", vehicle) -> float:
    """:func:`mission_flight_time`'s total (s)."""
    return mission_flight_time(mission, terrain, vehicle).total_s


# ------------------------------------------------------------------------ energy

def energy_s(flight: FlightTime, vehicle) -> float:
    """Battery use of a flight in seconds of level flight (docs/endurance.md): the time-based
    model charges every second alike, climbing at ``climb_power_ratio`` times that."""
    ratio = float(getattr(vehicle, "climb_power_ratio", 1.0))
    return flight.total_s + (ratio - 1.0) * flight.climb_s


def energy_fraction(flight: FlightTime, vehicle) -> "float | None":
    """Share of a full battery a flight uses (None when the endurance is unlimited)."""
    e = getattr(vehicle, "endurance_s", None)
    return None if e is None else energy_s(flight, vehicle) / float(e)


def climb_out_s(vehicle, climb_m: float, to_first_m: float) -> float:
    """Take-off to the top of the climb and on to a first waypoint ``to_first_m`` away
    horizontally (the same rules as :func:`mission_flight_time`), s."""
    from .tours.multirotor.velocity import rest_to_rest_time_s

    climb_m = max(float(climb_m), 0.0)
    if isinstance(vehicle, Multirotor):
        return (rest_to_rest_time_s(climb_m, vehicle.v_ver_m_s, vehicle.a_ver_m_s2)
                + rest_to_rest_time_s(to_first_m, vehicle.v_hor_m_s, vehicle.a_hor_m_s2))
    v = float(vehicle.cruise_speed_m_s)
    t = climb_m / vehicle.v_ver_m_s
    run = v * t
    if run > to_first_m:
        return t + (run - to_first_m + math.pi * vehicle.min_turn_radius_m) / v
    return t + (to_first_m - run) / v


def home_and_land_s(vehicle, back_m: float, drop_m: float, speed_m_s=None) -> float:
    """From a stop at the last waypoint: straight home ``back_m`` and down ``drop_m``, s."""
    from .tours.multirotor.velocity import rest_to_rest_time_s

    if isinstance(vehicle, Multirotor):
        v = vehicle.v_hor_m_s if speed_m_s is None else min(speed_m_s, vehicle.v_hor_m_s)
        return (rest_to_rest_time_s(back_m, v, vehicle.a_hor_m_s2)
                + rest_to_rest_time_s(max(drop_m, RTL_MIN_ALT_M), vehicle.v_ver_m_s,
                                      vehicle.a_ver_m_s2))
    return back_m / vehicle.cruise_speed_m_s + max(drop_m, 0.0) / vehicle.v_ver_m_s
