"""Euclidean TSP order over points, from the fast-tsp solver.

fast-tsp's Held–Karp solves up to 16 nodes exactly (it wants integer distances in
[0, 65535], so distances are scaled to that range; the rounding, ≤ max distance / 131070 per
edge, only affects ties). Beyond, a 2-opt/Or-opt iterated local search with a budget counted
in kicks (:mod:`._tsp_kernels`). fast-tsp's own heuristic stops on a wall clock and seeds
itself per call, so two runs on the same input gave different tours; it is not used.
"""
from __future__ import annotations

import numpy as np

_MAX_INT_DISTANCE = 65000


def tour_length_m(points_m: np.ndarray, order, closed: bool = True) -> float:
    """Length of the polyline through ``points_m[order]`` (m), closed back to the start."""
    p = np.asarray(points_m, float)[np.asarray(order, int)]
    if closed:
        p = np.vstack([p, p[:1]])
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


#: fast-tsp's exact solver (Held–Karp) up to this many nodes (20 nodes: 0.12 s)
EXACT_MAX_NODES = 16
#: neighbour-list length of the local search
NEIGHBOURS = 10
#: rows per block when building the matrix and the neighbour lists
_ROW_BLOCK = 256


def default_kicks(n: int) -> int:
    """Search budget for n points, as a count of iterated-local-search kicks: 20 per point
    between 1,000 and 10,000 (1,000 random points: 1.3 s, 1 % above fast-tsp's 2 s
    wall-clock search; 300 points: 0.2 %; 100 points: equal)."""
    return int(min(10_000, max(1_000, 20 * n)))


def _nearest_neighbour(D: np.ndarray, start: int) -> np.ndarray:
    n = len(D)
    left = np.ones(n, bool)
    order = np.empty(n, np.int64)
    order[0], left[start] = start, False
    for k in range(1, n):
        row = np.where(left, D[order[k - 1]], np.inf)
        j = int(np.argmin(row))
        order[k], left[j] = j, False
    return order


def solve_tsp_matrix(dist: np.ndarray, *, start: int = 0, kicks: int | None = None,
                     seed: int = 0) -> list[int]:
    """A short closed tour for the symmetric distance matrix ``dist``, from ``start``.

    Deterministic: exact (fast-tsp's Held–Karp) up to :data:`EXACT_MAX_NODES` nodes,
    beyond a 2-opt/Or-opt iterated local search whose budget is ``kicks`` (a count,
    :func:`default_kicks`), never a clock, so machine load cannot change the tour."""
    D = np.ascontiguousarray(dist, float)
    n = len(D)
    if n <= 3:
        return [start] + [i for i in range(n) if i != start]
    if n <= EXACT_MAX_NODES:
        import fast_tsp
        scale = _MAX_INT_DISTANCE / max(float(D.max()), 1e-9)
        order = list(fast_tsp.solve_tsp_exact(np.rint(D * scale).astype(np.int64).tolist()))
    else:
        from ._tsp_kernels import ils_tour
        k = min(NEIGHBOURS, n - 1)
        nbr = np.empty((n, k), np.int64)
        for a in range(0, n, _ROW_BLOCK):   # row blocks: no second n × n array
            masked = D[a:a + _ROW_BLOCK].copy()
            b = len(masked)
            masked[np.arange(b), np.arange(a, a + b)] = np.inf
            part = np.argpartition(masked, k - 1, axis=1)[:, :k]
            rows = np.arange(b)[:, None]
            nbr[a:a + b] = part[rows, np.lexsort((part, masked[rows, part]), axis=1)]
        budget = default_kicks(n) if kicks is None else int(kicks)
        order = ils_tour(D, _nearest_neighbour(D, start), np.ascontiguousarray(nbr), budget,
                         int(seed) & 0xFFFFFFFF).tolist()
    k = order.index(start)
    return order[k:] + order[:k]


def solve_etsp(points_m: np.ndarray, *, start: int = 0, kicks: int | None = None) -> list[int]:
    """A short closed tour through all rows of ``points_m`` (k-D, metres), from ``start``.

    Returns the visiting order as indices beginning with ``start`` (the return to it is
    implied). Deterministic: the same points give the same order on any machine
    (:func:`solve_tsp_matrix`).
    """
    pts = np.asarray(points_m, float)
    n = len(pts)
    if n <= 3:
        return [start] + [i for i in range(n) if i != start]
    # numpy, not scipy.spatial: importing that costs ~0.2 s of every CLI start-up; in row
    # blocks, so that the only n × n array is the matrix itself
    dist = np.empty((n, n))
    for a in range(0, n, _ROW_BLOCK):
        dist[a:a + _ROW_BLOCK] = np.sqrt(((pts[a:a + _ROW_BLOCK, None, :] - pts[None, :, :])
                                          ** 2).sum(axis=-1))
    return solve_tsp_matrix(dist, start=start, kicks=kicks)
