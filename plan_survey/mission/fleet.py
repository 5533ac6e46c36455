"""Fleet stage, for both kinds of vehicle: one tour per UAV, from a single loop (shared loop)
or from a partition. :func:`plan` is the stage (what the pipeline calls); the fixed wing's
launch, climb-out and landing glide around its tours are :func:`fixed_wing_fleet`.

Two methods of §5.3.2.2:

* :func:`shared_loop` — all m UAVs fly the same closed loop, evenly spaced in time.
  The loop is flown over and over without stopping (steady-state, periodic velocity
  profile of period T); UAV k starts at time offset τ_k = k·T/m along it, so every vantage
  point is seen every T/m. **Deployment (how a UAV reaches its start point):** UAV k takes
  off from home and flies *along the loop itself* (the planned, checked path, not a
  straight line that might cross roofs or terrain) up to its start point q_k = γ(τ_k),
  where it hovers. UAVs deploy one after another, the one going farthest first, so each
  stops behind those already holding ahead of it and never passes them. When all hover at
  their start points the loop starts for all at the same moment (synchronised start: one
  MAV_CMD_MISSION_START broadcast, or a common start time). Each UAV then flies one lap,
  the loop rotated to begin and end at q_k, and returns home along the rest of the loop;
  they arrive home one after another, T/m apart (UAV 0, whose start point is home, first).
  ``transit="straight"`` flies straight home→q_k and back instead (shorter, unchecked).
  In the waypoint list, the transit waypoints are shaping points (no vantage index);
  ``loop_slot.hold_at_waypoint_index`` is the waypoint to hold at until the start and
  ``loop_slot.lap_waypoint_range`` the lap's slice. From the synchronised start, UAV k's
  position is γ(τ_k + t); the tours carry that trajectory in ``notes['loop_path_m']`` /
  ``notes['loop_t_s']`` (t from the synchronised start).
  The first metres after the start are flown from hover, which delays every UAV by about
  the same start-up time; ``notes['startup_skew_s']`` states the largest difference.
  The timing works for a fixed wing too (constant speed), but it cannot hover: its hold
  at q_k has to be a loiter (:func:`fixed_wing_fleet`).
* :func:`partition` — the vantage set is split into m parts balanced by mission time
  (min–max objective: OR-Tools routing with a global span cost on a time dimension, and
  the split of the one-UAV tour into m time-balanced runs from home; the better is kept),
  then each part is planned by the given single-UAV planner (any vehicle kind).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable, Optional, Sequence

import numpy as np

from ..models import FixedWing, Limits, Multirotor
from .types import FleetPlan, LoopSlot, PlannerStatus, Tour, TourWaypoint, home_pose_m


def single(tour: Tour) -> FleetPlan:
    """One UAV, one tour."""
    return FleetPlan(tours=[tour], mode="single", start_offsets_s=[0.0],
                     revisit_period_s=tour.time_s)


# --------------------------------------------------------------------------- timing

def _loop_samples(tour: Tour) -> np.ndarray:
    """The tour's closed loop samples, last = first (home)."""
    p = np.asarray(tour.path_m, float)
    if np.linalg.norm(p[-1] - p[0]) > 1e-9:
        p = np.vstack([p, p[:1]])
    # drop zero-length steps (repeated samples) that carry no direction
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
    keep[-1] = True
    p = p[keep]
    # a sparse polyline (a planner that gives only its vertices) is resampled so that the
    # velocity profile sees its corners as corners and positions interpolate finely
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    max_seg = _max_loop_step_m(float(seg.sum()))
    if seg.max(initial=0.0) > max_seg:
        out = [p[:1]]
        for a, b, L in zip(p[:-1], p[1:], seg):
            k = max(1, int(math.ceil(L / max_seg)))
            out.append(a + (b - a) * (np.arange(1, k + 1) / k)[:, None])
        p = np.vstack(out)
    return p


def _max_loop_step_m(length_m: float) -> float:
    """Longest step (m) :func:`_loop_samples` leaves a loop of ``length_m`` unsplit."""
    return max(length_m / 3000.0, 0.1)


def loop_sample_step_m(tour: Tour) -> float:
    """Sample spacing (m) for detours spliced into ``tour`` before it is shared: within the
    longest step :func:`_loop_samples` leaves unsplit, with room for the loop to grow by a
    fifth (a detour step split in two would become a kink every step, which the velocity
    profile's finite differences brake for), and no coarser than the repair's own 1 m."""
    p = np.asarray(tour.path_m, float)
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0
    return min(1.0, _max_loop_step_m(length) / 1.2)


def periodic_times_s(loop_m: np.ndarray, vehicle) -> np.ndarray:
    """Time stamps (s) of a closed loop (last sample = first) flown periodically.

    Multirotor: steady-state velocity profile (mission/tours/multirotor/velocity.py, no stop anywhere);
    fixed wing: constant cruise speed.
    """
    if isinstance(vehicle, Multirotor):
        from .tours.multirotor.velocity import speed_profile
        return speed_profile(loop_m, vehicle, periodic=True).t_s
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(loop_m, axis=0), axis=1))])
    return s / vehicle.cruise_speed_m_s


def leg_time_s(p_m, q_m, vehicle) -> float:
    """Straight transit p→q: rest to rest for a multirotor, at cruise speed otherwise (s)."""
    if isinstance(vehicle, Multirotor):
        from .tours.multirotor.velocity import straight_leg_time_s
        return straight_leg_time_s(p_m, q_m, vehicle)
    return float(np.linalg.norm(np.asarray(q_m, float) - np.asarray(p_m, float))
                 / vehicle.cruise_speed_m_s)


def longest_transit_s(points_m: np.ndarray, home_m: np.ndarray, vehicle) -> float:
    """The longest straight transit from home to a vantage point (s)."""
    pts = np.asarray(points_m, float).reshape(-1, 3)
    if len(pts) == 0:
        return 0.0
    return max(leg_time_s(home_m, p, vehicle) for p in pts)


def _interp_path(t_s: np.ndarray, path_m: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, t_s, path_m[:, a]) for a in range(3)])


def synchronised_positions(loop_m, loop_t_s, offsets_s, t_s) -> np.ndarray:
    """Positions (m, len(t), 3) of UAVs at times t after the synchronised start."""
    T = float(loop_t_s[-1])
    return np.stack([_interp_path(loop_t_s, loop_m, np.mod(np.asarray(t_s) + o, T))
                     for o in offsets_s])


def min_pairwise_distance_m(positions: np.ndarray) -> float:
    """Smallest distance between any two UAVs at any common sample time."""
    m = positions.shape[0]
    best = math.inf
    for i in range(m):
        for j in range(i + 1, m):
            best = min(best, float(np.linalg.norm(positions[i] - positions[j], axis=1).min()))
    return best


def _max_cyclic_gap(offsets, T):
    o = np.sort(np.mod(np.asarray(offsets, float), T))
    gaps = np.diff(np.concatenate([o, [o[0] + T]]))
    return float(gaps.max())


# ------------------------------------------------------------------------ shared loop

def _speed_commands(wps, w_t, w_s, vehicle, t0=0.0, s0=0.0):
    """Leg speeds of a rotated waypoint list from the periodic profile: waypoint i gets
    the mean speed of the leg ending at it (w_t, w_s its loop time and arc), quantised
    down, only where it changes."""
    if not isinstance(vehicle, Multirotor):
        return list(wps)
    from .tours.multirotor.som import speed_quantum_m_s
    q = speed_quantum_m_s(vehicle)
    out, last = [], None
    for i, w in enumerate(wps):
        if i == 0:
            dt, ds = w_t[0] - t0, w_s[0] - s0
        else:
            dt, ds = w_t[i] - w_t[i - 1], w_s[i] - w_s[i - 1]
        v = ds / dt if dt > 0 else vehicle.v_hor_m_s
        v = round(max(q, math.floor(v / q + 1e-9) * q), 3)
        out.append(replace(w, speed_m_s=None if v == last else v))
        last = v
    return out


def _dedupe(path):
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-6])
    return path[keep] if keep.sum() >= 2 else path[[0, -1]]


def shared_loop(tour: Tour, uavs: int, vehicle, limits: Limits, *,
                samples: int = 4000, transit: str = "loop") -> FleetPlan:
    """All ``uavs`` UAVs on the same loop, time offsets k·T/m, synchronised start.

    See the module docstring for deployment. If the evenly spaced UAVs would come closer
    than c1 (a loop crossing itself, or m·c1 beyond the loop), the offsets are nudged by
    up to ±5 % of T/m to restore c1; if that fails the tours are APPROXIMATE and
    ``notes['min_separation_m']`` says by how much. Revisit period: the longest gap
    between two UAVs passing the same point, = max cyclic gap of the offsets.
    """
    m = int(uavs)
    if m <= 1:
        return single(tour)
    loop = _loop_samples(tour)
    t_loop = periodic_times_s(loop, vehicle)
    T = float(t_loop[-1])
    c1 = float(limits.separation_m)
    ts = np.linspace(0.0, T, samples, endpoint=False)
    base = np.arange(m) * T / m

    def sep(off):
        return min_pairwise_distance_m(synchronised_positions(loop, t_loop, off, ts))

    offsets = base.copy()
    best_sep = sep(offsets)
    if best_sep < c1:
        # coordinate search over nudges within ±5 % of T/m (UAV 0 stays at 0)
        span = 0.05 * T / m
        grid = np.linspace(-span, span, 11)
        for _ in range(3):
            for k in range(1, m):
                for g in grid:
                    trial = offsets.copy()
                    trial[k] = base[k] + g
                    s_ = sep(trial)
                    if s_ > best_sep + 1e-12:
                        best_sep, offsets = s_, trial
            if best_sep >= c1:
                break
    ok = best_sep >= c1
    revisit = _max_cyclic_gap(offsets, T)

    # loop time of every base waypoint (nearest loop sample)
    wps = list(tour.waypoints)
    wxyz = np.array([[w.x_m, w.y_m, w.alt_m] for w in wps]).reshape(-1, 3)
    w_t = np.array([t_loop[int(np.argmin(np.linalg.norm(loop - p, axis=1)))] for p in wxyz])
    home = loop[0]
    starts = _interp_path(t_loop, loop, np.mod(offsets, T))
    # deployment order: along the loop, the UAV going farthest first (a later one stops
    # behind those already holding); straight, the farthest start point first
    if transit == "loop":
        deploy = sorted(range(m), key=lambda k: -float(np.mod(offsets[k], T)))
    else:
        deploy = sorted(range(m), key=lambda k: -float(np.linalg.norm(starts[k] - home)))

    tours = []
    skews = []
    transit_paths = {}
    status_all = tour.status if ok else PlannerStatus.APPROXIMATE
    for k in range(m):
        tau = float(np.mod(offsets[k], T))
        q = starts[k]
        i0 = int(np.searchsorted(t_loop, tau, side="right"))  # first sample after q
        # rotated loop: q, samples after q up to home (= last), samples after home, q
        rot = np.vstack([q[None], loop[i0:], loop[1:i0], q[None]])
        rot_t = np.concatenate([[0.0], t_loop[i0:] - tau, t_loop[1:i0] + (T - tau), [T]])
        if k == 0 or np.linalg.norm(q - home) < 1e-9:
            rot, rot_t = loop.copy(), t_loop.copy()
        keep = np.concatenate([[True], np.linalg.norm(np.diff(rot, axis=0), axis=1) > 1e-6])
        keep[-1] = True
        if np.linalg.norm(rot[-1] - rot[-2]) <= 1e-6:
            keep[-2] = False
        rot, rot_t = rot[keep], rot_t[keep]
        rot_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(rot, axis=0), axis=1))])
        # rotated waypoints: those after q in loop time, home (a waypoint now), the rest,
        # and q again at both ends (UAV 0 starts at home: take-off and return cover it)
        home_wp = TourWaypoint(x_m=float(home[0]), y_m=float(home[1]), alt_m=float(home[2]))
        q_wp = TourWaypoint(x_m=float(q[0]), y_m=float(q[1]), alt_m=float(q[2]))
        items = [(float(np.mod(t - tau, T)), w) for t, w in zip(w_t, wps)]
        if k != 0:
            items.append((float(np.mod(-tau, T)), home_wp))
        items.sort(key=lambda x: x[0])
        if k != 0:
            items = [(0.0, q_wp)] + items + [(T, q_wp)]
        # deployment and return: along the loop (prefix home→q, suffix q→home) or straight
        pre_wps, suf_wps = [], []
        if k != 0 and transit == "loop":
            shaping = [(t, replace(w, vantage_index=None, acceptance_radius_m=None))
                       for t, w in zip(w_t, wps)]
            pre_wps = sorted([(t - tau, w) for t, w in shaping if t < tau], key=lambda x: x[0])
            suf_wps = sorted([(T + t - tau, w) for t, w in shaping if t > tau],
                             key=lambda x: x[0])
            prefix = np.vstack([loop[:i0], q[None]])
            suffix = np.vstack([q[None], loop[i0:]])
        else:
            prefix = np.linspace(home, q, 20)
            suffix = prefix[::-1]
        seq = pre_wps + items + suf_wps
        r = np.array([x[0] for x in seq])
        # leg speeds from the periodic profile (loop time, arc along the loop)
        t_ext = np.concatenate([rot_t - T, rot_t[1:], rot_t[1:] + T])
        s_ext = np.concatenate([rot_s - rot_s[-1], rot_s[1:], rot_s[1:] + rot_s[-1]])
        t0 = -tau if (k != 0 and transit == "loop") else 0.0
        all_wps = _speed_commands([x[1] for x in seq], r, np.interp(r, t_ext, s_ext), vehicle,
                                  t0, float(np.interp(t0, t_ext, s_ext)))
        # times: transit in and out, and the lap flown from hover at q
        from .tours.multirotor.velocity import speed_profile

        def rest_time(path):
            if len(path) < 2 or np.linalg.norm(path[-1] - path[0]) + \
                    np.linalg.norm(np.diff(path, axis=0), axis=1).sum() < 1e-9:
                return 0.0
            if isinstance(vehicle, Multirotor):
                return speed_profile(_dedupe(path), vehicle).time_s
            return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
                         / vehicle.cruise_speed_m_s)
        t_in = rest_time(prefix) if k != 0 else 0.0
        t_out = rest_time(suffix) if k != 0 else 0.0
        lap_rest = rest_time(rot)
        skews.append(lap_rest - T)
        path = np.vstack([prefix[:-1], rot, suffix[1:]]) if k != 0 else rot
        transit_paths[k] = prefix
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        notes = dict(tour.notes)
        notes.pop("path_t_s", None)
        notes.pop("path_speed_m_s", None)
        notes.update({"start_offset_s": tau, "loop_period_s": T,
                      "loop_path_m": rot, "loop_t_s": rot_t, "transit": transit,
                      "transit_in_s": t_in, "transit_out_s": t_out,
                      "lap_from_hover_s": lap_rest, "min_separation_m": best_sep})
        slot = LoopSlot(deploy_rank=deploy.index(k),
                        hold_at_waypoint_index=len(pre_wps) if k != 0 else None,
                        lap_waypoint_range=(len(pre_wps), len(pre_wps) + len(items)))
        tours.append(Tour(path_m=path, waypoints=all_wps, order=list(tour.order),
                          length_m=length, time_s=t_in + lap_rest + t_out,
                          planner=tour.planner + "+shared-loop", status=status_all,
                          notes=notes, loop_slot=slot, path_repair=tour.path_repair,
                          uav_index=k))
    # transit separation against UAVs already hovering at their start points
    tr_sep = math.inf
    for r_, k in enumerate(deploy):
        for k2 in deploy[:r_]:
            seg = transit_paths[k]
            if len(seg) >= 2:
                tr_sep = min(tr_sep, float(np.linalg.norm(seg - starts[k2], axis=1).min()))
    skew = float(max(skews) - min(skews))
    for t_ in tours:
        t_.notes["startup_skew_s"] = skew
        t_.notes["transit_min_separation_m"] = tr_sep
    return FleetPlan(tours=tours, mode="shared-loop", start_offsets_s=[float(o) for o in offsets],
                     revisit_period_s=revisit)


# ------------------------------------------------------------------------- partition

def _leg_costs_s(a: np.ndarray, b: np.ndarray, vehicle) -> np.ndarray:
    """:func:`_cost_matrix_s` for the legs a[k] -> b[k] only (rows broadcast)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    h = np.linalg.norm(d[..., :2], axis=-1)
    if isinstance(vehicle, Multirotor):
        return np.maximum(h / vehicle.v_hor_m_s, np.abs(d[..., 2]) / vehicle.v_ver_m_s)
    return np.linalg.norm(d, axis=-1) / vehicle.cruise_speed_m_s


def _cost_matrix_s(nodes: np.ndarray, vehicle) -> np.ndarray:
    """Estimated flight time between nodes (s): cruise time of the straight leg."""
    d = nodes[:, None, :] - nodes[None, :, :]
    h = np.linalg.norm(d[..., :2], axis=-1)
    if isinstance(vehicle, Multirotor):
        return np.maximum(h / vehicle.v_hor_m_s, np.abs(d[..., 2]) / vehicle.v_ver_m_s)
    return np.linalg.norm(d, axis=-1) / vehicle.cruise_speed_m_s


def _ortools_parts(cost_s, m, scales, *, seed, solution_limit):
    """Min–max vehicle routing from depot 0: returns m lists of node indices (≥ 1)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(cost_s)
    manager = pywrapcp.RoutingIndexManager(n, m, 0)
    routing = pywrapcp.RoutingModel(manager)
    cost_ms = [np.rint(cost_s * 1000.0 * s).astype(np.int64).tolist() for s in scales]
    cbs = []
    for v in range(m):
        mat = cost_ms[v]

        def cb(i, j, mat=mat):
            return mat[manager.IndexToNode(i)][manager.IndexToNode(j)]
        cbs.append(routing.RegisterTransitCallback(cb))
    for v in range(m):
        routing.SetArcCostEvaluatorOfVehicle(cbs[v], v)
    big = int(max(1, sum(max(r) for r in cost_ms[0])) * 2 * max(scales) + 1)
    routing.AddDimensionWithVehicleTransits(cbs, 0, big, True, "time")
    dim = routing.GetDimensionOrDie("time")
    dim.SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    # greedy descent stops at a local optimum: deterministic, unlike a time-limited
    # guided local search; its budget is a count of solutions, never a clock (a clock
    # would let machine load change the plan)
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT)
    params.solution_limit = int(solution_limit)
    sol = routing.SolveWithParameters(params)
    if sol is None:
        return None
    parts = []
    for v in range(m):
        idx = routing.Start(v)
        part = []
        while not routing.IsEnd(idx):
            node = manager.IndexToNode(idx)
            if node != 0:
                part.append(node)
            idx = sol.Value(routing.NextVar(idx))
        parts.append(part)
    return parts


def _split_tour(order: Sequence[int], nodes, vehicle, m, one_time_s):
    """Split one tour's visiting order into m consecutive runs from home of about equal
    estimated time (greedy on the cruise cost plus a share of the tour's overhead)."""
    order = list(order)
    if not order:
        return [[] for _ in range(m)]
    # only the legs along the order and to and from home are needed (no n² matrix): a run
    # is a contiguous slice of the order, so its time is a difference of prefix sums
    seq = np.array([0] + [i + 1 for i in order] + [0])
    along = _leg_costs_s(nodes[seq[:-1]], nodes[seq[1:]], vehicle)   # seq[k] -> seq[k+1]
    home_leg = _leg_costs_s(nodes[:1], nodes, vehicle)                # 0 -> node
    est = float(along.sum())
    f = one_time_s / est if est > 0 else 1.0
    inner = np.concatenate([[0.0], np.cumsum(along[1:-1])])   # legs between order entries
    where = {v: k for k, v in enumerate(order)}

    def span_time(first, last):   # the run of the order from vantage first to last
        a, b = where[first], where[last]
        return f * float(home_leg[first + 1] + (inner[b] - inner[a]) + home_leg[last + 1])

    def run_time(run):
        return span_time(run[0], run[-1])

    # binary search the largest run time that allows ≤ m runs
    lo, hi = 0.0, run_time(order)
    best = None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        runs, cur = [], []
        feasible = True
        for i in order:
            if cur and span_time(cur[0], i) > mid:
                runs.append(cur)
                cur = []
            if span_time(i, i) > mid:
                feasible = False
                break
            cur.append(i)
        runs.append(cur)
        if feasible and len(runs) <= m:
            best, hi = runs, mid
        else:
            lo = mid
    runs = best if best is not None else [order]
    return runs + [[] for _ in range(m - len(runs))]


def _empty_tour(home, planner="empty"):
    return Tour(path_m=np.vstack([home, home]), waypoints=[], order=[], length_m=0.0,
                time_s=0.0, planner=planner, status=PlannerStatus.EXACT)


def _remap(tour: Tour, idx: np.ndarray) -> Tour:
    """Map a sub-problem's vantage indices back to the full set."""
    wps = [replace(w, vantage_index=None if w.vantage_index is None
                   else int(idx[w.vantage_index])) for w in tour.waypoints]
    return replace(tour, waypoints=wps, order=[int(idx[i]) for i in tour.order])


def partition(points_m: np.ndarray, home_m: np.ndarray, uavs: int, plan_one: Callable,
              vehicle, limits: Limits, seed: int = 0, *,
              solution_limit: int = 100_000, ortools_max_points: int = 80,
              finish_part: Optional[Callable] = None) -> FleetPlan:
    """Split the vantage points into ``uavs`` tours balanced by mission time.

    ``plan_one(points, home, vehicle, limits, *, seed) -> Tour`` plans one part (any
    planner of the tours registry, multirotor or fixed wing). Candidates: (a) OR-Tools
    routing with m vehicles from home, arc costs the straight-leg cruise time, min–max via
    a global span cost, re-solved once with per-UAV cost scales calibrated on the planned
    tours; (b) the one-UAV tour split into m consecutive runs from home of equal estimated
    time. Each part is planned with ``plan_one``; the candidate with the smallest makespan
    (longest tour time) is returned. OR-Tools (greedy descent, deterministic) is tried up
    to ``ortools_max_points`` points: beyond, its local search with a span cost gets slow
    and the tour split alone is used. ``notes['one_uav_time_s']`` on every tour keeps the
    single-tour time for comparison. ``finish_part(tour, part_points_m) -> Tour``, when given,
    is applied to each part's tour before the candidates are compared (the path repair).
    """
    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float).reshape(3)
    m = int(uavs)
    one = plan_one(pts, home, vehicle, limits, seed=seed)
    if m <= 1:
        return single(one)
    nodes = np.vstack([home, pts])

    def plan_parts(parts):
        tours = []
        for part in parts:
            if not part:
                tours.append(_empty_tour(home, one.planner))
                continue
            idx = np.asarray(sorted(part), int)
            sub = plan_one(pts[idx], home, vehicle, limits, seed=seed)
            if finish_part is not None:
                sub = finish_part(sub, pts[idx])
            tours.append(_remap(sub, idx))
        return tours

    candidates = []
    split = _split_tour(one.order, nodes, vehicle, m, one.time_s)
    candidates.append(("tour-split", plan_parts(split)))
    if m <= len(pts) <= ortools_max_points:
        cost = _cost_matrix_s(nodes, vehicle)   # small: at most ortools_max_points + 1 nodes
        scales = [1.0] * m
        for rnd in range(2):
            parts = _ortools_parts(cost, m, scales, seed=seed,
                                   solution_limit=solution_limit)
            if parts is None:
                break
            parts_v = [[i - 1 for i in p] for p in parts]
            tours = plan_parts(parts_v)
            candidates.append((f"ortools-{rnd}", tours))
            # calibrate: planned time / estimated cruise time, per UAV
            new = []
            for p, t in zip(parts, tours):
                s = [0] + p + [0]
                est = sum(cost[s[i], s[i + 1]] for i in range(len(s) - 1))
                new.append(t.time_s / est if est > 0 and t.time_s > 0 else 1.0)
            scales = new
    name, tours = min(candidates, key=lambda c: max(t.time_s for t in c[1]))
    makespan = max(t.time_s for t in tours)
    status = (PlannerStatus.EXACT if all(t.status == PlannerStatus.EXACT for t in tours)
              else PlannerStatus.APPROXIMATE)
    out = []
    for k, t in enumerate(tours):
        notes = dict(t.notes)
        notes.update({"partition_method": name, "one_uav_time_s": one.time_s})
        out.append(replace(t, notes=notes, status=t.status if t.status != PlannerStatus.EXACT
                           else status, uav_index=k))
    return FleetPlan(tours=out, mode="partition", start_offsets_s=[0.0] * m,
                     revisit_period_s=makespan)


# --------------------------------------------------------------------------- the decision

def plan(vantage, terrain, vehicle, limits: Limits, *, plan_one: Callable, uavs: int = 1,
         fleet: str = "shared-loop", seed: int = 0, repair_paths: bool = True) -> FleetPlan:
    """The fleet stage, for both kinds of vehicle: tours for ``uavs`` UAVs from
    ``plan_one`` (a planner of the tours registry).

    Fixed wing: :func:`fixed_wing_fleet`. Multirotor: one tour (``single``), a time-balanced
    :func:`partition`, or one loop shared evenly spaced (:func:`shared_loop`); a shared loop
    is made safe (``repair_paths``: detours around obstacles and no-fly zones) before it is
    shared, so that its timing, and so the spacing of the UAVs along it, includes them."""
    if isinstance(vehicle, FixedWing):
        return fixed_wing_fleet(vantage, terrain, vehicle, limits, plan_one=plan_one,
                                uavs=uavs, fleet=fleet, seed=seed)
    points = vantage.points_m
    home = home_pose_m(terrain, vantage)
    if uavs == 1:
        return single(plan_one(points, home, vehicle, limits, seed=seed))
    if fleet == "partition":
        return partition(points, home, uavs, plan_one, vehicle, limits, seed=seed,
                         finish_part=_repairer(terrain, vehicle, limits) if repair_paths
                         else None)
    tour = plan_one(points, home, vehicle, limits, seed=seed)
    if repair_paths:
        from .safety.repair import KeepOut, repair_tour
        tour, _ = repair_tour(tour, terrain.home_xy_m, KeepOut.build(terrain, vehicle, limits),
                              vehicle, points, detour_sample_m=loop_sample_step_m(tour))
    # straight transits to and from the loop: quicker (3 UAVs on a 260 m x 180 m box: 421 s
    # against 639 s along the loop). Transits along the loop once came within 0.3 m in the
    # simulator, while it still circled back for overshot waypoints and so drifted off the
    # planned timing; since it tracks legs and turns on arcs they keep 44 m there too
    return shared_loop(tour, uavs, vehicle, limits, transit="straight")


def _repairer(terrain, vehicle, limits: Limits) -> Callable:
    """``finish_part`` for :func:`partition`: a part's tour with its blocked legs repaired,
    so that the candidate splits are compared by the time they will fly, detours included
    (the pipeline's repair then finds nothing left to do; the path certificate still judges
    the written missions)."""
    from .safety.repair import KeepOut, repair_tour
    keep_out = KeepOut.build(terrain, vehicle, limits)

    def finish(tour: Tour, points_m: np.ndarray) -> Tour:
        return repair_tour(tour, terrain.home_xy_m, keep_out, vehicle, points_m)[0]
    return finish


# --------------------------------------------------------------------------- fixed wing

def fixed_wing_fleet(vantage, terrain, vehicle: FixedWing, limits: Limits, *,
                     plan_one: Callable, uavs: int = 1, fleet: str = "shared-loop",
                     seed: int = 0) -> FleetPlan:
    """The fleet for a fixed wing.

    Checks the vehicle against the area (:func:`check_fixed_wing_feasible`). The aircraft is
    launched on a heading towards the area (or the nearest one whose straight climb-out is
    clear) and climbs straight to the lowest vantage altitude; every tour starts and ends at
    the top of that climb on the launch heading (:func:`climb_out_top_m`), and ends with the
    turn back onto the landing glide (:func:`with_landing`). ``fleet='partition'``:
    ``fleet.partition`` split by mission time. Otherwise, several disjoint areas and ``uavs``
    ≥ their number: one UAV per area (``per-area``); else one loop over everything, flown by
    one UAV (``single``) or shared by all evenly spaced (``fleet.shared_loop``)."""
    from .tours.fixedwing.planners import (check_fixed_wing_feasible, climb_out_top_m,
                                           default_home_heading_rad, with_landing)

    check_fixed_wing_feasible(terrain, vehicle, limits)
    pts = vantage.points_m
    launch = home_pose_m(terrain, vantage)
    climb_agl = float(launch[2])
    heading = default_home_heading_rad(pts, launch)
    if terrain.no_fly or terrain.obstacles or not terrain.is_flat:
        # the take-off climbs straight ahead: point it where the climb-out is clear
        from .safety.repair import KeepOut, safe_take_off_heading_rad
        heading = safe_take_off_heading_rad(terrain.home_xy_m, climb_agl, heading,
                                            KeepOut.build(terrain, vehicle, limits), vehicle)
    top_xy = climb_out_top_m(terrain.home_xy_m, climb_agl, heading, vehicle)
    # the tour's altitudes are above the ground below them: the top's, from the climb's AMSL
    top_agl = climb_agl + float(terrain.ground_amsl(*terrain.home_xy_m)) - \
        float(terrain.ground_amsl(*top_xy))
    home = np.array([top_xy[0], top_xy[1], top_agl])
    fleet_plan = _fixed_wing_fleet_from(vantage, terrain, vehicle, limits, plan_one, uavs,
                                        fleet, seed, home, heading)
    return replace(fleet_plan, tours=[with_landing(t, home, heading, vehicle)
                                      for t in fleet_plan.tours])


def _fixed_wing_fleet_from(vantage, terrain, vehicle, limits, plan_one, uavs, fleet, seed,
                           home, heading) -> FleetPlan:
    """The fleet of tours anchored at ``home`` (the climb-out top) on ``heading``."""
    from .tours.fixedwing.planners import area_labels

    pts = vantage.points_m

    def one(p, h, v, lim, *, seed=0):
        return plan_one(p, h, v, lim, seed=seed, home_heading_rad=heading)

    if fleet == "partition" and uavs > 1:
        return partition(pts, home, uavs, one, vehicle, limits, seed=seed)
    areas = list(getattr(terrain, "areas", []) or [])
    if len(areas) > 1 and uavs >= len(areas):
        labels = area_labels(pts[:, :2], areas)
        tours = []
        for a in range(len(areas)):
            idx = np.flatnonzero(labels == a)
            if len(idx) == 0:
                continue
            tours.append(_remap(one(pts[idx], home, vehicle, limits, seed=seed), idx))
        return FleetPlan(tours=tours, mode="per-area", start_offsets_s=[0.0] * len(tours),
                         revisit_period_s=max(t.time_s for t in tours))
    tour = one(pts, home, vehicle, limits, seed=seed)
    if uavs <= 1:
        return single(tour)
    return shared_loop(tour, uavs, vehicle, limits)
