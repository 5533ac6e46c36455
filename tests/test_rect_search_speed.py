"""The rectangle generator's fast search (numba kernels, ``_rect_kernels``) against plain
references kept here: the strips' projections against shapely's intersection of each strip
with the area, the greedy count against a pure-Python greedy, the bracket's counts against
the GEOS-only counts, and each fast search step against the same step with ``geos_only``
(which the generator's results must equal exactly: same points, same counts).

Areas: random star-shaped polygons, some with a hole cut out, some with a second part, at
random yaws (concave, holed, multi-part)."""
from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from plan_survey.mission.vantage import rect_lattice as rl
from plan_survey.mission.vantage._rect_kernels import (_projection, greedy_count,
                                                       meet_bracket, strip_count_bracket,
                                                       uncovered_witness)
from plan_survey.models import Camera

CAM = Camera(sensor_width_mm=13.2, sensor_height_mm=8.8, focal_length_mm=8.8,
             image_width_px=5472, image_height_px=3648)
#: an area with a spike 3e-14 m wide (y = 200 from x = 230 to 265) that GEOS's intersection
#: drops (hypothesis found it: the first bracket took it as area)
SPIKE = ("MULTIPOLYGON (((199.5794016060319 170.05976893423014, 157.51316464386522 "
         "150.80783780498467, 186.61737530258623 173.1503192531425, 193.6761260170766 "
         "170.6740964700471, 197.38166619016894 170.11447962540564, 199.5794016060319 "
         "170.05976893423014)), ((213.84034991447646 176.58639965993135, 228.805108599511 "
         "191.61753505403223, 238 200, 230 200, 265 200.00000000000003, 213.84034991447646 "
         "176.58639965993135)))")
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def areas(draw):
    """Star-shaped polygons of 3-12 vertices, 60-400 m across (local metres), with a hole
    and/or a second part."""
    n = draw(st.integers(3, 12))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n,
                                  unique=True)))
    radii = draw(st.lists(st.floats(30.0, 200.0), min_size=n, max_size=n))
    poly = Polygon([(200 + r * math.cos(a), 200 + r * math.sin(a))
                    for a, r in zip(angles, radii)]).buffer(0)
    if poly.is_empty or poly.area < 500.0:
        poly = box(140, 160, 260, 240)
    if draw(st.booleans()):          # a hole (a box around an interior point)
        c = poly.representative_point()
        hw, hh = draw(st.floats(2.0, 25.0)), draw(st.floats(2.0, 25.0))
        poly = poly.difference(box(c.x - hw, c.y - hh, c.x + hw, c.y + hh))
    if draw(st.booleans()):          # a second, disjoint part
        dx = draw(st.floats(-150.0, 150.0))
        poly = poly.union(box(650 + dx, 100, 700 + dx, 180 + abs(dx) / 3))
    return poly


def _greedy_reference(intervals, length):
    """Segments of the greedy left-to-right cover of closed intervals (pure Python)."""
    covered, count = -math.inf, 0
    for a, b in sorted(map(tuple, intervals)):
        if b <= covered:
            continue
        s = max(a, covered)
        while True:
            count += 1
            covered = s + length
            if covered >= b:
                break
            s = covered
    return count


def _geos_intervals(r, lo, hi):
    """x-extents of the positive-area parts of box(strip) ∩ r (shapely, as the generator's
    reference path computes them)."""
    x0, _, x1, _ = r.bounds
    parts = shapely.get_parts(shapely.intersection(box(x0 - 1, lo, x1 + 1, hi), r))
    parts = parts[shapely.area(parts) > 0.0]
    return shapely.bounds(parts)[:, [0, 2]] if len(parts) else np.empty((0, 2))


def _union(iv):
    out = []
    for a, b in sorted(map(tuple, iv)):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return np.array(out).reshape(-1, 2)


def _within(inner, outer, tol):
    """Every interval of ``inner`` inside one of ``outer`` (up to tol)."""
    return all(((outer[:, 0] <= a + tol) & (b - tol <= outer[:, 1])).any() for a, b in inner)


def _kernel_projection(edges4, lo, hi):
    ex0, ey0, ex1, ey1 = edges4
    ne = len(ex0)
    pa, pb, xs, tmp = (np.empty(2 * ne + 2), np.empty(2 * ne + 2), np.empty(ne + 1),
                       np.empty(ne + 1))
    n = _projection(ex0, ey0, ex1, ey1, lo, hi, pa, pb, xs, tmp)
    return np.column_stack([pa[:n], pb[:n]])


@FAST
@given(poly=areas(), yaw=st.floats(0.0, 180.0), swap=st.booleans(),
       y=st.floats(0.0, 1.0), pitch=st.floats(5.0, 120.0))
@example(poly=shapely.from_wkt(SPIKE), yaw=3.0, swap=False, y=0.35, pitch=10.0)
def test_strip_projection_brackets_shapelys_strip_parts(poly, yaw, swap, y, pitch):
    """The kernel's projection of a strip of the area contains every part shapely's
    intersection gives (x-extents), and that of the eroded area lies in their union; on an
    area without slivers the two are shapely's union to 1e-9 of the coordinates."""
    r, (thick, thin, eps) = rl._bracket_edges(poly, yaw, swap)
    _, y0, _, y1 = r.bounds
    lo = y0 - pitch / 2 + y * (y1 - y0 + pitch)
    geos = _union(_geos_intervals(r, lo, lo + pitch))
    assert _within(geos, _kernel_projection(thick, lo - eps, lo + pitch + eps), eps)
    assert _within(_kernel_projection(thin, lo + eps, lo + pitch - eps), geos, eps)
    if shapely.equals(poly, shapely.from_wkt(SPIKE)):
        return
    got = _kernel_projection(thick, lo, lo + pitch)
    if got.shape == geos.shape:
        assert np.allclose(got, geos, rtol=0, atol=eps)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(-500, 500), st.floats(0, 300)), min_size=0, max_size=8),
       st.floats(0.5, 100.0))
def test_greedy_count_is_the_python_greedy(raw, length):
    iv = _union([(a, a + d) for a, d in raw])
    a, b = np.ascontiguousarray(iv[:, 0]), np.ascontiguousarray(iv[:, 1])
    assert greedy_count(a, b, len(a), length, 0.0) == _greedy_reference(iv, length)
    assert greedy_count(a, b, len(a), length, 0.0) == len(rl._interval_cover(iv, length))


@FAST
@given(poly=areas(), yaw=st.floats(0.0, 180.0), swap=st.booleans(),
       pitch=st.floats(5.0, 120.0), length=st.floats(5.0, 150.0), off=st.floats(0.0, 1.0))
@example(poly=box(0, 0, 160, 110), yaw=0.0, swap=False, pitch=55.0, length=82.0, off=0.5)
@example(poly=box(140, 160, 260, 240), yaw=0.0, swap=False, pitch=5.0, length=5.0, off=0.0)
def test_bracket_counts_bound_the_geos_counts_and_decide_them_when_equal(poly, yaw, swap,
                                                                         pitch, length, off):
    """thin ≤ GEOS's count ≤ thick for every strip (GEOS's intervals, the pure-Python
    greedy), and the fast counts equal _strip_counts' (GEOS) everywhere. (The shrunk
    example: a 120 m strip at a 5 m length, a segment end exactly on the area's edge, which
    the bracket leaves to GEOS.)"""
    r, edges = rl._bracket_edges(poly, yaw, swap)
    thick, thin, eps = edges
    _, y0, _, y1 = r.bounds
    ys = y0 + (off - 0.5) * pitch + pitch * np.arange(-1, math.ceil((y1 - y0) / pitch) + 2)
    lo, hi = ys - pitch / 2, ys + pitch / 2
    n_thin, n_thick = strip_count_bracket(*thin, *thick, lo, hi, length, eps)
    ref = np.array([_greedy_reference(_geos_intervals(r, a, b), length)
                    for a, b in zip(lo, hi)])
    assert (n_thin <= ref).all() and (ref <= n_thick).all()
    assert np.array_equal(rl._strip_counts_fast(r, edges, length, lo, hi), ref)
    assert np.array_equal(rl._strip_counts(r, length, lo, hi)[0], ref)


@FAST
@given(poly=areas(), yaw=st.floats(0.0, 180.0), alt=st.floats(20.0, 90.0),
       u0=st.floats(0.0, 1.0), v0=st.floats(0.0, 1.0))
@example(poly=shapely.from_wkt(SPIKE), yaw=3.0, alt=20.0, u0=0.0, v0=0.0)
def test_lattice_meeting_bracket_agrees_with_geos(poly, yaw, alt, u0, v0):
    """The kernel's sure answers are GEOS's (positive-area intersection of the planning
    rectangle with the area), and the fast meeting set is the GEOS-only one."""
    w, h = CAM.stitch_footprint_size_m(alt)
    su, sv = w * (1 - 3 * rl.PLAN_SHRINK), h * (1 - 3 * rl.PLAN_SHRINK)
    uu, vv, right, fwd = rl._lattice_uv(poly, su, sv, yaw, u0 * su, v0 * sv)
    pts = np.outer(uu, right) + np.outer(vv, fwd)
    edges = rl._bracket_edges(poly, yaw, False)[1]
    thick, thin, eps = edges
    w1, h1 = CAM.stitch_footprint_size_m(1.0)
    a, b = alt * w1 / 2 * (1 - rl.PLAN_SHRINK), alt * h1 / 2 * (1 - rl.PLAN_SHRINK)
    got = meet_bracket(*thin, *thick, uu, vv, a, b, eps)
    rects = rl.rectangles(pts, np.full(len(pts), alt), np.full(len(pts), yaw), CAM,
                          rl.PLAN_SHRINK)
    geos = shapely.area(shapely.intersection(rects, poly)) > 0.0
    assert geos[got == 1].all() and not geos[got == 0].any()
    fast = rl._meeting(poly, pts, alt, yaw, CAM, uv=(uu, vv), edges=edges)
    assert np.array_equal(fast, rl._meeting(poly, pts, alt, yaw, CAM))
    assert np.array_equal(fast, pts[geos])


@FAST
@given(poly=areas(), yaw=st.floats(0.0, 180.0), alt=st.floats(25.0, 90.0),
       jitter=st.floats(0.0, 0.6), seed=st.integers(0, 1000))
def test_prune_witness_is_sound_and_the_prune_unchanged(poly, yaw, alt, jitter, seed):
    """A rectangle the witness keeps has a positive-area piece of its share outside its
    neighbours (GEOS), and the pruned set equals the GEOS-only prune. Starting sets: a
    lattice cover with jittered extra rectangles (redundant ones to drop)."""
    w, h = CAM.stitch_footprint_size_m(alt)
    pts = rl.search_lattice(poly, CAM, alt, [yaw], restarts=0)[0]
    rng = np.random.default_rng(seed)
    extra = pts[rng.integers(0, len(pts), max(1, len(pts) // 3))]
    pts = np.vstack([pts, extra + rng.uniform(-jitter, jitter, extra.shape) * (w, h)])
    assert np.array_equal(rl._prune(poly, pts.copy(), alt, yaw, CAM),
                          rl._prune(poly, pts.copy(), alt, yaw, CAM, geos_only=True))
    rects = rl.rectangles(pts, np.full(len(pts), alt), np.full(len(pts), yaw), CAM,
                          rl.PLAN_SHRINK)
    _, (_, thin, eps) = rl._bracket_edges(poly, yaw, False)
    psi = math.radians(yaw)
    cu = np.ascontiguousarray(pts @ np.array([math.cos(psi), -math.sin(psi)]))
    cv = np.ascontiguousarray(pts @ np.array([math.sin(psi), math.cos(psi)]))
    w1, h1 = CAM.stitch_footprint_size_m(1.0)
    a, b = alt * w1 / 2 * (1 - rl.PLAN_SHRINK), alt * h1 / 2 * (1 - rl.PLAN_SHRINK)
    tree = shapely.STRtree(rects)
    for k in range(len(pts)):
        near = np.array([j for j in tree.query(rects[k]) if j != k], np.int64)
        if len(near) and uncovered_witness(*thin, cu, cv, a, b, k, near, eps):
            share = shapely.intersection(rects[k], poly)
            assert share.difference(shapely.union_all(rects[near])).area > 0.0


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(poly=areas(), yaw=st.floats(0.0, 180.0), alt=st.floats(25.0, 90.0),
       seed=st.integers(0, 100))
@example(poly=box(0, 0, 160, 110), yaw=0.0, alt=54.75, seed=0)
def test_fast_strip_search_is_the_geos_only_search(poly, yaw, alt, seed):
    """The whole strip search (fixed-pitch covers at every offset, the dynamic programme,
    the ranking) at two yaws: same counts tried, same ranked points, bit for bit."""
    yaws = [yaw, (yaw + 47.0) % 180.0]
    fast = rl.search_strips(poly, CAM, alt, yaws, seed=seed, offsets=4)
    ref = rl.search_strips(poly, CAM, alt, yaws, seed=seed, offsets=4, geos_only=True)
    assert fast[2] == ref[2] and fast[1] == ref[1]
    assert len(fast[3]) == min(len(ref[3]), rl.FINISH_CANDIDATES)
    for (p, y), (q, z) in zip(fast[3], ref[3]):
        assert y == z and np.array_equal(p, q)
    for swap in (False, True):
        assert np.array_equal(rl.dp_strip_cover(poly, CAM, alt, yaw, swap),
                              rl.dp_strip_cover(poly, CAM, alt, yaw, swap, geos_only=True))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=0, max_size=14),
       st.sampled_from([0.5, 1.0, 2.0, 5.0, math.sqrt(2.0), math.nextafter(5.0, 0.0)]),
       st.floats(0.25, 4.0))
@example([(0, 0), (3, 4)], 5.0, 1.0)            # exactly at the distance: a pair
@example([(0, 0), (3, 4)], math.nextafter(5.0, 0.0), 1.0)
@example([(0, 0), (0, 0)], 0.5, 1.0)            # duplicates
def test_pair_check_is_ckdtrees(raw, dist, scale):
    """The generator's separation check against scipy's cKDTree.query_pairs, on grid points
    (scaled) with distances exactly at the bound."""
    from scipy.spatial import cKDTree
    pts = np.array(raw, float).reshape(-1, 2) * scale
    want = len(pts) > 1 and bool(len(cKDTree(pts).query_pairs(dist * scale)))
    assert rl._any_pair_within(pts, dist * scale) == want
