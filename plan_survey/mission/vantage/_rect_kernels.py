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

Written with 1-D arrays, explicit loops and a hand-written sort: numba compiles slicing,
2-D arrays and np.sort many times slower (seconds each on a cold cache).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _sift(key, val, start, end):
    root = start
    while True:
        child = 2 * root + 1
        if child > end:
            return
        if child + 1 <= end and key[child] < key[child + 1]:
            child += 1
        if key[root] < key[child]:
            key[root], key[child] = key[child], key[root]
            val[root], val[child] = val[child], val[root]
            root = child
        else:
            return


@njit(cache=True)
def _heapsort(key, val, n):
    """Sort key[:n] ascending in place, val[:n] along."""
    for start in range((n - 2) // 2, -1, -1):
        _sift(key, val, start, n - 1)
    for end in range(n - 1, 0, -1):
        key[0], key[end] = key[end], key[0]
        val[0], val[end] = val[end], val[0]
        _sift(key, val, 0, end - 1)


@njit(cache=True)
def _projection(ex0, ey0, ex1, ey1, c0, c1, pa, pb, xs, tmp):
    """Sorted, disjoint x-intervals [pa_i, pb_i] (their count returned) whose union is the
    projection onto x of region ∩ {c0 ≤ y ≤ c1}: the clipped edges' projections and the
    region's sections by the lines y = c0 and y = c1 (even-odd crossings, half-open in y so
    a vertex counts once). ``pa``, ``pb`` have room for 2 × edges + 2 values, ``xs`` and
    ``tmp`` for edges + 1."""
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
        pa[m] = xa
        pb[m] = xb
        m += 1
    for line in range(2):
        c = c0 if line == 0 else c1
        k = 0
        for e in range(ex0.shape[0]):
            y0, y1 = ey0[e], ey1[e]
            if (y0 <= c < y1) or (y1 <= c < y0):
                xs[k] = ex0[e] + (c - y0) * (ex1[e] - ex0[e]) / (y1 - y0)
                k += 1
        if k >= 2:
            _heapsort(xs, tmp, k)
            for q in range(0, k - 1, 2):
                pa[m] = xs[q]
                pb[m] = xs[q + 1]
                m += 1
    if m == 0:
        return 0
    _heapsort(pa, pb, m)
    n = 0
    ca, cb = pa[0], pb[0]
    for q in range(1, m):
        if pa[q] <= cb:
            if pb[q] > cb:
                cb = pb[q]
        else:
            pa[n] = ca
            pb[n] = cb
            n += 1
            ca, cb = pa[q], pb[q]
    pa[n] = ca
    pb[n] = cb
    return n + 1


@njit(cache=True)
def greedy_count(a, b, n, length, grow):
    """Segments of ``length`` the greedy cover from the left uses on the closed intervals
    [a_k − grow, b_k + grow], k < n, sorted by a (as rect_lattice._interval_cover counts
    them); grow < 0 shrinks them, and an interval shrunk to nothing is skipped."""
    covered = -math.inf
    count = 0
    for q in range(n):
        lo, hi = a[q] - grow, b[q] + grow
        if hi <= lo and grow < 0.0:
            continue
        if hi <= covered:
            continue
        s = max(lo, covered)
        while True:
            count += 1
            covered = s + length
            if covered >= hi:
                break
            s = covered
    return count


@njit(cache=True)
def strip_count_bracket(tx0, ty0, tx1, ty1, ex0, ey0, ex1, ey1, lo, hi, length, eps):
    """(thin, thick): per strip k, the greedy cover count of the projection of the eroded
    region (edges t…) ∩ [lo_k + eps, hi_k − eps] with each interval shrunk by eps at both
    ends, and of the region (edges e…) ∩ [lo_k − eps, hi_k + eps] with each interval grown
    by eps."""
    ne = max(ex0.shape[0], tx0.shape[0])
    pa, pb = np.empty(2 * ne + 2), np.empty(2 * ne + 2)
    xs, tmp = np.empty(ne + 1), np.empty(ne + 1)
    thin = np.zeros(lo.shape[0], np.int64)
    thick = np.zeros(lo.shape[0], np.int64)
    for k in range(lo.shape[0]):
        n = _projection(tx0, ty0, tx1, ty1, lo[k] + eps, hi[k] - eps, pa, pb, xs, tmp)
        thin[k] = greedy_count(pa, pb, n, length, -eps)
        n = _projection(ex0, ey0, ex1, ey1, lo[k] - eps, hi[k] + eps, pa, pb, xs, tmp)
        thick[k] = greedy_count(pa, pb, n, length, eps)
    return thin, thick


@njit(cache=True)
def _meets(pa, pb, n, x0, x1, grow):
    """Whether [x0 − grow, x1 + grow] meets one of the n intervals [pa_i − grow,
    pb_i + grow] (grow < 0: shrunk, and the overlap must be of positive length)."""
    for i in range(n):
        p, q = pa[i] - grow, pb[i] + grow
        if grow < 0.0:
            if p < q and max(p, x0 - grow) < min(q, x1 + grow):
                return True
        elif p <= x1 + grow and q >= x0 - grow:
            return True
    return False


@njit(cache=True)
def meet_bracket(tx0, ty0, tx1, ty1, ex0, ey0, ex1, ey1, uu, vv, a, b, eps):
    """Per box [u − a, u + a] × [v − b, v + b] (the strips' frame): 1 if the box shrunk by
    ``eps`` meets the eroded region (edges t…: the box and the region then share a disc, a
    positive area GEOS sees), 0 if the box grown by ``eps`` misses the region (edges e…),
    −1 if neither is sure. Boxes of one row (equal v, consecutive) share the row's
    projections."""
    ne = max(ex0.shape[0], tx0.shape[0])
    ta, tb = np.empty(2 * ne + 2), np.empty(2 * ne + 2)
    ga, gb = np.empty(2 * ne + 2), np.empty(2 * ne + 2)
    xs, tmp = np.empty(ne + 1), np.empty(ne + 1)
    out = np.empty(uu.shape[0], np.int8)
    v_row = math.nan
    n_thin = n_thick = 0
    for k in range(uu.shape[0]):
        if vv[k] != v_row:
            v_row = vv[k]
            n_thin = _projection(tx0, ty0, tx1, ty1, v_row - b + eps, v_row + b - eps, ta, tb,
                                 xs, tmp)
            n_thick = _projection(ex0, ey0, ex1, ey1, v_row - b - eps, v_row + b + eps, ga,
                                  gb, xs, tmp)
        if _meets(ta, tb, n_thin, uu[k] - a, uu[k] + a, -eps):
            out[k] = 1
        elif not _meets(ga, gb, n_thick, uu[k] - a, uu[k] + a, eps):
            out[k] = 0
        else:
            out[k] = -1
    return out


@njit(cache=True)
def uncovered_witness(ex0, ey0, ex1, ey1, cu, cv, a, b, k, near, eps):
    """Whether box k ([cu_k ± a] × [cv_k ± b], the strips' frame) has a piece of its share
    of the region that none of the boxes ``near`` covers, shown by a point: a cell of box k
    (cut at the neighbours' sides) inside none of them whose copy shrunk by ``eps`` meets the
    *eroded* region (edges e…). True proves the share minus the neighbours holds a disc, a
    positive area GEOS sees; False proves nothing."""
    x0, x1, y0, y1 = cu[k] - a, cu[k] + a, cv[k] - b, cv[k] + b
    nn = near.shape[0]
    gx, gy = np.empty(2 * nn + 2), np.empty(2 * nn + 2)
    scratch = np.empty(2 * nn + 2)
    gx[0], gx[1], gy[0], gy[1] = x0, x1, y0, y1
    nx = ny = 2
    for q in range(nn):
        j = near[q]
        for side in range(2):
            x = cu[j] - a if side == 0 else cu[j] + a
            if x0 < x < x1:
                gx[nx] = x
                nx += 1
            y = cv[j] - b if side == 0 else cv[j] + b
            if y0 < y < y1:
                gy[ny] = y
                ny += 1
    _heapsort(gx, scratch, nx)
    _heapsort(gy, scratch, ny)
    ne = ex0.shape[0]
    pa, pb = np.empty(2 * ne + 2), np.empty(2 * ne + 2)
    xs, tmp = np.empty(ne + 1), np.empty(ne + 1)
    for m in range(ny - 1):
        ya, yz = gy[m], gy[m + 1]
        if yz - ya <= 2.0 * eps:
            continue
        yc = 0.5 * (ya + yz)
        n = -1
        for i in range(nx - 1):
            xa, xz = gx[i], gx[i + 1]
            if xz - xa <= 2.0 * eps:
                continue
            xc = 0.5 * (xa + xz)
            covered = False
            for q in range(nn):
                j = near[q]
                if abs(xc - cu[j]) <= a and abs(yc - cv[j]) <= b:
                    covered = True
                    break
            if covered:
                continue
            if n < 0:
                n = _projection(ex0, ey0, ex1, ey1, ya + eps, yz - eps, pa, pb, xs, tmp)
            if _meets(pa, pb, n, xa, xz, -eps):
                return True
    return False
