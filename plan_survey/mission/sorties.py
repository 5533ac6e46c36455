"""Sorties: tours longer than a battery lasts, split into flights from home and back, and
the flights shared between the aircraft (docs/endurance.md).

* **Split** (:func:`split_tour`): the tour's waypoint order is kept and cut into runs; run
  [i..j] is flown as take-off, straight transit to waypoint i, the tour's legs i..j, and
  the return from j with the landing. Its time is the whole-flight time of
  :mod:`.flight_time` — the legs inside a run at their times within the whole tour's
  written mission, the transits and the climb by the same closed forms. A dynamic
  programme over the cut points finds, for this order, the fewest sorties and among
  those the least total flight time (exact for the order and the estimate; cuts fall
  where the transits cost least). Every sortie is then written, path-repaired and timed
  again from its own mission items; one over the usable endurance tightens the budget of
  the programme by its excess and the split is redone.
* **Improve**: a sortie's vantage points are re-planned as a tour of their own with the
  same planner; kept when it is quicker (and fits).
* **Petals** (:func:`petal_routes`, :func:`_petal_sorties`): the order chosen with the
  cuts — generalised Clarke–Wright savings from the launch points on an estimate of each
  route's whole flight, each route re-ordered as its own closed tour (a fixed wing's
  re-planned), timed from its items; overshooting routes give up points to routes that
  still fit. Of the two splits the one with fewer sorties, then less total time, is kept.
* **Sweep** (:func:`sweep_routes`, multirotor): the petals' other shape — the points around
  each launch point cut into wedges of consecutive bearings, each as large as its closed
  tour fits, the order polished with the corners counted (:func:`_polish_route`); the
  petal split keeps whichever of the savings shapes and the sweep the estimate says needs
  fewest routes, then least time.
* **Launch points** (``Terrain.launches_xy_m``): every run and route flies from the launch
  point that costs it least (``Tour.launch_xy_m``, ``Sortie.home``);
  :func:`assign_with_launches` keeps each aircraft at one launch point when there are
  enough aircraft.
* **Assign** (:func:`assign_sorties`): sorties to ``uavs`` aircraft, each flying its
  sorties back to back with a battery swap between two, minimising the makespan: longest
  processing time first, then moves and swaps of single sorties while they lower it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Optional, Sequence

import numpy as np

from ..errors import EnduranceExceeded
from ..models import FixedWing, Limits, Vehicle
from .flight_time import (climb_out_s, energy_fraction, energy_s, home_and_land_s,
                          mission_flight_time)
from .types import FleetPlan, Sortie, Tour, home_pose_m


#: share of the usable endurance kept for the error of the whole-flight time model (the
#: simulator flew the examples 1-4 % longer than planned)
TIME_MODEL_MARGIN = 0.05


@dataclass(frozen=True)
class SplitResult:
    runs: list            # [(i, j)] waypoint index ranges, inclusive
    estimate_s: list      # estimated whole-flight (energy) time of each run
    homes: list = None    # launch point of each run (index into the launch points)


def _amsl(terrain, wps) -> np.ndarray:
    xy = np.array([[w.x_m, w.y_m] for w in wps], float)
    g = np.asarray(terrain.ground_amsl(xy[:, 0], xy[:, 1]), float).reshape(-1)
    return np.column_stack([xy, g + np.array([w.alt_m for w in wps], float)])


def _effective_speeds(wps, vehicle) -> list:
    """The commanded speed on the leg into each waypoint (None: the cruise speed)."""
    out, cur = [], None
    for w in wps:
        if w.speed_m_s is not None:
            cur = w.speed_m_s
        out.append(cur)
    return out


def run_costs(tour: Tour, terrain, vehicle: Vehicle, limits: Limits, *,
              alt_frame: str = "relative", launches_xy_m=None):
    """(t_out[i], interior prefix C[k], t_back[j]) of the tour's waypoints (s): a run i..j
    is estimated at t_out[i] + C[j] − C[i] + t_back[j]. With ``launches_xy_m`` (several
    launch points) t_out and t_back are (launch points, waypoints) arrays: the run from
    launch point h costs t_out[h, i] + C[j] − C[i] + t_back[h, j]."""
    from .items import build_mission

    wps = list(tour.waypoints)
    full = build_mission(tour, terrain, vehicle, limits, alt_frame=alt_frame)
    ft = mission_flight_time(full, terrain, vehicle)
    legs = np.asarray(ft.leg_times_s, float)
    if len(legs) != len(wps):   # one leg per NAV_WAYPOINT, by construction of the items
        raise AssertionError(f"{len(legs)} legs for {len(wps)} waypoints")
    C = np.concatenate([[0.0], np.cumsum(legs[1:])])
    p = _amsl(terrain, wps)
    speeds = _effective_speeds(wps, vehicle)
    top_agl = float(wps[0].alt_m if wps else limits.min_alt_m)  # the take-off altitude
    homes = [terrain.home_xy_m] if launches_xy_m is None else list(launches_xy_m)
    outs, backs = [], []
    for hxy in homes:
        o, b = point_transits(p, speeds, hxy, top_agl, terrain, vehicle)
        outs.append(o)
        backs.append(b)
    if launches_xy_m is None:
        return outs[0], C, backs[0]
    return np.array(outs), C, np.array(backs)


def point_transits(p_amsl: np.ndarray, speeds, home_xy, top_agl_m: float, terrain,
                   vehicle: Vehicle):
    """(t_out, t_back) of points (x, y, z AMSL) from and to the launch point ``home_xy``:
    take-off to ``top_agl_m`` and straight out; straight back and the landing (s)."""
    hx, hy = float(home_xy[0]), float(home_xy[1])
    g0 = float(terrain.ground_amsl(hx, hy))
    top = g0 + top_agl_m
    h = np.hypot(p_amsl[:, 0] - hx, p_amsl[:, 1] - hy)
    t_out = np.array([climb_out_s(vehicle, top - g0, h[i])
                      + _vertical_transit_s(vehicle, abs(p_amsl[i, 2] - top), h[i])
                      for i in range(len(p_amsl))])
    t_back = np.array([home_and_land_s(vehicle, h[j], p_amsl[j, 2] - g0, speeds[j])
                       for j in range(len(p_amsl))])
    ratio = float(getattr(vehicle, "climb_power_ratio", 1.0))
    if ratio != 1.0:   # climbs cost more: charge the take-off climb at the ratio
        t_out = t_out + (ratio - 1.0) * top_agl_m / vehicle.v_ver_m_s
    return t_out, t_back


def _vertical_transit_s(vehicle, dz_m: float, h_m: float) -> float:
    """Extra time when the transit's climb (or descent) outlasts its horizontal part."""
    from .tours.multirotor.velocity import rest_to_rest_time_s

    if isinstance(vehicle, FixedWing):
        return max(0.0, dz_m / vehicle.v_ver_m_s - h_m / vehicle.cruise_speed_m_s)
    t_v = rest_to_rest_time_s(dz_m, vehicle.v_ver_m_s, vehicle.a_ver_m_s2)
    t_h = rest_to_rest_time_s(h_m, vehicle.v_hor_m_s, vehicle.a_hor_m_s2)
    return max(0.0, t_v - t_h)


def split_runs(t_out: np.ndarray, C: np.ndarray, t_back: np.ndarray, budget_s: float,
               cuttable: Optional[np.ndarray] = None) -> SplitResult:
    """Fewest runs of consecutive waypoints, then least total time, each run's estimate
    ≤ ``budget_s`` (dynamic programme over the cut points; O(n·w), w the longest run, the
    runs from one start vectorised). ``cuttable[k]``: a run may start at waypoint k
    (default: everywhere). Raises ValueError(k) with the first waypoint k that no run can
    hold. With (launch points, waypoints) arrays each run flies from the launch point
    that costs it least (``SplitResult.homes``)."""
    t_out = np.asarray(t_out, float)
    t_back = np.asarray(t_back, float)
    if t_out.ndim == 1:
        t_out, t_back = t_out[None, :], t_back[None, :]
    C = np.asarray(C, float)
    n = t_out.shape[1]
    out_min = t_out.min(axis=0)
    # (runs, time) lexicographic as one number: runs·BIG + time (times are far below BIG)
    big = 4.0 * (float(np.sum(t_out) + np.sum(t_back) + C[-1]) + 1.0) if n else 1.0
    best = np.full(n + 1, np.inf)
    back = np.full(n + 1, -1, int)
    best[0] = 0.0
    ok = np.ones(n, bool) if cuttable is None else np.asarray(cuttable, bool)
    # a run may end at j only if the next run can start at j + 1 (or j is the last)
    can_end = np.append(ok[1:], True)
    for i in range(n):           # runs starting at waypoint i
        if not np.isfinite(best[i]) or not ok[i]:
            continue
        # legs only add time: the run from i cannot reach past where out + inner > budget
        stop = int(np.searchsorted(C, budget_s - out_min[i] + C[i], side="right"))
        if stop <= i:
            continue
        j = np.arange(i, stop)
        est = C[i:stop] - C[i] + np.min(t_out[:, i:i + 1] + t_back[:, i:stop], axis=0)
        good = (est <= budget_s) & can_end[i:stop]
        if not good.any():
            continue
        j, est = j[good], est[good]
        key = best[i] + big + est
        better = key < best[j + 1]
        best[j[better] + 1] = key[better]
        back[j[better] + 1] = i
    if not np.isfinite(best[n]):
        reach = int(max(k for k in range(n + 1) if np.isfinite(best[k])))
        raise ValueError(reach)
    runs, est, homes = [], [], []
    j = n
    while j > 0:
        i = int(back[j])
        runs.append((i, j - 1))
        ends = t_out[:, i] + t_back[:, j - 1]
        homes.append(int(np.argmin(ends)))
        est.append(float(ends.min() + C[j - 1] - C[i]))
        j = i
    return SplitResult(runs=runs[::-1], estimate_s=est[::-1], homes=homes[::-1])


def sortie_tour(tour: Tour, i: int, j: int, home_m: np.ndarray, vehicle: Vehicle,
                launch_xy_m=None) -> Tour:
    """Waypoints i..j of ``tour`` as a tour of their own from home (or the launch point
    ``launch_xy_m``, above which ``home_m`` is) and back: the transit out at cruise speed,
    the tour's commanded speed restored on the leg after waypoint i."""
    wps = list(tour.waypoints)
    speeds = _effective_speeds(wps, vehicle)
    part = list(wps[i:j + 1])
    part[0] = replace(part[0], speed_m_s=float(vehicle.cruise_speed_m_s))
    if len(part) > 1 and part[1].speed_m_s is None:
        part[1] = replace(part[1], speed_m_s=speeds[i + 1] if speeds[i + 1] is not None
                          else float(vehicle.cruise_speed_m_s))
    home = np.asarray(home_m, float)
    pts = np.array([[w.x_m, w.y_m, w.alt_m] for w in part], float)
    path = np.vstack([home, pts, home])
    order = [w.vantage_index for w in part if w.vantage_index is not None]
    seen, uniq = set(), []
    for v in order:
        if v not in seen:
            seen.add(v)
            uniq.append(int(v))
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    notes = {"sortie_of_waypoints": [int(i), int(j)]}
    return Tour(path_m=path, waypoints=part, order=uniq, length_m=length,
                time_s=float("nan"), planner=tour.planner, status=tour.status, notes=notes,
                launch_xy_m=None if launch_xy_m is None else tuple(map(float, launch_xy_m)))


def _owner_waypoints(tour: Tour) -> dict:
    """vantage index -> the first waypoint index serving it."""
    out = {}
    for k, w in enumerate(tour.waypoints):
        if w.vantage_index is not None and w.vantage_index not in out:
            out[int(w.vantage_index)] = k
    return out


def _cuttable(tour: Tour) -> np.ndarray:
    """A sortie may start at any waypoint except one serving a vantage point that an
    earlier waypoint serves too (so that each vantage point belongs to one sortie)."""
    first = _owner_waypoints(tour)
    ok = np.ones(len(tour.waypoints), bool)
    for k, w in enumerate(tour.waypoints):
        if w.vantage_index is not None and first[int(w.vantage_index)] != k:
            ok[k] = False
    return ok


def assign_sorties(durations_s: Sequence[float], uavs: int, swap_s: float
                   ) -> list[list[int]]:
    """Sortie indices per aircraft minimising the makespan Σ durations + swaps between
    consecutive sorties: LPT, then single moves / pairwise swaps while the makespan drops."""
    m = max(1, int(uavs))
    d = [float(x) for x in durations_s]
    loads = [[] for _ in range(m)]

    def span(lst):
        return sum(d[k] for k in lst) + swap_s * max(len(lst) - 1, 0)
    for k in sorted(range(len(d)), key=lambda k: (-d[k], k)):
        best = min(range(m), key=lambda u: (span(loads[u] + [k]), u))
        loads[best].append(k)
    improved = True
    guard = 0
    while improved and guard < 10_000:
        improved = False
        guard += 1
        spans = [span(lst) for lst in loads]
        top = max(range(m), key=lambda u: spans[u])
        cur = spans[top]
        for k in list(loads[top]):
            for u in range(m):
                if u == top:
                    continue
                a = [x for x in loads[top] if x != k]
                if max(span(a), span(loads[u] + [k])) < cur - 1e-9:
                    loads[top], loads[u] = a, loads[u] + [k]
                    improved = True
                    break
                for k2 in loads[u]:
                    a2 = a + [k2]
                    b2 = [x for x in loads[u] if x != k2] + [k]
                    if max(span(a2), span(b2)) < cur - 1e-9:
                        loads[top], loads[u] = a2, b2
                        improved = True
                        break
                if improved:
                    break
            if improved:
                break
    return [sorted(lst) for lst in loads]


def continuous_loop_aircraft(loop_s: float, transit_s: float, usable_s: float,
                             swap_s: float, slots: int) -> Optional[int]:
    """Aircraft that keep ``slots`` positions on a shared loop flown without a gap: each
    aircraft is on station for usable − transits per battery and away for transits + swap,
    so a slot needs ⌈(usable + swap) / (usable − transits)⌉ aircraft. None when one battery
    cannot even reach the loop and come back."""
    on_station = usable_s - transit_s
    if not math.isfinite(usable_s):
        return slots
    if on_station <= 0:
        return None
    return slots * int(math.ceil((usable_s + swap_s) / on_station - 1e-9))


def fleet_fits(fleet_plan: FleetPlan, terrain, vehicle: Vehicle, limits: Limits, *,
               alt_frame: str = "relative") -> bool:
    """Whether every tour's whole flight fits the sortie budget (usable endurance less the
    model margin)."""
    from .items import build_mission

    budget = vehicle.usable_endurance_s * (1.0 - TIME_MODEL_MARGIN)
    for t in fleet_plan.tours:
        m = build_mission(t, terrain, vehicle, limits, alt_frame=alt_frame)
        if energy_s(mission_flight_time(m, terrain, vehicle), vehicle) > budget:
            return False
    return True


def launch_index(tour: Tour, launches) -> int:
    """0-based index of the launch point a tour flies from (0: home)."""
    if tour.launch_xy_m is None:
        return 0
    d = [math.hypot(tour.launch_xy_m[0] - x, tour.launch_xy_m[1] - y) for x, y in launches]
    return int(np.argmin(d))


def assign_with_launches(durations_s: Sequence[float], homes: Sequence[int], uavs: int,
                         swap_s: float) -> tuple[list[list[int]], list[Optional[int]]]:
    """Sortie indices per aircraft and each aircraft's launch point (None: it flies from
    several). With at least as many aircraft as launch points in use, each aircraft stays
    at one launch point: one per launch point, then each further aircraft to the launch
    point whose schedule (:func:`assign_sorties`) ends last. With fewer, the sorties are
    shared as from one launch point (moving an aircraft between launch points is not
    timed)."""
    used = sorted(set(int(h) for h in homes))
    m = max(1, int(uavs))
    if len(used) <= 1 or m < len(used):
        groups = assign_sorties(durations_s, m, swap_s)
        at = []
        for g in groups:
            hs = {int(homes[k]) for k in g}
            at.append(hs.pop() if len(hs) == 1 else (used[0] if not hs and len(used) == 1
                                                       else None))
        return groups, at
    members = {h: [k for k in range(len(homes)) if int(homes[k]) == h] for h in used}
    alloc = {h: 1 for h in used}

    def plan(h):
        ks = members[h]
        gs = assign_sorties([durations_s[k] for k in ks], alloc[h], swap_s)
        gs = [[ks[x] for x in g] for g in gs]
        span = max(sum(durations_s[k] for k in g) + swap_s * max(len(g) - 1, 0) for g in gs)
        return gs, span
    for _ in range(m - len(used)):
        worst = max(used, key=lambda h: (plan(h)[1], -h))
        alloc[worst] += 1
    groups, at = [], []
    for h in used:
        for g in plan(h)[0]:
            groups.append(sorted(g))
            at.append(h)
    return groups, at


def plan_sorties(fleet_plan: FleetPlan, terrain, vehicle: Vehicle, limits: Limits,
                 vantage, *, uavs: int, swap_s: float = 0.0, alt_frame: str = "relative",
                 repair: Optional[Callable[[FleetPlan], FleetPlan]] = None,
                 replan: Optional[Callable[..., Tour]] = None,
                 build: Optional[Callable] = None) -> FleetPlan:
    """The fleet's tours split into sorties within the usable endurance and assigned to
    ``uavs`` aircraft (see the module docstring). A fleet whose every flight fits is
    returned unchanged. ``repair`` makes a fleet's legs safe (the pipeline's path repair;
    it must honour each tour's ``launch_xy_m``), ``replan(vantage_indices, home_m) -> Tour``
    plans a set of vantage points from the launch point below ``home_m`` (the petal split
    and the improvement step; None skips both). Raises EnduranceExceeded naming a vantage
    point that no sortie can reach and return from."""
    from .items import build_mission

    usable = vehicle.usable_endurance_s
    if not math.isfinite(usable):
        return fleet_plan
    # the planned time is within a few % of the flown one (tests/test_flight_time.py):
    # sorties are planned to fit with that error to spare, so that it eats no reserve
    usable = usable * (1.0 - TIME_MODEL_MARGIN)
    launches = [tuple(map(float, xy)) for xy in terrain.launches_xy_m]
    poses = [home_pose_m(terrain, vantage, xy) for xy in launches]

    def exact_s(t: Tour) -> float:
        m = build_mission(t, terrain, vehicle, limits, alt_frame=alt_frame)
        return energy_s(mission_flight_time(m, terrain, vehicle), vehicle)

    whole = [exact_s(t) for t in fleet_plan.tours]
    if all(w <= usable for w in whole):
        # every tour fits: one sortie per UAV, the tours (and so the missions) unchanged
        records = []
        for k, t in enumerate(fleet_plan.tours):
            ft = mission_flight_time(build_mission(t, terrain, vehicle, limits,
                                                   alt_frame=alt_frame), terrain, vehicle)
            records.append(Sortie(uav=k + 1, index=1, tour=k, start_s=0.0,
                                  duration_s=ft.total_s,
                                  energy_fraction=float(energy_fraction(ft, vehicle)),
                                  vantage_indices=tuple(int(v) for v in t.order),
                                  home=launch_index(t, launches) + 1))
        return replace(fleet_plan, sorties=tuple(records))
    kept: list[Tour] = []
    to_split: list[Tour] = []
    for tour, w in zip(fleet_plan.tours, whole):
        if not tour.waypoints:
            continue
        (kept if w <= usable else to_split).append(tour)
    idx = np.array(sorted({int(v) for t in to_split for v in t.order}), int)
    _check_reachable(idx, vantage, terrain, vehicle, launches, poses, usable)
    per_point_s = [_per_leg_overhead_s(t, terrain, vehicle, limits, alt_frame)
                   for t in to_split]
    candidates, names, failed = [], [], None
    # (1) petals: the order chosen with the cuts (savings from the launch points)
    petals = None
    if replan is not None:
        try:
            petals = _petal_sorties(idx, vantage, terrain, vehicle, limits, launches, poses,
                                    usable, max(per_point_s, default=0.0), exact_s, repair,
                                    replan, alt_frame, planner_name="sortie-petals")
        except EnduranceExceeded as exc:
            failed = exc
    # (2) the route-first split: each long tour cut where the returns cost least
    try:
        dp: list[Tour] = []
        for tour in to_split:
            dp.extend(_split_checked(tour, terrain, vehicle, limits, vantage, poses, usable,
                                     exact_s, repair, alt_frame, launches))
        # re-planning each sortie keeps its count: worth it only if the count can win
        if replan is not None and (petals is None or len(dp) <= len(petals)):
            dp = _improve(dp, launches, poses, vehicle, usable, exact_s, repair, replan)
        candidates.append(dp)
        names.append("route-first split")
    except EnduranceExceeded as exc:   # the tour's own order leaves no cut (slow curves)
        failed = failed or exc
    if petals is not None:
        candidates.append(petals)
        names.append("petals")
    if not candidates:
        raise failed
    times_of = [[exact_s(t) for t in c] for c in candidates]
    best = min(range(len(candidates)), key=lambda k: (len(candidates[k]), sum(times_of[k]), k))
    sorties = kept + candidates[best]
    choice = names[best]
    times = [exact_s(t) for t in kept] + times_of[best]
    homes = [launch_index(t, launches) for t in sorties]
    groups, at = assign_with_launches(times, homes, uavs, swap_s)
    tours, records = [], []
    for u, group in enumerate(groups):
        start = 0.0
        for n_k, k in enumerate(sorted(group)):
            m = build_mission(sorties[k], terrain, vehicle, limits, alt_frame=alt_frame)
            ft = mission_flight_time(m, terrain, vehicle)
            t = replace(sorties[k], notes={**sorties[k].notes,
                                           "flight_time_s": ft.total_s,
                                           "sortie_split": choice,
                                           "uav_launch_point": None if at[u] is None
                                           else at[u] + 1},
                        uav_index=u, sortie_number=n_k + 1 if len(group) > 1 else None)
            if not math.isfinite(t.time_s):
                # a split run: its tour time between the points above home, from its items
                t = replace(t, time_s=ft.legs_s + ft.return_s)
            records.append(Sortie(uav=u + 1, index=n_k + 1, tour=len(tours), start_s=start,
                                  duration_s=ft.total_s,
                                  energy_fraction=float(energy_fraction(ft, vehicle)),
                                  vantage_indices=tuple(int(v) for v in t.order),
                                  home=homes[k] + 1))
            tours.append(t)
            start += ft.total_s + swap_s
    makespan = max((r.start_s + r.duration_s for r in records), default=0.0)
    mode = "partition" if len(groups) > 1 else fleet_plan.mode
    return FleetPlan(tours=tours, mode=mode, start_offsets_s=[r.start_s for r in records],
                     revisit_period_s=makespan, sorties=tuple(records))


def leg_estimate_s(a_amsl: np.ndarray, b_amsl: np.ndarray, vehicle: Vehicle) -> np.ndarray:
    """Straight legs a→b (x, y, z AMSL rows) at cruise speed, or the vertical channel's
    rest-to-rest time when that is longer (s)."""
    from .tours.multirotor.velocity import rest_to_rest_time_s

    a, b = np.atleast_2d(a_amsl), np.atleast_2d(b_amsl)
    t_h = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]) / float(vehicle.cruise_speed_m_s)
    dz = np.abs(b[:, 2] - a[:, 2])
    if isinstance(vehicle, FixedWing):
        t_v = dz / float(vehicle.v_ver_m_s)
    else:
        t_v = np.array([rest_to_rest_time_s(float(z), vehicle.v_ver_m_s, vehicle.a_ver_m_s2)
                        for z in dz])
    return np.maximum(t_h, t_v)


def corner_penalty_s(a, b, c, vehicle: Vehicle) -> float:
    """Time a multirotor loses passing waypoint b between a and c (x, y rows): braking to
    the corner speed of :func:`~.flight_time.corner_pass_speed_m_s` and speeding up again,
    (v − v_c)² / (a·v) with both legs long enough to reach cruise (0 for a fixed wing)."""
    from .flight_time import corner_pass_speed_m_s

    if isinstance(vehicle, FixedWing):
        return 0.0
    u = np.asarray(b[:2], float) - np.asarray(a[:2], float)
    w = np.asarray(c[:2], float) - np.asarray(b[:2], float)
    nu, nw = float(np.hypot(*u)), float(np.hypot(*w))
    if nu < 1e-9 or nw < 1e-9:
        turn = math.pi
    else:
        turn = math.acos(max(-1.0, min(1.0, float(np.dot(u, w)) / (nu * nw))))
    v, acc = float(vehicle.v_hor_m_s), float(vehicle.a_hor_m_s2)
    vc = corner_pass_speed_m_s(turn, 2.0, nu, nw, acc, v)
    return (v - vc) ** 2 / (acc * v)


def _per_leg_overhead_s(tour, terrain, vehicle, limits, alt_frame) -> float:
    """Mean time a leg of ``tour`` takes beyond :func:`leg_estimate_s` and its corner's
    :func:`corner_penalty_s`: the petal estimate's per-leg charge, measured on the tour."""
    _, C, _ = run_costs(tour, terrain, vehicle, limits, alt_frame=alt_frame)
    p = _amsl(terrain, tour.waypoints)
    if len(p) < 2:
        return 0.0
    extra = float(C[-1]) - float(leg_estimate_s(p[:-1], p[1:], vehicle).sum())
    extra -= sum(corner_penalty_s(p[k - 1], p[k], p[k + 1], vehicle)
                 for k in range(1, len(p) - 1))
    return max(0.0, extra / (len(p) - 1))


def petal_routes(p_amsl: np.ndarray, t_out: np.ndarray, t_back: np.ndarray, vehicle: Vehicle,
                 per_leg_s: float, budget_s: float, neighbours: int = 24, shape: float = 1.0
                 ) -> list[tuple[int, list[int]]]:
    """Routes from launch points through the points, each estimated within ``budget_s``
    (Clarke–Wright savings, the classic construction for distance-constrained vehicle
    routing: every point starts as its own out-and-back; the joins between near
    neighbours are taken in order of the return legs they save while the joined route's
    estimate fits). A route's estimate is its cheapest launch point h and direction:
    t_out[h, first] + Σ legs (:func:`leg_estimate_s` + per_leg_s) + t_back[h, last].
    ``t_out``, ``t_back``: (launch points, points); ``shape`` the generalised savings'
    weight of the join's leg. Returns [(launch point, point order)]."""
    from scipy.spatial import cKDTree

    n = len(p_amsl)
    t_out = np.asarray(t_out, float).reshape(-1, n)
    t_back = np.asarray(t_back, float).reshape(-1, n)
    if n == 0:
        return []
    route_of = list(range(n))
    routes = {k: [k] for k in range(n)}
    inner = {k: 0.0 for k in range(n)}

    def ends_cost(a, b):
        return float(min(np.min(t_out[:, a] + t_back[:, b]), np.min(t_out[:, b] + t_back[:, a])))

    if n > 1:
        kk = min(n - 1, neighbours)
        d, nb = cKDTree(p_amsl[:, :2]).query(p_amsl[:, :2], k=kk + 1)
        ii = np.repeat(np.arange(n), kk)
        jj = nb[:, 1:].reshape(-1)
        keep = ii < jj
        ii, jj = ii[keep], jj[keep]
        leg = leg_estimate_s(p_amsl[ii], p_amsl[jj], vehicle) + per_leg_s
        ret = np.min(t_back, axis=0)
        out = np.min(t_out, axis=0)
        # ``shape`` λ weighs the join's own leg (generalised savings: λ > 1 prefers joins
        # of close neighbours, thinner petals)
        save = ret[ii] + out[jj] - shape * leg
        for q in np.argsort(-save, kind="stable"):
            i, j = int(ii[q]), int(jj[q])
            ra, rb = route_of[i], route_of[j]
            if ra == rb:
                continue
            a, b = routes[ra], routes[rb]
            if i not in (a[0], a[-1]) or j not in (b[0], b[-1]):
                continue
            a2 = a if a[-1] == i else a[::-1]
            b2 = b if b[0] == j else b[::-1]
            t_in = inner[ra] + inner[rb] + float(leg[q])
            if len(a2) > 1:        # the corners the join makes at i and at j
                t_in += corner_penalty_s(p_amsl[a2[-2]], p_amsl[i], p_amsl[j], vehicle)
            if len(b2) > 1:
                t_in += corner_penalty_s(p_amsl[i], p_amsl[j], p_amsl[b2[1]], vehicle)
            if t_in + ends_cost(a2[0], b2[-1]) > budget_s:
                continue
            merged = a2 + b2
            routes[ra] = merged
            inner[ra] = t_in
            del routes[rb], inner[rb]
            for v in b:
                route_of[v] = ra
    out_routes = []
    for k in sorted(routes, key=lambda k: routes[k][0]):
        r = routes[k]
        a, b = r[0], r[-1]
        fwd = t_out[:, a] + t_back[:, b]
        rev = t_out[:, b] + t_back[:, a]
        if rev.min() < fwd.min():
            r = r[::-1]
            h = int(np.argmin(rev))
        else:
            h = int(np.argmin(fwd))
        out_routes.append((h, r))
    return out_routes


def _petal_sorties(idx, vantage, terrain, vehicle, limits, launches, poses, usable,
                   per_leg_s, exact_s, repair, replan, alt_frame,
                   planner_name: str = "petals") -> Optional[list[Tour]]:
    """The vantage points ``idx`` as savings routes (:func:`petal_routes`), each re-planned
    by the planner from its launch point, made safe and timed from its items; a route
    whose flight still exceeds ``usable`` is split by the route-first split. None when
    nothing to plan."""
    if len(idx) == 0:
        return None
    pts = vantage.points_m[idx]
    g = np.asarray(terrain.ground_amsl(pts[:, 0], pts[:, 1]), float).reshape(-1)
    p_amsl = np.column_stack([pts[:, :2], g + pts[:, 2]])
    top_agl = float(poses[0][2])
    speeds = [None] * len(idx)
    outs, backs = zip(*[point_transits(p_amsl, speeds, xy, top_agl, terrain, vehicle)
                        for xy in launches])
    t_out, t_back = np.array(outs), np.array(backs)
    best = None
    budget = usable
    for _attempt in range(3):
        swept = None
        # generalised savings: of a few shapes, the routes the estimate says are fewest,
        # then quickest
        tries = []
        for shape in PETAL_SHAPES:
            rs = petal_routes(p_amsl, t_out, t_back, vehicle, per_leg_s, budget, shape=shape)
            est = sum(_route_estimate_s(r, h, p_amsl, t_out, t_back, vehicle, per_leg_s)
                      for h, r in rs)
            tries.append((len(rs), est, shape, rs))
        if len(launches) == len(t_out) and not isinstance(vehicle, FixedWing):
            # sector routes: on open ground they survey on the way out and back
            rs = sweep_routes(p_amsl, t_out, t_back, launches, vehicle, per_leg_s, budget)
            est = sum(_route_estimate_s(r, h, p_amsl, t_out, t_back, vehicle, per_leg_s)
                      for h, r in rs)
            tries.append((len(rs), est, 0.0, rs))
            swept = rs
        routes = min(tries, key=lambda x: x[:3])[3]
        if isinstance(vehicle, FixedWing):   # its tours need the planner's turns
            planned = [_launched(replan(idx[np.asarray(r, int)], poses[h]), launches, h)
                       for h, r in routes]
            if repair is not None:
                planned = list(repair(FleetPlan(tours=planned, mode="partition")).tours)
            times = [exact_s(t) for t in planned]
        else:
            keep = routes is swept     # the sweep's orders: polished, not re-solved

            def make(h, r):
                if keep:      # a route changed by the fitting below is polished again
                    r = _polish_route(r, p_amsl, t_out[h], t_back[h], vehicle, per_leg_s)[0]
                t = _launched(_route_tour(r, idx, vantage, p_amsl, t_out[h], t_back[h],
                                          poses[h], vehicle, per_leg_s, planner_name,
                                          keep_order=keep), launches, h)
                if keep:
                    t = replace(t, notes={**t.notes, "sortie_petal_shape": "sweep"})
                if repair is not None:
                    t = repair(FleetPlan(tours=[t], mode="partition")).tours[0]
                return t, exact_s(t)
            planned, times = _fit_routes(routes, make, idx, p_amsl, t_out, t_back, vehicle,
                                         per_leg_s, usable)
        out: list[Tour] = []
        for t, x in zip(planned, times):
            if x <= usable:
                out.append(t)
            else:
                out.extend(_split_checked(t, terrain, vehicle, limits, vantage, poses, usable,
                                          exact_s, repair, alt_frame, launches))
        key = (len(out), sum(exact_s(t) for t in out))
        if best is None or key < best[0]:
            best = (key, out)
        worst = max(times)
        if worst <= usable:
            break
        # the estimate was short: plan the routes again to a budget tightened by it
        budget *= usable / worst
    return best[1]


#: the generalised savings weights the petal split tries (1: Clarke–Wright's own)
PETAL_SHAPES = (1.0, 0.8, 1.2, 1.5)


def _fit_routes(routes, make, idx, p_amsl, t_out, t_back, vehicle, per_leg_s, usable):
    """Routes whose exact flight (``make(h, r) -> (tour, s)``) overshoots ``usable`` give up
    points — each time the one whose removal the estimate says saves most — until they fit;
    the points given up are inserted where the estimate says it costs least into a route
    that still fits with them (checked exactly), and what is left is routed again by
    savings. Returns (tours, exact times); a tour may still exceed ``usable`` (the caller
    splits it)."""
    local = {int(v): k for k, v in enumerate(idx)}

    def leg(a, b, h):     # a, b local indices; None: the launch point
        if a is None:
            return float(t_out[h, b])
        if b is None:
            return float(t_back[h, a])
        return float(leg_estimate_s(p_amsl[a], p_amsl[b], vehicle)[0]) + per_leg_s

    def order_of(t):
        return [local[int(v)] for v in t.order]

    done, pool = [], []
    for h, r in routes:
        t, x = make(h, r)
        r = order_of(t)
        while x > usable and len(r) > 1:
            ext = [None] + r + [None]
            save = [leg(ext[k], ext[k + 1], h) + leg(ext[k + 1], ext[k + 2], h)
                    - leg(ext[k], ext[k + 2], h) for k in range(len(r))]
            k = int(np.argmax(save))
            pool.append(r[k])
            r = r[:k] + r[k + 1:]
            t, x = make(h, r)
            r = order_of(t)
        done.append([h, r, t, x])
    left = []
    for q in pool:
        options = []
        for n_d, (h, r, t, x) in enumerate(done):
            if x > usable:
                continue
            ext = [None] + r + [None]
            cost = min((leg(ext[k], q, h) + leg(q, ext[k + 1], h) - leg(ext[k], ext[k + 1], h),
                        k) for k in range(len(r) + 1))
            if x + cost[0] <= usable:
                options.append((cost[0], n_d, cost[1]))
        for _cost, n_d, k in sorted(options)[:3]:
            h, r, _, _ = done[n_d]
            t, x = make(h, r[:k] + [q] + r[k:])
            if x <= usable:
                done[n_d] = [h, order_of(t), t, x]
                break
        else:
            left.append(q)
    if left:
        sub = np.asarray(left, int)
        for h, r in petal_routes(p_amsl[sub], t_out[:, sub], t_back[:, sub], vehicle,
                                 per_leg_s, usable):
            t, x = make(h, [int(sub[k]) for k in r])
            done.append([h, order_of(t), t, x])
    return [d[2] for d in done], [d[3] for d in done]


def _route_estimate_s(r, h, p_amsl, t_out, t_back, vehicle, per_leg_s) -> float:
    """The savings estimate of route r from launch point h (s)."""
    r = list(r)
    t = float(t_out[h, r[0]] + t_back[h, r[-1]])
    if len(r) > 1:
        t += float((leg_estimate_s(p_amsl[r[:-1]], p_amsl[r[1:]], vehicle) + per_leg_s).sum())
        t += sum(corner_penalty_s(p_amsl[r[k - 1]], p_amsl[r[k]], p_amsl[r[k + 1]], vehicle)
                 for k in range(1, len(r) - 1))
    return t


def _route_tour(route, idx, vantage, p_amsl, t_out, t_back, home_m, vehicle, per_leg_s,
                planner_name, keep_order: bool = False) -> Tour:
    """A multirotor sortie through the route's points (positions in ``idx``): their order
    re-optimised as a closed tour from the launch point (:func:`~.tours.etsp.solve_tsp_matrix`
    on the legs' estimated times, the launch point's legs at the mean of out and back),
    flown in the cheaper direction, straight legs between the vantage points. With
    ``keep_order`` the route's own order is kept (only its direction chosen)."""
    from .tours.etsp import solve_tsp_matrix
    from .types import PlannerStatus, TourWaypoint

    r = np.asarray(route, int)
    m = len(r)
    if m > 2 and not keep_order:
        q = p_amsl[r]
        D = np.zeros((m + 1, m + 1))
        ii, jj = np.triu_indices(m, 1)
        D[ii + 1, jj + 1] = leg_estimate_s(q[ii], q[jj], vehicle) + per_leg_s
        D[jj + 1, ii + 1] = D[ii + 1, jj + 1]
        D[0, 1:] = D[1:, 0] = 0.5 * (t_out[r] + t_back[r])
        order = solve_tsp_matrix(D, start=0)
        r = r[np.asarray(order[1:], int) - 1]
    if m > 1 and t_out[r[-1]] + t_back[r[0]] < t_out[r[0]] + t_back[r[-1]]:
        r = r[::-1]
    pts = vantage.points_m[idx[r]]
    wps = [TourWaypoint(float(x), float(y), float(z), vantage_index=int(v))
           for (x, y, z), v in zip(pts, idx[r])]
    home = np.asarray(home_m, float)
    path = np.vstack([home, pts, home])
    return Tour(path_m=path, waypoints=wps, order=[int(v) for v in idx[r]],
                length_m=float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
                time_s=float("nan"), planner=planner_name, status=PlannerStatus.APPROXIMATE,
                notes={"sortie_petal": True})


def _check_reachable(idx, vantage, terrain, vehicle, launches, poses, usable) -> None:
    """EnduranceExceeded naming the vantage point of ``idx`` whose own out-and-back from
    its cheapest launch point (take-off, straight out and back at cruise speed, landing)
    does not fit ``usable``."""
    if len(idx) == 0:
        return
    pts = vantage.points_m[idx]
    g = np.asarray(terrain.ground_amsl(pts[:, 0], pts[:, 1]), float).reshape(-1)
    p_amsl = np.column_stack([pts[:, :2], g + pts[:, 2]])
    need = np.min([np.add(*point_transits(p_amsl, [None] * len(idx), xy, float(poses[0][2]),
                                          terrain, vehicle)) for xy in launches], axis=0)
    k = int(np.argmax(need))
    if need[k] <= usable:
        return
    x, y, alt = pts[k]
    lon, lat = terrain.frame.to_wgs84(x, y)
    where = f"lat {float(lat):.6f}, lon {float(lon):.6f}, {alt:.1f} m AGL"
    homes = "home" if len(launches) == 1 else "its nearest launch point"
    raise EnduranceExceeded(f"vantage point {int(idx[k])} ({where}) cannot be reached and "
                            f"returned from within the usable endurance ({need[k]:.0f} s "
                            f"needed from {homes} and back, {usable:.0f} s to plan with: "
                            f"the usable endurance less {100 * TIME_MODEL_MARGIN:g} % model "
                            f"margin): raise --endurance-min or lower --reserve-pct")


def _launched(t: Tour, launches, h: int) -> Tour:
    """``t`` flown from launch point h (0: home, no launch point of its own)."""
    return replace(t, launch_xy_m=None if h == 0 else tuple(map(float, launches[h])))


def remap_tour(tour: Tour, idx: np.ndarray) -> Tour:
    """A tour planned on ``points[idx]`` with its vantage indices mapped back to the set."""
    wps = [replace(w, vantage_index=None if w.vantage_index is None
                   else int(idx[w.vantage_index])) for w in tour.waypoints]
    return replace(tour, waypoints=wps, order=[int(idx[i]) for i in tour.order])


def _split_checked(tour, terrain, vehicle, limits, vantage, poses, usable, exact_s, repair,
                   alt_frame, launches=None) -> list[Tour]:
    launches = launches or [tuple(terrain.home_xy_m)]
    t_out, C, t_back = run_costs(tour, terrain, vehicle, limits, alt_frame=alt_frame,
                                 launches_xy_m=launches)
    cut = _cuttable(tour)
    budget = usable
    for _attempt in range(8):
        try:
            split = split_runs(t_out, C, t_back, budget, cut)
        except ValueError as exc:
            k = int(exc.args[0])
            raise _unreachable(tour, k, t_out.min(axis=0), t_back.min(axis=0), usable,
                               terrain) from None
        parts = [_launched(sortie_tour(tour, i, j, poses[h], vehicle), launches, h)
                 for (i, j), h in zip(split.runs, split.homes)]
        if repair is not None:
            parts = list(repair(FleetPlan(tours=parts, mode="partition")).tours)
        times = [exact_s(p) for p in parts]
        excess = max(t - usable for t in times)
        if excess <= 0:
            return parts
        budget -= excess + 0.5
    raise EnduranceExceeded(f"a tour could not be split into sorties within the usable "
                            f"endurance {usable:.0f} s (last excess {excess:.1f} s)")


def _unreachable(tour, k, t_out, t_back, usable, terrain):
    wps = tour.waypoints
    kk = min(k, len(wps) - 1)
    # the first waypoint from k on that serves a vantage point names it
    vi = next((w.vantage_index for w in wps[kk:] if w.vantage_index is not None), None)
    w = wps[kk]
    need = float(t_out[kk] + t_back[kk])
    lon, lat = terrain.frame.to_wgs84(w.x_m, w.y_m)
    where = f"lat {float(lat):.6f}, lon {float(lon):.6f}, {w.alt_m:.1f} m AGL"
    what = (f"vantage point {vi} ({where})" if vi is not None
            else f"waypoint {kk} ({where})")
    return EnduranceExceeded(f"{what} cannot be reached and returned from within the usable "
                             f"endurance ({need:.0f} s needed from home and back, "
                             f"{usable:.0f} s to plan with: the usable endurance less "
                             f"{100 * TIME_MODEL_MARGIN:g} % model margin): raise "
                             f"--endurance-min or lower --reserve-pct")


def _improve(sorties, launches, poses, vehicle, usable, exact_s, repair, replan) -> list[Tour]:
    """Each sortie re-planned from its own vantage points and launch point; kept when
    quicker and fitting."""
    out = []
    for t in sorties:
        cur = exact_s(t)
        if len(t.order) < 3:
            out.append(t)
            continue
        h = launch_index(t, launches)
        new = _launched(replan(np.asarray(t.order, int), poses[h]), launches, h)
        if repair is not None:
            new = repair(FleetPlan(tours=[new], mode="single")).tours[0]
        s = exact_s(new)
        if s < cur - 1e-6 and s <= usable:
            new = replace(new, notes={**new.notes, "sortie_replanned_from_s": cur})
            out.append(new)
        else:
            out.append(t)
    return out


def _leg_matrix_s(q_amsl: np.ndarray, vehicle: Vehicle, per_leg_s: float) -> np.ndarray:
    """(m, m) :func:`leg_estimate_s` + ``per_leg_s`` between the rows (s), vectorised."""
    d = np.hypot(q_amsl[:, None, 0] - q_amsl[None, :, 0], q_amsl[:, None, 1] - q_amsl[None, :, 1])
    t_h = d / float(vehicle.cruise_speed_m_s)
    dz = np.abs(q_amsl[:, None, 2] - q_amsl[None, :, 2])
    if isinstance(vehicle, FixedWing):
        t_v = dz / float(vehicle.v_ver_m_s)
    else:     # rest_to_rest_time_s, vectorised
        v, a = float(vehicle.v_ver_m_s), float(vehicle.a_ver_m_s2)
        t_v = np.where(dz <= v * v / a, 2.0 * np.sqrt(dz / a), dz / v + v / a)
    D = np.maximum(t_h, t_v) + per_leg_s
    np.fill_diagonal(D, 0.0)
    return D


def _closed_route(r, p_amsl, t_out_h, t_back_h, vehicle, per_leg_s, kicks=None):
    """The points ``r`` (indices into ``p_amsl``) ordered as a closed tour from the launch
    point (:func:`~.tours.etsp.solve_tsp_matrix` on the estimated leg times, the launch
    point's legs at the mean of out and back), flown in the cheaper direction; returns
    (order, the savings estimate of :func:`_route_estimate_s`)."""
    from .tours.etsp import solve_tsp_matrix

    r = np.asarray(r, int)
    m = len(r)
    if m > 2:
        D = np.zeros((m + 1, m + 1))
        D[1:, 1:] = _leg_matrix_s(p_amsl[r], vehicle, per_leg_s)
        D[0, 1:] = D[1:, 0] = 0.5 * (t_out_h[r] + t_back_h[r])
        order = solve_tsp_matrix(D, start=0, kicks=kicks)
        r = r[np.asarray(order[1:], int) - 1]
    if m > 1 and t_out_h[r[-1]] + t_back_h[r[0]] < t_out_h[r[0]] + t_back_h[r[-1]]:
        r = r[::-1]
    r = [int(x) for x in r]
    est = _route_estimate_s(r, 0, p_amsl, t_out_h[None, :], t_back_h[None, :], vehicle,
                            per_leg_s)
    return r, est


def sweep_routes(p_amsl: np.ndarray, t_out: np.ndarray, t_back: np.ndarray, launches_xy,
                 vehicle: Vehicle, per_leg_s: float, budget_s: float, starts: int = 16,
                 kicks: int = 200) -> list[tuple[int, list[int]]]:
    """Sector ("sweep", Gillett–Miller) routes: each point belongs to its cheapest launch
    point; around each launch point the points are taken in order of their bearing and cut
    into wedges of consecutive bearings, each wedge as large as its closed tour's estimate
    (:func:`_closed_route`) allows within ``budget_s`` (found by doubling and bisection on
    the wedge's end). On open ground a wedge is flown out along one edge and back along
    the other, surveying on the way out and back — the transits the savings' routes fly
    empty. ``starts`` first bearings are tried per launch point; the fewest wedges, then
    the least estimated time, is kept. Returns [(launch point, point order)]."""
    n = len(p_amsl)
    t_out = np.asarray(t_out, float).reshape(-1, n)
    t_back = np.asarray(t_back, float).reshape(-1, n)
    if n == 0:
        return []
    owner = np.argmin(t_out + t_back, axis=0)
    out: list[tuple[int, list[int]]] = []
    for h in range(t_out.shape[0]):
        pts = np.flatnonzero(owner == h)
        if len(pts) == 0:
            continue
        hx, hy = map(float, launches_xy[h])
        ang = np.arctan2(p_amsl[pts, 1] - hy, p_amsl[pts, 0] - hx)
        ring = pts[np.lexsort((np.hypot(p_amsl[pts, 0] - hx, p_amsl[pts, 1] - hy), ang))]
        m = len(ring)
        memo: dict = {}

        def route(a, b):     # wedge ring[a:b] (indices mod m), b − a ≤ m
            key = (a % m, b - a)
            if key not in memo:
                memo[key] = _closed_route(np.take(ring, np.arange(a, b), mode="wrap"),
                                          p_amsl, t_out[h], t_back[h], vehicle, per_leg_s,
                                          kicks)
            return memo[key]

        best = None
        for s in sorted({int(round(k * m / starts)) % m for k in range(starts)}):
            wedges, a, total = [], s, 0.0
            while a < s + m:
                hi_ok, step = a + 1, 1        # a single point always fits (checked elsewhere)
                while hi_ok < s + m:
                    b = min(s + m, hi_ok + step)
                    if route(a, b)[1] <= budget_s:
                        hi_ok, step = b, step * 2
                    else:
                        break
                lo, hi = hi_ok, min(s + m, hi_ok + step)
                while hi - lo > 1:            # largest fitting end in (lo, hi)
                    mid = (lo + hi) // 2
                    if route(a, mid)[1] <= budget_s:
                        lo = mid
                    else:
                        hi = mid
                r, est = route(a, lo)
                wedges.append(r)
                total += est
                a = lo
            key = (len(wedges), total)
            if best is None or key < best[0]:
                best = (key, s)
        # the best first bearing swept again, each wedge's order improved with its corners
        # counted (:func:`_polish_route`) and the wedge grown while the polished one fits
        s = best[1]
        a = s
        while a < s + m:
            b = a + 1
            while b < s + m and route(a, b + 1)[1] <= budget_s:
                b += 1
            r, est = _polish_route(route(a, b)[0], p_amsl, t_out[h], t_back[h], vehicle,
                                   per_leg_s)
            while b < s + m:
                r2, e2 = _polish_route(route(a, b + 1)[0], p_amsl, t_out[h], t_back[h],
                                       vehicle, per_leg_s)
                if e2 > budget_s:
                    break
                r, est, b = r2, e2, b + 1
            out.append((h, r))
            a = b
    return out


def _polish_route(r, p_amsl, t_out_h, t_back_h, vehicle, per_leg_s, passes: int = 20):
    """Route r (indices into ``p_amsl``) improved by a local search whose cost is the
    savings estimate with its corners (:func:`_route_estimate_s`; 2-opt and Or-opt moves,
    mission/_route_kernels.py): the corner a zig-zag costs a multirotor is invisible to a
    TSP on leg times. Returns (order, estimate)."""
    from ._route_kernels import improve_route
    from .flight_time import CORNER_ACCEPT_SHARE, CORNER_LATERAL_SHARE

    r = np.asarray(r, int)
    if isinstance(vehicle, FixedWing) or len(r) < 3:
        return [int(x) for x in r], _route_estimate_s(list(r), 0, p_amsl, t_out_h[None, :],
                                                      t_back_h[None, :], vehicle, per_leg_s)
    q = np.ascontiguousarray(p_amsl[r])
    D = _leg_matrix_s(q, vehicle, per_leg_s)
    loc, _ = improve_route(np.arange(len(r)), np.ascontiguousarray(q[:, :2]), D,
                           np.ascontiguousarray(t_out_h[r], float),
                           np.ascontiguousarray(t_back_h[r], float),
                           float(vehicle.v_hor_m_s), float(vehicle.a_hor_m_s2),
                           CORNER_ACCEPT_SHARE, CORNER_LATERAL_SHARE, 2.0, passes)
    out = [int(x) for x in r[loc]]
    return out, _route_estimate_s(out, 0, p_amsl, t_out_h[None, :], t_back_h[None, :],
                                  vehicle, per_leg_s)
