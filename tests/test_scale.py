"""Near-linear planning (issue 16, item 1): the generator's simplified boundary is a superset
of the exact one, the blocked descent polish keeps an exact covering, the large-set descent
skips only trials the area law rules out, the Hilbert start order is a permutation, and a
many-vertex boundary still certifies 1.0 on the exact boundary."""
from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import example, given, settings, strategies as st
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from plan_survey.mission.coverage.flat import certify_flat
from plan_survey.mission.vantage.disk_cover import covering_radius_m
from plan_survey.mission.vantage.lattice import (_Problem, blocked_polish,
                                                 descent_trial_worth, lattice_vertices)
from plan_survey.models import Camera, Limits
from plan_survey.pipeline import certified_vantage_set
from plan_survey.terrain import simplify
from plan_survey.terrain.frame import LocalFrame
from plan_survey.terrain.model import Terrain

FRAME = LocalFrame.for_lonlat_bounds(150.3, -33.72, 150.32, -33.70)


def _terrain(poly) -> Terrain:
    c = poly.centroid
    return Terrain(areas=(poly,), frame=FRAME, home_xy_m=(c.x, c.y), source="test")


def wiggly(vertices: int, radius_m: float, depth_m: float, waves: int, seed: int) -> Polygon:
    """A star-ish polygon: ``vertices`` points at random-phase wiggles of ``depth_m`` around a
    circle of ``radius_m`` (simple: the radius stays positive and the angle increases)."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 2.0 * math.pi, vertices))
    t = np.unique(np.round(t, 9))
    phase = rng.uniform(0.0, 2.0 * math.pi, 3)
    r = radius_m - depth_m * 0.5 * (1.0 + np.sin(waves * t + phase[0])) \
        - 0.3 * depth_m * rng.uniform(0.0, 1.0, len(t))
    return Polygon(np.column_stack([r * np.cos(t), r * np.sin(t)]) + radius_m)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), vertices=st.integers(450, 3_000),
       depth=st.floats(0.05, 8.0), waves=st.integers(3, 60),
       min_alt=st.sampled_from([10.0, 20.0, 60.0]))
@example(seed=3, vertices=450, depth=2.0, waves=3, min_alt=60.0)  # CI: GEOS overshot 0.9·tol
def test_generator_simplification_is_a_superset_with_fewer_vertices(seed, vertices, depth,
                                                                    waves, min_alt):
    """generator_terrain: every simplified area covers its exact area (so covering it covers
    the area), lies within 2·tol of it, and never has more vertices."""
    poly = wiggly(vertices, 300.0, depth, waves, seed)
    assert poly.is_valid
    cam, lim = Camera(), Limits(min_alt_m=min_alt)
    t = _terrain(poly)
    g = simplify.generator_terrain(t, cam, lim)
    tol = simplify.simplify_tolerance_m(cam, lim)
    for exact, gen in zip(t.areas, g.areas):
        assert gen.covers(exact)
        assert gen.difference(exact.buffer(2.0 * tol)).area <= 1e-9 * exact.area
        assert shapely.get_num_coordinates(gen) <= shapely.get_num_coordinates(exact)


def _dense_samples(region, step):
    x0, y0, x1, y1 = region.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1 + step, step), np.arange(y0, y1 + step, step))
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    inside = shapely.contains_xy(region, pts[:, 0], pts[:, 1])
    edge = shapely.get_coordinates(shapely.segmentize(region.boundary, step))
    return np.vstack([pts[inside], edge])


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 1000), side=st.floats(3.0, 5.0), aim=st.floats(0.9, 1.0))
def test_blocked_polish_returns_an_exact_radius_within_target_or_the_sites_unchanged(
        seed, side, aim):
    """blocked_polish (several blocks here): the radius it returns is the true covering
    radius of the sites it returns (checked against dense sampling, an independent oracle);
    either that is within the target, or the sites are the ones given."""
    rng = np.random.default_rng(seed)
    region = Polygon([(0, 0), (900, 0), (900, 500), (300, 700), (0, 500)])
    r = 60.0
    sites = lattice_vertices(r * 0.97, float(rng.uniform(0, 1)), 0.0, 0.0, region.bounds, r)
    sites = sites[shapely.contains_xy(region.buffer(r * 0.5), sites[:, 0], sites[:, 1])]
    sites = sites + rng.uniform(-4.0, 4.0, sites.shape)
    sites = sites[shapely.contains_xy(region, sites[:, 0], sites[:, 1])]
    pb = _Problem(region, region, r)
    start = covering_radius_m(sites, region, r)
    target = aim * start
    rho, out = blocked_polish(pb, sites, target, block_side_r=side, lloyd_iterations=8,
                              slp_iterations=8)
    assert out.shape == sites.shape
    assert rho <= target or (np.array_equal(out, sites) and rho == start)
    samples = _dense_samples(region, 2.0)
    d, _ = cKDTree(out).query(samples)
    assert d.max() <= rho + 1e-6            # the radius covers every sampled point
    assert d.max() >= rho - 2.5             # and is tight (up to the sampling step)
    assert np.all(shapely.covers(region, shapely.points(out)))


@given(n=st.integers(1, 50_000), alt=st.floats(2.0, 500.0), budget=st.integers(1, 100))
def test_descent_trial_is_skipped_only_when_the_area_law_needs_more_than_twice_the_budget(
        n, alt, budget):
    extra = n * ((alt / (alt - 1.0)) ** 2 - 1.0)
    assert descent_trial_worth(n, alt, budget) == (extra <= 2 * budget)


def test_small_sets_always_run_the_descent_trial():
    """The shipped examples (≤ ~800 points at 110–120 m, 24 attempts) keep the trial."""
    for n in (30, 107, 400, 837):
        assert descent_trial_worth(n, 115.0, 24)
    assert not descent_trial_worth(9_700, 118.0, 24)


def test_hilbert_order_is_a_home_first_permutation_of_local_steps():
    from plan_survey.mission.tours.multirotor.som import hilbert_order

    rng = np.random.default_rng(4)
    pts = np.column_stack([rng.uniform(0, 1000, (500, 2)), np.full(500, 50.0)])
    order = hilbert_order(pts)
    assert order[0] == 0 and sorted(order.tolist()) == list(range(500))
    # a space-filling order is far shorter than a random one
    length = np.linalg.norm(np.diff(pts[order, :2], axis=0), axis=1).sum()
    rand = np.linalg.norm(np.diff(pts[rng.permutation(500), :2], axis=0), axis=1).sum()
    assert length < 0.25 * rand


def test_many_vertex_boundary_certifies_on_the_exact_boundary():
    """A 6,000-vertex wiggly area (simplified for the generator): the vantage set certifies
    1.0 by the exact disk union on the exact boundary, checked again here independently."""
    poly = wiggly(6_000, 220.0, 4.0, 40, 7)
    assert shapely.get_num_coordinates(poly) > 6_000 * 0.99
    t = _terrain(poly)
    cam, lim = Camera(), Limits(altitude_m=60.0)
    g = simplify.generator_terrain(t, cam, lim)
    assert simplify.boundary_vertex_count(g) < 0.5 * simplify.boundary_vertex_count(t)
    vantage, cert = certified_vantage_set(t, cam, lim)
    assert cert.certified and cert.fraction_seen == 1.0
    again = certify_flat(vantage, t, cam)   # on the exact 6,000-vertex area
    assert again.uncovered_area_m2 == 0.0
    samples = _dense_samples(poly, 3.0)
    d, _ = cKDTree(vantage.xy_m).query(samples)
    assert d.max() <= float(np.min(vantage.footprint_radius_m))


def test_etsp_row_blocked_matrix_and_neighbours_equal_the_dense_ones():
    """solve_etsp builds its matrix and neighbour lists in row blocks (one n × n array):
    the tour equals the one from the dense construction (n above one block)."""
    from plan_survey.mission.tours import etsp
    from plan_survey.mission.tours._tsp_kernels import ils_tour

    rng = np.random.default_rng(11)
    pts = rng.uniform(0, 1000, (etsp._ROW_BLOCK + 77, 2))
    pts[5] = pts[4]                                   # a tie
    n = len(pts)
    D = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(axis=-1))
    masked = D + np.diag(np.full(n, np.inf))
    k = etsp.NEIGHBOURS
    nbr = np.argpartition(masked, k - 1, axis=1)[:, :k]
    rows = np.arange(n)[:, None]
    nbr = nbr[rows, np.lexsort((nbr, masked[rows, nbr]), axis=1)].astype(np.int64)
    dense = ils_tour(D, etsp._nearest_neighbour(D, 0), np.ascontiguousarray(nbr),
                     etsp.default_kicks(n), 0).tolist()
    k0 = dense.index(0)
    assert etsp.solve_etsp(pts) == dense[k0:] + dense[:k0]


def test_open_ground_limit_only_for_a_multirotor_with_the_linear_memory_planner():
    """An 8 km square at the defaults (~5,100 estimated points): refused for the fixed
    wing and the etsp planner (n × n matrices, limit 5,000), accepted for the SOM planner
    on open ground (limit 10,000); an obstacle brings the 5,000 limit back."""
    import pytest

    from plan_survey.errors import InputError
    from plan_survey.terrain.checks import (MAX_VANTAGE_ESTIMATE, MAX_VANTAGE_ESTIMATE_OPEN,
                                            check_problem_size, estimated_vantage_count)
    from plan_survey.terrain.model import Obstacle

    t = _terrain(Polygon([(0, 0), (8000, 0), (8000, 8000), (0, 8000)]))
    cam, lim = Camera(), Limits()
    n = estimated_vantage_count(t, cam, lim)
    assert MAX_VANTAGE_ESTIMATE < n < MAX_VANTAGE_ESTIMATE_OPEN
    check_problem_size(t, cam, lim, 1, vehicle_kind="multirotor", planner="auto")
    check_problem_size(t, cam, lim, 1, vehicle_kind="multirotor", planner="som")
    for kind, planner in (("fixed-wing", "auto"), ("multirotor", "etsp"), (None, "auto")):
        with pytest.raises(InputError, match="limit of 5,000"):
            check_problem_size(t, cam, lim, 1, vehicle_kind=kind, planner=planner)
    from dataclasses import replace
    tri = Polygon([(10, 10), (20, 10), (20, 20)])
    walled = replace(t, obstacles=(Obstacle(footprint=tri, top=tri, height_m=5.0),))
    with pytest.raises(InputError, match="limit of 5,000"):
        check_problem_size(walled, cam, lim, 1, vehicle_kind="multirotor", planner="som")
