"""Lower bound on any multirotor tour's time: exact against brute force, below every planner,
and equal to the closed form where the closed form is known."""
import itertools
import math

import numpy as np
from hypothesis import given, settings, strategies as st

from plan_survey.mission.tours.multirotor.som import plan_som, plan_tos
from plan_survey.mission.tours.multirotor.time_bound import (_held_karp, _one_tree, leg_bounds_s,
                                            tour_time_lower_bound)
from plan_survey.models import Limits, Multirotor

VEH = Multirotor(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5, a_ver_m_s2=0.5)
LIM = Limits(min_alt_m=1, delta_m=0.4, separation_m=1.0, clearance_m=0.5)


def _instance(seed, n, side=20.0):
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(0, side, (n, 2)), rng.uniform(2.0, 2.0 + side / 2, n)])
    return pts, np.array([0.0, 0.0, 2.0])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 6))
def test_held_karp_equals_brute_force_and_one_tree_is_weaker(seed, n):
    pts, home = _instance(seed, n)
    cost = leg_bounds_s(pts, home, VEH, LIM.delta_m)
    brute = min(cost[0, p[0]] + sum(cost[a, b] for a, b in zip(p, p[1:])) + cost[p[-1], 0]
                for p in itertools.permutations(range(1, n + 1)))
    assert math.isclose(_held_karp(cost), brute, rel_tol=1e-12, abs_tol=1e-12)
    assert _one_tree(cost) <= brute + 1e-9


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 16))
def test_no_planner_beats_the_bound(seed, n):
    pts, home = _instance(seed, n)
    bound = tour_time_lower_bound(pts, home, VEH, LIM.delta_m)
    assert bound.exact_cycle == (n <= 13)
    assert bound.time_s > 0
    for tour in (plan_som(pts, home, VEH, LIM, seed=seed), plan_tos(pts, home, VEH, LIM)):
        assert tour.time_s >= bound.time_s - 1e-9


def test_closed_forms_of_single_legs():
    # one point straight above home: up through (h − δ) from rest and back down to rest
    h = 10.0
    b = tour_time_lower_bound(np.array([[0.0, 0.0, 2.0 + h]]), np.array([0.0, 0.0, 2.0]),
                              VEH, 0.4).time_s
    d = h - 0.4
    assert d >= VEH.v_ver_m_s ** 2 / (2 * VEH.a_ver_m_s2)
    assert math.isclose(b, 2 * (d / VEH.v_ver_m_s + VEH.v_ver_m_s / (2 * VEH.a_ver_m_s2)))
    # a short horizontal hop: never reaches cruise, √(2d/a) each way
    b = tour_time_lower_bound(np.array([[0.6, 0.0, 2.0]]), np.array([0.0, 0.0, 2.0]),
                              VEH, 0.4).time_s
    assert math.isclose(b, 2 * math.sqrt(2 * 0.2 / VEH.a_hor_m_s2))
    # the stop-everywhere tour is at least the rest-to-rest closed form ≥ the bound
    tos = plan_tos(np.array([[30.0, 0.0, 2.0]]), np.array([0.0, 0.0, 2.0]), VEH, LIM).time_s
    assert math.isclose(tos, 2 * (30.0 / 1.2 + 1.2 / 1.2), rel_tol=1e-3)
    assert tos > tour_time_lower_bound(np.array([[30.0, 0.0, 2.0]]), np.array([0.0, 0.0, 2.0]),
                                       VEH, 0.4).time_s


def test_report_gives_each_multirotor_tour_its_lower_bound():
    """report.json: one UAV and a partition carry mission_time_lower_bound_s, recomputed here
    from the tour's own vantage points; a shared loop (rotated, with transits) carries none."""
    from shapely.geometry import box

    from plan_survey import build_report
    from plan_survey.mission.types import home_pose_m
    from plan_survey.models import Camera
    from plan_survey.pipeline import plan_survey
    from plan_survey.terrain.frame import LocalFrame
    from plan_survey.terrain.model import Terrain

    frame = LocalFrame.for_lonlat_bounds(150.3, -33.7, 150.31, -33.69)
    hx, hy = (float(v) for v in frame.to_local(150.305, -33.695))
    terrain = Terrain("t", frame, [box(hx, hy, hx + 120, hy + 90)], (hx - 5, hy - 5))
    lim = Limits(min_alt_m=10, max_alt_m=20, delta_m=0.5, separation_m=1.2, clearance_m=1.0)
    for uavs, fleet in ((1, "shared-loop"), (2, "partition"), (2, "shared-loop")):
        plan = plan_survey(terrain, camera=Camera(fov_deg=90), vehicle=VEH, limits=lim,
                           uavs=uavs, fleet=fleet)
        rows = build_report(plan)["uavs"]
        if uavs == 2 and fleet == "shared-loop":
            assert all(r["mission_time_lower_bound_s"] is None for r in rows)
            continue
        home = home_pose_m(terrain, plan.vantage)
        for tour, row in zip(plan.tours, rows):
            pts = plan.vantage.points_m[list(tour.order)]
            bound = tour_time_lower_bound(pts, home, VEH, lim.delta_m).time_s
            assert math.isclose(row["mission_time_lower_bound_s"], bound, abs_tol=1e-3)
            assert 0 < bound <= row["mission_time_s"] + 1e-3


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 60),
       flat=st.booleans(), side=st.sampled_from([5.0, 20.0, 400.0]))
def test_matrix_free_one_tree_equals_the_dense_one(seed, n, flat, side):
    """Above DENSE_MAX_POINTS the 1-tree is Prim's tree computed leg by leg (O(n) memory):
    on small instances it must equal the dense matrix's 1-tree (scipy's spanning tree plus
    the two cheapest home legs), coincident and co-altitude points included."""
    from plan_survey.mission.tours.multirotor.time_bound import _one_tree_prim

    pts, home = _instance(seed, n, side)
    if flat:
        pts[:, 2] = 3.0
    if n > 3:
        pts[1] = pts[0]          # a zero-cost leg (csgraph's "no edge" case)
    dense = _one_tree(leg_bounds_s(pts, home, VEH, LIM.delta_m))
    free = _one_tree_prim(pts, home, VEH, LIM.delta_m)
    assert math.isclose(free, dense, rel_tol=1e-9, abs_tol=1e-9)


def test_large_sets_take_the_matrix_free_bound_and_stay_below_a_tour(monkeypatch):
    """The switch to the matrix-free 1-tree (patched down to 30 points here) gives the same
    bound as the dense path, and it stays below an actual planned tour's time."""
    from plan_survey.mission.tours.multirotor import time_bound as tb

    pts, home = _instance(3, 40, side=60.0)
    dense = tb.tour_time_lower_bound(pts, home, VEH, LIM.delta_m)
    monkeypatch.setattr(tb, "DENSE_MAX_POINTS", 30)
    free = tb.tour_time_lower_bound(pts, home, VEH, LIM.delta_m)
    assert not free.exact_cycle and math.isclose(free.time_s, dense.time_s, rel_tol=1e-9)
    tour = plan_tos(pts, home, VEH, LIM)
    assert free.time_s <= tour.time_s + 1e-9
