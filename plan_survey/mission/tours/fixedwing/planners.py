"""Fixed-wing tours (§5.2.2.2): closed Dubins loops from home through the δ-neighbourhood of
every vantage point, for a vehicle at constant speed with minimum turn radius ρ.

Planners (each ``plan(points_m (n, 3), home_m (3,), vehicle: FixedWing, limits, *, seed=0,
home_heading_rad=0.0) -> Tour``; the loop starts and ends at home with the home heading, so it
can be flown again and again):

- ``alternating`` — Savla, Frazzoli & Bullo (2008): a short Euclidean TSP order
  (``etsp.solve_etsp``: the fast-tsp Or-opt/Lin–Kernighan search, exact below 21 nodes —
  faster than OR-Tools' routing solver at equal quality for plain ETSP), every other leg
  straight, the others Dubins paths;
- ``spiral`` — the chain of nested convex hulls, anticlockwise, headings along the chain;
- ``csa`` — clustered spiral-alternating (the thesis's proposal, [256]): clusters by the rule
  of :func:`dtsp.cluster_points` (single linkage at 2ρ, clusters wider than 8ρ split by
  2-means), a spiral inside each cluster, clusters in Euclidean TSP order joined by straight
  legs (alternating rule), Dubins paths elsewhere; the split extent is tried at 4, 8, 16ρ
  and unsplit, the shortest kept;
- ``best`` — a Dubins TSP with neighbourhoods solver (:class:`dtsp.DTSPNSolver`): headings and
  entry points inside the δ/2-discs by dynamic programming, the sequence improved by 2-opt and
  Or-opt scored on Dubins lengths, iterated local search; started from the ETSP and the spiral
  orders, the shorter kept;
- :func:`plan_auto` — runs all four and returns the shortest (``notes['candidates_m']``).

The flown path is the chain of Dubins paths between consecutive poses. ``Tour.path_m`` samples
it every ≤ ρ/10 (and at every segment junction); the altitude goes linearly along each leg
from one vantage altitude to the next (home: ``home_m[2]``). Waypoints follow the rule of
:func:`path_waypoints` (docs/fixed-wing.md): a waypoint at every junction of an arc and a
straight segment, and along arcs every ≤ 30° of turn, so that an autopilot flying straight
between consecutive waypoints stays within ρ(1 − cos 15°) ≈ 0.034ρ of the arc.

Vantage waypoints are placed where the path passes (within δ/2 of the vantage point for the
``best`` planner, at the point itself for the others) and carry ``acceptance_radius_m`` =
δ − that offset, so reaching a waypoint's acceptance circle implies passing within δ of its
vantage point. Status: EXACT when sampling the path finds every vantage point within δ,
INFEASIBLE otherwise (``notes['missed']`` lists them).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from ....errors import InputError
from ....models import FixedWing, Limits
from . import dtsp, dubins
from .dubins import ARC_WAYPOINT_STEP_RAD, path_waypoints  # noqa: F401 (re-export)
from ...types import PlannerStatus, Tour, TourWaypoint

#: margin (m) by which a loop may leave the area's bounding box while turning
DEFAULT_TURN_MARGIN_M = 100.0


# --------------------------------------------------------------------------- cycle planners
# Each works on discs (centres (n, 2), radii (n,)) and an optional anchor pose (home) that
# becomes node n, and returns a dtsp.DTSPNResult (seq over node indices, poses in seq order).

def _anchor_seq(n: int, order: Sequence[int], has_anchor: bool) -> list[int]:
    order = [int(i) for i in order]
    if has_anchor:
        k = order.index(n)
        return order[k:] + order[:k]
    return order


def alternating_cycle(centres_m, radii_m, rho_m: float, *, anchor_pose=None, seed: int = 0,
                      order: Sequence[int] | None = None) -> dtsp.DTSPNResult:
    """Alternating algorithm on the disc centres (radii unused: it visits the centres)."""
    c = np.asarray(centres_m, float).reshape(-1, 2)
    n = len(c)
    nodes = c if anchor_pose is None else np.vstack([c, np.asarray(anchor_pose, float)[:2]])
    if order is None:
        order = dtsp.etsp_cycle(nodes, start=n if anchor_pose is not None else 0)
    seq = _anchor_seq(n, order, anchor_pose is not None)
    h, _ = dtsp.alternating_headings(nodes[seq], fixed_first=None if anchor_pose is None
                                     else float(anchor_pose[2]))
    poses = np.column_stack([nodes[seq], h])
    return dtsp.DTSPNResult(seq, poses, dtsp.poses_length(poses, rho_m))


def _spiral_headings(xy_seq: np.ndarray, anchor_heading: float | None) -> np.ndarray:
    h = dtsp.tangent_headings(xy_seq, closed=True)
    if anchor_heading is not None:
        h[0] = anchor_heading
    return h


def spiral_cycle(centres_m, radii_m, rho_m: float, *, anchor_pose=None, seed: int = 0) -> dtsp.DTSPNResult:
    """Spiral algorithm: nested convex hulls from the outside in, entered near home."""
    c = np.asarray(centres_m, float).reshape(-1, 2)
    n = len(c)
    entry = c.mean(axis=0) if anchor_pose is None else np.asarray(anchor_pose, float)[:2]
    order = dtsp.spiral_order(c, entry)
    if anchor_pose is not None:
        nodes = np.vstack([c, np.asarray(anchor_pose, float)[:2]])
        seq = [n] + order
        h = _spiral_headings(nodes[seq], float(anchor_pose[2]))
    else:
        nodes, seq = c, order
        h = _spiral_headings(nodes[seq], None)
    poses = np.column_stack([nodes[seq], h])
    return dtsp.DTSPNResult(seq, poses, dtsp.poses_length(poses, rho_m))


#: cluster extents tried by the CSA planner, in units of ρ (inf: single linkage only)
CSA_EXTENTS = (4.0, 8.0, 16.0, math.inf)


def csa_cycle(centres_m, radii_m, rho_m: float, *, anchor_pose=None, seed: int = 0,
              extents: Sequence[float] = CSA_EXTENTS) -> dtsp.DTSPNResult:
    """Clustered spiral-alternating: spiral per cluster, clusters in ETSP order of their
    centroids, each inter-cluster leg flown straight (both end headings along it).

    Clustering rule (:func:`dtsp.cluster_points`): single linkage at 2ρ, then clusters wider
    than E·ρ split by 2-means; E is tried in ``extents`` and the shortest tour kept
    (``notes['extent_rho']``)."""
    best = None
    for e in extents:
        res = _csa_cycle_one(centres_m, rho_m, anchor_pose=anchor_pose, seed=seed, extent=e)
        if best is None or res.length_m < best.length_m - 1e-9:
            best = res
    return best


def _csa_cycle_one(centres_m, rho_m, *, anchor_pose, seed, extent) -> dtsp.DTSPNResult:
    c = np.asarray(centres_m, float).reshape(-1, 2)
    n = len(c)
    if n == 0:
        return spiral_cycle(c, None, rho_m, anchor_pose=anchor_pose, seed=seed)
    labels = dtsp.cluster_points(c, rho_m, seed=seed, max_extent_factor=extent)
    ids = np.unique(labels)
    cent = np.array([c[labels == i].mean(axis=0) for i in ids])
    if anchor_pose is not None:
        cnodes = np.vstack([cent, np.asarray(anchor_pose, float)[:2]])
        corder = dtsp.etsp_cycle(cnodes, start=len(ids))[1:]
        cur = np.asarray(anchor_pose, float)[:2]
    else:
        corder = dtsp.etsp_cycle(cent, start=0)
        cur = cent[corder[-1]]
    seq: list[int] = []
    straight_into: set[int] = set()      # positions in seq entered by a straight leg
    for ci in corder:
        members = np.flatnonzero(labels == ids[ci])
        local = dtsp.spiral_order(c[members], cur)
        if seq:
            straight_into.add(len(seq))
        seq.extend(int(members[j]) for j in local)
        cur = c[seq[-1]]
    if anchor_pose is None and len(corder) > 1:
        straight_into.add(0)             # the closing leg joins the last cluster to the first
    nodes = c if anchor_pose is None else np.vstack([c, np.asarray(anchor_pose, float)[:2]])
    if anchor_pose is not None:
        seq = [n] + seq
        straight_into = {p + 1 for p in straight_into}
    xy = nodes[seq]
    h = dtsp.tangent_headings(xy, closed=True)
    k = len(seq)
    for p in sorted(straight_into):
        a, b = (p - 1) % k, p
        d = xy[b] - xy[a]
        if np.hypot(*d) > 0:
            h[a] = h[b] = math.atan2(d[1], d[0])
    if anchor_pose is not None:
        h[0] = float(anchor_pose[2])
    poses = np.column_stack([xy, h])
    return dtsp.DTSPNResult(seq, poses, dtsp.poses_length(poses, rho_m),
                            notes={"clusters": len(ids), "extent_rho": extent})


#: above this many points the best planner starts from the ETSP order only (the spiral start
#: rarely wins on large sets and doubles the local-search time)
SPIRAL_START_MAX_POINTS = 200


#: points whose distances across the pass heading differ by more than this (m) are on
#: different lanes (a strip cover's lane is one line; points moved onto the area leave it)
LANE_GAP_M = 5.0


def lane_order(centres_m, heading_rad: float) -> list[int]:
    """Serpentine order of the points in lanes along ``heading_rad`` (radians from east):
    lanes by their distance across the heading (a gap over :data:`LANE_GAP_M` starts the
    next), each flown along the heading, the next back — a start order for the DTSPN search
    of a fixed wing's rectangle plan, which then improves it (a racetrack start, every other
    lane out and the rest back, measured no better on Katoomba: the points the generator
    moved onto the area leave their lanes)."""
    c = np.asarray(centres_m, float).reshape(-1, 2)
    along = c @ np.array([math.cos(heading_rad), math.sin(heading_rad)])
    across = c @ np.array([-math.sin(heading_rad), math.cos(heading_rad)])
    order = np.argsort(across, kind="stable")
    lanes, cur = [], [int(order[0])] if len(order) else []
    for a, b in zip(order[:-1], order[1:]):
        if across[b] - across[a] > LANE_GAP_M:
            lanes.append(cur)
            cur = []
        cur.append(int(b))
    if cur:
        lanes.append(cur)
    out = []
    for k, lane in enumerate(lanes):
        lane.sort(key=lambda i: along[i] if k % 2 == 0 else -along[i])
        out.extend(lane)
    return out


def best_cycle(centres_m, radii_m, rho_m: float, *, anchor_pose=None, seed: int = 0,
               keep_out=None, pass_heading_rad=None, lead_m: float = 0.0,
               **solver_kw) -> dtsp.DTSPNResult:
    """DTSPN solver started from the ETSP order and (up to 200 points) from the spiral
    order; the shorter. ``keep_out`` (:class:`.keep_out.LegKeepOut`): legs whose Dubins
    paths meet it are penalised in the search; ``pass_heading_rad``: every vantage point
    passed on that heading or its reverse, legs costed with straight leads of ``lead_m``
    (:class:`dtsp.DTSPNSolver`)."""
    c = np.asarray(centres_m, float).reshape(-1, 2)
    n = len(c)
    nodes = c if anchor_pose is None else np.vstack([c, np.asarray(anchor_pose, float)[:2]])
    starts = {"etsp": dtsp.etsp_cycle(nodes, start=n if anchor_pose is not None else 0)}
    if n <= SPIRAL_START_MAX_POINTS:
        entry = c.mean(axis=0) if anchor_pose is None else np.asarray(anchor_pose, float)[:2]
        sp = dtsp.spiral_order(c, entry)
        starts["spiral"] = ([n] + sp) if anchor_pose is not None else sp
    if pass_heading_rad is not None and n > 1:
        lanes = lane_order(c, pass_heading_rad)
        starts["lanes"] = ([n] + lanes) if anchor_pose is not None else lanes
    solver = dtsp.DTSPNSolver(c, radii_m, rho_m, anchor_pose=anchor_pose, seed=seed,
                              keep_out=keep_out, pass_heading_rad=pass_heading_rad,
                              lead_m=lead_m)
    res = solver.solve(list(starts.values()), **solver_kw)
    res.notes["start"] = list(starts)[res.notes.get("best_start", 0)]
    return res


# --------------------------------------------------------------------------- path and tour

def sharp_turns(path_m: np.ndarray, rho_m: float, *, window_factor: float = 2.0,
                threshold_rad: float = math.pi / 2) -> int:
    """Number of sharp turns on a sampled closed path: places where the heading changes by
    more than ``threshold_rad`` (90°) within ``window_factor``·ρ (2ρ) of path length.
    Overlapping windows count once."""
    p = np.asarray(path_m, float)[:, :2]
    d = np.diff(p, axis=0)
    step = np.hypot(*d.T)
    keep = step > 1e-9
    d, step = d[keep], step[keep]
    if len(d) < 2:
        return 0
    h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    s = np.concatenate([[0.0], np.cumsum(step)])[:-1]
    win = window_factor * rho_m
    j = np.searchsorted(s, s + win, side="right") - 1
    change = np.abs(h[j] - h)
    flagged = np.flatnonzero(change > threshold_rad)
    count, end = 0, -math.inf
    for i in flagged:
        if s[i] > end:
            count += 1
            end = s[j[i]]
        else:
            end = max(end, s[j[i]])
    return count


def _coverage_missed(path_xy: np.ndarray, points_xy: np.ndarray, delta_m: float) -> list[int]:
    if len(points_xy) == 0:
        return []
    dist, _ = cKDTree(path_xy).query(points_xy)
    return [int(i) for i in np.flatnonzero(dist > delta_m * (1 + 1e-9) + 1e-9)]


def _straight_samples(q, length_m: float, step_m: float) -> np.ndarray:
    """Poses every ≤ ``step_m`` along a straight of ``length_m`` from pose ``q`` (end left out)."""
    k = max(1, int(math.ceil(length_m / step_m - 1e-9)))
    t = np.arange(k) * (length_m / k)
    return np.column_stack([q[0] + t * math.cos(q[2]), q[1] + t * math.sin(q[2]),
                            np.full(k, q[2])])


def _leg_geometry(q0, q1, rho_m: float, step_m: float, lead_out_m: float, lead_in_m: float):
    """One leg q0 → q1: (samples (k, 3) from q0, end left out; shaping waypoints (w, 2);
    their arc lengths (w,); the leg's length m; which waypoints end a lead (w,) bool). With
    leads: straight ``lead_out_m`` on q0's heading, the Dubins path, straight ``lead_in_m``
    into q1 on its heading — unless the Dubins path is itself one straight (a pass already
    in line)."""
    dp = dubins.shortest_path(q0, q1, rho_m)
    L = dp.length_m
    straight = L <= float(np.hypot(*(np.asarray(q1[:2]) - np.asarray(q0[:2])))) + 1e-6 * max(1.0, L)
    if (lead_out_m <= 0 and lead_in_m <= 0) or straight:
        samp = dp.sample(step_m, include_end=False) if L > 0 else np.asarray(q0, float)[None, :]
        sh, s_at = path_waypoints(q0, q1, rho_m)
        return samp, sh, s_at, L, np.zeros(len(sh), bool)
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    a = q0 + np.array([lead_out_m * math.cos(q0[2]), lead_out_m * math.sin(q0[2]), 0.0])
    b = q1 - np.array([lead_in_m * math.cos(q1[2]), lead_in_m * math.sin(q1[2]), 0.0])
    mid = dubins.shortest_path(a, b, rho_m)
    Lm = mid.length_m
    parts, wps, s_at, lead = [], [], [], []
    if lead_out_m > 0:
        parts.append(_straight_samples(q0, lead_out_m, step_m))
        wps.append(a[:2])
        s_at.append(lead_out_m)
        lead.append(True)
    parts.append(mid.sample(step_m, include_end=False) if Lm > 0 else a[None, :])
    sh, s_mid = path_waypoints(a, b, rho_m)
    wps.extend(sh)
    s_at.extend(lead_out_m + s_mid)
    lead.extend([False] * len(sh))
    if lead_in_m > 0:
        parts.append(_straight_samples(b, lead_in_m, step_m))
        wps.append(b[:2])
        s_at.append(lead_out_m + Lm)
        lead.append(True)
    return (np.vstack(parts), np.array(wps, float).reshape(-1, 2), np.array(s_at, float),
            lead_out_m + Lm + lead_in_m, np.array(lead, bool))


def build_tour(res: dtsp.DTSPNResult, points_m: np.ndarray, home_m: np.ndarray,
               vehicle: FixedWing, limits: Limits, planner: str, *, notes: dict | None = None,
               lead_m: float = 0.0) -> Tour:
    """Turn a solved cycle (anchor = home = node n first) into a Tour: dense path, waypoints,
    time at cruise speed, coverage status by sampling.

    ``lead_m`` > 0: every vantage pose is flown straight for ``lead_m`` before and after it
    (unless its legs are straight already), so that the heading at the pass — where a fixed
    camera's footprint is certified — is the pose's and not that of a turn cut short by the
    path follower (:func:`_leg_geometry`)."""
    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float).reshape(3)
    n = len(pts)
    rho = vehicle.min_turn_radius_m
    delta = limits.delta_m
    seq = list(res.seq)
    assert seq[0] == n, "the anchor (home) must be first"
    poses = np.vstack([res.poses, res.poses[:1]])
    alt = np.array([home[2] if v == n else pts[v, 2] for v in seq] + [home[2]])
    step = rho / 10.0
    path, wps = [], []
    speed_set = False
    total = 0.0
    for j in range(len(seq)):
        q0, q1 = poses[j], poses[j + 1]
        samp, sh, s_at, L, ends_lead = _leg_geometry(q0, q1, rho, step,
                                                     lead_m if j > 0 else 0.0,
                                                     lead_m if j + 1 < len(seq) else 0.0)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(samp[:, :2], axis=0).T))])
        frac = s / L if L > 0 else np.zeros(len(s))
        z = alt[j] + (alt[j + 1] - alt[j]) * np.clip(frac, 0, 1)
        path.append(np.column_stack([samp[:, :2], z]))
        for (x, y), sa, is_lead in zip(sh, s_at, ends_lead):
            za = alt[j] + (alt[j + 1] - alt[j]) * (sa / L if L > 0 else 0.0)
            wps.append(TourWaypoint(x_m=float(x), y_m=float(y), alt_m=float(za),
                                    speed_m_s=None if speed_set else vehicle.speed_m_s,
                                    pass_lead=bool(is_lead)))
            speed_set = True
        if j + 1 < len(seq):
            v = seq[j + 1]
            off = float(np.hypot(*(q1[:2] - pts[v, :2])))
            wps.append(TourWaypoint(x_m=float(q1[0]), y_m=float(q1[1]), alt_m=float(pts[v, 2]),
                                    vantage_index=int(v),
                                    speed_m_s=None if speed_set else vehicle.speed_m_s,
                                    acceptance_radius_m=max(delta - off, 1e-3 * delta)))
            speed_set = True
        total += L
    path.append(np.array([[home[0], home[1], home[2]]]))
    path_m = np.vstack(path)
    missed = _coverage_missed(path_m[:, :2], pts[:, :2], delta)
    status = PlannerStatus.EXACT if not missed else PlannerStatus.INFEASIBLE
    out_notes = {"rho_m": rho, "speed_m_s": vehicle.speed_m_s, "sample_step_m": step,
                 "waypoint_rule": "arc junctions + every <= 30 deg of turn",
                 "sharp_turns": sharp_turns(path_m, rho), "missed": missed,
                 "home_heading_rad": float(poses[0, 2])}
    if lead_m > 0:
        out_notes["pass_lead_m"] = float(lead_m)
    out_notes.update(res.notes)
    out_notes.update(notes or {})
    return Tour(path_m=path_m, waypoints=wps, order=[v for v in seq[1:]], length_m=float(total),
                time_s=float(total) / vehicle.speed_m_s, planner=planner, status=status,
                notes=out_notes)


def pass_heading_errors_deg(tour: Tour, heading_rad: float, lead_m: float) -> dict:
    """For each vantage waypoint of ``tour`` (vantage index -> degrees): the largest turn
    from ``heading_rad`` (modulo π: a rectangle turned by π is itself) of the written
    straight legs flown within ``lead_m`` before and after it (or up to the neighbouring
    vantage waypoint, or the tour's end); inf if those legs are not one pass (one of them
    turns more than 90° from the first)."""
    wps = tour.waypoints
    out = {}
    for k, w in enumerate(wps):
        if w.vantage_index is None:
            continue
        directions = []
        for step in (-1, 1):
            prev = np.array([w.x_m, w.y_m])
            run = 0.0
            j = k + step
            while 0 <= j < len(wps):
                q = np.array([wps[j].x_m, wps[j].y_m])
                d = (q - prev) if step > 0 else (prev - q)      # in the direction flown
                n = float(np.hypot(*d))
                if n > 1e-9:
                    directions.append(math.atan2(d[1], d[0]))
                run += n
                if run >= lead_m or wps[j].vantage_index is not None:
                    break
                prev = q
                j += step
        err = 0.0
        for a in directions:
            if abs(math.remainder(a - directions[0], 2 * math.pi)) > math.pi / 2:
                err = math.inf
                break
            err = max(err, abs(math.remainder(a - heading_rad, math.pi)))
        out[int(w.vantage_index)] = math.degrees(err)
    return out


def _check_fw(vehicle, name: str) -> None:
    if not isinstance(vehicle, FixedWing):
        raise InputError("vehicle", f"planner '{name}' is for a fixed-wing vehicle")


def _solve_cycle(plan_fn: Callable, points_xy, radii, rho: float, anchor, seed: int,
                 keep_out, pass_heading_rad=None, lead_m: float = 0.0) -> dtsp.DTSPNResult:
    """The planner's cycle; with ``keep_out`` (:class:`.keep_out.LegKeepOut`) a planner that
    can steer clear of it is given it, and every cycle gets ``notes['keep_out_legs']``, the
    number of its Dubins legs that meet it. ``pass_heading_rad``: only the DTSPN search can
    pass every point on a given heading (or its reverse)."""
    if pass_heading_rad is not None:
        if not plan_fn.keep_out_aware:
            raise InputError("planner", f"planner '{plan_fn.planner_name}' cannot pass the "
                                        "vantage points on the footprints' heading; "
                                        "rectangle footprints on a fixed wing plan with "
                                        "'best' (or 'auto')")
        return plan_fn.cycle_fn(points_xy, radii, rho, anchor_pose=anchor, seed=seed,
                                keep_out=keep_out, pass_heading_rad=pass_heading_rad,
                              lead_m=lead_m)
    if keep_out is not None and plan_fn.keep_out_aware:
        return plan_fn.cycle_fn(points_xy, radii, rho, anchor_pose=anchor, seed=seed,
                                keep_out=keep_out)
    res = plan_fn.cycle_fn(points_xy, radii, rho, anchor_pose=anchor, seed=seed)
    if keep_out is not None:
        res.notes["keep_out_legs"] = keep_out.legs_meeting(res.poses, rho)
    return res


def make_planner(cycle_fn: Callable, name: str, *, disc_fraction: float = 0.0) -> Callable:
    def plan(points_m: np.ndarray, home_m: np.ndarray, vehicle: FixedWing, limits: Limits, *,
             seed: int = 0, home_heading_rad: float = 0.0, keep_out=None,
             pass_heading_rad=None, lead_m: float = 0.0) -> Tour:
        _check_fw(vehicle, name)
        pts = np.asarray(points_m, float).reshape(-1, 3)
        home = np.asarray(home_m, float).reshape(3)
        rho = vehicle.min_turn_radius_m
        anchor = (float(home[0]), float(home[1]), float(home_heading_rad))
        radii = np.full(len(pts), disc_fraction * limits.delta_m)
        res = _solve_cycle(plan, pts[:, :2], radii, rho, anchor, seed, keep_out,
                           pass_heading_rad, lead_m)
        return build_tour(res, pts, home, vehicle, limits, name, lead_m=lead_m)

    plan.planner_name = name
    plan.__name__ = f"plan_{name}"
    plan.__doc__ = f"Fixed-wing '{name}' tour (see module docstring)."
    plan.cycle_fn = cycle_fn
    plan.disc_fraction = disc_fraction
    # only the DTSPN search can trade length against legs that meet a keep-out
    plan.keep_out_aware = cycle_fn is best_cycle
    return plan


plan_alternating = make_planner(alternating_cycle, "alternating")
plan_spiral = make_planner(spiral_cycle, "spiral")
plan_csa = make_planner(csa_cycle, "csa")
# entry points within δ/2 of each vantage point: the waypoint's acceptance radius δ/2 then
# still guarantees passing within δ
plan_best = make_planner(best_cycle, "best", disc_fraction=0.5)

FIXED_WING_PLANNERS: dict[str, Callable] = {
    "alternating": plan_alternating,
    "spiral": plan_spiral,
    "csa": plan_csa,
    "best": plan_best,
}


#: above this many points ``auto`` leaves out ``best`` (its local search grows faster than
#: n log n when points are denser than ρ: ~4 s at 1,000 points, a minute at 5,000)
AUTO_BEST_MAX_POINTS = 2000

#: above this many points (and while ``best`` runs) ``auto`` runs only ``spiral`` (a cheap
#: covering fallback) and ``best``: at 1,000 random points (ρ = 20 m) best is 2.2× shorter
#: than alternating and 2.5× shorter than CSA, and the three cheap planners cost ~1.8 s
AUTO_CHEAP_MAX_POINTS = 300


def plan_auto(points_m: np.ndarray, home_m: np.ndarray, vehicle: FixedWing, limits: Limits, *,
              seed: int = 0, home_heading_rad: float = 0.0,
              planners: Sequence[str] = ("alternating", "spiral", "csa", "best"),
              keep_out=None, pass_heading_rad=None, lead_m: float = 0.0) -> Tour:
    """Run the named planners and return the shortest tour that covers every point
    (``notes['candidates_m']`` records each cycle length). With ``keep_out``
    (:class:`.keep_out.LegKeepOut`) ``best`` steers clear of it and the cycles are ranked by
    length plus ``keep_out.penalty_m`` per leg that meets it. Above ``AUTO_BEST_MAX_POINTS``
    points ``best`` is left out; between ``AUTO_CHEAP_MAX_POINTS`` and it, only ``spiral``
    and ``best`` run (the others never won there in our measurements).

    Only the cycles are computed for every planner (the tour length is the cycle length);
    the dense path, waypoints and coverage check are built for the shortest one, and for
    the next shortest only if that one fails the coverage check. The ETSP order is shared
    between planners (``dtsp.etsp_cycle`` memo).

    ``pass_heading_rad`` (rectangle footprints of a camera fixed to the airframe): only
    ``best`` runs, every point passed on that heading or its reverse, with straight leads of
    ``lead_m`` either side (:func:`build_tour`); its two headings a node keep the search
    cheap at any size, so it is not left out above ``AUTO_BEST_MAX_POINTS``."""
    _check_fw(vehicle, "auto")
    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float).reshape(3)
    n = len(pts)
    if pass_heading_rad is not None:
        planners = ["best"]
    elif n > AUTO_BEST_MAX_POINTS:
        planners = [p for p in planners if p != "best"] or ["csa"]
    elif n > AUTO_CHEAP_MAX_POINTS and "best" in planners:
        planners = [p for p in planners if p in ("spiral", "best")]
    rho = vehicle.min_turn_radius_m
    anchor = (float(home[0]), float(home[1]), float(home_heading_rad))
    cycles = {}
    for name in planners:
        fn = FIXED_WING_PLANNERS[name]
        radii = np.full(n, fn.disc_fraction * limits.delta_m)
        cycles[name] = _solve_cycle(fn, pts[:, :2], radii, rho, anchor, seed, keep_out,
                                    pass_heading_rad, lead_m)

    def cost(k):
        meets = cycles[k].notes.get("keep_out_legs", 0) if keep_out is not None else 0
        return cycles[k].length_m + (keep_out.penalty_m * meets if meets else 0.0)
    ranked = sorted(cycles, key=lambda k: (cost(k), list(planners).index(k)))
    t = None
    for name in ranked:
        t = build_tour(cycles[name], pts, home, vehicle, limits, name, lead_m=lead_m)
        if t.status is PlannerStatus.EXACT:
            break
    else:
        name = ranked[0]
        t = build_tour(cycles[name], pts, home, vehicle, limits, name, lead_m=lead_m)
    notes = dict(t.notes)
    notes["candidates_m"] = {k: float(v.length_m) for k, v in cycles.items()}
    notes["chosen"] = name
    return Tour(path_m=t.path_m, waypoints=t.waypoints, order=t.order, length_m=t.length_m,
                time_s=t.time_s, planner=f"auto:{name}", status=t.status, notes=notes)


# --------------------------------------------------------------------------- validation

def check_fixed_wing_feasible(terrain_or_region_bounds, vehicle: FixedWing, limits: Limits, *,
                              margin_m: float = DEFAULT_TURN_MARGIN_M) -> None:
    """Raise InputError unless a fixed wing can fly loops over the area.

    Accepts a Terrain (its region's bounds), a shapely geometry, or bounds
    (min_x, min_y, max_x, max_y) in metres. Rules: speed and turn radius > 0; and a full
    turn circle (diameter 2ρ) must fit inside the area's bounding box grown by ``margin_m``
    on every side (default 100 m: how far the aircraft may stray outside the area while
    turning), i.e. 2ρ ≤ min(width, height) + 2·margin.
    """
    if not isinstance(vehicle, FixedWing):
        return
    if not vehicle.speed_m_s > 0:
        raise InputError("speed_m_s", f"speed must be positive, got {vehicle.speed_m_s} m/s")
    rho = vehicle.min_turn_radius_m
    if not (rho > 0 and math.isfinite(rho)):
        raise InputError("turn_radius_m", f"turn radius must be positive, got {rho} m")
    b = terrain_or_region_bounds
    if hasattr(b, "region"):
        b = b.region
    if hasattr(b, "bounds"):
        b = b.bounds
    minx, miny, maxx, maxy = (float(v) for v in b)
    width, height = maxx - minx, maxy - miny
    limit = min(width, height) + 2.0 * margin_m
    if 2.0 * rho > limit:
        raise InputError("turn_radius_m",
                         f"turn radius {rho:.1f} m is too large: a full turn (diameter "
                         f"{2 * rho:.1f} m) does not fit in the area's {width:.0f} m x "
                         f"{height:.0f} m bounds plus a {margin_m:.0f} m margin")


def default_home_heading_rad(points_m: np.ndarray, home_m: np.ndarray) -> float:
    """Heading from home towards the centroid of the vantage points (0 if none or on top):
    the loop starts and ends with the aircraft pointing at the area."""
    pts = np.asarray(points_m, float).reshape(-1, 3)
    if len(pts) == 0:
        return 0.0
    d = pts[:, :2].mean(axis=0) - np.asarray(home_m, float)[:2]
    return float(math.atan2(d[1], d[0])) if np.hypot(*d) > 1e-9 else 0.0


def area_labels(points_xy: np.ndarray, areas) -> np.ndarray:
    """Index of the area (polygon) each point lies in, or the nearest one."""
    import shapely

    pts = shapely.points(np.asarray(points_xy, float).reshape(-1, 2))
    if len(areas) <= 1:
        return np.zeros(len(pts), int)
    dist = np.column_stack([shapely.distance(a, pts) for a in areas])
    return np.argmin(dist, axis=1)


def climb_out_top_m(home_xy_m, climb_to_agl_m: float, heading_rad: float,
                    vehicle: FixedWing) -> np.ndarray:
    """(x, y) where a straight climb from the launch point on ``heading_rad`` at the climb
    gradient v_ver / v reaches ``climb_to_agl_m`` above the launch point's ground."""
    run = climb_to_agl_m * vehicle.speed_m_s / vehicle.v_ver_m_s
    return np.asarray(home_xy_m, float)[:2] + run * np.array([math.cos(heading_rad),
                                                               math.sin(heading_rad)])


def with_landing(tour: Tour, top_m: np.ndarray, heading_rad: float,
                 vehicle: FixedWing) -> Tour:
    """The tour (which starts and ends at the climb-out top ``top_m`` on the launch heading)
    with the top as its last waypoint, then a Dubins turn back onto the reverse heading through
    the same point, so that the landing glide home retraces the climb-out line; its length and
    time at cruise speed added. A tour that does not end at the top is returned unchanged."""
    if len(tour.path_m) == 0 or float(np.hypot(*(tour.path_m[-1][:2] - top_m[:2]))) > 1.0:
        return tour
    rho = vehicle.min_turn_radius_m
    q0 = (float(top_m[0]), float(top_m[1]), float(heading_rad))
    q1 = (q0[0], q0[1], float(heading_rad + math.pi))
    turn = dubins.shortest_path(q0, q1, rho)
    shaping, _ = path_waypoints(q0, q1, rho)
    alt = float(top_m[2])
    top_wp = TourWaypoint(x_m=q0[0], y_m=q0[1], alt_m=alt)
    wps = [*tour.waypoints, top_wp,
           *(TourWaypoint(x_m=float(x), y_m=float(y), alt_m=alt) for x, y in shaping), top_wp]
    samples = turn.sample(rho / 10.0, include_end=True)
    path = np.vstack([tour.path_m, np.column_stack([samples[:, :2], np.full(len(samples),
                                                                            alt)])])
    return replace(tour, waypoints=wps, path_m=path, length_m=tour.length_m + turn.length_m,
                   time_s=tour.time_s + turn.length_m / vehicle.speed_m_s,
                   take_off_top_m=np.array([q0[0], q0[1], alt]))
