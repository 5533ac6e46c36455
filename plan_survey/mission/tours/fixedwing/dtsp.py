"""Dubins travelling salesman (with neighbourhoods) on planar point sets: the building blocks
of the fixed-wing planners in ``tours_fixedwing``.

Everything here is a pure function of arrays in one metric frame (metres, headings in
radians anticlockwise from +x). A *tour* is a cyclic sequence of node indices with one
pose (x, y, heading) per node; its length is the sum of the shortest Dubins paths between
consecutive poses, closing back to the first. A node may be a fixed pose (home: position
and heading given) or a disc of radius r (a vantage point to be passed within δ).

Contents:
- headings: the alternating rule (Savla, Frazzoli & Bullo 2008) and a tangent rule;
- orders: Euclidean TSP (``etsp.solve_etsp``), nested convex hulls (spiral), clustering;
- ``DTSPNSolver``: headings *and* entry points inside the discs by dynamic programming over
  discretised states, the visiting sequence improved by 2-opt / Or-opt moves evaluated on
  Dubins lengths, iterated local search with seeded double-bridge kicks, and a final local
  refinement of the states (shrinking offsets). Deterministic for a given seed.
"""
from __future__ import annotations

import functools

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from . import dubins
from ._dubins_kernels import lengths_matrix
from ..etsp import solve_etsp

_L = dubins.fast_lengths

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- lengths

def poses_length(poses: np.ndarray, rho_m: float, *, closed: bool = True) -> float:
    """Sum of shortest Dubins path lengths along the pose sequence (k, 3) (m)."""
    p = np.asarray(poses, float)
    if len(p) < 2:
        return 0.0
    q1 = np.roll(p, -1, axis=0) if closed else p[1:]
    q0 = p if closed else p[:-1]
    return float(_L(q0, q1, rho_m).sum())


def edge_lengths(poses: np.ndarray, rho_m: float, *, closed: bool = True) -> np.ndarray:
    """Shortest Dubins length of each leg of the pose sequence (m)."""
    p = np.asarray(poses, float)
    q1 = np.roll(p, -1, axis=0) if closed else p[1:]
    q0 = p if closed else p[:-1]
    return _L(q0, q1, rho_m)


# --------------------------------------------------------------------------- headings

def alternating_headings(xy: np.ndarray, *, fixed_first: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Headings of the alternating algorithm for the closed sequence ``xy`` (k, 2).

    Every other leg is flown straight: leg (1→2), (3→4), … ; the node headings at both ends
    of a straight leg are its direction; the remaining legs are Dubins paths. With
    ``fixed_first`` (home with a given heading) node 0 keeps that heading and pairing starts
    at node 1, so the legs touching home are Dubins paths. Without it, pairing starts at
    node 0 and a closed tour of k nodes has ⌈k/2⌉ Dubins legs (Savla et al.: then
    L ≤ L_ETSP + ⌈k/2⌉·κπρ, κ < 2.658). Returns (headings, straight-leg mask by leg start).
    """
    xy = np.asarray(xy, float)
    k = len(xy)
    h = np.zeros(k)
    straight = np.zeros(k, bool)
    if k == 0:
        return h, straight
    first = 0 if fixed_first is None else 1
    i = first
    while i + 1 < k:
        d = xy[i + 1] - xy[i]
        ang = math.atan2(d[1], d[0]) if np.hypot(*d) > 0 else (h[i - 1] if i > 0 else 0.0)
        h[i] = h[i + 1] = ang
        straight[i] = True
        i += 2
    if i == k - 1:
        # an unpaired last node: head towards the start (its leg home is a Dubins path)
        d = xy[0] - xy[i]
        h[i] = math.atan2(d[1], d[0]) if np.hypot(*d) > 0 else 0.0
    if fixed_first is not None:
        h[0] = fixed_first
    return h, straight


def tangent_headings(xy: np.ndarray, *, closed: bool = True) -> np.ndarray:
    """Heading at each node of a sequence along the chord from its predecessor to its
    successor (a discrete tangent, the natural heading on a smooth loop through them)."""
    xy = np.asarray(xy, float)
    if len(xy) < 2:
        return np.zeros(len(xy))
    nxt = np.roll(xy, -1, axis=0)
    prv = np.roll(xy, 1, axis=0)
    if not closed:
        nxt[-1] = xy[-1] + (xy[-1] - xy[-2])
        prv[0] = xy[0] - (xy[1] - xy[0])
    d = nxt - prv
    return np.arctan2(d[:, 1], d[:, 0])


# --------------------------------------------------------------------------- orders

def etsp_cycle(xy: np.ndarray, *, start: int = 0) -> list[int]:
    """A short Euclidean TSP cycle through ``xy`` starting at ``start`` (indices)."""
    n = len(xy)
    if n <= 3:
        return [start] + [i for i in range(n) if i != start]
    a = np.ascontiguousarray(xy, float)
    return list(_etsp_cycle_of(a.shape, a.tobytes(), int(start)))


def clear_etsp_memo() -> None:
    """Forget the remembered ETSP orders (a benchmark or test timing fresh runs)."""
    _etsp_cycle_of.cache_clear()


@functools.lru_cache(maxsize=8)
def _etsp_cycle_of(shape: tuple, data: bytes, start: int) -> tuple[int, ...]:
    """:func:`solve_etsp` of the points in ``data``, remembered for the last few point sets:
    ``auto`` runs several planners on the same nodes (alternating and best both start from
    the ETSP order), which must not pay twice. The solver's budget is a count, so the
    answer depends on the points alone and the memo never changes a result."""
    a = np.frombuffer(data, float).reshape(shape).copy()
    return tuple(solve_etsp(a, start=start))


def hull_layers(xy: np.ndarray) -> list[np.ndarray]:
    """Nested convex hulls (onion peeling) of ``xy``: index arrays, outer first, each
    anticlockwise. Collinear remainders are one layer ordered along their line."""
    xy = np.asarray(xy, float)
    remaining = np.arange(len(xy))
    layers = []
    while len(remaining):
        if len(remaining) <= 2:
            layers.append(remaining)
            break
        try:
            hull = ConvexHull(xy[remaining])
            layer = remaining[hull.vertices]          # anticlockwise for 2-D input
        except QhullError:
            c = xy[remaining] - xy[remaining].mean(axis=0)
            axis = np.linalg.svd(c, full_matrices=False)[2][0]
            layer = remaining[np.argsort(c @ axis)]
        layers.append(layer)
        remaining = np.setdiff1d(remaining, layer, assume_unique=True)
    return layers


def spiral_order(xy: np.ndarray, entry_xy) -> list[int]:
    """Visit order along the nested convex hulls (spiral algorithm): start on the outer hull
    at the vertex nearest ``entry_xy``, go anticlockwise round each layer, then step to the
    nearest vertex of the next inner layer, and so on inwards."""
    xy = np.asarray(xy, float)
    order: list[int] = []
    cur = np.asarray(entry_xy, float)
    for layer in hull_layers(xy):
        k = int(np.argmin(np.hypot(*(xy[layer] - cur).T)))
        seq = np.roll(layer, -k)
        order.extend(int(i) for i in seq)
        cur = xy[seq[-1]]
    return order


def cluster_points(xy: np.ndarray, rho_m: float, *, link_factor: float = 2.0,
                   max_extent_factor: float = 8.0, seed: int = 0) -> np.ndarray:
    """Cluster labels for the clustered spiral-alternating planner.

    Rule: (1) single linkage at ``link_factor``·ρ — points closer than 2ρ are "dense
    relative to ρ" (a Dubins path between them cannot turn freely), so groups separated by
    more than that are apart; (2) any cluster whose bounding-box diagonal exceeds
    ``max_extent_factor``·ρ is split in two by 2-means (seeded), recursively, so a spiral
    never has to cover more than a few turn diameters (its inner hulls stay flyable and the
    legs between clusters become the long straight legs of the alternating rule).
    """
    xy = np.asarray(xy, float)
    n = len(xy)
    if n == 0:
        return np.zeros(0, int)
    pairs = cKDTree(xy).query_pairs(link_factor * rho_m, output_type="ndarray")
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) \
        if len(pairs) else coo_matrix((n, n))
    _, labels = connected_components(g, directed=False)
    rng = np.random.default_rng(seed)
    out = np.empty(n, int)
    next_label = 0
    stack = [np.flatnonzero(labels == c) for c in np.unique(labels)]
    while stack:
        idx = stack.pop()
        ext = xy[idx].max(axis=0) - xy[idx].min(axis=0)
        if len(idx) >= 4 and math.hypot(*ext) > max_extent_factor * rho_m:
            parts = _two_means(xy[idx], rng)
            if 0 < parts.sum() < len(idx):
                stack.append(idx[parts])
                stack.append(idx[~parts])
                continue
        out[idx] = next_label
        next_label += 1
    return out


def _two_means(pts: np.ndarray, rng: np.random.Generator, iters: int = 30) -> np.ndarray:
    """Boolean split of ``pts`` by Lloyd's 2-means started across the longest axis."""
    c = pts - pts.mean(axis=0)
    axis = np.linalg.svd(c, full_matrices=False)[2][0]
    proj = c @ axis
    mask = proj > np.median(proj) + 1e-12 * rng.standard_normal()
    for _ in range(iters):
        if mask.all() or not mask.any():
            break
        a, b = pts[mask].mean(axis=0), pts[~mask].mean(axis=0)
        new = np.hypot(*(pts - a).T) < np.hypot(*(pts - b).T)
        if (new == mask).all():
            break
        mask = new
    return mask


# --------------------------------------------------------------------------- DTSPN solver

@dataclass
class DTSPNResult:
    """A solved tour: ``seq`` node indices (cyclic, seq[0] is the anchor), ``poses`` (k, 3)
    the pose at each visited node in sequence order, ``length_m`` the Dubins tour length."""

    seq: list
    poses: np.ndarray
    length_m: float
    notes: dict = field(default_factory=dict)


def _heading_grid(k: int, offset: float = 0.0) -> np.ndarray:
    return offset + np.arange(k) * (TWO_PI / k)


class DTSPNSolver:
    """Dubins TSP with neighbourhoods on discs, optionally with a fixed-pose anchor node.

    ``centres_m`` (n, 2), ``radii_m`` (n,) (0 for a point), ``rho_m`` the turn radius.
    ``anchor_pose`` (x, y, heading) adds node n, a fixed pose where the tour starts and ends
    (home). Positions inside a disc are kept at most ``shrink``·r from its centre so the
    δ-check by sampling passes with a margin.

    ``keep_out`` (a :class:`.keep_out.LegKeepOut`, e.g. no-fly zones with the path repair's
    clearance): a leg whose written waypoints' straight legs come within its clearance costs
    its length plus ``keep_out.penalty_m`` (up to twice that, the closer), in the leg table,
    in every DP and in the refinement, so the sequence and the pass headings are chosen with
    as few such legs as the search finds
    (legs between nodes outside each other's K nearest neighbours, computed outside the
    table on large sets, are not penalised). The result's ``length_m`` is the tour's Dubins
    length without penalties; ``notes['keep_out_legs']`` counts the legs that still meet it.

    ``pass_heading_rad`` (radians, counter-clockwise from east): every node but the anchor is
    passed on that heading or its reverse, the only two poses in which a camera fixed to the
    airframe sees a footprint planned at one yaw (a rectangle is the same turned by π); the
    heading grids then hold those two headings and the refinement moves positions only.
    ``lead_m``: each leg is costed as flown with straights of ``lead_m`` out of and into
    every vantage point, unless it is one straight (``_dtsp_kernels.leg_len``), as
    :func:`.planners.build_tour` flies it.
    """

    def __init__(self, centres_m, radii_m, rho_m: float, *, anchor_pose=None, seed: int = 0,
                 shrink: float = 0.999, keep_out=None, pass_heading_rad=None,
                 lead_m: float = 0.0):
        self.c = np.asarray(centres_m, float).reshape(-1, 2)
        self.r = np.broadcast_to(np.asarray(radii_m, float), (len(self.c),)).copy() * shrink
        self.rho = float(rho_m)
        self.n = len(self.c)
        self.anchor = None if anchor_pose is None else np.asarray(anchor_pose, float)
        self.rng = np.random.default_rng(seed)
        self.evals = 0
        self.keep_out = keep_out
        self.pass_heading = None if pass_heading_rad is None else float(pass_heading_rad)
        if self.anchor is not None:
            self.c = np.vstack([self.c, self.anchor[:2]])
            self.r = np.append(self.r, 0.0)
        self.m = len(self.c)          # nodes including the anchor
        # the kernels' leg geometry: ρ, then the lead of every node (none at the anchor)
        leads = np.full(self.m, float(lead_m))
        if self.anchor is not None:
            leads[self.n] = 0.0
        self.geo = (np.array([self.rho]) if lead_m <= 0 else
                    np.concatenate([[self.rho], leads]))

    # ---- state sets ------------------------------------------------------------------
    def _headings(self, k_headings: int) -> np.ndarray:
        """The heading grid of ``k_headings`` (with a pass heading: it and its reverse)."""
        if self.pass_heading is not None:
            return _heading_grid(2, self.pass_heading)
        return _heading_grid(k_headings)

    def initial_states(self, k_headings: int, m_positions: int) -> list[np.ndarray]:
        """Per node an (S, 3) array of candidate poses: ``m_positions`` points on the
        (shrunk) disc boundary (or the centre when r = 0 or m_positions = 0) times
        ``k_headings`` headings. The anchor has its one fixed pose."""
        states = []
        hs = self._headings(k_headings)
        for i in range(self.m):
            if self.anchor is not None and i == self.n:
                states.append(self.anchor[None, :].copy())
                continue
            if self.r[i] > 0 and m_positions > 0:
                ang = _heading_grid(m_positions)
                pos = self.c[i] + self.r[i] * np.column_stack([np.cos(ang), np.sin(ang)])
            else:
                pos = self.c[i][None, :]
            P = np.repeat(pos, len(hs), axis=0)
            H = np.tile(hs, len(pos))
            states.append(np.column_stack([P, H]))
        return states

    def local_states(self, poses: dict, step_pos: float, step_head: float) -> list[np.ndarray]:
        """Candidate poses near the current pose of each node: offsets of ``step_pos``·r in
        four directions (clipped into the disc) and headings ± ``step_head``."""
        states = []
        dirs = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]], float)
        for i in range(self.m):
            p = poses[i]
            if self.anchor is not None and i == self.n:
                states.append(self.anchor[None, :].copy())
                continue
            if self.r[i] > 0:
                off = (p[:2] - self.c[i])[None, :] + dirs * step_pos * self.r[i]
                norm = np.hypot(*off.T)
                scale = np.where(norm > self.r[i], self.r[i] / np.maximum(norm, 1e-300), 1.0)
                pos = self.c[i] + off * scale[:, None]
            else:
                pos = self.c[i][None, :]
            hs = p[2] + (np.zeros(1) if self.pass_heading is not None
                         else np.array([0.0, -step_head, step_head]))
            P = np.repeat(pos, len(hs), axis=0)
            H = np.tile(hs, len(pos))
            states.append(np.column_stack([P, H]))
        return states

    def cycle_length(self, seq, poses: np.ndarray) -> float:
        """Length (m) of the closed tour through ``poses`` (sequence order), leads included."""
        if len(self.geo) == 1:
            return poses_length(poses, self.rho)
        from . import _dtsp_kernels as K
        k = len(seq)
        return float(sum(K.leg_matrix(seq[t], poses[t:t + 1], seq[(t + 1) % k],
                                      poses[(t + 1) % k:(t + 1) % k + 1], self.geo)[0, 0]
                         for t in range(k)))

    # ---- dynamic programming over states ------------------------------------------------
    def _edge(self, A: np.ndarray, B: np.ndarray, i: int, j: int) -> np.ndarray:
        """Leg lengths from node i's poses ``A`` to node j's ``B`` (with leads and penalties)."""
        self.evals += len(A) * len(B)
        A, B = np.ascontiguousarray(A), np.ascontiguousarray(B)
        if len(self.geo) > 1:
            from . import _dtsp_kernels as K
            L = K.leg_matrix(i, A, j, B, self.geo)
        else:
            L = lengths_matrix(A, B, self.rho)
        if self.keep_out is not None:
            L = L + self.keep_out.penalty(A, B, self.rho)
        return L

    def dp(self, seq, states, *, anchor_state: int | None = None, return_index: bool = False):
        """Best poses for the cyclic sequence ``seq`` given per-node candidate ``states``.

        The first node of ``seq`` is the anchor of the cycle: with ``anchor_state`` (or a
        single state) the DP is linear from that state back to it; otherwise it runs for
        every state of the first node at once (min-plus, S³ per leg). Returns
        (length_m, poses (k, 3) in sequence order).
        """
        seq = list(seq)
        S0 = states[seq[0]]
        starts = S0 if anchor_state is None else S0[anchor_state:anchor_state + 1]
        k = len(seq)
        # cost[s0, s]: best length from start state s0 to state s of the current node
        cost = np.where(np.eye(len(starts), dtype=bool), 0.0, np.inf)
        prev_states = starts
        back = []
        for j in range(1, k + 1):
            nxt = starts if j == k else states[seq[j]]
            C = self._edge(prev_states, nxt, seq[j - 1], seq[j % k])   # (Sp, Sn)
            tot = cost[:, :, None] + C[None, :, :]                 # (S0, Sp, Sn)
            arg = np.argmin(tot, axis=1)                            # (S0, Sn)
            cost = np.take_along_axis(tot, arg[:, None, :], axis=1)[:, 0, :]
            back.append(arg)
            prev_states = nxt
        final = np.diagonal(cost)
        s0 = int(np.argmin(final))
        length = float(final[s0])
        # backtrack
        idx = [0] * (k + 1)
        idx[k] = s0
        for j in range(k, 0, -1):
            idx[j - 1] = int(back[j - 1][s0, idx[j]])
        poses = np.empty((k, 3))
        poses[0] = starts[idx[0]]
        for j in range(1, k):
            poses[j] = states[seq[j]][idx[j]]
        if return_index:
            first = idx[0] if anchor_state is None else anchor_state
            return length, poses, [first] + idx[1:k]
        return length, poses

    # ---- sampled (GTSP) local search ---------------------------------------------------------
    def grid_states(self, k_headings: int, m_positions: int) -> tuple[np.ndarray, np.ndarray]:
        """Uniform (m, S, 3) state grid (position-major) and the heading-flip permutation.
        Point nodes and the anchor repeat their one position; the anchor its one pose."""
        if self.pass_heading is not None:
            k_headings = 2
        k_headings += k_headings % 2                # even, so that flipping maps grid to grid
        hs = self._headings(k_headings)
        ang = _heading_grid(max(1, m_positions))
        S = k_headings * max(1, m_positions)
        states = np.empty((self.m, S, 3))
        for i in range(self.m):
            if self.anchor is not None and i == self.n:
                states[i] = self.anchor
                continue
            rad = self.r[i] if m_positions > 0 else 0.0
            pos = self.c[i] + rad * np.column_stack([np.cos(ang), np.sin(ang)])
            states[i, :, :2] = np.repeat(pos, k_headings, axis=0)
            states[i, :, 2] = np.tile(hs, len(pos))
        s = np.arange(S)
        flip = (s // k_headings) * k_headings + (s % k_headings + k_headings // 2) % k_headings
        return states, flip.astype(np.int64)

    def _neighbours(self, K: int) -> np.ndarray:
        K = min(K, self.m - 1)
        _, nb = cKDTree(self.c).query(self.c, k=K + 1)
        nb = np.asarray(nb).reshape(self.m, -1)
        # the node itself is usually first but not always (coincident points): drop it
        out = np.empty((self.m, K), np.int64)
        for i in range(self.m):
            row = [j for j in nb[i] if j != i][:K]
            out[i] = row
        return out

    # ---- driver ------------------------------------------------------------------------------
    def solve(self, seq0: list, *, k_headings: int = 16, m_positions: int = 4,
              neighbours: int = 8, window: int = 1, ils_rounds: int = 40,
              fine: tuple = (8, 4), refine_rounds: int = 6,
              max_table_bytes: float = 2e8, ils_budget: float = 1200.0,
              pass_budget: float = 1e4) -> DTSPNResult:
        """Optimise the cyclic visiting sequence ``seq0`` (all nodes, anchor first if any),
        or several start sequences (a list of them): each is improved, the best kept.

        1. states: ``m_positions`` points on each disc's boundary × ``k_headings`` headings
           (positions only where r > 0); legs to the K nearest neighbours tabulated;
        2. initial states by DP over the grid on ``seq0``; 2-opt/Or-opt local search with
           chain-DP scoring (``_dtsp_kernels``); ``ils_rounds`` seeded double-bridge kicks,
           each followed by local search, keeping the best;
        3. a DP on the finer grid ``fine`` (headings, positions) on the best sequence, then
           ``refine_rounds`` of continuous local refinement (offsets and headings halving).
        """
        from . import _dtsp_kernels as K

        starts = [list(seq0)] if np.ndim(seq0[0]) == 0 else [list(q) for q in seq0]
        if self.anchor is not None:
            starts = [q[q.index(self.n):] + q[:q.index(self.n)] for q in starts]
        k = len(starts[0])
        if k == 1:
            st = self.initial_states(1, 0)[starts[0][0]]
            return DTSPNResult(starts[0], st[:1].copy(), 0.0)
        # entry points on the disc boundaries matter only when the discs are not tiny
        # against the turn radius (below 5% of ρ the continuous refinement handles them)
        has_disc = bool((self.r > 0.05 * self.rho).any())
        mpos = m_positions if has_disc else 0
        kh = 2 if self.pass_heading is not None else k_headings
        Kn = max(1, min(neighbours, self.m - 1))
        # keep the leg table within budget (large n): fewer states first
        while self.m * Kn * (kh * max(1, mpos)) ** 2 * 8 > max_table_bytes and kh * max(1, mpos) > 8:
            if mpos > 2:
                mpos //= 2
            else:
                kh //= 2
        states, flip = self.grid_states(kh, mpos)
        cand = self._neighbours(Kn)
        S = states.shape[1]
        if self.m * self.m * S * S * 8 <= max_table_bytes / 2:
            nb = np.zeros((self.m, 0), np.int64)            # dense table of all legs
            table = K.build_dense_table(states, self.geo)
        else:
            nb = _symmetric_neighbours(cand)
            table = K.build_table(states, nb, self.geo)
        self.evals += table.size
        penalised = 0 if self.keep_out is None else \
            self.keep_out.penalise(table, states, nb, self.rho)
        # cache of leg matrices between pairs outside the table (bounded memory)
        slots = 0 if nb.shape[1] == 0 else int(max_table_bytes / 2 / (S * S * 8))
        cache, pool, cnt = K.new_cache(slots, S)
        cc = (cache, pool)
        grid_list = [states[i] for i in range(self.m)]
        # local-search passes: up to 50 (k ≤ 200 nodes), then pass_budget / k, at least 5
        # (a pass costs O(k·K)); a count, not a clock, so the result is deterministic.
        # 1,000 random points at ρ = 20 m: 10 passes give the same length as 50 (±1 %)
        passes = int(max(5, min(50, pass_budget / k)))
        best_len, best_seq, best_st, best_start = math.inf, None, None, 0
        rounds_done = 0
        for si, seq in enumerate(starts):
            # initial states on the start order by DP over the grid, then local search
            L0, P0, idx0 = self.dp(seq, grid_list, return_index=True)
            st = np.zeros(self.m, np.int64)
            st[seq] = idx0
            cur_seq = np.asarray(seq, np.int64)
            K.local_search(cur_seq, st, states, flip, cand, nb, table, self.geo, window,
                           passes, cache, pool, cnt)
            cur_len = K.tour_cost(cur_seq, st, states, nb, table, self.geo, *cc)
            cur_st = st
            if k >= 8:
                # deterministic effort: fewer kicks on large tours (each costs O(k) moves)
                for _ in range(min(ils_rounds, int(ils_budget / k))):
                    cseq = np.asarray(_double_bridge(list(cur_seq), self.rng), np.int64)
                    cst = cur_st.copy()
                    K.local_search(cseq, cst, states, flip, cand, nb, table, self.geo, window,
                                   passes, cache, pool, cnt)
                    L = K.tour_cost(cseq, cst, states, nb, table, self.geo, *cc)
                    rounds_done += 1
                    if L < cur_len - 1e-9:
                        cur_len, cur_seq, cur_st = L, cseq, cst
            if cur_len < best_len:
                best_len, best_seq, best_st, best_start = cur_len, cur_seq, cur_st, si
        seq = [int(v) for v in best_seq]
        length = float(best_len)
        poses = states[best_seq, best_st[best_seq]]
        # finer grid DP on the final sequence, the first node kept at its pose (linear DP,
        # S² per leg), then refinement
        fk, fm = fine
        fine_states = self.initial_states(fk, fm if (self.r > 0).any() else 0)
        fine_states = [np.vstack([fs, poses[j][None, :]]) for j, fs in
                       sorted(zip(range(k), [fine_states[v] for v in seq]), key=lambda t: t[0])]
        by_node = [None] * self.m
        for j, v in enumerate(seq):
            by_node[v] = fine_states[j]
        L, P = self.dp(seq, by_node, anchor_state=len(by_node[seq[0]]) - 1)
        if L < length:
            length, poses = L, P
        step_p, step_h = 0.5, TWO_PI / max(fk, kh) / 2
        # refinement rounds: halved on large tours (each is a DP over 15 states a node; at
        # 1,000 points the last three rounds shorten the tour by < 0.5 % for ~0.4 s)
        for _ in range(refine_rounds if k <= 200 else max(2, refine_rounds // 2)):
            pose = {node: poses[j] for j, node in enumerate(seq)}
            loc = self.local_states(pose, step_p, step_h)
            L, P = self.dp(seq, loc)
            if L <= length:
                length, poses = L, P
            step_p *= 0.5
            step_h *= 0.5
        notes = {"grid_states": int(states.shape[1]), "neighbours": Kn,
                 "ils_rounds": rounds_done, "grid_length_m": float(best_len),
                 "best_start": best_start, "dense_table": bool(nb.shape[1] == 0)}
        if self.keep_out is not None:
            length = self.cycle_length(seq, poses)   # the tour's length, penalties off
            notes["grid_length_m"] = None
            notes["keep_out_legs"] = self.keep_out.legs_meeting(poses, self.rho)
            notes["keep_out_table_legs"] = penalised
        return DTSPNResult(seq, poses, float(length), notes=notes)


def _symmetric_neighbours(nb: np.ndarray) -> np.ndarray:
    """Rows j ∈ KNN(i) ∪ {j : i ∈ KNN(j)}, padded with -1: the pairs local search meets."""
    m = len(nb)
    rows = [set(r.tolist()) for r in nb]
    for i in range(m):
        for j in nb[i]:
            rows[int(j)].add(i)
    width = max(len(r) for r in rows)
    out = np.full((m, width), -1, np.int64)
    for i, r in enumerate(rows):
        out[i, :len(r)] = sorted(r)
    return out


def _double_bridge(seq: list, rng: np.random.Generator) -> list:
    """Double-bridge kick keeping seq[0] first: A B C D -> A C B D."""
    k = len(seq)
    if k < 8:
        i, j = sorted(rng.choice(np.arange(1, k), size=2, replace=False))
        s = list(seq)
        s[i], s[j] = s[j], s[i]
        return s
    a, b, c = sorted(rng.choice(np.arange(2, k - 1), size=3, replace=False))
    return seq[:a] + seq[b:c] + seq[a:b] + seq[c:]
