"""Multirotor surveillance tours: SOM + cubic Bézier curves minimising travel time (§5.3.2.2).

``plan_som`` follows Algorithm 4 of the thesis (after Faigl & Váňa's unsupervised-learning
surveillance planner):

1. a ring of 2n neurons on a small circle around home (home is a target with δ = 0);
2. epochs over the targets in a seeded random order: the winner is the nearest neuron not
   yet a winner in this epoch, its alternate location s_p is where the segment
   winner→target enters the target's δ-sphere, and the winner and its ring neighbours move
   by ν' = ν + μ·f(σ, d)·(s_p − ν), f = exp(−d²/σ²) for ring distance d < 0.2M (eq. 5.14,
   5.15); σ = 12.41n + 0.6, μ = 0.5, σ ← (1 − η)σ with η = 0.1, at most 100 epochs,
   early stop once every winner lies inside its δ-neighbourhood;
3. non-winners are removed: the winners' ring order is the visiting order;
4. Local Iterative Optimisation (LIO) of the headings (θ_i, ψ_i) and tangent lengths
   (l_a^i, l_b^i) of the G1 Bézier chain through the waypoints, minimising the travel
   time of the velocity profile (mission/tours/multirotor/velocity.py).

Engineering additions (documented, switchable): the SOM order is polished by 2-opt/Or-opt
on the targets (``polish``), the waypoints are seated at the alternate locations of the
straight-line tour before LIO, and LIO also moves each waypoint inside its δ-ball (the
neighbourhood is a free region: thesis §5.3.2.2, CETSP). Waypoints are kept within
``ball_fraction``·δ of their targets so that an autopilot accepting a waypoint within
δ − |w − p| of it is still within δ of the vantage point; the default
:data:`DEFAULT_BALL_FRACTION` leaves the autopilot a quarter of δ to track the path.

Geometry is planned in (x, y, alt AGL) as the autopilot flies a terrain-relative altitude;
on flat ground this is the metric 3-D frame.

``plan_tos`` is the thesis's time-optimal-strategy baseline: Euclidean TSP order, straight
legs, stopping at every vantage point.
"""
from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np

from ....errors import InputError
from ....models import Limits, Multirotor
from . import _som_kernels as K
from .bezier import angles_from_headings, control_points, headings_from_angles, sample_chain
from ...types import PlannerStatus, Tour, TourWaypoint
from .velocity import kinematic_limits, speed_profile, straight_leg_clock_s, straight_leg_time_s

#: waypoints within this fraction of δ of their vantage points: the acceptance radius left,
#: (1 − f)·δ, is the autopilot's tracking margin. 0.9 left 0.2 m at δ = 2 m, and the
#: simulated multirotor overshot such spheres at 9.5 m/s and circled back (flown lap 1.29x
#: the planned time on the Katoomba example); 0.75 costs 0.3-0.6 % of planned time and
#: brought the flown lap to 1.12x (1.20x on the test box)
DEFAULT_BALL_FRACTION = 0.75

#: Algorithm 4 parameters
SOM_GAIN = (12.41, 0.6)
SOM_MU = 0.5
SOM_ETA = 0.1
SOM_MAX_EPOCHS = 100

#: commanded speeds are multiples of this fraction of v_hor, rounded down (and ≥ 1 step)
SPEED_QUANTUM_FRACTION = 0.05
#: minimum speed quantum (m/s)
SPEED_QUANTUM_MIN_M_S = 0.1


# the compiled kernels a baseline planner can build on (bench/multirotor_baselines.py's EA)
seat_waypoints = K.seat_waypoints
clamp_headings_z = K.clamp_headings_z
chain_time = K.chain_time

def _check_inputs(points_m, home_m, vehicle):
    if not isinstance(vehicle, Multirotor):
        raise InputError("vehicle",
                         f"the SOM-Bézier planner needs a multirotor, got {vehicle.kind}")
    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float).reshape(3)
    bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
    if len(bad):
        raise InputError("vantage points", "coordinates are not finite", int(bad[0]))
    if not np.isfinite(home).all():
        raise InputError("home", "coordinates are not finite")
    return pts, home


def _som_order(targets, radii, rng, n_neurons_factor=2.0):
    """Run Algorithm 4 on targets (row 0 home); return visiting order (starts at 0) and
    the winner positions (n, 3)."""
    n = len(targets)
    M = max(int(round(n_neurons_factor * n)), n, 3)
    perms = np.empty((SOM_MAX_EPOCHS, n), np.int64)
    for e in range(SOM_MAX_EPOCHS):
        perms[e] = rng.permutation(n)
    extent = float(np.max(np.linalg.norm(targets - targets[0], axis=1))) if n > 1 else 1.0
    r0 = max(0.1 * extent, 1e-3)
    gain0 = SOM_GAIN[0] * n + SOM_GAIN[1]
    winner, nu, epochs = K.som_adapt(targets, radii, perms, M, SOM_MU, SOM_ETA, gain0,
                                     targets[0].copy(), r0)
    order = np.argsort(winner, kind="stable")
    k0 = int(np.flatnonzero(order == 0)[0])
    order = np.roll(order, -k0)
    return order.astype(np.int64), nu[winner[order]], int(epochs)


#: above this many vantage points the SOM is replaced by a Hilbert-curve start order
SOM_MAX_POINTS = 2_000


def hilbert_order(targets: np.ndarray, bits: int = 16) -> np.ndarray:
    """Visiting order of the targets (row 0, home, first) along a Hilbert curve over their
    horizontal bounding square: O(n log n), nearby targets mostly consecutive."""
    xy = np.asarray(targets, float)[:, :2]
    lo = xy.min(axis=0)
    span = max(float((xy.max(axis=0) - lo).max()), 1e-9)
    side = (1 << bits) - 1
    x, y = (np.rint((xy - lo) / span * side).astype(np.int64)).T
    d = np.zeros(len(xy), np.int64)
    s_ = 1 << (bits - 1)
    while s_ > 0:
        rx = ((x & s_) > 0).astype(np.int64)
        ry = ((y & s_) > 0).astype(np.int64)
        d += s_ * s_ * ((3 * rx) ^ ry)
        flip = ry == 0
        swap_x = np.where(flip & (rx == 1), side - x, x)
        swap_y = np.where(flip & (rx == 1), side - y, y)
        x, y = np.where(flip, swap_y, swap_x), np.where(flip, swap_x, swap_y)
        s_ >>= 1
    order = np.argsort(d, kind="stable")
    k0 = int(np.flatnonzero(order == 0)[0])
    return np.roll(order, -k0).astype(np.int64)


def _neighbour_lists(P, wz, k=10):
    """The k nearest other targets of each target in the tour metric (cruise time with
    ``wz`` > 0, else Euclidean), nearest first: candidates from a k-d tree in the space
    with the vertical axis stretched by wz (the metric is within √2 of that norm)."""
    from scipy.spatial import cKDTree
    n = len(P)
    k = max(1, min(k, n - 1))
    sc = P * np.array([1.0, 1.0, wz if wz > 0 else 1.0])
    kk = min(2 * k + 1, n)
    _, idx = cKDTree(sc).query(sc, kk)
    idx = np.asarray(idx).reshape(n, kk)[:, 1:]
    d = P[idx] - P[:, None, :]
    if wz > 0:
        dist = np.maximum(np.linalg.norm(d[..., :2], axis=-1), wz * np.abs(d[..., 2]))
    else:
        dist = np.linalg.norm(d, axis=-1)
    o = np.argsort(dist, axis=1, kind="stable")[:, :k]
    return np.ascontiguousarray(np.take_along_axis(idx, o, 1), dtype=np.int64)


def _metric_cost(P, wz):
    """Closed-tour cost in the cruise-time metric (horizontal metres)."""
    d = np.diff(np.vstack([P, P[:1]]), axis=0)
    return float(np.maximum(np.linalg.norm(d[:, :2], axis=1), wz * np.abs(d[:, 2])).sum())


def _lk_order(targets, wz):
    """Short tour over the targets (row 0 first) in the cruise-time metric (wz > 0,
    vertical stretched by wz) or the Euclidean one (deterministic:
    :func:`.etsp.solve_tsp_matrix`)."""
    from ..etsp import solve_tsp_matrix

    n = len(targets)
    if n <= 3:
        return np.arange(n, dtype=np.int64)
    d = targets[:, None, :] - targets[None, :, :]
    if wz > 0:
        dist = np.maximum(np.linalg.norm(d[..., :2], axis=-1), wz * np.abs(d[..., 2]))
    else:
        dist = np.linalg.norm(d, axis=-1)
    return np.asarray(solve_tsp_matrix(dist, start=0), np.int64)


def initial_chain(W):
    """Catmull-Rom-like headings and tangent lengths a quarter of the adjacent chords."""
    nxt = np.roll(W, -1, axis=0)
    prv = np.roll(W, 1, axis=0)
    h = nxt - prv
    nh = np.linalg.norm(h, axis=1)
    fallback = nxt - W
    h[nh < 1e-9] = fallback[nh < 1e-9]
    h[np.linalg.norm(h, axis=1) < 1e-12] = np.array([1.0, 0.0, 0.0])
    th, ps = angles_from_headings(h)
    la = np.maximum(0.25 * np.linalg.norm(nxt - W, axis=1), 1e-2)
    lb = np.maximum(0.25 * np.linalg.norm(W - prv, axis=1), 1e-2)
    return th, ps, la, lb


def optimise_chain(W, P, R, lim, *, samples=16, sweeps=40):
    """LIO on a closed chain in tour order (index 0 home). Returns (W, θ, ψ, la, lb, time)."""
    W = np.ascontiguousarray(W, float).copy()
    th, ps, la, lb = initial_chain(W)
    tgrid = 0.5 * (1.0 - np.cos(np.pi * np.linspace(0.0, 1.0, samples + 1)))
    K.clamp_headings_z(W, th, ps, la, lb)
    t, _ = K.lio(W, np.ascontiguousarray(P, float), np.ascontiguousarray(R, float),
                 th, ps, la, lb, tgrid, np.asarray(lim, float), sweeps, 0.3, 0.4, 0.5, 1e-4,
                 -1e300, 1e300, True, -1.0)
    return W, th, ps, la, lb, t


def _samples_per_curve(ctrl, spacing_m=0.05, lo=32, hi=400):
    chord = np.linalg.norm(ctrl[:, 3] - ctrl[:, 0], axis=1) + np.linalg.norm(
        ctrl[:, 1] - ctrl[:, 0], axis=1) + np.linalg.norm(ctrl[:, 2] - ctrl[:, 3], axis=1)
    return np.clip(np.ceil(chord / spacing_m), lo, hi).astype(int)


def speed_quantum_m_s(vehicle: Multirotor) -> float:
    """Step of commanded speeds (m/s): 5 % of v_hor, at least 0.1 m/s."""
    return max(SPEED_QUANTUM_MIN_M_S, SPEED_QUANTUM_FRACTION * vehicle.v_hor_m_s)


def _flatten_curve(pos, tol_m):
    """Indices of samples of one curve kept as waypoints so that every sample lies within
    ``tol_m`` of the chord between kept neighbours (greedy, first and last kept)."""
    keep = [0]
    i = 0
    last = len(pos) - 1
    while i < last:
        j = last
        while j > i + 1:
            a, b = pos[i], pos[j]
            ab = b - a
            L2 = float(ab @ ab)
            mid = pos[i + 1:j]
            if L2 < 1e-18:
                dev = np.linalg.norm(mid - a, axis=1)
            else:
                tt = np.clip((mid - a) @ ab / L2, 0.0, 1.0)
                dev = np.linalg.norm(mid - (a + tt[:, None] * ab), axis=1)
            if dev.max(initial=0.0) <= tol_m:
                break
            j = (i + j) // 2 if j - i > 8 else j - 1
        keep.append(j)
        i = j
    return keep


def build_tour(ctrl, order_targets, targets_m, delta_m, vehicle, *, planner, status,
               wp_tolerance_m=None, notes=None) -> Tour:
    """Tour from a Bézier chain (curve i from waypoint i of ``order_targets``).

    ``order_targets[0]`` must be -1 (home); the others are vantage indices. Samples the
    chain densely, computes the rest-to-rest velocity profile, picks NAV_WAYPOINTs along
    the curves (chord deviation ≤ ``wp_tolerance_m``, default max(δ/2, 0.1 m): the
    autopilot smooths corners itself, and items are a scarce resource) and sets each
    waypoint's ``speed_m_s`` to the mean planned speed on the leg that ends at it
    (items.py emits DO_CHANGE_SPEED before that NAV_WAYPOINT, so it governs the leg into
    it), quantised down to :func:`speed_quantum_m_s`, only where the quantised value
    changes. Vantage waypoints carry ``vantage_index`` and an acceptance radius of
    δ − |w − p|.
    """
    ch = sample_chain(ctrl, _samples_per_curve(ctrl))
    pos = ch["pos"]
    prof = speed_profile(pos, vehicle, tangents=ch["tang"], curvature=ch["curv"])
    tol = max(delta_m / 2.0, 0.1) if wp_tolerance_m is None else wp_tolerance_m
    joint = ch["joint"]
    n = len(ctrl)
    q = speed_quantum_m_s(vehicle)
    idx_all = []  # (sample index, vantage index or None)
    for i in range(n):
        a, b = joint[i], joint[i + 1]
        keep = _flatten_curve(pos[a:b + 1], tol)
        for j in keep[1:]:
            k = a + j
            vi = None
            if j == b - a:  # the end of curve i is waypoint i+1
                tgt = order_targets[(i + 1) % n]
                vi = None if tgt < 0 else int(tgt)
            idx_all.append((k, vi))
    wps = []
    last_cmd = None
    prev = 0
    for k, vi in idx_all:
        if k == len(pos) - 1:   # back at home: the mission's return item covers it
            break
        dt = prof.t_s[k] - prof.t_s[prev]
        ds = prof.s_m[k] - prof.s_m[prev]
        v_leg = ds / dt if dt > 0 else vehicle.v_hor_m_s
        v_cmd = max(q, math.floor(v_leg / q + 1e-9) * q)
        v_cmd = round(v_cmd, 3)
        speed = None
        if v_cmd != last_cmd:
            speed = v_cmd
            last_cmd = v_cmd
        acc = None
        if vi is not None:
            acc = max(float(delta_m - np.linalg.norm(pos[k] - targets_m[vi])), 0.0)
        wps.append(TourWaypoint(x_m=float(pos[k, 0]), y_m=float(pos[k, 1]),
                                alt_m=float(pos[k, 2]), vantage_index=vi, speed_m_s=speed,
                                acceptance_radius_m=acc))
        prev = k
    order = [int(t) for t in order_targets[1:]]
    nt = dict(notes or {})
    nt["path_t_s"] = prof.t_s
    nt["path_speed_m_s"] = prof.speed_m_s
    return Tour(path_m=pos, waypoints=wps, order=order, length_m=float(prof.s_m[-1]),
                time_s=float(prof.time_s), planner=planner, status=status, notes=nt)


def _visited(path_m, targets_m, delta_m, waypoints_m) -> bool:
    """Every target within δ of the path (checked on the waypoints the curve passes)."""
    if len(targets_m) == 0:
        return True
    d = np.linalg.norm(waypoints_m - targets_m, axis=1)
    return bool(np.all(d <= delta_m * (1 + 1e-9)))


def plan_som(points_m: np.ndarray, home_m: np.ndarray, vehicle: Multirotor, limits: Limits,
             *, seed: int = 0, polish: bool = True, lio_samples: int = 16,
             lio_sweeps: Optional[int] = None, ball_fraction: float = DEFAULT_BALL_FRACTION,
             restarts: Optional[int] = None, tsp_orders: bool = True,
             shortlist: Optional[int] = None,
             ils_kicks: Optional[int] = None, z_monotone: bool = True,
             footprint_tan: Optional[float] = None,
             wp_tolerance_m: Optional[float] = None,
             leg_penalty_s: Optional[np.ndarray] = None) -> Tour:
    """Shortest-time closed multirotor tour from home through the δ-neighbourhood of every
    vantage point (x, y, alt AGL; metres), at rest at home at both ends.

    ``restarts`` SOM runs (default 6 up to 50 points, 3 up to 400, else 1), each order
    polished in the cruise-time metric (iterated local search: neighbour-list 2-opt and
    Or-opt with ``ils_kicks`` local double-bridge kicks per restart, default
    min(50·n, 50,000)) and in the Euclidean one (a quarter of the kicks); up to 19 points
    (``tsp_orders``) the exact TSP orders of fast-tsp in both metrics compete too. The
    ``shortlist`` (default 6 up to 50 points, 3 up to SOM_MAX_POINTS, else 1) candidates
    of least cruise-time tour cost get a short LIO and the fastest is optimised fully
    (``lio_sweeps``, default 40, 12 above SOM_MAX_POINTS; ``notes['order_source']`` says
    which won). Above SOM_MAX_POINTS (2,000) a Hilbert-curve order replaces the SOM's.
    Altitude: the tour never leaves [min(floor, home, lowest point), max(ceiling, highest
    point)] (``limits.min_alt_m``/``max_alt_m``, AGL); with ``z_monotone`` (default) each
    curve also stays between the altitudes of its two waypoints, so it never climbs above
    the higher nor dips below the lower (towards roofs or terrain) between them.
    Coverage: a waypoint below or beside its vantage point sees a smaller or shifted
    footprint. With ``footprint_tan`` = tan(α/2) of the camera (``Camera.half_angle_tan``)
    waypoints stay in the part of the δ-ball where the footprint on flat ground contains
    the vantage point's own (at least d_h/tan(α/2) higher when d_h off horizontally);
    default None keeps the thesis's whole ball.
    ``leg_penalty_s`` ((n+1) × (n+1), row 0 home, then the points in input order): time (s)
    a straight leg between two of them would add when flown safely (a detour round a no-fly
    zone, from :func:`..safety.repair.crossing_penalty_s`); the candidate orders are then
    ranked with it, an order solved on the metric plus it competes, and the shortlist is
    decided by LIO time plus the penalties of the order's legs (``notes['leg_penalty_s']``).
    Deterministic for a given ``seed`` (it only seeds the SOM's presentation orders and
    the local search's kicks). Status EXACT when every vantage point's δ-ball is visited
    (always, by construction: the curves pass through waypoints inside the balls;
    checked).
    """
    t0 = time.perf_counter()
    pts, home = _check_inputs(points_m, home_m, vehicle)
    delta = float(limits.delta_m)
    n = len(pts)
    lim = kinematic_limits(vehicle)
    if n == 0:
        path = np.vstack([home, home])
        return Tour(path_m=path, waypoints=[], order=[], length_m=0.0, time_s=0.0,
                    planner="som", status=PlannerStatus.EXACT,
                    notes={"path_t_s": np.zeros(2), "path_speed_m_s": np.zeros(2)})
    # plan in home-centred coordinates (UTM-sized numbers lose digits in the curvature)
    targets = np.vstack([home, pts]) - home
    radii = np.concatenate([[0.0], np.full(n, delta)])
    # the SOM and the order polish work in a space whose vertical axis is stretched by
    # v_hor/v_ver, where straight-leg cruise time is (nearly) proportional to distance
    wz = vehicle.v_hor_m_s / vehicle.v_ver_m_s
    scale = np.array([1.0, 1.0, wz])
    if restarts is None:
        restarts = 6 if n <= 50 else (3 if n <= 400 else 1)
    tgrid = 0.5 * (1.0 - np.cos(np.pi * np.linspace(0.0, 1.0, lio_samples + 1)))
    lim_a = np.asarray(lim, float)
    # altitude band (home-centred): never above the ceiling nor below the lowest of the
    # home and the altitude floor, whatever the δ-balls allow
    zmin = min(float(limits.min_alt_m), float(home[2]), float(pts[:, 2].min())) - home[2]
    zmax = max(float(limits.max_alt_m), float(home[2]), float(pts[:, 2].max())) - home[2]
    candidates, seen = [], set()
    epochs = 0
    runs = []
    nbr_time = _neighbour_lists(targets, wz)
    nbr_euclid = _neighbour_lists(targets, 0.0)
    for r in range(max(1, restarts)):
        rng = np.random.default_rng([seed, r])
        if n > SOM_MAX_POINTS:
            # the SOM costs O(n²) per epoch (every target against 2n neurons): a Hilbert
            # curve order starts the same local search instead (notes: som_epochs 0)
            order0, winners, ep = hilbert_order(targets), targets * scale, 0
        else:
            order0, winners, ep = _som_order(targets * scale, radii, rng)
        epochs = max(epochs, ep)
        winners = winners / scale
        if polish:
            # iterated local search, budget in kicks (not seconds): deterministic
            kicks = int(min(50 * (n + 1), 50_000)) if ils_kicks is None else ils_kicks
            s_ = seed * 7919 + r
            variants = [K.ils_neighbour_lists(targets, order0, nbr_time, kicks, wz, s_),
                        K.ils_neighbour_lists(targets, order0, nbr_euclid, kicks // 4, 0.0, s_)]
            if n <= 50:   # the SOM's own order, only 2-opted: diversity for the shortlist
                variants.append(K.two_opt(targets, order0, 50, wz))
        else:
            variants = [order0]
        runs.append((order0, winners, [("som", v) for v in variants]))
    if polish and tsp_orders and n + 1 <= 20:
        # exact TSP orders (fast-tsp solves ≤ 20 nodes exactly, hence deterministically;
        # beyond, its search stops on a clock) in the cruise-time and Euclidean metrics
        extra = [("lk-time", _lk_order(targets, wz)), ("lk-euclid", _lk_order(targets, 0.0))]
        runs.append((runs[0][0], runs[0][1], [(k, o) for k, o in extra if o is not None]))
    pen = None
    if leg_penalty_s is not None:
        pen = np.asarray(leg_penalty_s, float)
        if pen.shape != (n + 1, n + 1):
            raise ValueError(f"leg_penalty_s has shape {pen.shape}, expected {(n + 1, n + 1)}")
        if polish and n + 1 > 3 and pen.any():
            from ..etsp import solve_tsp_matrix
            d = targets[:, None, :] - targets[None, :, :]
            metric = np.maximum(np.linalg.norm(d[..., :2], axis=-1), wz * np.abs(d[..., 2]))
            aware = np.asarray(solve_tsp_matrix(metric + pen * vehicle.v_hor_m_s, start=0,
                                                seed=seed), np.int64)
            runs.append((runs[0][0], runs[0][1], [("crossing-aware", aware)]))

    def penalty(order) -> float:
        if pen is None:
            return 0.0
        o = np.asarray(order)
        return float(pen[o, np.roll(o, -1)].sum())

    pool = []
    for order0, winners, variants in runs:
        for source, order in variants:
            order = K.two_opt(targets, order, 50, wz) if source.startswith("lk") else order
            if len(order) > 2 and order[1] > order[-1]:   # one orientation per cycle
                order = np.concatenate([order[:1], order[1:][::-1]])
            key = tuple(order.tolist())
            if key in seen:
                continue
            seen.add(key)
            pool.append((_metric_cost(targets[order], wz) + penalty(order) * vehicle.v_hor_m_s,
                         source, order, order0, winners))
    # rank by the cruise-time tour cost; a short LIO decides among the best few
    pool.sort(key=lambda c: c[0])
    if shortlist is None:
        shortlist = 6 if n <= 50 else (3 if n <= SOM_MAX_POINTS else 1)
    if lio_sweeps is None:
        # above SOM_MAX_POINTS: 12 sweeps (2,640 points: mission time +0.08 %, a quarter
        # less planning time than 3 candidates and 40 sweeps)
        lio_sweeps = 40 if n <= SOM_MAX_POINTS else 12
    quick = 4   # sweeps of the ranking LIO
    cone = -1.0 if footprint_tan is None else float(footprint_tan)
    for _, source, order, order0, winners in pool[:shortlist]:
        P = targets[order]
        R = radii[order] * ball_fraction
        W = P.copy() if polish else winners.copy()   # unpolished: the SOM's own winners
        # clip into the balls, then seat at the alternate locations
        d = np.linalg.norm(W - P, axis=1)
        far = d > R
        W[far] = P[far] + (R[far] / np.maximum(d[far], 1e-300))[:, None] * (W[far] - P[far])
        W = K.seat_waypoints(P, R, np.ascontiguousarray(W), 3)
        W[:, 2] = np.clip(W[:, 2], zmin, zmax)
        if footprint_tan is not None and footprint_tan > 0:
            # keep the footprint: seat inside the cone above the point, else on the point
            dz = W[:, 2] - P[:, 2]
            dh = np.linalg.norm(W[:, :2] - P[:, :2], axis=1)
            bad = dz < dh / footprint_tan
            W[bad] = P[bad]
        th, ps, la, lb = initial_chain(W)
        K.clamp_headings_z(W, th, ps, la, lb)
        # a short LIO ranks the candidates; the best one is then optimised fully
        t_q, _ = K.lio(W, P, R, th, ps, la, lb, tgrid, lim_a, quick, 0.3, 0.4, 0.5, 1e-4,
                       zmin, zmax, z_monotone, cone)
        candidates.append((t_q, order, W, P, R, th, ps, la, lb, source))
    t_q, order, W, P, R, th, ps, la, lb, source = min(
        candidates, key=lambda c: c[0] + penalty(c[1]))
    t_lio, _ = K.lio(W, P, R, th, ps, la, lb, tgrid, lim_a, lio_sweeps, 0.15, 0.2, 0.25, 1e-4,
                     zmin, zmax, z_monotone, cone)
    H = headings_from_angles(th, ps)
    W = W + home
    P = P + home
    ctrl = control_points(W, H, la, lb)
    order_t = np.concatenate([[-1], order[1:] - 1])
    ok = _visited(None, P[1:], delta, W[1:])
    status = PlannerStatus.EXACT if ok else PlannerStatus.APPROXIMATE
    tour = build_tour(ctrl, order_t, pts, delta, vehicle, planner="som", status=status,
                      wp_tolerance_m=wp_tolerance_m,
                      notes={"som_epochs": epochs, "lio_time_s": float(t_lio),
                             "order_source": source, "candidates": len(candidates),
                             **({} if pen is None else {"leg_penalty_s": penalty(order)}),
                             "ctrl_m": ctrl, "seed": seed})
    tour.notes["planning_time_s"] = time.perf_counter() - t0
    return tour


# ------------------------------------------------------------------------- TOS baseline

def etsp_order(points_m: np.ndarray) -> np.ndarray:
    """A short closed tour over the rows (row 0 first): the shared ETSP solver, then 2-opt."""
    from ..etsp import solve_etsp
    pts = np.asarray(points_m, float)
    n = len(pts)
    if n <= 3:
        return np.arange(n)
    order = np.asarray(solve_etsp(pts, start=0), np.int64)
    return K.two_opt(pts, order, 50, 0.0)


def plan_tos(points_m: np.ndarray, home_m: np.ndarray, vehicle: Multirotor, limits: Limits,
             *, seed: int = 0) -> Tour:
    """Time-optimal strategy baseline (thesis Tables 5.2–5.3): ETSP order over the vantage
    points, straight legs, stopping at each point (rest to rest on every leg, time from
    the closed form with separate horizontal/vertical limits). ``seed`` is unused."""
    pts, home = _check_inputs(points_m, home_m, vehicle)
    n = len(pts)
    nodes = np.vstack([home, pts])
    order = etsp_order(nodes) if n else np.array([0])
    path = np.vstack([nodes[order], home[None]])
    legs = [straight_leg_time_s(path[i], path[i + 1], vehicle) for i in range(len(path) - 1)]
    # dense samples and time stamps: each leg is a rest-to-rest bang–coast–bang
    dense, tst = [path[:1]], [np.zeros(1)]
    t_acc = 0.0
    for i in range(len(path) - 1):
        seg = np.linspace(path[i], path[i + 1], 33)[1:]
        s_seg = np.linalg.norm(seg - path[i], axis=1)
        dense.append(seg)
        tst.append(t_acc + straight_leg_clock_s(path[i], path[i + 1], s_seg, vehicle))
        t_acc += legs[i]
    dense = np.vstack(dense)
    wps = [TourWaypoint(x_m=float(pts[i, 0]), y_m=float(pts[i, 1]), alt_m=float(pts[i, 2]),
                        vantage_index=int(i), speed_m_s=float(vehicle.v_hor_m_s) if k == 0
                        else None, acceptance_radius_m=None)
           for k, i in enumerate(order[1:] - 1)]
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return Tour(path_m=dense, waypoints=wps, order=[int(i) for i in order[1:] - 1],
                length_m=length, time_s=float(sum(legs)), planner="tos",
                status=PlannerStatus.EXACT, notes={"path_t_s": np.concatenate(tst)})


def _unit(v):
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else np.array([1.0, 0.0, 0.0])
