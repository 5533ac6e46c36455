"""A proven lower bound on the number of sorties (and on their total flight time) that any
plan needs to visit a set of vantage points from one or several launch points within a
usable endurance (issue 15; docs/endurance.md).

**Model.** A sortie takes off at a launch point, flies a closed walk over the ground (the
horizontal projection of its legs) through some vantage points and back to the same
launch point, and lands. Its whole-flight time is at least

    o + L / v,

L the length of the walk's ground track, v the top horizontal speed (a multirotor's
``v_hor_m_s`` caps every commanded speed; a fixed wing flies at its airspeed, still air),
o the part of the flight with no horizontal progress: a multirotor climbs vertically to at
least ``climb_m`` and descends at least ``descend_m`` over home, each rest to rest at
(v_ver, a_ver); a fixed wing spirals down over home from at least ``descend_m`` at v_ver
(its climb-out flies on, so it counts nothing). Defaults: ``min_alt_m`` and
``RTL_MIN_ALT_M``, which every flight of :mod:`.items` climbs to and descends from. A
caller may pass more when it holds for every flight: plan-survey's take-off climbs to its
first waypoint's height, which is at least the lowest vantage altitude, and on flat ground
the return flies home at the last waypoint's height, so it descends at least that too. Every term of
:func:`~.flight_time.mission_flight_time` is at least its part of this (legs slowed at
corners, climbs, holds and accelerations only add), and the battery use is at least the
flight time, so a sortie within the usable endurance U has a walk of at most
``Lcap = v·(U − o)`` (less, for a multirotor, the stops at both ends: below).

**The bound.** Let h_i be vantage point i's ground distance to its nearest launch point and
D_ρ = {points within ρ of some launch point} (the "inside"; F_ρ the points outside it).
Split each walk at the boundary of D_ρ. Every visit of a point has two legs of the walk
(a point visited several times: take one visit); give each point a share of them that no
other point's share overlaps:

* point i outside (i ∈ F_ρ): of a leg to another point j ∈ F_ρ, half of that leg's part
  outside D_ρ, which is at least ``min(d_ij, (h_i − ρ) + (h_j − ρ)) / 2`` (if the leg
  enters D_ρ it first covers the ≥ h_i − ρ to the boundary, and the ≥ h_j − ρ from it);
  of a leg to an inside point or to a launch point, its whole part outside, ≥ h_i − ρ;
* point i inside: of a leg to another inside point j, half of its part inside D_ρ, at least
  ``min(d_ij, (ρ − h_i) + (ρ − h_j)) / 2`` (the disk of radius ρ − h_i around i is in D_ρ;
  with one launch point D_ρ is convex and this is d_ij / 2); of a leg to an outside point,
  its whole part inside, ≥ ρ − h_i; of a leg to a launch point, the whole leg, ≥ h_i.

With m_i the least of i's candidate shares, each of its two legs gives at least m_i, so the
walks' total length outside D_ρ is at least W_out(ρ) = Σ_{i∈F_ρ} 2·m_i and inside at least
W_in(ρ) = Σ_{i∉F_ρ} 2·m_i. A sortie that reaches F_ρ flies at least 2ρ inside D_ρ (out from
its launch point to distance ρ and back), so at most Lcap − 2ρ outside it: at least
k_F = ⌈W_out / (Lcap − 2ρ)⌉ sorties reach F_ρ. The total inside length is at least
max(W_in, 2ρ·k_F), so the total length is at least Λ(ρ) = W_out + max(W_in, 2ρ·k_F) and

    k ≥ max(k_F, ⌈Λ(ρ) / Lcap⌉)   for every ρ in [0, Lcap / 2),

and the total flight time of the k sorties is at least k·o + Λ(ρ)/v. At ρ = 0 this is the
"area" bound (all the survey's length over one battery's); at larger ρ it charges the
unavoidable transits out to the far points and back. A point with 2·h_i > Lcap cannot be
reached at all.

**Rings** (sixth session). The inside can be cut further, into rings R = {r_a ≤ g < r_b}
of a grid 0 = r_0 < r_1 < … (g the distance to the nearest launch point, 1-Lipschitz).
Two lower bounds hold for the walks' total length inside a ring:

* its points' shares, S(a, b) = Σ_{i∈R} 2·m_i, with e_i the distance from i to the ring's
  boundary (≥ min(h_i − r_a, r_b − h_i); r_b − h_i for the innermost ring) and m_i the
  least of: ``min(d_ij, e_i + e_j) / 2`` for another point j of the ring (half of the
  leg's part inside the ring: the whole leg, or at least the way out of the ring from i
  and back in to j); e_i for a leg to a point outside the ring (its part inside the ring
  next to i); and, innermost ring, min(h_i, e_i) for a leg to a launch point — the same
  disjoint shares as above, one ring at a time;
* the crossings: every sortie that reaches g ≥ r_b crosses the ring out and back, at
  least 2·(r_b − r_a) inside it.

With V(a) a bound on the total length flown at g ≥ r_a and K(a) on the number of sorties
that reach g ≥ r_a, from the outermost grid radius inward:

    V(a) = max( W_out(r_a),  max_{b > a} [ max(S(a, b), 2·(r_b − r_a)·K(b)) + V(b) ] ),
    K(a) = max( K(a + 1), ⌈V(a) / (Lcap − 2·r_a)⌉ )      (0 with no point at g ≥ r_a),

(the sorties that reach r_a fly at least 2·r_a inside it, so at most Lcap − 2·r_a
outside; the rings are disjoint, so their lengths add), and k ≥ max(K(0), ⌈V(0) / Lcap⌉).
The one-ρ bound above is the case of one inner ring [0, ρ) (with a weaker share for legs
between two inside points: e_i + e_j ≤ (ρ − h_i) + (ρ − h_j)), so the bound kept is the
larger of the two.

**At rest at both ends.** A multirotor's walk starts at rest (after the vertical climb)
and ends at rest (over home, before the descent), with tangential acceleration at most
a_hor: it takes at least the rest-to-rest time of its length, L/v + v/a_hor when
L ≥ v²/a_hor (:func:`~.tours.multirotor.velocity.rest_to_rest_time_s`). So a sortie's
walk is at most the length whose rest-to-rest time is U − o: v·(U − o − v/a_hor) when
U − o ≥ 2·v/a_hor (a fixed wing keeps v·(U − o): it does not stop).
:func:`sortie_lower_bound` evaluates both on a grid of radii and keeps the best.
tests/test_sortie_bound.py checks it against brute-forced optima of tiny instances.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..models import FixedWing, Limits, Vehicle


@dataclass(frozen=True)
class SortieBound:
    """``sorties``: no plan within the usable endurance has fewer; ``total_time_s``: their
    total whole-flight time is at least this; ``rho_m`` the radius that gave it;
    ``overhead_s`` the o and ``walk_cap_m`` the Lcap of the docstring; ``reachable``
    False when some point cannot be reached and returned from at all."""

    sorties: int
    total_time_s: float
    rho_m: float
    overhead_s: float
    walk_cap_m: float
    reachable: bool = True

    def makespan_s(self, uavs: int, swap_s: float = 0.0, longest_s: float = 0.0) -> float:
        """No schedule of these sorties on ``uavs`` aircraft ends sooner: the total flight
        time and the at least k − N battery swaps shared evenly, and the longest sortie."""
        n = max(1, int(uavs))
        return max((self.total_time_s + max(self.sorties - n, 0) * swap_s) / n, longest_s)


def _rest_to_rest_s(length_m: float, v: float, a: float) -> float:
    if length_m <= 0.0:
        return 0.0
    if length_m <= v * v / a:
        return 2.0 * math.sqrt(length_m / a)
    return length_m / v + v / a


def overhead_s(vehicle: Vehicle, limits: Limits, climb_m: Optional[float] = None,
               descend_m: Optional[float] = None) -> float:
    """o of the module docstring: the least time of a flight spent without horizontal
    progress (take-off climb and landing)."""
    from .flight_time import RTL_MIN_ALT_M

    up = float(limits.min_alt_m if climb_m is None else climb_m)
    down = max(float(RTL_MIN_ALT_M if descend_m is None else descend_m), RTL_MIN_ALT_M)
    if isinstance(vehicle, FixedWing):
        return down / float(vehicle.v_ver_m_s)
    v, a = float(vehicle.v_ver_m_s), float(vehicle.a_ver_m_s2)
    return _rest_to_rest_s(up, v, a) + _rest_to_rest_s(down, v, a)


def walk_cap_m(vehicle: Vehicle, horizontal_s: float) -> float:
    """Lcap of the module docstring: the longest walk (m) a flight can fly in
    ``horizontal_s`` seconds at the top speed — a multirotor from rest to rest at a_hor."""
    v, t = top_speed_m_s(vehicle), float(horizontal_s)
    if not math.isfinite(t) or isinstance(vehicle, FixedWing):
        return v * t
    if t <= 0.0:
        return v * t
    a = float(vehicle.a_hor_m_s2)
    if t >= 2.0 * v / a:
        return v * (t - v / a)
    return a * (0.5 * t) ** 2       # never reaches v: accelerate half the time, brake half


def top_speed_m_s(vehicle: Vehicle) -> float:
    """The fastest a flight crosses the ground (m/s): the cruise speed (a multirotor's
    commanded speeds are capped at v_hor, which is its cruise speed)."""
    return float(vehicle.cruise_speed_m_s)


def _nearest_home_m(points_xy_m: np.ndarray, homes_xy_m: np.ndarray) -> np.ndarray:
    """Each point's horizontal distance to its nearest launch point (m); both (k, 2) local
    metres."""
    return np.min(np.hypot(points_xy_m[:, None, 0] - homes_xy_m[None, :, 0],
                           points_xy_m[:, None, 1] - homes_xy_m[None, :, 1]), axis=1)


def _nearest_other(xy: np.ndarray) -> np.ndarray:
    """Distance from each point to its nearest other point (inf if alone)."""
    n = len(xy)
    if n < 2:
        return np.full(n, np.inf)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(xy).query(xy, k=2)
    return np.asarray(d[:, 1], float)


def _min_other(values: np.ndarray, pick_max: bool = False) -> np.ndarray:
    """For each i, the least (or greatest) of the values of the others (inf / -inf)."""
    n = len(values)
    if n < 2:
        return np.full(n, -np.inf if pick_max else np.inf)
    v = -values if pick_max else values
    order = np.argsort(v, kind="stable")
    first, second = v[order[0]], v[order[1]]
    out = np.full(n, first)
    out[order[0]] = second
    return -out if pick_max else out


def walk_bound(points_xy_m: np.ndarray, homes_xy_m: np.ndarray, walk_cap_m: float,
               rho_m: float) -> tuple[int, float]:
    """(k, Λ) of the module docstring at one ρ: at least k walks of length ≤ walk_cap_m,
    of total length at least Λ (m). k = 0 when there are no points."""
    p = np.asarray(points_xy_m, float).reshape(-1, 2)
    homes = np.asarray(homes_xy_m, float).reshape(-1, 2)
    if len(p) == 0:
        return 0, 0.0
    h = _nearest_home_m(p, homes)
    rho = float(rho_m)
    out = h >= rho
    w_out = 0.0
    if out.any():
        po, ho = p[out], h[out]
        cand = np.minimum(_nearest_other(po), ho - 2 * rho + _min_other(ho)) / 2.0
        m = np.minimum(ho - rho, cand)
        w_out = float(2.0 * m.sum())
    w_in = 0.0
    if (~out).any():
        pi, hi = p[~out], h[~out]
        cand = np.minimum(_nearest_other(pi), 2 * rho - hi - _min_other(hi, pick_max=True)) / 2.0
        m = np.minimum(hi, cand)
        if out.any():
            m = np.minimum(m, rho - hi)
        w_in = float(2.0 * m.sum())
    room = walk_cap_m - 2.0 * rho
    if out.any():
        if room <= 0:
            return 10 ** 9, math.inf
        k_f = int(math.ceil(w_out / room - 1e-9))
    else:
        k_f = 0
    total = w_out + max(w_in, 2.0 * rho * k_f)
    k = max(k_f, int(math.ceil(total / walk_cap_m - 1e-9)), 1)
    return k, total


def _ring_shares(p: np.ndarray, h: np.ndarray, r_a: float, r_b: float) -> float:
    """S(a, b) of the module docstring: the ring r_a ≤ h < r_b's points' shares (m)."""
    sel = (h >= r_a) & (h < r_b)
    if not sel.any():
        return 0.0
    hi = h[sel]
    e = (r_b - hi) if r_a <= 0.0 else np.minimum(hi - r_a, r_b - hi)
    f = np.minimum(hi, e) if r_a <= 0.0 else e
    m = np.minimum(f, np.minimum(_nearest_other(p[sel]), e + _min_other(e)) / 2.0)
    return float(2.0 * np.maximum(m, 0.0).sum())


def _outer_shares(p: np.ndarray, h: np.ndarray, rho: float) -> float:
    """W_out(ρ) of the module docstring (m)."""
    out = h >= rho
    if not out.any():
        return 0.0
    po, ho = p[out], h[out]
    cand = np.minimum(_nearest_other(po), ho - 2 * rho + _min_other(ho)) / 2.0
    return float(2.0 * np.minimum(ho - rho, cand).sum())


def ring_bound(points_xy_m: np.ndarray, homes_xy_m: np.ndarray, walk_cap_m: float,
               radii_m: Sequence[float]) -> tuple[int, float]:
    """(k, V(0)) of the rings of the module docstring on the grid ``radii_m`` (sorted,
    the first 0, all below walk_cap_m / 2): at least k walks of length ≤ walk_cap_m, of
    total length at least V(0) (m)."""
    p = np.asarray(points_xy_m, float).reshape(-1, 2)
    homes = np.asarray(homes_xy_m, float).reshape(-1, 2)
    if len(p) == 0:
        return 0, 0.0
    h = _nearest_home_m(p, homes)
    r = np.unique(np.concatenate([[0.0], np.asarray(radii_m, float)]))
    r = r[(r >= 0.0) & (r < walk_cap_m / 2.0)]
    g = len(r)
    V = np.zeros(g)
    K = np.zeros(g + 1, int)
    for a in range(g - 1, -1, -1):
        v = _outer_shares(p, h, float(r[a]))
        for b in range(a + 1, g):
            cross = 2.0 * float(r[b] - r[a]) * int(K[b])
            v = max(v, max(_ring_shares(p, h, float(r[a]), float(r[b])), cross) + float(V[b]))
        V[a] = v
        room = walk_cap_m - 2.0 * float(r[a])
        need = int(math.ceil(v / room - 1e-9)) if (h >= r[a]).any() else 0
        K[a] = max(int(K[a + 1]), need)
    k = max(int(K[0]), int(math.ceil(float(V[0]) / walk_cap_m - 1e-9)), 1)
    return k, float(V[0])


def sortie_lower_bound(points_xy_m: np.ndarray, homes_xy_m: Sequence, vehicle: Vehicle,
                       limits: Limits, usable_s: Optional[float] = None,
                       grid: int = 48, climb_m: Optional[float] = None,
                       descend_m: Optional[float] = None) -> SortieBound:
    """The bound of the module docstring for the vantage points' ground positions, the
    launch points and the usable endurance (default: the vehicle's); ``climb_m``,
    ``descend_m`` as there."""
    usable = float(vehicle.usable_endurance_s if usable_s is None else usable_s)
    o = overhead_s(vehicle, limits, climb_m, descend_m)
    v = top_speed_m_s(vehicle)
    cap = walk_cap_m(vehicle, usable - o)
    p = np.asarray(points_xy_m, float).reshape(-1, 2)
    homes = np.asarray(homes_xy_m, float).reshape(-1, 2)
    if len(p) == 0:
        return SortieBound(0, 0.0, 0.0, o, cap)
    h = _nearest_home_m(p, homes)
    if not math.isfinite(cap):
        return SortieBound(1, o + float(2 * h.max()) / v, 0.0, o, cap)
    if cap <= 0 or 2.0 * float(h.max()) > cap:
        return SortieBound(10 ** 9, math.inf, 0.0, o, cap, reachable=False)
    rhos = np.unique(np.concatenate([[0.0], np.quantile(h, np.linspace(0, 1, grid)),
                                     np.linspace(0, min(float(h.max()), cap / 2), grid)]))
    rhos = rhos[rhos < cap / 2]
    best_k, best_rho, best_len = 0, 0.0, 0.0
    for rho in rhos:
        k, total = walk_bound(p, homes, cap, float(rho))
        if k > best_k:
            best_k, best_rho = k, float(rho)
        best_len = max(best_len, total)
    k_r, len_r = ring_bound(p, homes, cap, np.linspace(0.0, min(float(h.max()), cap / 2),
                                                       grid, endpoint=False))
    if k_r > best_k:
        best_k, best_rho = k_r, 0.0
    best_len = max(best_len, len_r)
    k, rho = best_k, best_rho
    # every sortie's overhead, and the walks' least total length at the top speed
    total_s = k * o + best_len / v
    return SortieBound(int(k), float(total_s), rho, o, cap)
