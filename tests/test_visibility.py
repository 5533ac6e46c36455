"""Visibility: an analytic wall shadow cell by cell, brute-force 3-D oracles for prisms and
frusta, and GDAL's viewshed as an independent oracle on a real DEM."""
from __future__ import annotations

import math

import numpy as np
import pytest
import rasterio
import shapely
from rasterio.transform import from_origin
from shapely.geometry import Polygon, box

import gdal_oracle
from occlusion_cases import jacksboro_dem, terrain
from plan_survey.terrain.model import Obstacle
from plan_survey.terrain.visibility import (build_occluders, cell_grid, cells_seen_from,
                                            frustum_cross_sections, in_cone, visible)

WIDE = math.tan(math.radians(85.0))   # a 170° cone: occlusion alone decides


def _wall_shadow_oracle(gx, gy, p, wall_x0, wall_x1, wall_y0, wall_y1, h):
    """Closed form for a wall box [x0,x1]×[y0,y1]×[0,h] and an observer west of it at p.

    The ray p→g is inside the wall's x-slab for t ∈ [(x0−px)/(gx−px), (x1−px)/(gx−px)]; its
    height z(t) = pz·(1 − t) (flat ground at 0) is below h for t > 1 − h/pz; the y at t is
    linear. Blocked iff some t in the intersection of those intervals has y(t) in [y0, y1].
    """
    px, py, pz = p
    blocked = np.zeros(len(gx), bool)
    behind = gx > wall_x0
    t_in = np.where(behind, (wall_x0 - px) / (gx - px), 2.0)
    t_out = np.where(behind, np.minimum(1.0, (wall_x1 - px) / (gx - px)), -1.0)
    t_lo = np.maximum(t_in, 1.0 - h / pz)
    ok = t_lo <= t_out
    ya = py + t_lo * (gy - py)
    yb = py + t_out * (gy - py)
    y_min, y_max = np.minimum(ya, yb), np.maximum(ya, yb)
    blocked = ok & (y_max >= wall_y0) & (y_min <= wall_y1)
    return blocked


@pytest.mark.parametrize("y_extent", [(-500.0, 500.0), (-2.3, 1.7)])
def test_vertical_wall_shadow_cell_by_cell(y_extent):
    wy0, wy1 = y_extent
    wall = box(10.0, wy0, 10.2, wy1)
    area = box(0.0, -6.0, 40.0, 6.0)
    t = terrain(area, [(wall, None, 5.0)])
    occ = build_occluders(t)
    grid = cell_grid(t, 0.1, occ=occ)
    p = np.array([0.0, 0.31, 20.3])
    seen = np.zeros(len(grid), bool)
    seen[cells_seen_from(p, grid, occ, WIDE)] = True
    hidden = _wall_shadow_oracle(grid.x_m, grid.y_m, p, 10.0, 10.2, wy0, wy1, 5.0)
    assert hidden.sum() > 100                     # the shadow is really there …
    np.testing.assert_array_equal(seen, ~hidden)  # … and matches cell by cell
    if wy1 > 100:  # infinite wall: the shadow ends at x = 10.2·pz/(pz − h)
        edge = 10.2 * 20.3 / (20.3 - 5.0)
        assert np.all(hidden[grid.x_m > edge + 1e-9] == False)  # noqa: E712
        assert np.all(hidden[(grid.x_m > 10.2) & (grid.x_m < edge - 1e-9)])


def _brute_force_blocked(p, g, inside_solid, n=4000):
    t = np.linspace(0.0, 1.0, n + 1)[1:-1]
    pts = p[None, :] + t[:, None] * (g - p)[None, :]
    return bool(np.any(inside_solid(pts)))


def test_prism_and_frustum_against_a_sampled_3d_solid():
    rng = np.random.default_rng(3)
    fp = Polygon([(20, 20), (34, 22), (31, 35), (18, 31)])
    top = Polygon([(24, 24), (30, 25), (28.5, 31), (22.5, 29)])
    for top_face in (None, top):
        ob = Obstacle(footprint=fp, top=fp if top_face is None else top_face, height_m=9.0)
        t = terrain(box(0, 0, 55, 55), [(fp, top_face, 9.0)])
        occ = build_occluders(t)
        g_vert = np.asarray(fp.exterior.coords)[:-1]
        e_vert = np.asarray(ob.top.exterior.coords)[:-1]
        # rebuild the true solid independently: pair corners by nearest vertex and
        # interpolate; a point (x, y, z) is inside iff it is left of every edge of the
        # (convex, counter-clockwise) section at height z
        e_pair = e_vert[[int(np.argmin(np.hypot(*(e_vert - v).T))) for v in g_vert]]
        if not shapely.is_ccw(fp.exterior):
            g_vert, e_pair = g_vert[::-1], e_pair[::-1]

        def inside(pts):
            s = pts[:, 2:3] / 9.0                                   # (n, 1)
            sec = (1 - s[:, :, None]) * g_vert[None] + s[:, :, None] * e_pair[None]
            a, b = sec, np.roll(sec, -1, axis=1)                    # (n, 4, 2)
            rel = pts[:, None, :2] - a
            cross = (b[..., 0] - a[..., 0]) * rel[..., 1] - (b[..., 1] - a[..., 1]) * rel[..., 0]
            return (pts[:, 2] <= 9.0) & np.all(cross >= 0, axis=1)

        n_rays = 300
        ours = np.zeros(n_rays, bool)
        brute = np.zeros(n_rays, bool)
        for i in range(n_rays):
            p = np.array([rng.uniform(0, 55), rng.uniform(0, 55), rng.uniform(10, 25)])
            while fp.buffer(1).contains(shapely.Point(p[:2])):
                p[:2] = rng.uniform(0, 55, 2)
            g = np.array([rng.uniform(8, 46), rng.uniform(8, 47), 0.0])   # near the obstacle
            while fp.contains(shapely.Point(g[:2])):
                g[:2] = rng.uniform(8, 46, 2)
            ours[i] = not visible(p, g[:1], g[1:2], g[2:], occ, WIDE)[0]
            brute[i] = _brute_force_blocked(p, g, inside)
        assert brute.sum() > 30
        # never optimistic: a ray the true solid blocks is blocked for us
        assert not np.any(brute & ~ours)
        if top_face is None:   # prisms are exact
            assert np.array_equal(ours, brute)
        else:                  # frusta: the 8-slab envelope may block a few grazing rays more
            assert np.mean(ours == brute) >= 0.95


def test_frustum_sections_interpolate_vertices():
    fp = box(0, 0, 10, 10)
    top = box(2, 2, 8, 8)
    secs = frustum_cross_sections(Obstacle(footprint=fp, top=top, height_m=4.0), 4)
    # side 10 − 4s at s = 0, 1/4, 1/2, 3/4 (the lower level of each slab)
    assert [round(s.area, 6) for s in secs] == [100.0, 81.0, 64.0, 49.0]


def test_windowing_keeps_every_visible_cell():
    t = terrain(box(0, 0, 60, 40), [(box(20, 10, 30, 20), None, 6.0),
                                    (Polygon([(40, 25), (50, 28), (44, 36)]), None, 9.0)])
    occ = build_occluders(t)
    grid = cell_grid(t, 0.5, occ=occ)
    tan = math.tan(math.radians(30))
    for p in ([10.0, 10.0, 25.0], [35.0, 22.0, 40.0], [58.0, 2.0, 12.0]):
        p = np.array(p)
        win = np.sort(cells_seen_from(p, grid, occ, tan))
        full = np.nonzero(visible(p, grid.x_m, grid.y_m, grid.z_m, occ, tan))[0]
        np.testing.assert_array_equal(win, full)


@pytest.mark.skipif(gdal_oracle.available() is None, reason="GDAL viewshed not available")
def test_terrain_visibility_agrees_with_gdal_viewshed(tmp_path):
    """Jacksboro DEM at 30 m posts (1-arcsec-like relief), UAV 120 m above the ground,
    90° cone: ≥ 99% of the cells inside the cone agree with GDAL (Wang et al., EDGE mode)."""
    res = 30.0
    dem = jacksboro_dem(res)
    ny, nx = dem.shape
    tif = str(tmp_path / "dem.tif")
    north = dem.y0_m + (ny - 1) * res + res / 2
    with rasterio.open(tif, "w", driver="GTiff", width=nx, height=ny, count=1,
                       dtype="float64", crs="EPSG:32616",
                       transform=from_origin(dem.x0_m - res / 2, north, res, res)) as dst:
        dst.write(dem.z_m[::-1], 1)
    gx, gy = np.meshgrid(dem.xs_m, dem.ys_m)
    X, Y, Z = gx.ravel(), gy.ravel(), dem.z_m.ravel()
    occ = build_occluders(terrain(box(0, 0, 10, 10), dem=dem))
    rng = np.random.default_rng(7)
    agree = total = 0
    for _ in range(12):
        i, j = rng.integers(20, nx - 20), rng.integers(20, ny - 20)
        p = np.array([dem.xs_m[i], dem.ys_m[j], dem.z_m[j, i] + 120.0])
        vis_gdal = gdal_oracle.viewshed(tif, str(tmp_path / "v.tif"), float(p[0]),
                                        float(p[1]), 120.0)[::-1].ravel()
        cone = np.nonzero(in_cone(p, X, Y, Z, 1.0))[0]
        if gdal_oracle.available() == "cli":
            # Debian's GDAL 3.6 marks the cells next to the observer invisible
            # (OSGeo/gdal#10205, fixed in 3.10): leave those 8 cells out of the comparison
            cone = cone[np.hypot(X[cone] - p[0], Y[cone] - p[1]) > 1.5 * res]
        ours = visible(p, X[cone], Y[cone], Z[cone], occ, 1.0)
        agree += int(np.sum(ours == vis_gdal[cone]))
        total += len(cone)
        assert np.mean(ours == vis_gdal[cone]) >= 0.95
    assert total > 500
    assert agree / total >= 0.99, agree / total
