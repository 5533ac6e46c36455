"""Keep-out polygons for the fixed-wing tour planners: which Dubins legs come too close.

A :class:`LegKeepOut` is a set of polygons (local frame, metres) and a clearance ``clear_m``.
The autopilot flies straight between the waypoints a tour writes along each Dubins path (its
ends, every junction of its segments, every ≤ 30° along its arcs: ``dubins.path_waypoints``);
a Dubins leg *meets* the keep-out when one of those straight legs comes within ``clear_m`` of
a polygon (or enters one). Distances are exact segment–polygon distances (edges; inside by
the even–odd rule per polygon, holes included). The planners use it to steer the tour's pass
headings and order away from legs the path repair would have to re-route (a fixed wing near
a no-fly zone has little room to turn: a repaired leg can cost many turn radii, a leg chosen
clear of the zone in the first place costs nothing). It is the planners' own test; the path
repair and the path certificate judge the written mission afterwards, whatever was chosen.

Shortcut (exact, not a heuristic): every point P of a path of length L from A to B, and of
the chords between points of it, has |AP| + |PB| ≤ L, so a leg can only come within r of a
polygon when dist(A, polygons) + dist(B, polygons) ≤ L + 2r; pairs outside that ellipse are
not examined.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ._dubins_kernels import mod_two_pi, dubins_len

TWO_PI = 2.0 * math.pi

# turn of each segment of each word, in dubins.WORDS order (LSL, LSR, RSL, RSR, RLR, LRL)
_TURN = np.array([[1, 0, 1], [1, 0, -1], [-1, 0, 1], [-1, 0, -1], [-1, 1, -1], [1, -1, 1]],
                 np.float64)


@njit(cache=True)
def dubins_words(x0, y0, h0, x1, y1, h1, rho):
    """(6, 3) segment lengths (m) t, p, q of every Dubins word from (x0, y0, h0) to
    (x1, y1, h1), in dubins.WORDS order (inf where a word does not exist): the closed forms
    of ``dubins_len``."""
    out = np.full((6, 3), np.inf)
    dx = x1 - x0
    dy = y1 - y0
    d = math.sqrt(dx * dx + dy * dy) / rho
    th = math.atan2(dy, dx) if d > 0.0 else 0.0
    a = mod_two_pi(h0 - th)
    b = mod_two_pi(h1 - th)
    sa = math.sin(a)
    sb = math.sin(b)
    ca = math.cos(a)
    cb = math.cos(b)
    cab = math.cos(a - b)
    d2 = d * d
    # LSL
    p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sa - sb)
    if p2 >= -1e-12:
        if p2 < 1e-14:
            out[0, 0], out[0, 1], out[0, 2] = mod_two_pi(b - a), 0.0, 0.0
        else:
            tmp = math.atan2(cb - ca, d + sa - sb)
            out[0, 0], out[0, 1], out[0, 2] = mod_two_pi(-a + tmp), math.sqrt(p2), mod_two_pi(b - tmp)
    # LSR
    p2 = -2.0 + d2 + 2.0 * cab + 2.0 * d * (sa + sb)
    if p2 >= -1e-12:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out[1, 0], out[1, 1], out[1, 2] = mod_two_pi(-a + tmp), p, mod_two_pi(-b + tmp)
    # RSL
    p2 = -2.0 + d2 + 2.0 * cab - 2.0 * d * (sa + sb)
    if p2 >= -1e-12:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out[2, 0], out[2, 1], out[2, 2] = mod_two_pi(a - tmp), p, mod_two_pi(b - tmp)
    # RSR
    p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sb - sa)
    if p2 >= -1e-12:
        if p2 < 1e-14:
            out[3, 0], out[3, 1], out[3, 2] = mod_two_pi(a - b), 0.0, 0.0
        else:
            tmp = math.atan2(ca - cb, d - sa + sb)
            out[3, 0], out[3, 1], out[3, 2] = mod_two_pi(a - tmp), math.sqrt(p2), mod_two_pi(-b + tmp)
    # RLR
    c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
    if abs(c) <= 1.0:
        phi = math.atan2(ca - cb, d - sa + sb)
        p = mod_two_pi(TWO_PI - math.acos(c))
        t = mod_two_pi(a - phi + p / 2.0)
        out[4, 0], out[4, 1], out[4, 2] = t, p, mod_two_pi(a - b - t + p)
    # LRL
    c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
    if abs(c) <= 1.0:
        phi = math.atan2(ca - cb, d + sa - sb)
        p = mod_two_pi(TWO_PI - math.acos(c))
        t = mod_two_pi(-a - phi + p / 2.0)
        out[5, 0], out[5, 1], out[5, 2] = t, p, mod_two_pi(b - a - t + p)
    return out * rho


#: two words whose lengths differ by less than this (m) are both taken for the shortest:
#: which one the tour writes depends on rounding, so a leg is judged by the worse of them
_TIE_M = 1e-6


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
def _segment_distance(ax, ay, bx, by, cx, cy, dx, dy):
    """Distance (m) between the segments ab and cd (0 when they cross)."""
    # proper or touching crossing: orientations of each segment's ends about the other
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if ((d1 > 0.0) != (d2 > 0.0)) and ((d3 > 0.0) != (d4 > 0.0)):
        return 0.0
    best = math.inf
    for px, py, x0, y0, x1, y1 in ((ax, ay, cx, cy, dx, dy), (bx, by, cx, cy, dx, dy),
                                   (cx, cy, ax, ay, bx, by), (dx, dy, ax, ay, bx, by)):
        ex, ey = x1 - x0, y1 - y0
        ll = ex * ex + ey * ey
        u = 0.0 if ll <= 0.0 else ((px - x0) * ex + (py - y0) * ey) / ll
        u = min(1.0, max(0.0, u))
        fx, fy = x0 + u * ex - px, y0 + u * ey - py
        best = min(best, math.sqrt(fx * fx + fy * fy))
    return best


@njit(cache=True)
def _chord_distance(ax, ay, bx, by, edges, ptr, bbox, cap):
    """Distance (m) from the segment ab to the nearest polygon (0 if it enters one), or
    ``cap`` when that is at least ``cap`` (the segment's box is ``cap`` off theirs)."""
    if max(ax, bx) < bbox[0] - cap or min(ax, bx) > bbox[2] + cap or \
            max(ay, by) < bbox[1] - cap or min(ay, by) > bbox[3] + cap:
        return cap
    best = cap
    for k in range(ptr.shape[0] - 1):
        lo, hi = ptr[k], ptr[k + 1]
        if _poly_distance(ax, ay, edges, lo, hi) == 0.0:
            return 0.0
        for e in range(lo, hi):
            d = _segment_distance(ax, ay, bx, by, edges[e, 0], edges[e, 1], edges[e, 2],
                                  edges[e, 3])
            if d < best:
                best = d
    return best


#: turn between the shaping waypoints the fixed-wing tours write along an arc (rad): the rule
#: of dubins.path_waypoints (ARC_WAYPOINT_STEP_RAD), repeated here for the compiled kernel
_ARC_STEP_RAD = math.radians(30.0)


@njit(cache=True, inline="always")
def _advance(x, y, h, turn, s, rho):
    """The pose (x, y m, heading rad) after ``s`` metres along a straight (``turn`` 0) or an
    arc of radius ``rho`` turning left (+1) or right (-1)."""
    if turn == 0.0:
        return x + s * math.cos(h), y + s * math.sin(h), h
    h2 = h + turn * s / rho
    return (x + turn * rho * (math.sin(h2) - math.sin(h)),
            y - turn * rho * (math.cos(h2) - math.cos(h)), h2)


@njit(cache=True)
def _word_clearance(x0, y0, h0, x1, y1, w, segs, rho, edges, ptr, bbox, cap):
    """:func:`path_clearance` of the one word ``w`` with segment lengths ``segs`` (m)."""
    total = segs[0] + segs[1] + segs[2]
    x, y, h = x0, y0, h0
    px, py = x0, y0           # the last waypoint
    s0 = 0.0
    best = cap
    for k in range(3):
        seg = segs[k]
        if seg <= 1e-9:
            continue
        turn = _TURN[w, k]
        sub = 1 if turn == 0.0 else max(1, int(math.ceil(seg / rho / _ARC_STEP_RAD - 1e-9)))
        for j in range(1, sub + 1):
            s = seg * j / sub
            qx, qy, _ = _advance(x, y, h, turn, s, rho)
            if s0 + s < total - 1e-6 * max(1.0, rho):
                d = _chord_distance(px, py, qx, qy, edges, ptr, bbox, best)
                if d < best:
                    best = d
                px, py = qx, qy
        x, y, h = _advance(x, y, h, turn, seg, rho)
        s0 += seg
    d = _chord_distance(px, py, x1, y1, edges, ptr, bbox, best)
    return min(best, d)


@njit(cache=True)
def path_clearance(x0, y0, h0, x1, y1, h1, rho, edges, ptr, bbox, cap):
    """Least distance (m, at most ``cap``) from the polygons to the straight legs between
    the waypoints a tour writes along the shortest Dubins path (x0, y0, h0) → (x1, y1, h1):
    its ends, every junction of its segments and every ≤ 30° along its arcs (the rule of
    ``dubins.path_waypoints``). Exact segment–polygon distances; when two words tie for the
    shortest (within :data:`_TIE_M`), the lesser of their clearances."""
    W = dubins_words(x0, y0, h0, x1, y1, h1, rho)
    lens = W[:, 0] + W[:, 1] + W[:, 2]
    shortest = lens.min()
    best = cap
    for w in range(6):
        if lens[w] <= shortest + _TIE_M:
            best = min(best, _word_clearance(x0, y0, h0, x1, y1, w, W[w], rho, edges, ptr,
                                             bbox, best))
    return best


@njit(cache=True, inline="always")
def _penalty(clearance, clear, penalty):
    """``penalty`` (m) for a leg that comes within ``clear`` of a polygon, up to twice it the
    deeper it comes (so that among legs that cannot keep clear the search prefers the ones
    that come least close); 0 for a leg that keeps clear."""
    if clearance >= clear:
        return 0.0
    return penalty * (2.0 - clearance / clear)


@njit(cache=True)
def _pose_distances(P, edges, ptr):
    out = np.empty(P.shape[0])
    for i in range(P.shape[0]):
        out[i] = _distance(P[i, 0], P[i, 1], edges, ptr)
    return out


@njit(cache=True)
def clearance_matrix(A, B, rho, edges, ptr, bbox, clear):
    """(len(A), len(B)) :func:`path_clearance` of the leg from pose A[i] to pose B[j],
    capped at ``clear`` (legs that keep ``clear`` away get ``clear``)."""
    dA = _pose_distances(A, edges, ptr)
    dB = _pose_distances(B, edges, ptr)
    out = np.full((A.shape[0], B.shape[0]), clear)
    for i in range(A.shape[0]):
        a = A[i]
        for j in range(B.shape[0]):
            b = B[j]
            L = dubins_len(a[0], a[1], a[2], b[0], b[1], b[2], rho)
            if dA[i] + dB[j] > L + 2.0 * clear:
                continue      # outside the ellipse every point of the path lies in
            out[i, j] = path_clearance(a[0], a[1], a[2], b[0], b[1], b[2], rho, edges, ptr,
                                       bbox, clear)
    return out


@njit(cache=True)
def penalise_table(table, states, nb, rho, edges, ptr, bbox, clear, penalty):
    """Add :func:`_penalty` to every leg of a DTSPN leg table (``_dtsp_kernels.build_table``
    / ``build_dense_table`` layout: dense when ``nb`` has no columns) whose written legs come
    within ``clear`` of the polygons; the table's entries are the legs' lengths. Returns how
    many were."""
    m, S, _ = states.shape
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
                    if d[i, s] + d[j, r] > table[i, kk, s, r] + 2.0 * clear:
                        continue
                    b = states[j, r]
                    c = path_clearance(a[0], a[1], a[2], b[0], b[1], b[2], rho, edges, ptr,
                                       bbox, clear)
                    if c < clear:
                        table[i, kk, s, r] += _penalty(c, clear, penalty)
                        count += 1
    return count


@dataclass(frozen=True, eq=False)
class LegKeepOut:
    """Polygons (shapely, local frame, m) that the written legs of a fixed-wing tour's Dubins
    paths keep ``clear_m`` (m) from; ``penalty_m`` (m) is what a planner adds to the length of
    a leg that does not, up to twice it the closer the leg comes (large: one such leg
    outweighs any detour)."""

    edges: np.ndarray       # (E, 4) x0, y0, x1, y1 of every ring's edges, polygon by polygon
    ptr: np.ndarray         # (polygons + 1,) edges[ptr[k]:ptr[k + 1]] belong to polygon k
    bbox: np.ndarray        # (4,) min x, min y, max x, max y of all polygons
    clear_m: float
    penalty_m: float = 1e4

    @classmethod
    def from_polygons(cls, polygons, clear_m: float, *,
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
                   penalty_m=float(penalty_m))

    def clearance(self, A: np.ndarray, B: np.ndarray, rho_m: float) -> np.ndarray:
        """(len(A), len(B)) least distance (m, capped at ``clear_m``) from the polygons to
        the written legs of the Dubins path from pose A[i] to B[j]."""
        A = np.ascontiguousarray(np.asarray(A, float).reshape(-1, 3))
        B = np.ascontiguousarray(np.asarray(B, float).reshape(-1, 3))
        return clearance_matrix(A, B, float(rho_m), self.edges, self.ptr, self.bbox,
                                self.clear_m)

    def penalty(self, A: np.ndarray, B: np.ndarray, rho_m: float) -> np.ndarray:
        """(len(A), len(B)) what a planner adds (m) to the leg from pose A[i] to B[j]."""
        c = self.clearance(A, B, rho_m)
        return np.where(c < self.clear_m, self.penalty_m * (2.0 - c / self.clear_m), 0.0)

    def legs_meeting(self, poses: np.ndarray, rho_m: float, *, closed: bool = True) -> int:
        """How many legs of the pose sequence (k, 3) (closed back to the first) come within
        ``clear_m`` of the polygons."""
        p = np.asarray(poses, float).reshape(-1, 3)
        if len(p) < 2:
            return 0
        q0 = p if closed else p[:-1]
        q1 = np.roll(p, -1, axis=0) if closed else p[1:]
        return int(sum(bool(self.clearance(a, b, rho_m)[0, 0] < self.clear_m)
                       for a, b in zip(q0, q1)))

    def penalise(self, table: np.ndarray, states: np.ndarray, nb: np.ndarray,
                 rho_m: float) -> int:
        """:func:`penalise_table` in place; how many legs were penalised."""
        return int(penalise_table(table, np.ascontiguousarray(states), nb, float(rho_m),
                                  self.edges, self.ptr, self.bbox, self.clear_m,
                                  self.penalty_m))
