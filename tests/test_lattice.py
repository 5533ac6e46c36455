"""Fixed-altitude vantage set (§5.2.2.1 lattice, pruned and reduced) and its certificate.

Oracles: lattice geometry in closed form (side √3·R, hexagon area 3√3/2·R²), the exact
certificate (GEOS polygon union, a different code path from the generator's Voronoi test),
and the sampling oracle of coverage_oracle.py (cKDTree, true circles).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from coverage_oracle import terrain_of, uncovered_samples
from geometries import AREAS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from plan_survey.mission.coverage.flat import certify_flat
from plan_survey.mission.types import PlannerStatus
from plan_survey.mission.vantage.lattice import (
    hexagon_cells,
    lattice_only_search,
    lattice_vantage_set,
    lattice_vertices,
    thesis_lattice,
)
from plan_survey.models import Camera, Limits


def check_plan(v, terrain, camera, limits):
    """Certificate exactly 1.0, sampling oracle agrees, waypoint constraints hold."""
    assert v.status == PlannerStatus.EXACT, v.notes
    cert = certify_flat(v, terrain, camera)
    assert cert.fraction_seen == 1.0 and cert.uncovered_area_m2 == 0.0, cert.uncovered_area_m2
    R = float(v.footprint_radius_m[0])
    assert np.allclose(v.footprint_radius_m, camera.footprint_radius_m(v.alt_m))
    spacing = max(0.5, min(R / 20.0, 5.0))
    assert len(uncovered_samples(terrain.region, v.xy_m, R, spacing)) == 0
    pts = shapely.points(v.xy_m)
    assert shapely.covers(terrain.region, pts).all(), "waypoint not over the area (5.2)"
    if terrain.no_fly:
        assert not shapely.intersects(terrain.no_fly_union, pts).any(), "waypoint in no-fly"
    if len(v) > 1:
        assert pdist(v.xy_m).min() >= limits.separation_m
    return cert


# ---------------------------------------------------------------- lattice primitives ----
@pytest.mark.parametrize("lam", [0.0, 0.3, 1.0])
def test_lattice_geometry_closed_forms(lam):
    R = 37.0
    v = lattice_vertices(R, lam, 5.0, -3.0, (0, 0, 400, 300), 0.0)
    d, _ = cKDTree(v).query(v, k=7)
    interior = (v[:, 0] > 100) & (v[:, 0] < 300) & (v[:, 1] > 100) & (v[:, 1] < 200)
    assert np.allclose(d[interior, 1:], math.sqrt(3) * R)  # six neighbours at √3·R
    cells = hexagon_cells(v, R, lam)
    assert np.allclose(shapely.area(cells), 1.5 * math.sqrt(3) * R * R)
    # the cells tile the plane: no overlaps, and they cover the interior
    inner = box(60, 60, 340, 240)
    assert unary_union(cells).buffer(1e-6).covers(inner)  # seams differ by rounding only
    assert sum(shapely.area(shapely.intersection(cells, inner))) == pytest.approx(inner.area)
    # each cell is the Voronoi cell: its corners are at distance R from its vertex
    corners, idx = shapely.get_coordinates(cells, return_index=True)
    assert np.allclose(np.hypot(*(corners - v[idx]).T), R)


def test_thesis_rule_covers_and_search_keeps_the_best():
    region = AREAS["concave_l"]
    R = 40.0
    v = thesis_lattice(region, R, 0.2, 3.0, 7.0)
    assert len(uncovered_samples(region, v, R * (1 + 1e-9), 2.0)) == 0
    best, params, counts = lattice_only_search(region, R, restarts=16, seed=3)
    assert len(best) == min(counts) and len(counts) == 16
    assert len(thesis_lattice(region, R, *params)) == len(best)


# --------------------------------------------------------------- the generator ----------
@pytest.mark.parametrize("fov_deg", [60.0, 90.0])
@pytest.mark.parametrize("alt_m", [25.0, 70.0])
@pytest.mark.parametrize("name", sorted(AREAS))
def test_certified_on_awkward_geometries(name, alt_m, fov_deg):
    terrain = terrain_of(AREAS[name])
    camera = Camera(fov_deg=fov_deg)
    limits = Limits(altitude_m=alt_m)
    v = lattice_vantage_set(terrain, camera, limits)
    check_plan(v, terrain, camera, limits)
    assert np.all(v.alt_m == alt_m)
    # never worse than the lattice it started from
    assert len(v) <= v.notes["lattice_only_count"]


def _star(cx, cy, radii, phase):
    n = len(radii)
    ang = phase + np.arange(n) * 2 * math.pi / n
    return Polygon(np.column_stack([cx + radii * np.cos(ang), cy + radii * np.sin(ang)]))


@st.composite
def holed_polygons(draw):
    n = draw(st.integers(5, 11))
    radii = np.array(draw(st.lists(st.floats(80.0, 300.0), min_size=n, max_size=n)))
    outer = _star(0.0, 0.0, radii, draw(st.floats(0, 1)))
    holes = []
    for _ in range(draw(st.integers(0, 2))):
        hx, hy = draw(st.floats(-120, 120)), draw(st.floats(-120, 120))
        k = draw(st.integers(3, 6))
        hr = np.array(draw(st.lists(st.floats(10.0, 45.0), min_size=k, max_size=k)))
        h = _star(hx, hy, hr, 0.0)
        if outer.buffer(-5).contains(h) and all(h.distance(o) > 5 for o in holes):
            holes.append(h)
    poly = Polygon(outer.exterior.coords, [h.exterior.coords for h in holes])
    return shapely.make_valid(poly)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(geom=holed_polygons(), alt_m=st.sampled_from([30.0, 55.0, 100.0]),
       fov_deg=st.sampled_from([50.0, 75.0, 90.0]), seed=st.integers(0, 3))
def test_certified_on_random_polygons_with_holes(geom, alt_m, fov_deg, seed):
    polys = [g for g in shapely.get_parts(geom) if isinstance(g, Polygon) and g.area > 1.0]
    terrain = terrain_of(shapely.MultiPolygon(polys) if len(polys) > 1 else polys[0])
    camera = Camera(fov_deg=fov_deg)
    limits = Limits(altitude_m=alt_m)
    check_plan(lattice_vantage_set(terrain, camera, limits, seed=seed), terrain, camera, limits)


def test_no_fly_zones_hold_no_waypoint_but_are_still_seen():
    area = box(0, 0, 600, 400)
    no_fly = [box(150, 100, 210, 170), Polygon([(400, 50), (520, 80), (450, 200)])]
    terrain = terrain_of(area, no_fly)
    camera = Camera(fov_deg=70.0)  # R = 42 m at 60 m
    limits = Limits(altitude_m=60.0)
    v = lattice_vantage_set(terrain, camera, limits)
    cert = check_plan(v, terrain, camera, limits)
    assert cert.area_m2 == pytest.approx(area.area)  # the no-fly ground is part of the area


def test_infeasible_when_a_no_fly_zone_hides_its_middle():
    # the middle of a 110 m × 150 m no-fly zone is 55 m from any allowed point; R = 42 m
    terrain = terrain_of(box(0, 0, 600, 400), [box(150, 100, 260, 250)])
    v = lattice_vantage_set(terrain, Camera(fov_deg=70.0), Limits(altitude_m=60.0))
    assert v.status == PlannerStatus.INFEASIBLE
    assert not certify_flat(v, terrain, Camera(fov_deg=70.0)).certified


def test_deterministic_for_a_seed():
    terrain = terrain_of(AREAS["holed"])
    camera, limits = Camera(fov_deg=80.0), Limits(altitude_m=45.0)
    a = lattice_vantage_set(terrain, camera, limits, seed=7)
    b = lattice_vantage_set(terrain, camera, limits, seed=7)
    assert np.array_equal(a.xy_m, b.xy_m)


def test_works_in_utm_coordinates():
    # the same shape 6,267 km north: the generator shifts to a local origin internally
    far = shapely.affinity.translate(AREAS["comb"], 251_000.0, 6_267_000.0)
    terrain = terrain_of(far)
    camera, limits = Camera(fov_deg=90.0), Limits(altitude_m=40.0)
    check_plan(lattice_vantage_set(terrain, camera, limits), terrain, camera, limits)


# --------------------------------------------------------------- altitude descent -------
@pytest.mark.parametrize("name, fov_deg", [("concave_l", 60.0), ("holed", 90.0),
                                           ("two_disjoint", 75.0), ("comb", 60.0)])
def test_lowest_altitude_that_keeps_the_minimal_count(name, fov_deg):
    terrain = terrain_of(AREAS[name])
    camera = Camera(fov_deg=fov_deg)
    limits = Limits(min_alt_m=20.0, max_alt_m=120.0)
    v = lattice_vantage_set(terrain, camera, limits)
    check_plan(v, terrain, camera, limits)
    z = float(v.alt_m[0])
    assert limits.min_alt_m <= z <= limits.max_alt_m and z == round(z)
    at_max = lattice_vantage_set(terrain, camera, Limits(altitude_m=limits.max_alt_m))
    assert len(v) <= len(at_max)
    if z > limits.min_alt_m:
        lower = lattice_vantage_set(terrain, camera, Limits(altitude_m=z - 1.0))
        assert len(lower) > len(v), v.notes["altitude_steps"]


def test_descent_stops_at_min_alt_when_one_point_suffices():
    terrain = terrain_of(AREAS["tiny"])
    limits = Limits(min_alt_m=20.0, max_alt_m=120.0)
    v = lattice_vantage_set(terrain, Camera(fov_deg=60.0), limits)
    assert len(v) == 1 and float(v.alt_m[0]) == 20.0


def test_unreachable_separation_is_reported_not_hidden():
    # c1 = 60 m is more than the footprint spacing at R ≈ 14 m allows
    terrain = terrain_of(box(0, 0, 120, 80))
    camera = Camera(fov_deg=60.0)
    limits = Limits(altitude_m=25.0, separation_m=60.0)
    v = lattice_vantage_set(terrain, camera, limits)
    too_close = len(v) > 1 and pdist(v.xy_m).min() < limits.separation_m
    assert v.status == (PlannerStatus.APPROXIMATE if too_close else PlannerStatus.EXACT)
    assert too_close  # coverage needs closer points than c1 here
    assert certify_flat(v, terrain, camera).certified


def test_waypoints_on_the_boundary_are_moved_robustly_inside():
    # found by hypothesis: a site landed exactly on an edge in the shifted frame and fell
    # 1e-14 m outside the area once shifted back
    geom = shapely.from_wkt(
        "POLYGON ((188.76797969530216 114.92453977177368, -33.04560786810667 139.4271723284093, "
        "-249.17132711727695 20.338381022465175, -113.5861856587657 -271.984817457689, "
        "180.99925884780183 -155.49918273963698, 188.76797969530216 114.92453977177368), "
        "(-50 0, -66.84375 11.853722714299504, -74.50000000000001 -25.114736709748712, -50 0))")
    terrain = terrain_of(geom)
    camera, limits = Camera(fov_deg=90.0), Limits(altitude_m=100.0)
    check_plan(lattice_vantage_set(terrain, camera, limits, seed=2), terrain, camera, limits)
