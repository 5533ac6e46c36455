"""Numba kernels of the rectangle generator's strip search (:mod:`.rect_lattice`): for a
polygonal region given by its edges and horizontal strips [lo, hi] (the strips' frame: x along
the strips, metres), the greedy 1-D cover counts of the strips' projections onto x, computed
on a slightly thinner and a slightly thicker strip so that the caller can tell when the count
of the strip itself (as GEOS computes it) is determined without GEOS.

Why a bracket and not the count itself: the generator's points are built from GEOS's
intersection of each strip with the region, whose interval ends differ from any other
computation in the last bits. The cover count is monotone in the covered set (greedy is
optimal and a cover of a set covers its subsets), so when the thinner strip (projection
shrunk by ``eps`` too) and the thicker one (projection grown by ``eps``) give the same count,
the strip's own count is that number; otherwise the caller asks GEOS.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _projection(ex0, ey0, ex1, ey1, c0, c1, work, xs):
    """Sorted, merged x-intervals (rows of ``work``, count returned) of the projection onto x
    of region ∩ {c0 ≤ y ≤ c1}: the clipped edges' projections and the region's sections by
    the lines y = c0 and y = c1 (even-odd crossings; half-open in y so vertices count once).
    ``work`` has room for 2 × edges rows, ``xs`` for edges values."""
    m = 0
    if not c1 >= c0:
        return 0
    for e in range(ex0.shape[0]):
        x0, y0, x1, y1 = ex0[e], ey0[e], ex1[e], ey1[e]
        if y0 > y1:
            x0, y0, x1, y1 = x1, y1, x0, y0
        if y1 < c0 or y0 > c1:
            continue
        if y0 == y1:
            xa, xb = x0, x1
        else:
            xa = x0 if y0 >= c0 else x0 + (c0 - y0) * (x1 - x0) / (y1 - y0)
            xb = x1 if y1 <= c1 else x0 + (c1 - y0) * (x1 - x0) / (y1 - y0)
        if xa > xb:
            xa, xb = xb, xa
        work[m, 0] = xa
        work[m, 1] = xb
        m += 1
    for c in (c0, c1):
        k = 0
        for e in range(ex0.shape[0]):
            y0, y1 = ey0[e], ey1[e]
            if (y0 <= c < y1) or (y1 <= c < y0):
                xs[k] = ex0[e] + (c - y0) * (ex1[e] - ex0[e]) / (y1 - y0)
                k += 1
        if k >= 2:
            s = np.sort(xs[:k])
            for q in range(0, k - 1, 2):
                work[m, 0] = s[q]
                work[m, 1] = s[q + 1]
                m += 1
    if m == 0:
        return 0
    order = np.argsort(work[:m, 0])
    a = work[order, 0].copy()
    b = work[order, 1].copy()
    n = 0
    ca, cb = a[0], b[0]
    for q in range(1, m):
        if a[q] <= cb:
            if b[q] > cb:
                cb = b[q]
        else:
            work[n, 0] = ca
            work[n, 1] = cb
            n += 1
            ca, cb = a[q], b[q]
    work[n, 0] = ca
    work[n, 1] = cb
    return n + 1


@njit(cache=True)
def greedy_count(a, b, length):
    """Segments of ``length`` the greedy cover from the left uses on the closed intervals
    [a_k, b_k] sorted by a (as rect_lattice._interval_cover counts them)."""
    covered = -math.inf
    count = 0
    for q in range(a.shape[0]):
        if b[q] <= covered:
            continue
        s = max(a[q], covered)
        while True:
            count += 1
            covered = s + length
            if covered >= b[q]:
                break
            s = covered
    return count


@njit(cache=True)
def strip_count_bracket(ex0, ey0, ex1, ey1, lo, hi, length, eps):
    """(thin, thick): per strip k, the greedy cover count of the projection of region ∩
    [lo_k + eps, hi_k − eps] with each interval shrunk by eps at both ends, and of region ∩
    [lo_k − eps, hi_k + eps] with each interval grown by eps."""
    ne = ex0.shape[0]
    work = np.empty((2 * ne + 2, 2))
    xs = np.empty(ne + 1)
    thin = np.zeros(lo.shape[0], np.int64)
    thick = np.zeros(lo.shape[0], np.int64)
    for k in range(lo.shape[0]):
        n = _projection(ex0, ey0, ex1, ey1, lo[k] + eps, hi[k] - eps, work, xs)
        a = np.empty(n)
        b = np.empty(n)
        q = 0
        for i in range(n):
            if work[i, 1] - work[i, 0] > 2.0 * eps:
                a[q] = work[i, 0] + eps
                b[q] = work[i, 1] - eps
                q += 1
        thin[k] = greedy_count(a[:q], b[:q], length)
        n = _projection(ex0, ey0, ex1, ey1, lo[k] - eps, hi[k] + eps, work, xs)
        a = work[:n, 0] - eps
        b = work[:n, 1] + eps
        thick[k] = greedy_count(a, b, length)
    return thin, thick


@njit(cache=True)
def _meets(work, n, x0, x1, grow):
    """Whether [x0 − grow, x1 + grow] meets one of the n intervals in ``work`` grown by
    ``grow`` (grow < 0: shrunk, and the overlap must be of positive length)."""
    for i in range(n):
        p, q = work[i, 0] - grow, work[i, 1] + grow
        if grow < 0.0:
            if p < q and max(p, x0 - grow) < min(q, x1 + grow):
                return True
        elif p <= x1 + grow and q >= x0 - grow:
            return True
    return False


@njit(cache=True)
def meet_bracket(ex0, ey0, ex1, ey1, uu, vv, a, b, eps):
    """Per box [u − a, u + a] × [v − b, v + b] (the strips' frame): 1 if the box shrunk by
    ``eps`` meets the region (the box's interior then meets the region's: a positive-area
    share), 0 if the box grown by ``eps`` misses it, −1 if neither is sure. Boxes of one row
    (equal v, consecutive) share the row's projections."""
    ne = ex0.shape[0]
    thin = np.empty((2 * ne + 2, 2))
    thick = np.empty((2 * ne + 2, 2))
    xs = np.empty(ne + 1)
    out = np.empty(uu.shape[0], np.int8)
    v_row = math.nan
    n_thin = n_thick = 0
    for k in range(uu.shape[0]):
        if vv[k] != v_row:
            v_row = vv[k]
            n_thin = _projection(ex0, ey0, ex1, ey1, v_row - b + eps, v_row + b - eps, thin,
                                 xs)
            n_thick = _projection(ex0, ey0, ex1, ey1, v_row - b - eps, v_row + b + eps,
                                  thick, xs)
        if _meets(thin, n_thin, uu[k] - a, uu[k] + a, -eps):
            out[k] = 1
        elif not _meets(thick, n_thick, uu[k] - a, uu[k] + a, eps):
            out[k] = 0
        else:
            out[k] = -1
    return out


@njit(cache=True)
def uncovered_witness(ex0, ey0, ex1, ey1, cu, cv, a, b, k, near, eps):
    """Whether box k ([cu_k ± a] × [cv_k ± b], the strips' frame) has a piece of its share
    of the region that none of the boxes ``near`` covers, shown by a point: a cell of box k
    (cut at the neighbours' sides) inside none of them whose copy shrunk by ``eps`` meets the
    region. True proves the share minus the neighbours has positive area; False proves
    nothing."""
    x0, x1, y0, y1 = cu[k] - a, cu[k] + a, cv[k] - b, cv[k] + b
    xb = [x0, x1]
    yb = [y0, y1]
    for j in near:
        for x in (cu[j] - a, cu[j] + a):
            if x0 < x < x1:
                xb.append(x)
        for y in (cv[j] - b, cv[j] + b):
            if y0 < y < y1:
                yb.append(y)
    xs_ = np.sort(np.array(xb))
    ys_ = np.sort(np.array(yb))
    ne = ex0.shape[0]
    work = np.empty((2 * ne + 2, 2))
    xs = np.empty(ne + 1)
    for m in range(ys_.shape[0] - 1):
        ya, yz = ys_[m], ys_[m + 1]
        if yz - ya <= 2.0 * eps:
            continue
        yc = 0.5 * (ya + yz)
        n = -1
        for i in range(xs_.shape[0] - 1):
            xa, xz = xs_[i], xs_[i + 1]
            if xz - xa <= 2.0 * eps:
                continue
            xc = 0.5 * (xa + xz)
            covered = False
            for j in near:
                if abs(xc - cu[j]) <= a and abs(yc - cv[j]) <= b:
                    covered = True
                    break
            if covered:
                continue
            if n < 0:
                n = _projection(ex0, ey0, ex1, ey1, ya + eps, yz - eps, work, xs)
            if _meets(work, n, xa, xz, -eps):
                return True
    return False
