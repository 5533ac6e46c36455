"""Numba kernels of the raster line of sight (terrain/visibility.py): the per-sample loops of
:func:`plan_survey.terrain.visibility.blocked_by_terrain`, which numpy ran as (rays × samples)
matrices (metres, the terrain's local frame, heights AMSL).

Each kernel evaluates the same floating-point expressions in the same order as the numpy
code it replaces (no fastmath, so no contraction or reassociation), so its answers are the
same bit for bit; it stops at a ray's first blocking sample instead of sampling it all.
tests/test_los_kernels.py checks the agreement on random scenes.
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def _bilinear(z, x0, y0, res, x, y):
    """Dem.elevation at one point (clamped to the post extent), the same expression."""
    ny, nx = z.shape
    fx = (x - x0) / res
    if fx < 0.0:
        fx = 0.0
    if fx > nx - 1.0:
        fx = nx - 1.0
    fy = (y - y0) / res
    if fy < 0.0:
        fy = 0.0
    if fy > ny - 1.0:
        fy = ny - 1.0
    i0 = min(int(fx), nx - 2)
    j0 = min(int(fy), ny - 2)
    tx = fx - i0
    ty = fy - j0
    return ((z[j0, i0] * (1 - tx) + z[j0, i0 + 1] * tx) * (1 - ty)
            + (z[j0 + 1, i0] * (1 - tx) + z[j0 + 1, i0 + 1] * tx) * ty)


@njit(cache=True)
def terrain_blocked(px, py, pz, gx, gy, gz, d, k0, k1, todo, step, z, x0, y0, res, out):
    """For each ray r in ``todo``: out[r] = some sample k ∈ [k0[r], k1[r]] at horizontal
    distance step·k along p→g has the bilinear ground above the segment by more than 1 µm
    (t = step·k / d[r], sample = p + t·(g − p))."""
    for n in range(todo.shape[0]):
        r = todo[n]
        dr = d[r]
        ux = gx[r] - px
        uy = gy[r] - py
        uz = gz[r] - pz
        for k in range(k0[r], k1[r] + 1):
            t = (step * k) / dr
            sx = px + t * ux
            sy = py + t * uy
            ray = pz + t * uz
            if _bilinear(z, x0, y0, res, sx, sy) > ray + 1e-6:
                out[r] = True
                break


@njit(cache=True)
def segments_cross_edges(ax, ay, bx, by, idx, e0, e1, hit):
    """For each segment r in ``idx``: hit[r] = segment A→B crosses or touches one of the
    edges e0[k]→e1[k] (orientation signs, collinear pairs only with overlapping bounding
    boxes), as _segments_hit_polygon's edge test."""
    ne = e0.shape[0]
    for n in range(idx.shape[0]):
        r = idx[n]
        Ax, Ay, Bx, By = ax[r], ay[r], bx[r], by[r]
        dx, dy = Bx - Ax, By - Ay
        sxlo, sxhi = min(Ax, Bx), max(Ax, Bx)
        sylo, syhi = min(Ay, By), max(Ay, By)
        for k in range(ne):
            e0x, e0y, e1x, e1y = e0[k, 0], e0[k, 1], e1[k, 0], e1[k, 1]
            d1 = dx * (e0y - Ay) - dy * (e0x - Ax)
            d2 = dx * (e1y - Ay) - dy * (e1x - Ax)
            ex, ey = e1x - e0x, e1y - e0y
            d3 = ex * (Ay - e0y) - ey * (Ax - e0x)
            d4 = ex * (By - e0y) - ey * (Bx - e0x)
            if (d1 * d2 <= 0) and (d3 * d4 <= 0) \
                    and max(sxlo, min(e0x, e1x)) <= min(sxhi, max(e0x, e1x)) \
                    and max(sylo, min(e0y, e1y)) <= min(syhi, max(e0y, e1y)):
                hit[r] = True
                break


@njit(cache=True)
def _point_segment_distance(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    t = ((px - ax) * dx + (py - ay) * dy) / (L2 if L2 > 0 else 1.0)
    if t < 0.0:
        t = 0.0
    if t > 1.0:
        t = 1.0
    return math.hypot(px - (ax + t * dx), py - (ay + t * dy))


@njit(cache=True)
def _phi(mu, gx, gy, ux, uy, e0x, e0y, e1x, e1y, delta_m):
    return _point_segment_distance(gx + mu * ux, gy + mu * uy, e0x, e0y, e1x, e1y) - mu * delta_m


@njit(cache=True)
def disks_meet_edges(gx, gy, ux, uy, mu_lo, mu_hi, delta_m, e0, e1, steps, gold, out):
    """visibility._disks_meet_edges per ray and edge: golden-section search of
    φ(μ) = dist(g + μu, e) − μδ over [μ_lo, μ_hi] (``steps`` steps), out[r] = some edge's
    minimum found is within the bracket × (|u| + δ) + 1e-9 of 0."""
    ne = e0.shape[0]
    for r in range(gx.shape[0]):
        Gx, Gy, Ux, Uy = gx[r], gy[r], ux[r], uy[r]
        slope = math.hypot(Ux, Uy) + delta_m
        for k in range(ne):
            e0x, e0y, e1x, e1y = e0[k, 0], e0[k, 1], e1[k, 0], e1[k, 1]
            lo = mu_lo[r]
            hi = mu_hi[r]
            m1 = hi - gold * (hi - lo)
            m2 = lo + gold * (hi - lo)
            f1 = _phi(m1, Gx, Gy, Ux, Uy, e0x, e0y, e1x, e1y, delta_m)
            f2 = _phi(m2, Gx, Gy, Ux, Uy, e0x, e0y, e1x, e1y, delta_m)
            for _ in range(steps):
                if f1 <= f2:
                    hi = m2
                    m_new = hi - gold * (hi - lo)
                    f_new = _phi(m_new, Gx, Gy, Ux, Uy, e0x, e0y, e1x, e1y, delta_m)
                    m1, m2 = m_new, m1
                    f1, f2 = f_new, f1
                else:
                    lo = m1
                    m_new = lo + gold * (hi - lo)
                    f_new = _phi(m_new, Gx, Gy, Ux, Uy, e0x, e0y, e1x, e1y, delta_m)
                    m1, m2 = m2, m_new
                    f1, f2 = f2, f_new
            mid = 0.5 * (lo + hi)
            slack = (hi - lo) * slope + 1e-9
            if _phi(mid, Gx, Gy, Ux, Uy, e0x, e0y, e1x, e1y, delta_m) <= slack:
                out[r] = True
                break


@njit(cache=True, error_model="numpy")
def slab_candidates(px, py, pz, gx, gy, gz, bx0, by0, bx1, by1, z_lo, z_hi, blocked,
                    out_idx, out_ta, out_tb):
    """blocked_by_obstacles' filter for one slab: the rays p→g not yet blocked whose
    bounding box meets the slab's, with the parameters [ta, tb] of their part within the
    slab's heights (clipped to [0, 1]; z_lo = −inf: tb = 1), kept where ta ≤ tb. Writes
    them to the out arrays in ray order; returns how many (numpy's division semantics)."""
    n = 0
    for i in range(gx.shape[0]):
        if blocked[i]:
            continue
        x, y = gx[i], gy[i]
        if max(x, px) >= bx0 and min(x, px) <= bx1 and max(y, py) >= by0 \
                and min(y, py) <= by1:
            d = pz - gz[i]
            ta = (pz - z_hi) / d
            if ta < 0.0:
                ta = 0.0
            if ta > 1.0:
                ta = 1.0
            if z_lo == -math.inf:
                tb = 1.0
            else:
                tb = (pz - z_lo) / d
                if tb < 0.0:
                    tb = 0.0
                if tb > 1.0:
                    tb = 1.0
            if ta <= tb:
                out_idx[n] = i
                out_ta[n] = ta
                out_tb[n] = tb
                n += 1
    return n
