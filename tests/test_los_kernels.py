"""The compiled line-of-sight loops (terrain/_los_kernels.py) answer exactly what the numpy
code they replaced answered: the reference implementations below are that numpy code, kept
verbatim as the oracle, and every random scene must agree ray by ray (bit-identical plans
depend on it). A second, independent oracle marches each ray in plain Python with
``Dem.elevation`` one sample at a time."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import shapely.affinity
from shapely.geometry import Polygon, box

from occlusion_cases import terrain
from plan_survey.terrain import visibility as vis
from plan_survey.terrain.dem import Dem


def _reference_blocked_by_terrain(p, gx, gy, gz, dem, *, step_m=None):
    """blocked_by_terrain as it was before the kernel: (rays × samples) numpy matrices."""
    px, py, pz = float(p[0]), float(p[1]), float(p[2])
    n = len(gx)
    blocked = np.zeros(n, bool)
    if n == 0:
        return blocked
    step = step_m if step_m is not None else 0.5 * dem.res_m
    d = np.hypot(gx - px, gy - py)
    end = d - vis._END_FRAC * dem.res_m
    zmax = dem.max_within_m(px, py, float(d.max()) if n else 0.0)
    s0 = np.where(pz > zmax, d * (pz - zmax) / np.maximum(pz - gz, vis._EPS_M), 0.0)
    k0 = np.maximum(1, np.floor(s0 / step).astype(np.intp))
    k1 = np.floor(np.maximum(end, 0.0) / step).astype(np.intp)
    todo = np.nonzero((end > 0) & (k1 >= k0))[0]
    if not len(todo):
        return blocked
    count = k1[todo] - k0[todo] + 1
    order = todo[np.argsort(count, kind="stable")]
    m = max(1, 50_000 // int(count.max()))
    for i in range(0, len(order), m):
        ii = order[i:i + m]
        kk = int((k1[ii] - k0[ii]).max()) + 1
        k = k0[ii, None] + np.arange(kk)[None, :]
        valid = k <= k1[ii, None]
        t = (step * k) / d[ii, None]
        sx = px + t * (gx[ii, None] - px)
        sy = py + t * (gy[ii, None] - py)
        ray = pz + t * (gz[ii, None] - pz)
        ground = dem.elevation(sx, sy)
        blocked[ii] = np.any(valid & (ground > ray + 1e-6), axis=1)
    return blocked


def _march_one_ray(p, g, dem, step):
    """Plain Python: every sample from the observer to half a post before g, one at a time
    (no window shortcut: the kernel's start index only skips samples above every post)."""
    d = math.hypot(g[0] - p[0], g[1] - p[1])
    end = d - vis._END_FRAC * dem.res_m
    if end <= 0:
        return False
    for k in range(1, int(math.floor(end / step)) + 1):
        t = (step * k) / d
        x, y = p[0] + t * (g[0] - p[0]), p[1] + t * (g[1] - p[1])
        if float(dem.elevation(x, y)) > p[2] + t * (g[2] - p[2]) + 1e-6:
            return True
    return False


def _random_dem(rng):
    ny, nx = rng.integers(3, 40, size=2)
    res = float(rng.choice([0.5, 1.0, 2.5, 30.0]))
    xs, ys = np.meshgrid(np.arange(nx), np.arange(ny))
    z = np.full((ny, nx), rng.uniform(-50, 500))
    for _ in range(rng.integers(1, 5)):
        cx, cy = rng.uniform(0, nx), rng.uniform(0, ny)
        s = rng.uniform(1.0, 6.0)
        z += rng.uniform(-10, 40) * res / 2 * np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / s ** 2)
    z += rng.normal(0, 0.3 * res, size=z.shape) * rng.integers(0, 2)
    if rng.random() < 0.2:
        z = np.round(z)                     # plateaus: ties between ground and ray
    return Dem(z_m=z, x0_m=float(rng.uniform(-100, 100)), y0_m=float(rng.uniform(-100, 100)),
               res_m=res)


@pytest.mark.parametrize("seed", range(40))
def test_terrain_kernel_agrees_with_the_numpy_matrices(seed):
    rng = np.random.default_rng(seed)
    dem = _random_dem(rng)
    xmin, ymin, xmax, ymax = dem.bounds
    pad = 2 * dem.res_m              # a little outside the posts: the clamped extrapolation
    n = int(rng.integers(1, 400))
    gx = rng.uniform(xmin - pad, xmax + pad, n)
    gy = rng.uniform(ymin - pad, ymax + pad, n)
    if rng.random() < 0.3:           # cells on the post lattice itself
        gx = np.round((gx - dem.x0_m) / dem.res_m) * dem.res_m + dem.x0_m
        gy = np.round((gy - dem.y0_m) / dem.res_m) * dem.res_m + dem.y0_m
    gz = dem.elevation(gx, gy)
    p = np.array([rng.uniform(xmin - pad, xmax + pad), rng.uniform(ymin - pad, ymax + pad),
                  float(dem.z_m.max()) + rng.uniform(-0.5, 3.0) * dem.res_m * 4])
    step = None if rng.random() < 0.7 else float(rng.uniform(0.1, 1.0) * dem.res_m)
    new = vis.blocked_by_terrain(p, gx, gy, gz, dem, step_m=step)
    ref = _reference_blocked_by_terrain(p, gx, gy, gz, dem, step_m=step)
    np.testing.assert_array_equal(new, ref)
    if seed % 4 == 0:
        st = step if step is not None else 0.5 * dem.res_m
        slow = np.array([_march_one_ray(p, (gx[i], gy[i], gz[i]), dem, st)
                         for i in range(min(n, 60))])
        np.testing.assert_array_equal(new[:len(slow)], slow)
    assert new.dtype == bool and new.shape == (n,)


# -- obstacles: the edge test and the δ-disk search ------------------------------------

def _reference_segments_hit_polygon(ax, ay, bx, by, slab):
    """_segments_hit_polygon as it was: shapely end points, then (segments × edges) signs."""
    hit = shapely.intersects_xy(slab.polygon, ax, ay) | shapely.intersects_xy(slab.polygon, bx, by)
    rest = ~hit
    if not rest.any():
        return hit
    idx = np.nonzero(rest)[0]
    e0x, e0y = slab.e0[:, 0], slab.e0[:, 1]
    e1x, e1y = slab.e1[:, 0], slab.e1[:, 1]
    step = max(1, 400_000 // max(1, len(e0x)))
    for s in range(0, len(idx), step):
        ii = idx[s:s + step]
        Ax, Ay, Bx, By = ax[ii, None], ay[ii, None], bx[ii, None], by[ii, None]
        dx, dy = Bx - Ax, By - Ay
        d1 = dx * (e0y - Ay) - dy * (e0x - Ax)
        d2 = dx * (e1y - Ay) - dy * (e1x - Ax)
        ex, ey = e1x - e0x, e1y - e0y
        d3 = ex * (Ay - e0y) - ey * (Ax - e0x)
        d4 = ex * (By - e0y) - ey * (Bx - e0x)
        cross = (d1 * d2 <= 0) & (d3 * d4 <= 0)
        overlap = ((np.maximum(np.minimum(Ax, Bx), np.minimum(e0x, e1x))
                    <= np.minimum(np.maximum(Ax, Bx), np.maximum(e0x, e1x)))
                   & (np.maximum(np.minimum(Ay, By), np.minimum(e0y, e1y))
                      <= np.minimum(np.maximum(Ay, By), np.maximum(e0y, e1y))))
        hit[ii] = np.any(cross & overlap, axis=1)
    return hit


def _reference_point_segment_distance(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return np.hypot(px - (ax + t * dx), py - (ay + t * dy))


def _reference_disks_meet_edges(gx, gy, ux, uy, mu_lo, mu_hi, delta_m, slab):
    """_disks_meet_edges as it was: the golden-section search on (rays × edges) matrices."""
    e0x, e0y = slab.e0[None, :, 0], slab.e0[None, :, 1]
    e1x, e1y = slab.e1[None, :, 0], slab.e1[None, :, 1]
    out = np.zeros(len(gx), bool)
    step = max(1, 200_000 // max(1, slab.e0.shape[0]))
    for s0 in range(0, len(gx), step):
        sl = slice(s0, s0 + step)
        Gx, Gy, Ux, Uy = gx[sl, None], gy[sl, None], ux[sl, None], uy[sl, None]
        lo = np.broadcast_to(mu_lo[sl, None], (len(Gx), e0x.shape[1])).copy()
        hi = np.broadcast_to(mu_hi[sl, None], lo.shape).copy()

        def phi(mu):
            return _reference_point_segment_distance(Gx + mu * Ux, Gy + mu * Uy, e0x, e0y,
                                                     e1x, e1y) - mu * delta_m
        m1 = hi - vis._GOLD * (hi - lo)
        m2 = lo + vis._GOLD * (hi - lo)
        f1, f2 = phi(m1), phi(m2)
        for _ in range(vis._SEARCH_STEPS):
            left = f1 <= f2
            hi = np.where(left, m2, hi)
            lo = np.where(left, lo, m1)
            m_new = np.where(left, hi - vis._GOLD * (hi - lo), lo + vis._GOLD * (hi - lo))
            f_new = phi(m_new)
            m2, f2 = np.where(left, m1, m2), np.where(left, f1, f2)
            m1, f1 = np.where(left, m_new, m1), np.where(left, f_new, f1)
            m1, m2 = np.where(left, m1, m2), np.where(left, m2, m_new)
            f1, f2 = np.where(left, f1, f2), np.where(left, f2, f_new)
        mid = 0.5 * (lo + hi)
        slack = (hi - lo) * (np.hypot(Ux, Uy) + delta_m) + 1e-9
        out[sl] = np.any(phi(mid) <= slack, axis=1)
    return out


def _reference_blocked_by_obstacles(p, gx, gy, gz, slabs):
    """blocked_by_obstacles as it was: numpy masks per slab, then the 2-D test."""
    px, py, pz = float(p[0]), float(p[1]), float(p[2])
    blocked = np.zeros(len(gx), bool)
    if not len(slabs) or not len(gx):
        return blocked
    sxmin = np.minimum(gx, px)
    sxmax = np.maximum(gx, px)
    symin = np.minimum(gy, py)
    symax = np.maximum(gy, py)
    dz = pz - gz
    for slab in slabs:
        bx0, by0, bx1, by1 = slab.bbox
        cand = (~blocked & (sxmax >= bx0) & (sxmin <= bx1) & (symax >= by0) & (symin <= by1))
        if not cand.any():
            continue
        c = np.nonzero(cand)[0]
        d = dz[c]
        ta = np.clip((pz - slab.z_hi_m) / d, 0.0, 1.0)
        tb = (np.ones_like(d) if slab.z_lo_m == -math.inf
              else np.clip((pz - slab.z_lo_m) / d, 0.0, 1.0))
        live = ta <= tb
        if not live.any():
            continue
        c, ta, tb = c[live], ta[live], tb[live]
        ux, uy = gx[c] - px, gy[c] - py
        hit = _reference_segments_hit_polygon(px + ta * ux, py + ta * uy, px + tb * ux,
                                              py + tb * uy, slab)
        blocked[c[hit]] = True
    return blocked


def _random_obstacles(rng, n):
    """Boxes, rotated rectangles, holed blocks, stars and frusta on a 60 m square; some
    vertices on integer metres so that rays graze corners and run along walls."""
    obs = []
    for _ in range(n):
        cx, cy = rng.uniform(5, 55, 2)
        kind = rng.integers(0, 4)
        if kind == 0:
            w, h = rng.integers(1, 8, 2)
            fp = box(round(cx), round(cy), round(cx) + w, round(cy) + h)
        elif kind == 1:
            fp = shapely.affinity.rotate(box(cx - 3, cy - 1, cx + 3, cy + 1), rng.uniform(0, 180))
        elif kind == 2:
            fp = Polygon(box(cx - 4, cy - 4, cx + 4, cy + 4).exterior.coords,
                         [box(cx - 2, cy - 2, cx + 1, cy + 2).exterior.coords[::-1]])
        else:
            k = int(rng.integers(5, 12))
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
            rad = rng.uniform(1.0, 5.0, k)
            fp = Polygon(np.c_[cx + rad * np.cos(ang), cy + rad * np.sin(ang)])
            if not fp.is_valid:
                fp = fp.convex_hull
        top = fp.buffer(-0.4) if rng.random() < 0.3 and kind in (0, 1) else None
        if top is not None and (top.is_empty or top.geom_type != "Polygon"):
            top = None
        obs.append((fp, top, float(rng.uniform(2, 25))))
    return obs


def _scene(rng):
    obs = _random_obstacles(rng, int(rng.integers(1, 7)))
    t = terrain(box(0, 0, 60, 60), obs)
    occ = vis.build_occluders(t)
    n = int(rng.integers(50, 600))
    gx, gy = rng.uniform(-5, 65, n), rng.uniform(-5, 65, n)
    if rng.random() < 0.4:
        gx, gy = np.round(gx), np.round(gy)
    gz = np.zeros(n)
    p = np.array([float(rng.choice([rng.uniform(0, 60), 30.0])),
                  float(rng.choice([rng.uniform(0, 60), 20.0])), float(rng.uniform(8, 80))])
    return occ, p, gx, gy, gz


@pytest.mark.parametrize("seed", range(30))
def test_obstacle_kernels_agree_with_the_numpy_matrices(seed, monkeypatch):
    rng = np.random.default_rng(1000 + seed)
    occ, p, gx, gy, gz = _scene(rng)
    delta_m = float(rng.choice([0.25, 1.0, 3.0]))
    for slab in occ.slabs:               # the edge test on its own, touching cases included
        m = len(gx)
        ax, ay = np.full(m, p[0]), np.full(m, p[1])
        np.testing.assert_array_equal(vis._segments_hit_polygon(ax, ay, gx, gy, slab),
                                      _reference_segments_hit_polygon(ax, ay, gx, gy, slab))
        mu_lo = rng.uniform(0, 0.5, m)
        mu_hi = np.minimum(1.0, mu_lo + rng.uniform(0, 1, m))
        ux, uy = p[0] - gx, p[1] - gy
        np.testing.assert_array_equal(
            vis._disks_meet_edges(gx, gy, ux, uy, mu_lo, mu_hi, delta_m, slab),
            _reference_disks_meet_edges(gx, gy, ux, uy, mu_lo, mu_hi, delta_m, slab))
    new_point = vis.blocked_by_obstacles(p, gx, gy, gz, occ.slabs)
    new_robust = vis.robust_blocked_by_obstacles(p, gx, gy, gz, occ.slabs, delta_m)
    monkeypatch.setattr(vis, "_segments_hit_polygon", _reference_segments_hit_polygon)
    monkeypatch.setattr(vis, "_disks_meet_edges", _reference_disks_meet_edges)
    np.testing.assert_array_equal(new_point,
                                  _reference_blocked_by_obstacles(p, gx, gy, gz, occ.slabs))
    np.testing.assert_array_equal(
        new_robust, vis.robust_blocked_by_obstacles(p, gx, gy, gz, occ.slabs, delta_m))
