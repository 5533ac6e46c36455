"""numba kernel of the Douglas–Peucker decimation of plan.geojson (see geojson_out.py).

Imported on first use only (numba is heavy: tests/test_lazy_imports.py)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def split_tolerances(p, tol):
    """Douglas–Peucker at ``tol`` on the rows of ``p`` (k, d), recording for each vertex the
    largest tolerance at which it is still kept: the split tree of Douglas–Peucker does not
    depend on the tolerance (each stretch is split at its farthest vertex), only how deep it
    is followed, so a vertex split off at distance d_m under ancestors split off at d_a is
    kept at tolerance T ≥ ``tol`` iff min(d_m, d_a…) > T. Returns that minimum per vertex
    (inf at both ends, 0 for vertices dropped at ``tol``)."""
    n = p.shape[0]
    dim = p.shape[1]
    eff = np.zeros(n)
    eff[0] = math.inf
    eff[n - 1] = math.inf
    si = np.empty(n, np.int64)
    sj = np.empty(n, np.int64)
    se = np.empty(n)
    top = 0
    si[0] = 0
    sj[0] = n - 1
    se[0] = math.inf
    top = 1
    ab = np.empty(dim)
    while top > 0:
        top -= 1
        i = si[top]
        j = sj[top]
        e = se[top]
        if j <= i + 1:
            continue
        den = 0.0
        for a in range(dim):
            ab[a] = p[j, a] - p[i, a]
            den += ab[a] * ab[a]
        best = -1.0
        m = i + 1
        for q in range(i + 1, j):
            t = 0.0
            if den > 0.0:
                dot = 0.0
                for a in range(dim):
                    dot += (p[q, a] - p[i, a]) * ab[a]
                t = min(max(dot / den, 0.0), 1.0)
            s = 0.0
            for a in range(dim):
                r = (p[q, a] - p[i, a]) - t * ab[a]
                s += r * r
            d = math.sqrt(s)
            if d > best:   # the first farthest vertex, as np.argmax
                best = d
                m = q
        if best > tol:
            em = min(e, best)
            eff[m] = em
            # at most one stack entry per kept vertex pair: n entries suffice
            si[top] = i
            sj[top] = m
            se[top] = em
            top += 1
            si[top] = m
            sj[top] = j
            se[top] = em
            top += 1
    return eff
