"""Euclidean TSP order over points, from the fast-tsp solver.

fast-tsp solves up to 20 nodes exactly and runs a time-bounded Or-opt/Lin–Kernighan local
search beyond. It wants integer distances in [0, 65535], so distances are scaled to that
range; the rounding (≤ max distance / 131070 per edge) only affects ties.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

_MAX_INT_DISTANCE = 65000


def tour_length_m(points_m: np.ndarray, order, closed: bool = True) -> float:
    """Length of the polyline through ``points_m[order]`` (m), closed back to the start."""
    p = np.asarray(points_m, float)[np.asarray(order, int)]
    if closed:
        p = np.vstack([p, p[:1]])
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def default_time_limit_s(n: int) -> float:
    """Search budget for n points: exact below 21 points, then about 2 ms per point."""
    return float(min(3.0, 0.05 + 0.002 * n))


def solve_etsp(points_m: np.ndarray, *, start: int = 0, time_limit_s: float | None = None) -> list[int]:
    """A short closed tour through all rows of ``points_m`` (k-D, metres), from ``start``.

    Returns the visiting order as indices beginning with ``start`` (the return to it is
    implied). Deterministic for given input (single-threaded search that stops when it
    converges or at ``time_limit_s``).
    """
    import fast_tsp

    pts = np.asarray(points_m, float)
    n = len(pts)
    if n <= 3:
        return [start] + [i for i in range(n) if i != start]
    dist = cdist(pts, pts)
    scale = _MAX_INT_DISTANCE / max(float(dist.max()), 1e-9)
    dist_int = np.rint(dist * scale).astype(np.int64)
    budget = default_time_limit_s(n) if time_limit_s is None else time_limit_s
    order = list(fast_tsp.find_tour(dist_int.tolist(), duration_seconds=budget,
                                    max_threads=1, stop_when_converged=True))
    k = order.index(start)
    order = order[k:] + order[:k]
    return order
