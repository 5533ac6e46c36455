"""Algorithm 3 Step I/II: triangulation, hole-joining cuts, Fisk 3-colouring, altitudes."""
from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from shapely.geometry import Polygon, box

from geometries import COMB, CONCAVE_L, HOLED, SQUARE
from occlusion_cases import terrain
from plan_survey.mission.coverage.los import certify_los
from plan_survey.mission.types import VantageSet
from plan_survey.mission.vantage.colouring import (algorithm3_points,
                                                   triangulate_and_colour)
from plan_survey.models import Camera, Limits
from plan_survey.terrain.visibility import surveyed_region

THESIS_LIMITS = Limits(min_alt_m=4, max_alt_m=25, delta_m=0.25, separation_m=1,
                       clearance_m=0.5)
THESIS_OBSTACLES = [
    ([(3.2, 3.1), (8.1, 4.0), (4.5, 8.3)], None, 3.0),
    ([(11.2, 2.5), (16.8, 3.1), (16.1, 7.9), (11.6, 7.2)], None, 5.0),
    ([(6.3, 11.4), (13.7, 12.1), (13.1, 16.8), (5.8, 16.2)],
     [(7.3, 12.4), (12.7, 13.1), (12.1, 15.8), (6.8, 15.2)], 4.0),
]


def _check_colouring(poly: Polygon):
    ct = triangulate_and_colour(poly)
    n_holes = len(poly.interiors)
    n_total = len(poly.exterior.coords) - 1 + sum(len(r.coords) - 1 for r in poly.interiors)
    # a triangulation of a polygon with h holes and V vertices has V + 2h − 2 triangles
    assert len(ct.triangles) == n_total + 2 * n_holes - 2
    # the cuts make a simple polygon of n + Σn_i + 2i vertex copies
    assert len(ct.cuts) == n_holes
    assert len(ct.copy_vertex) == n_total + 2 * n_holes == ct.simple_polygon_vertex_count
    # proper: no triangulation edge (between the copies at its ends) joins equal colours
    for tri in ct.corner_copy:
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            assert ct.colour[a] != ct.colour[b]
    # the dual graph without the cut edges is a tree: T − 1 edges and connected
    edge_tris = defaultdict(list)
    for ti, tri in enumerate(ct.triangles):
        for u, v in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            edge_tris[(min(u, v), max(u, v))].append(ti)
    cut = {tuple(sorted(map(int, c))) for c in ct.cuts}
    dual = [ts for e, ts in edge_tris.items() if len(ts) == 2 and e not in cut]
    assert len(dual) == len(ct.triangles) - 1
    parent = list(range(len(ct.triangles)))

    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a
    for a, b in dual:
        parent[find(a)] = find(b)
    assert len({find(t) for t in range(len(ct.triangles))}) == 1
    # the cuts join a hole to another ring (and copies of a vertex are on either side)
    for u, v in ct.cuts:
        assert ct.ring[u] != ct.ring[v]
    # the chosen class guards every triangle, within Fisk's bound
    chosen = set(map(int, ct.chosen))
    assert all(chosen & set(map(int, tri)) for tri in ct.corner_copy)
    assert len(ct.chosen) <= (n_total + 2 * n_holes) // 3
    assert len(ct.chosen) == min(np.bincount(ct.colour, minlength=3))
    return ct


@pytest.mark.parametrize("poly", [SQUARE, CONCAVE_L, COMB, HOLED], ids=["square", "L", "comb",
                                                                       "holed"])
def test_fisk_colouring_on_awkward_polygons(poly):
    _check_colouring(poly)


def test_thesis_scenario_colouring_and_altitudes():
    t = terrain(box(0, 0, 20, 20), THESIS_OBSTACLES, home=(1.0, 1.0))
    region = surveyed_region(t)
    ct = _check_colouring(region)
    # n = 4, n_i = 3, 4, 4, i = 3: a 21-vertex simple polygon, at most 7 guards
    assert ct.simple_polygon_vertex_count == 4 + 3 + 4 + 4 + 6
    cam = Camera(fov_deg=90)
    xy, alt, notes = algorithm3_points(t, cam, THESIS_LIMITS)
    assert len(xy) <= 7
    assert np.all(alt >= THESIS_LIMITS.min_alt_m) and np.all(alt <= THESIS_LIMITS.max_alt_m)
    # Step II by hand for every guard: plain vertex max(Zmin, d_l/t); obstacle vertex
    # max(Zmin, b + c2 + max(d_e, d_l)/t), t = tan 45° = 1
    verts = ct.vertices
    for (x, y), a in zip(xy, alt):
        v = int(np.argmin(np.hypot(verts[:, 0] - x, verts[:, 1] - y)))
        d_l = max(np.hypot(*(verts[w] - verts[v])) for tri in ct.triangles if v in tri
                  for w in tri if w != v)
        expected = max(4.0, d_l)
        for fp, top, h in THESIS_OBSTACLES:
            if Polygon(fp).exterior.distance(Polygon([(x, y), (x, y + 1e-9), (x + 1e-9, y)])
                                             ) < 1e-6:
                e = np.asarray(top if top is not None else fp)
                d_e = float(np.max(np.hypot(e[:, 0] - x, e[:, 1] - y)))
                expected = max(expected, h + 0.5 + max(d_e, d_l))
        assert a == pytest.approx(min(expected, 25.0))
    # on flat ground with prisms/frusta and no altitude cap, Steps I–II already see all
    assert notes["capped_at_max_alt"] == 0
    raw = VantageSet(xy_m=xy, alt_m=alt, footprint_radius_m=alt * cam.half_angle_tan,
                     method="colouring")
    assert certify_los(raw, t, cam, resolution_m=0.1).fraction_seen == 1.0


@st.composite
def obstacle_layouts(draw):
    """1–4 non-overlapping obstacles (triangles, quads, some frusta) in a 30 m square."""
    obs, placed = [], []
    for _ in range(draw(st.integers(1, 4))):
        cx = draw(st.floats(5, 25))
        cy = draw(st.floats(5, 25))
        r = draw(st.floats(1.0, 3.5))
        k = draw(st.sampled_from([3, 4, 5]))
        rot = draw(st.floats(0, 2 * math.pi))
        pts = [(cx + r * math.cos(rot + 2 * math.pi * j / k),
                cy + r * math.sin(rot + 2 * math.pi * j / k)) for j in range(k)]
        fp = Polygon(pts)
        if any(fp.buffer(1.5).intersects(p) for p in placed):
            continue
        placed.append(fp)
        shrink = draw(st.sampled_from([None, 0.6]))
        top = None if shrink is None else [(cx + shrink * (x - cx), cy + shrink * (y - cy))
                                           for x, y in pts]
        obs.append((pts, top, draw(st.floats(1.0, 8.0))))
    return obs


@settings(max_examples=25, deadline=None)
@given(obstacle_layouts())
def test_colouring_is_proper_on_random_layouts(obs):
    t = terrain(box(0, 0, 30, 30), obs)
    _check_colouring(surveyed_region(t))
