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
from .types import FleetPlan, Sortie, Tour


#: share of the usable endurance kept for the error of the whole-flight time model (the
#: simulator flew the examples 1-4 % longer than planned)
TIME_MODEL_MARGIN = 0.05


@dataclass(frozen=True)
class SplitResult:
    runs: list            # [(i, j)] waypoint index ranges, inclusive
    estimate_s: list      # estimated whole-flight (energy) time of each run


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
              alt_frame: str = "relative"):
    """(t_out[i], interior prefix C[k], t_back[j]) of the tour's waypoints (s): a run i..j
    is estimated at t_out[i] + C[j] − C[i] + t_back[j]."""
    from .items import build_mission

    wps = list(tour.waypoints)
    full = build_mission(tour, terrain, vehicle, limits, alt_frame=alt_frame)
    ft = mission_flight_time(full, terrain, vehicle)
    legs = np.asarray(ft.leg_times_s, float)
    if len(legs) != len(wps):   # one leg per NAV_WAYPOINT, by construction of the items
        raise AssertionError(f"{len(legs)} legs for {len(wps)} waypoints")
    C = np.concatenate([[0.0], np.cumsum(legs[1:])])
    p = _amsl(terrain, wps)
    hx, hy = terrain.home_xy_m
    g0 = float(terrain.home_ground_amsl_m)
    top = g0 + float(wps[0].alt_m if wps else limits.min_alt_m)  # the take-off altitude
    h = np.hypot(p[:, 0] - hx, p[:, 1] - hy)
    speeds = _effective_speeds(wps, vehicle)
    t_out = np.array([climb_out_s(vehicle, top - g0, h[i])
                      + _vertical_transit_s(vehicle, abs(p[i, 2] - top), h[i])
                      for i in range(len(wps))])
    t_back = np.array([home_and_land_s(vehicle, h[j], p[j, 2] - g0, speeds[j])
                       for j in range(len(wps))])
    ratio = float(getattr(vehicle, "climb_power_ratio", 1.0))
    if ratio != 1.0:   # climbs cost more: charge the take-off climb at the ratio
        climb = (top - g0) / vehicle.v_ver_m_s
        t_out = t_out + (ratio - 1.0) * climb
    return t_out, C, t_back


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
    hold."""
    t_out = np.asarray(t_out, float)
    t_back = np.asarray(t_back, float)
    C = np.asarray(C, float)
    n = len(t_out)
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
        stop = int(np.searchsorted(C, budget_s - t_out[i] + C[i], side="right"))
        if stop <= i:
            continue
        j = np.arange(i, stop)
        est = t_out[i] + C[i:stop] - C[i] + t_back[i:stop]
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
    runs, est = [], []
    j = n
    while j > 0:
        i = int(back[j])
        runs.append((i, j - 1))
        est.append(float(t_out[i] + C[j - 1] - C[i] + t_back[j - 1]))
        j = i
    return SplitResult(runs=runs[::-1], estimate_s=est[::-1])


def sortie_tour(tour: Tour, i: int, j: int, home_m: np.ndarray, vehicle: Vehicle) -> Tour:
    """Waypoints i..j of ``tour`` as a tour of their own from home and back: the transit
    out at cruise speed, the tour's commanded speed restored on the leg after waypoint i."""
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
                time_s=float("nan"), planner=tour.planner, status=tour.status, notes=notes)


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


def plan_sorties(fleet_plan: FleetPlan, terrain, vehicle: Vehicle, limits: Limits,
                 vantage, *, uavs: int, swap_s: float = 0.0, alt_frame: str = "relative",
                 repair: Optional[Callable[[FleetPlan], FleetPlan]] = None,
                 replan: Optional[Callable[[np.ndarray], Tour]] = None,
                 build: Optional[Callable] = None) -> FleetPlan:
    """The fleet's tours split into sorties within the usable endurance and assigned to
    ``uavs`` aircraft (see the module docstring). A fleet whose every flight fits is
    returned unchanged. ``repair`` makes a fleet's legs safe (the pipeline's path repair),
    ``replan(vantage_indices) -> Tour`` re-plans a set of vantage points from home (the
    improvement step; None skips it). Raises EnduranceExceeded naming a vantage point that
    no sortie can reach and return from."""
    from .items import build_mission
    from .types import home_pose_m

    usable = vehicle.usable_endurance_s
    if not math.isfinite(usable):
        return fleet_plan
    # the planned time is within a few % of the flown one (tests/test_flight_time.py):
    # sorties are planned to fit with that error to spare, so that it eats no reserve
    usable = usable * (1.0 - TIME_MODEL_MARGIN)
    home = home_pose_m(terrain, vantage)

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
                                  vantage_indices=tuple(int(v) for v in t.order)))
        return replace(fleet_plan, sorties=tuple(records))
    sorties: list[Tour] = []
    for tour, w in zip(fleet_plan.tours, whole):
        if not tour.waypoints:
            continue
        if w <= usable:
            sorties.append(tour)
            continue
        sorties.extend(_split_checked(tour, terrain, vehicle, limits, vantage, home, usable,
                                      exact_s, repair, alt_frame))
    if replan is not None:
        sorties = _improve(sorties, home, vehicle, usable, exact_s, repair, replan)
    times = [exact_s(t) for t in sorties]
    groups = assign_sorties(times, uavs, swap_s)
    tours, records = [], []
    for u, group in enumerate(groups):
        start = 0.0
        for n_k, k in enumerate(sorted(group)):
            m = build_mission(sorties[k], terrain, vehicle, limits, alt_frame=alt_frame)
            ft = mission_flight_time(m, terrain, vehicle)
            t = replace(sorties[k], notes={**sorties[k].notes, "uav": u,
                                           "flight_time_s": ft.total_s,
                                           "sortie": n_k + 1 if len(group) > 1 else None})
            if not math.isfinite(t.time_s):
                # a split run: its tour time between the points above home, from its items
                t = replace(t, time_s=ft.legs_s + ft.return_s)
            records.append(Sortie(uav=u + 1, index=n_k + 1, tour=len(tours), start_s=start,
                                  duration_s=ft.total_s,
                                  energy_fraction=float(energy_fraction(ft, vehicle)),
                                  vantage_indices=tuple(int(v) for v in t.order)))
            tours.append(t)
            start += ft.total_s + swap_s
    makespan = max((r.start_s + r.duration_s for r in records), default=0.0)
    mode = "partition" if len(groups) > 1 else fleet_plan.mode
    return FleetPlan(tours=tours, mode=mode, start_offsets_s=[r.start_s for r in records],
                     revisit_period_s=makespan, sorties=tuple(records))


def remap_tour(tour: Tour, idx: np.ndarray) -> Tour:
    """A tour planned on ``points[idx]`` with its vantage indices mapped back to the set."""
    wps = [replace(w, vantage_index=None if w.vantage_index is None
                   else int(idx[w.vantage_index])) for w in tour.waypoints]
    return replace(tour, waypoints=wps, order=[int(idx[i]) for i in tour.order])


def _split_checked(tour, terrain, vehicle, limits, vantage, home, usable, exact_s, repair,
                   alt_frame) -> list[Tour]:
    t_out, C, t_back = run_costs(tour, terrain, vehicle, limits, alt_frame=alt_frame)
    cut = _cuttable(tour)
    budget = usable
    for _attempt in range(8):
        try:
            split = split_runs(t_out, C, t_back, budget, cut)
        except ValueError as exc:
            k = int(exc.args[0])
            raise _unreachable(tour, k, t_out, t_back, usable, terrain) from None
        parts = [sortie_tour(tour, i, j, home, vehicle) for i, j in split.runs]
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


def _improve(sorties, home, vehicle, usable, exact_s, repair, replan) -> list[Tour]:
    """Each sortie re-planned from its own vantage points; kept when quicker and fitting."""
    out = []
    for t in sorties:
        cur = exact_s(t)
        if len(t.order) < 3:
            out.append(t)
            continue
        new = replan(np.asarray(t.order, int))
        if repair is not None:
            new = repair(FleetPlan(tours=[new], mode="single")).tours[0]
        s = exact_s(new)
        if s < cur - 1e-6 and s <= usable:
            new = replace(new, notes={**new.notes, "sortie_replanned_from_s": cur})
            out.append(new)
        else:
            out.append(t)
    return out
