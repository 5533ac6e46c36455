"""Keep-out polygons for the fixed-wing tour planners: which Dubins legs come too close.

A :class:`LegKeepOut` is a set of polygons (local frame, metres) and a clearance ``clear_m``;
a Dubins shortest path between two poses *meets* it when some point of the path is within
``clear_m`` of a polygon (or inside one). The planners use it to steer the tour's pass
headings and order away from legs the path repair would have to re-route (a fixed wing near
a no-fly zone has little room to turn: a repaired leg can cost many turn radii, a leg chosen
clear of the zone in the first place costs nothing). The test is the planners' own and is
conservative only up to its sampling bound (below); the path repair and the path certificate
judge the written mission afterwards, whatever the planner chose.

Sampling bound: the path is sampled every ≤ ``step_m`` of arc length (and at its end), so
every point of it is within step/2 of a sample; a leg is judged clear when every sample is at
least ``clear_m + step/2`` from every polygon, which implies every point of the path is at
least ``clear_m`` from them. Distances are exact point–polygon distances (edges; inside by
the even–odd rule per polygon, holes included).

Shortcut (exact, not a heuristic): every point P of a path of length L from A to B has
|AP| + |PB| ≤ L, so a path can only come within r of a polygon when
dist(A, polygons) + dist(B, polygons) ≤ L + 2r; pairs outside that ellipse are not sampled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ._dubins_kernels import _m2pi, dubins_len

TWO_PI = 2.0 * math.pi

# turn of each segment of each word, in dubins.WORDS order (LSL, LSR, RSL, RSR, RLR, LRL)
_TURN = np.array([[1, 0, 1], [1, 0, -1], [-1, 0, 1], [-1, 0, -1], [-1, 1, -1], [1, -1, 1]],
                 np.float64)


@njit(cache=True)
def dubins_word(x0, y0, h0, x1, y1, h1, rho):
    """(word index in dubins.WORDS order, t, p, q in metres) of the shortest Dubins path:
    the same closed forms and the same order of comparison as ``dubins_len``."""
    dx = x1 - x0
    dy = y1 - y0
    d = math.sqrt(dx * dx + dy * dy) / rho
    th = math.atan2(dy, dx) if d > 0.0 else 0.0
    a = _m2pi(h0 - th)
    b = _m2pi(h1 - th)
    sa = math.sin(a)
    sb = math.sin(b)
    ca = math.cos(a)
    cb = math.cos(b)
    cab = math.cos(a - b)
    d2 = d * d
    best = math.inf
    w, bt, bp, bq = -1, 0.0, 0.0, 0.0
    # LSL
    p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sa - sb)
    if p2 >= -1e-12:
        if p2 < 1e-14:
            t, p, q = _m2pi(b - a), 0.0, 0.0
        else:
            tmp = math.atan2(cb - ca, d + sa - sb)
            t, p, q = _m2pi(-a + tmp), math.sqrt(p2), _m2pi(b - tmp)
        if t + p + q < best:
            best, w, bt, bp, bq = t + p + q, 0, t, p, q
    # RSR
    p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sb - sa)
    if p2 >= -1e-12:
        if p2 < 1e-14:
            t, p, q = _m2pi(a - b), 0.0, 0.0
        else:
            tmp = math.atan2(ca - cb, d - sa + sb)
            t, p, q = _m2pi(a - tmp), math.sqrt(p2), _m2pi(-b + tmp)
        if t + p + q < best:
            best, w, bt, bp, bq = t + p + q, 3, t, p, q
    # LSR
    p2 = -2.0 + d2 + 2.0 * cab + 2.0 * d * (sa + sb)
    if p2 >= -1e-12:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        t, q = _m2pi(-a + tmp), _m2pi(-b + tmp)
        if t + p + q < best:
            best, w, bt, bp, bq = t + p + q, 1, t, p, q
    # RSL
    p2 = -2.0 + d2 + 2.0 * cab - 2.0 * d * (sa + sb)
    if p2 >= -1e-12:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        t, q = _m2pi(a - tmp), _m2pi(b - tmp)
        if t + p + q < best:
            best, w, bt, bp, bq = t + p + q, 2, t, p, q
    # RLR
    c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
    if abs(c) <= 1.0:
        phi = math.atan2(ca - cb, d - sa + sb)
        p = _m2pi(TWO_PI - math.acos(c))
        t = _m2pi(a - phi + p / 2.0)
        q = _m2pi(a - b - t + p)
        if t + p + q < best:
            best, w, bt, bp, bq = t + p + q, 4, t, p, q
    # LRL
    c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
    if abs(c) <= 1.0:
        phi = math.atan2(ca - cb, d + sa - sb)
        p = _m2pi(TWO_PI - math.acos(c))
        t = _m2pi(-a - phi + p / 2.0)
        q = _m2pi(b - a - t + p)
        if t + p + q < best:
            best, w, bt, bp, bq = t + p + q, 5, t, p, q
    return w, bt * rho, bp * rho, bq * rho


@njit(cache=True)
def _poly_distance(px, py, edges, lo, hi):
    """Distance (m) from (px, py) to the polygon whose edges (x0, y0, x1, y1) are
    edges[lo:hi] (every ring, holes included); 0 inside (even–odd rule)."""
    best = math.inf
    inside = False
    for e in range(lo, hi):
        x0, y0, x1, y1 = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        if (y0 > py) != (y1 > py):
            xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
            if px < xc:
                inside = not inside
        dx, dy = x1 - x0, y1 - y0
        ll = dx * dx + dy * dy
        u = 0.0 if ll <= 0.0 else ((px - x0) * dx + (py - y0) * dy) / ll
        u = min(1.0, max(0.0, u))
        ex, ey = x0 + u * dx - px, y0 + u * dy - py
        dd = ex * ex + ey * ey
        if dd < best:
            best = dd
    return 0.0 if inside else math.sqrt(best)


@njit(cache=True)
def _distance(px, py, edges, ptr):
    """Distance (m) from (px, py) to the nearest of the polygons (0 inside one)."""
    best = math.inf
    for k in range(ptr.shape[0] - 1):
        d = _poly_distance(px, py, edges, ptr[k], ptr[k + 1])
        if d < best:
            best = d
    return best


@njit(cache=True)
def path_meets(x0, y0, h0, x1, y1, h1, rho, edges, ptr, bbox, clear, step):
    """Whether the shortest Dubins path (x0, y0, h0) → (x1, y1, h1) comes within ``clear``
    of a polygon, judged on samples every ≤ ``step`` of arc length against clear + step/2
    (see the module docstring)."""
    reach = clear + 0.5 * step
    w, t, p, q = dubins_word(x0, y0, h0, x1, y1, h1, rho)
    segs = (t, p, q)
    x, y, h = x0, y0, h0
    for k in range(3):
        s_len = segs[k]
        turn = _TURN[w, k]
        n = max(1, int(math.ceil(s_len / step)))
        for i in range(n + 1 if k == 2 else n):
            s = s_len * i / n
            if turn == 0.0:
                px, py = x + s * math.cos(h), y + s * math.sin(h)
            else:
                h2 = h + turn * s / rho
                px = x + turn * rho * (math.sin(h2) - math.sin(h))
                py = y - turn * rho * (math.cos(h2) - math.cos(h))
            if px < bbox[0] - reach or px > bbox[2] + reach or \
                    py < bbox[1] - reach or py > bbox[3] + reach:
                continue
            if _distance(px, py, edges, ptr) < reach:
                return True
        # advance to the segment's end
        if turn == 0.0:
            x, y = x + s_len * math.cos(h), y + s_len * math.sin(h)
        else:
            h2 = h + turn * s_len / rho
            x = x + turn * rho * (math.sin(h2) - math.sin(h))
            y = y - turn * rho * (math.cos(h2) - math.cos(h))
            h = h2
    return False


@njit(cache=True)
def _pose_distances(P, edges, ptr):
    out = np.empty(P.shape[0])
    for i in range(P.shape[0]):
        out[i] = _distance(P[i, 0], P[i, 1], edges, ptr)
    return out


@njit(cache=True)
def meets_matrix(A, B, rho, edges, ptr, bbox, clear, step):
    """(len(A), len(B)) booleans: the leg from pose A[i] to pose B[j] meets the polygons."""
    dA = _pose_distances(A, edges, ptr)
    dB = _pose_distances(B, edges, ptr)
    reach = clear + 0.5 * step
    out = np.zeros((A.shape[0], B.shape[0]), np.bool_)
    for i in range(A.shape[0]):
        a = A[i]
        for j in range(B.shape[0]):
            b = B[j]
            L = dubins_len(a[0], a[1], a[2], b[0], b[1], b[2], rho)
            if dA[i] + dB[j] > L + 2.0 * reach:
                continue
            out[i, j] = path_meets(a[0], a[1], a[2], b[0], b[1], b[2], rho, edges, ptr,
                                   bbox, clear, step)
    return out


@njit(cache=True)
def penalise_table(table, states, nb, rho, edges, ptr, bbox, clear, step, penalty):
    """Add ``penalty`` to every leg of a DTSPN leg table (``_dtsp_kernels.build_table`` /
    ``build_dense_table`` layout: dense when ``nb`` has no columns) whose Dubins path meets
    the polygons; the table's entries are the legs' lengths. Returns how many were."""
    m, S, _ = states.shape
    reach = clear + 0.5 * step
    d = np.empty((m, S))
    for i in range(m):
        d[i] = _pose_distances(states[i], edges, ptr)
    dense = nb.shape[1] == 0
    K = m if dense else nb.shape[1]
    count = 0
    for i in range(m):
        for kk in range(K):
            j = kk if dense else nb[i, kk]
            if j < 0 or j == i:
                continue
            for s in range(S):
                a = states[i, s]
                for r in range(S):
                    if d[i, s] + d[j, r] > table[i, kk, s, r] + 2.0 * reach:
                        continue
                    b = states[j, r]
                    if path_meets(a[0], a[1], a[2], b[0], b[1], b[2], rho, edges, ptr, bbox,
                                  clear, step):
                        table[i, kk, s, r] += penalty
                        count += 1
    return count


@dataclass(frozen=True, eq=False)
class LegKeepOut:
    """Polygons (shapely, local frame, m) a fixed-wing tour's Dubins legs keep ``clear_m``
    (m) from, judged on samples every ``step_m`` (m); ``penalty_m`` (m) is what a planner adds
    to the length of a leg that does not (large: one such leg outweighs any detour)."""

    edges: np.ndarray       # (E, 4) x0, y0, x1, y1 of every ring's edges, polygon by polygon
    ptr: np.ndarray         # (polygons + 1,) edges[ptr[k]:ptr[k + 1]] belong to polygon k
    bbox: np.ndarray        # (4,) min x, min y, max x, max y of all polygons
    clear_m: float
    step_m: float = 2.0
    penalty_m: float = 1e4

    @classmethod
    def from_polygons(cls, polygons, clear_m: float, *, step_m: float = 2.0,
                      penalty_m: float = 1e4) -> "LegKeepOut | None":
        """From shapely (Multi)Polygons; None when there are none."""
        edges, ptr = [], [0]
        for g in polygons:
            for poly in getattr(g, "geoms", [g]):
                for ring in [poly.exterior, *poly.interiors]:
                    c = np.asarray(ring.coords, float)[:, :2]
                    edges.append(np.hstack([c[:-1], c[1:]]))
                ptr.append(ptr[-1] + sum(len(r.coords) - 1
                                         for r in [poly.exterior, *poly.interiors]))
        if not edges:
            return None
        E = np.ascontiguousarray(np.vstack(edges))
        bbox = np.array([min(E[:, 0].min(), E[:, 2].min()), min(E[:, 1].min(), E[:, 3].min()),
                         max(E[:, 0].max(), E[:, 2].max()), max(E[:, 1].max(), E[:, 3].max())])
        return cls(edges=E, ptr=np.asarray(ptr, np.int64), bbox=bbox, clear_m=float(clear_m),
                   step_m=float(step_m), penalty_m=float(penalty_m))

    def meets(self, A: np.ndarray, B: np.ndarray, rho_m: float) -> np.ndarray:
        """(len(A), len(B)) booleans: the Dubins leg from pose A[i] to B[j] meets the set."""
        A = np.ascontiguousarray(np.asarray(A, float).reshape(-1, 3))
        B = np.ascontiguousarray(np.asarray(B, float).reshape(-1, 3))
        return meets_matrix(A, B, float(rho_m), self.edges, self.ptr, self.bbox,
                            self.clear_m, self.step_m)

    def legs_meeting(self, poses: np.ndarray, rho_m: float, *, closed: bool = True) -> int:
        """How many legs of the pose sequence (k, 3) (closed back to the first) meet it."""
        p = np.asarray(poses, float).reshape(-1, 3)
        if len(p) < 2:
            return 0
        q0 = p if closed else p[:-1]
        q1 = np.roll(p, -1, axis=0) if closed else p[1:]
        return int(sum(bool(self.meets(a, b, rho_m)[0, 0]) for a, b in zip(q0, q1)))

    def penalise(self, table: np.ndarray, states: np.ndarray, nb: np.ndarray,
                 rho_m: float) -> int:
        """:func:`penalise_table` in place; how many legs were penalised."""
        return int(penalise_table(table, np.ascontiguousarray(states), nb, float(rho_m),
                                  self.edges, self.ptr, self.bbox, self.clear_m, self.step_m,
                                  self.penalty_m))
