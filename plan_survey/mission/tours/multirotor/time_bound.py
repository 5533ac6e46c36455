"""A lower bound on the mission time of *any* multirotor tour through a vantage set.

The tour starts at home at rest, passes within δ of every vantage point in some order and
ends at home at rest, under the point-mass model of :mod:`plan_survey.mission.tours.multirotor.velocity`
(horizontal speed ≤ v_hor and acceleration ≤ a_hor, vertical speed ≤ v_ver and
acceleration ≤ a_ver, limited separately). Between passing two δ-balls i and j the vehicle
covers at least h⁻ = max(0, h_ij − r_i − r_j) horizontally and z⁻ = max(0, |Δz_ij| − r_i −
r_j) vertically (r = δ for a vantage point, 0 for home), so the leg takes at least
max(h⁻/v_hor, z⁻/v_ver); the first and last legs also start or end at rest, so they take at
least the rest-to-cruise time T(d) = √(2d/a) for d < v²/(2a), else d/v + v/(2a), per axis.
A tour's time is at least the sum of its legs' bounds, so the cheapest cycle under these
costs bounds every planner (SOM-Bézier, TOS, 3DAA, EA, anything else).

The cycle is solved exactly (Held–Karp) up to :data:`EXACT_MAX_POINTS` vantage points; above
that the 1-tree bound (spanning tree of the vantage points plus the two cheapest home legs)
is returned, which is weaker but still a bound. Above :data:`DENSE_MAX_POINTS` the spanning
tree is Prim's algorithm computing each leg's cost when it is needed (:func:`_one_tree_prim`:
O(n²) time, O(n) memory, the same tree and weight as the dense matrix; 9,000 points need
~0.5 s and a few hundred kB instead of 5 GB of (n+1)² matrices). Units: metres, seconds;
local metric frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from numba import njit
from scipy.sparse.csgraph import minimum_spanning_tree

#: Held–Karp is O(2ⁿ·n²): 13 points are ~1.4 M operations, vectorised over one index
EXACT_MAX_POINTS = 13
#: above this many points the 1-tree is computed without the (n+1)² matrix
DENSE_MAX_POINTS = 1_000


@dataclass(frozen=True)
class TimeBound:
    """``time_s`` is a lower bound on any tour's time; ``exact_cycle`` says whether it is the
    optimum of the relaxed cycle problem (Held–Karp) or the weaker 1-tree bound."""

    time_s: float
    exact_cycle: bool


def _rest_to_cruise_s(d_m: np.ndarray, v: float, a: float) -> np.ndarray:
    """Least time to cover d from rest (or to rest) with |acc| ≤ a and speed ≤ v."""
    d = np.maximum(d_m, 0.0)
    ramp = v * v / (2.0 * a)
    return np.where(d < ramp, np.sqrt(2.0 * d / a), d / v + v / (2.0 * a))


def leg_bounds_s(points_m: np.ndarray, home_m: np.ndarray, vehicle, delta_m: float
                 ) -> np.ndarray:
    """(n+1)×(n+1) matrix of leg lower bounds (s); node 0 is home, legs from/to it include
    the start or stop at rest."""
    nodes = np.vstack([np.asarray(home_m, float).reshape(1, 3),
                       np.asarray(points_m, float).reshape(-1, 3)])
    radius = np.full(len(nodes), float(delta_m))
    radius[0] = 0.0
    slack = radius[:, None] + radius[None, :]
    dxy = nodes[:, None, :2] - nodes[None, :, :2]
    h = np.maximum(np.hypot(dxy[..., 0], dxy[..., 1]) - slack, 0.0)
    z = np.maximum(np.abs(nodes[:, None, 2] - nodes[None, :, 2]) - slack, 0.0)
    v_h, a_h = float(vehicle.v_hor_m_s), float(vehicle.a_hor_m_s2)
    v_z, a_z = float(vehicle.v_ver_m_s), float(vehicle.a_ver_m_s2)
    cost = np.maximum(h / v_h, z / v_z)
    home_leg = np.maximum(_rest_to_cruise_s(h[0], v_h, a_h), _rest_to_cruise_s(z[0], v_z, a_z))
    cost[0, :] = home_leg
    cost[:, 0] = home_leg
    np.fill_diagonal(cost, 0.0)
    return cost


def _held_karp(cost: np.ndarray) -> float:
    """Cheapest Hamiltonian cycle through node 0 and nodes 1..n (exact)."""
    n = len(cost) - 1
    if n == 0:
        return 0.0
    full = 1 << n
    dp = np.full((full, n), np.inf)
    for j in range(n):
        dp[1 << j, j] = cost[0, j + 1]
    inner = cost[1:, 1:]
    for mask in range(1, full):
        row = dp[mask]
        if not np.isfinite(row).any():
            continue
        # extend every path ending at k in mask by an unvisited j
        best = np.min(row[:, None] + inner, axis=0)
        for j in range(n):
            bit = 1 << j
            if mask & bit:
                continue
            nxt = mask | bit
            if best[j] < dp[nxt, j]:
                dp[nxt, j] = best[j]
    return float(np.min(dp[full - 1] + cost[1:, 0]))


def _one_tree(cost: np.ndarray) -> float:
    """Spanning tree of the vantage points plus the two cheapest legs from home."""
    n = len(cost) - 1
    if n == 0:
        return 0.0
    if n == 1:
        return float(cost[0, 1] + cost[1, 0])
    # csgraph treats entries within ~1e-8 of 0 as "no edge" (a nudge of 1e-12 was dropped,
    # and the tree then overstated the bound): every spanning tree has n − 1 edges, so the
    # tree under cost + 1 is the same tree, weighing n − 1 more
    inner = cost[1:, 1:] + 1.0
    np.fill_diagonal(inner, 0.0)
    tree = float(minimum_spanning_tree(inner).sum()) - (n - 1)
    two = np.sort(cost[0, 1:])[:2]
    return tree + float(two.sum())


@njit(cache=True)
def _prim_tree_s(nodes, delta_m, v_h, v_z):
    """Weight of the minimum spanning tree of the vantage points (rows of ``nodes``, x/y/z)
    under the leg costs of :func:`leg_bounds_s` (both ends δ-balls), by Prim's algorithm
    with each cost computed when needed: O(n²) time, O(n) memory."""
    n = nodes.shape[0]
    best = np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    slack = 2.0 * delta_m
    total = 0.0
    cur = 0
    done[0] = True
    for _ in range(n - 1):
        nxt = -1
        nb = np.inf
        for j in range(n):
            if done[j]:
                continue
            h = max(math.hypot(nodes[cur, 0] - nodes[j, 0], nodes[cur, 1] - nodes[j, 1])
                    - slack, 0.0)
            z = max(abs(nodes[cur, 2] - nodes[j, 2]) - slack, 0.0)
            c = max(h / v_h, z / v_z)
            if c < best[j]:
                best[j] = c
            if best[j] < nb:
                nb = best[j]
                nxt = j
        total += nb
        done[nxt] = True
        cur = nxt
    return total


def _one_tree_prim(points_m, home_m, vehicle, delta_m: float) -> float:
    """:func:`_one_tree` without the matrix: Prim's tree plus the two cheapest home legs."""
    pts = np.ascontiguousarray(np.asarray(points_m, float).reshape(-1, 3))
    n = len(pts)
    if n == 0:
        return 0.0
    home = np.asarray(home_m, float).reshape(3)
    v_h, a_h = float(vehicle.v_hor_m_s), float(vehicle.a_hor_m_s2)
    v_z, a_z = float(vehicle.v_ver_m_s), float(vehicle.a_ver_m_s2)
    h0 = np.maximum(np.hypot(pts[:, 0] - home[0], pts[:, 1] - home[1]) - delta_m, 0.0)
    z0 = np.maximum(np.abs(pts[:, 2] - home[2]) - delta_m, 0.0)
    home_leg = np.maximum(_rest_to_cruise_s(h0, v_h, a_h), _rest_to_cruise_s(z0, v_z, a_z))
    if n == 1:
        return float(2.0 * home_leg[0])
    tree = float(_prim_tree_s(pts, float(delta_m), v_h, v_z))
    return tree + float(np.sort(home_leg)[:2].sum())


def tour_time_lower_bound(points_m, home_m, vehicle, delta_m: float) -> TimeBound:
    """Lower bound (s) on the time of any tour from home through every δ-ball and back."""
    pts = np.asarray(points_m, float).reshape(-1, 3)
    if len(pts) > DENSE_MAX_POINTS:
        return TimeBound(_one_tree_prim(pts, home_m, vehicle, delta_m), False)
    cost = leg_bounds_s(pts, home_m, vehicle, delta_m)
    if len(pts) <= EXACT_MAX_POINTS:
        return TimeBound(_held_karp(cost), True)
    return TimeBound(_one_tree(cost), False)


__all__ = ["TimeBound", "tour_time_lower_bound", "leg_bounds_s", "EXACT_MAX_POINTS",
           "DENSE_MAX_POINTS"]
