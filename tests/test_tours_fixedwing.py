"""Fixed-wing tours: coverage within δ by sampling, curvature ≤ 1/ρ, closure at home with the
home heading, the alternating bound, waypoint spacing on arcs, auto, several areas, bad
parameters."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon, box

from plan_survey.errors import InputError
from plan_survey.mission.tours.fixedwing import dtsp
from plan_survey.mission.tours.fixedwing import planners as T
from plan_survey.mission.types import PlannerStatus
from plan_survey.models import FixedWing, Limits

KAPPA = 2.657
LIM = Limits(altitude_m=80.0, delta_m=2.0)
VEH = FixedWing(speed_m_s=15.0, turn_radius_m=25.0)


def _points(n, seed, w=400.0, h=300.0, alt=80.0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0, w, n), rng.uniform(0, h, n), np.full(n, alt)])


def _menger(xy):
    a, b, c = xy[:-2], xy[1:-1], xy[2:]
    ab, bc, ca = (np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                  np.linalg.norm(a - c, axis=1))
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    ok = (ab > 1e-6) & (bc > 1e-6) & (ca > 1e-6)
    return 2 * cross[ok] / (ab[ok] * bc[ok] * ca[ok])


PLANNERS = sorted(T.FIXED_WING_PLANNERS)


@pytest.mark.parametrize("name", PLANNERS)
@pytest.mark.parametrize("seed", [0, 1])
def test_tour_passes_within_delta_and_is_flyable(name, seed):
    pts = _points(25, seed)
    home = np.array([-50.0, -40.0, 30.0])
    heading = 0.7
    tour = T.FIXED_WING_PLANNERS[name](pts, home, VEH, LIM, seed=seed, home_heading_rad=heading)
    p = np.asarray(tour.path_m)
    rho = VEH.min_turn_radius_m
    # independent check by sampling: every vantage point within δ of the flown path
    line = LineString(p[:, :2])
    assert max(line.distance(Point(q)) for q in pts[:, :2]) <= LIM.delta_m + 1e-9
    assert tour.status is PlannerStatus.EXACT
    # closed at home, leaving and arriving with the home heading
    assert np.allclose(p[0], home) and np.allclose(p[-1], home)
    for d in (p[1, :2] - p[0, :2], p[-1, :2] - p[-2, :2]):
        assert abs(math.remainder(math.atan2(d[1], d[0]) - heading, 2 * math.pi)) < 0.06
    # dense sampling and curvature never above 1/ρ (Menger curvature of sample triples)
    steps = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    assert steps.max() <= rho / 10 + 1e-9
    assert (_menger(p[:, :2]) <= (1 + 1e-6) / rho).all()
    # length: the polyline through the samples is a slightly shorter chord chain
    assert steps.sum() <= tour.length_m + 1e-6 and steps.sum() >= 0.999 * tour.length_m
    assert tour.time_s == pytest.approx(tour.length_m / VEH.speed_m_s)
    assert sorted(tour.order) == list(range(len(pts)))


@pytest.mark.parametrize("name", PLANNERS)
def test_waypoints_keep_an_autopilot_on_the_arcs(name):
    pts = _points(15, 3)
    home = np.array([0.0, 0.0, 80.0])
    tour = T.FIXED_WING_PLANNERS[name](pts, home, VEH, LIM)
    rho = VEH.min_turn_radius_m
    wp = np.array([[w.x_m, w.y_m] for w in tour.waypoints])
    # straight lines between consecutive waypoints (from and back to home) stay within the
    # sagitta of a 30° arc, ρ(1 − cos 15°) ≈ 0.034ρ, of the Dubins path
    poly = LineString(np.vstack([home[:2], wp, home[:2]]))
    dev = max(poly.distance(Point(q)) for q in tour.path_m[:, :2])
    assert dev <= rho * (1 - math.cos(math.radians(15))) + rho / 100
    # each vantage point has exactly one waypoint; reaching its acceptance circle means
    # passing within δ of the vantage point
    vw = [w for w in tour.waypoints if w.vantage_index is not None]
    assert sorted(w.vantage_index for w in vw) == list(range(len(pts)))
    for w in vw:
        off = math.hypot(w.x_m - pts[w.vantage_index, 0], w.y_m - pts[w.vantage_index, 1])
        assert off + w.acceptance_radius_m <= LIM.delta_m + 1e-9
        assert w.alt_m == pytest.approx(pts[w.vantage_index, 2])
    assert tour.waypoints[0].speed_m_s == VEH.speed_m_s


def _brute_etsp(xy):
    n = len(xy)
    best = math.inf
    for perm in itertools.permutations(range(1, n)):
        o = (0,) + perm
        L = sum(math.dist(xy[o[i]], xy[o[(i + 1) % n]]) for i in range(n))
        best = min(best, L)
    return best


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 7), seed=st.integers(0, 10_000), rho=st.floats(0.5, 80.0))
def test_alternating_bound(n, seed, rho):
    xy = np.random.default_rng(seed).uniform(0, 100, (n, 2))
    res = T.alternating_cycle(xy, None, rho)
    bound = _brute_etsp(xy) + KAPPA * math.ceil(n / 2) * math.pi * rho
    assert res.length_m <= bound + 1e-6
    # independent recomputation of the length from the poses
    assert res.length_m == pytest.approx(dtsp.poses_length(res.poses, rho))


def test_alternating_headings_keep_every_other_leg_straight():
    xy = np.random.default_rng(4).uniform(0, 200, (10, 2))
    res = T.alternating_cycle(xy, None, 10.0)
    legs = dtsp.edge_lengths(res.poses, 10.0)
    chords = np.linalg.norm(np.roll(res.poses[:, :2], -1, axis=0) - res.poses[:, :2], axis=1)
    assert np.allclose(legs[0::2], chords[0::2])


def test_best_is_never_worse_than_the_baselines_on_discs():
    rng = np.random.default_rng(9)
    c = rng.uniform(0, 12, (14, 2))
    r = np.full(14, 0.5)
    best = T.best_cycle(c, r, 1.0)
    for fn in (T.alternating_cycle, T.spiral_cycle, T.csa_cycle):
        assert best.length_m <= fn(c, r, 1.0).length_m + 1e-9
    # and it passes within each disc: the poses are inside them
    d = np.hypot(*(best.poses[:, :2] - c[best.seq]).T)
    assert (d <= r[best.seq] + 1e-9).all()


def test_auto_picks_the_shortest_candidate():
    pts = _points(12, 5)
    tour = T.plan_auto(pts, np.array([0.0, 0.0, 80.0]), VEH, LIM)
    cands = tour.notes["candidates_m"]
    assert set(cands) == set(PLANNERS)
    assert tour.length_m == pytest.approx(min(cands.values()))


def test_auto_tour_equals_the_chosen_planners_own_tour():
    # auto builds only the winner's tour from its cycle: it must be the tour that planner
    # returns on its own (same order and length); ETSP orders come from the shared memo
    pts = _points(15, 8)
    home = np.array([0.0, 0.0, 80.0])
    tour = T.plan_auto(pts, home, VEH, LIM)
    name = tour.notes["chosen"]
    own = T.FIXED_WING_PLANNERS[name](pts, home, VEH, LIM)
    assert tour.status is PlannerStatus.EXACT
    assert tour.order == own.order
    assert tour.length_m == pytest.approx(own.length_m, rel=1e-12)


def test_auto_on_large_sets_runs_spiral_and_best_only(monkeypatch):
    monkeypatch.setattr(T, "AUTO_CHEAP_MAX_POINTS", 10)
    pts = _points(14, 9)
    tour = T.plan_auto(pts, np.array([0.0, 0.0, 80.0]), VEH, LIM)
    assert set(tour.notes["candidates_m"]) == {"spiral", "best"}
    assert tour.length_m == pytest.approx(min(tour.notes["candidates_m"].values()))


def test_etsp_memo_returns_independent_copies():
    xy = _points(12, 3)[:, :2]
    a = dtsp.etsp_cycle(xy, start=2)
    a.reverse()
    b = dtsp.etsp_cycle(xy, start=2)
    assert b[0] == 2 and sorted(b) == list(range(12)) and b != a


@pytest.mark.parametrize("n", [0, 1, 2])
def test_tiny_point_sets(n):
    pts = _points(n, 2)
    home = np.array([10.0, 10.0, 50.0])
    for fn in T.FIXED_WING_PLANNERS.values():
        t = fn(pts, home, VEH, LIM, home_heading_rad=1.0)
        assert t.status is PlannerStatus.EXACT
        assert sorted(t.order) == list(range(n))
        assert np.allclose(t.path_m[0], home) and np.allclose(t.path_m[-1], home)


def test_sharp_turn_counter_on_known_paths():
    rho = 10.0
    # a straight line: none; a full circle of radius ρ: one long sharp turn; a square with
    # corners rounded at radius ρ: none (each turns exactly 90°); a triangle rounded at ρ:
    # three (120° each)
    s = np.linspace(0, 500, 2001)
    assert T.sharp_turns(np.column_stack([s, 0 * s]), rho) == 0
    a = np.linspace(0, 2 * math.pi, 721)
    assert T.sharp_turns(np.column_stack([rho * np.cos(a), rho * np.sin(a)]), rho) == 1
    sq = box(0, 0, 300, 300).buffer(-rho).buffer(rho, quad_segs=32).exterior.coords
    sq = np.array(LineString(sq).segmentize(1.0).coords)
    assert T.sharp_turns(sq, rho) == 0
    tri = Polygon([(0, 0), (300, 0), (150, 260)]).buffer(-rho).buffer(rho, quad_segs=32)
    tri = np.array(LineString(tri.exterior.coords).segmentize(1.0).coords)
    assert T.sharp_turns(tri, rho) == 3


def test_feasibility_check():
    T.check_fixed_wing_feasible((0, 0, 700, 900), VEH, LIM)
    T.check_fixed_wing_feasible(box(0, 0, 3, 3), VEH, LIM)   # loops around a tiny area
    with pytest.raises(InputError, match="too large"):
        T.check_fixed_wing_feasible((0, 0, 100, 100), FixedWing(turn_radius_m=200.0), LIM)
    with pytest.raises(InputError, match="turn_radius_m"):  # the field; the CLI names the flag
        T.check_fixed_wing_feasible((0, 0, 100, 100), FixedWing(turn_radius_m=200.0), LIM,
                                    margin_m=10.0)
    bad = FixedWing.model_construct(speed_m_s=0.0, turn_radius_m=10.0, bank_deg=None)
    with pytest.raises(InputError, match="speed"):
        T.check_fixed_wing_feasible((0, 0, 100, 100), bad, LIM)
    bad = FixedWing.model_construct(speed_m_s=10.0, turn_radius_m=-1.0, bank_deg=None)
    with pytest.raises(InputError, match="turn radius"):
        T.check_fixed_wing_feasible((0, 0, 100, 100), bad, LIM)


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parent.parent / "examples"


def test_fleet_stage_per_area_on_two_areas_and_bad_radius():
    from plan_survey.io.geojson_in import load_terrain
    from plan_survey.mission.types import VantageSet
    from plan_survey.pipeline import plan_fleet

    ter = load_terrain(EXAMPLES / "two-areas-600x600.geojson")
    assert len(ter.areas) == 2
    # a few vantage points inside each area (the fleet stage does not care how they came)
    xy = []
    for a in ter.areas:
        c = np.array(a.representative_point().coords[0])
        xy += [c, c + (20.0, 0.0), c + (0.0, 25.0)]
    xy = np.array(xy)
    vs = VantageSet(xy, np.full(len(xy), 60.0), np.full(len(xy), 30.0), "test")
    veh = FixedWing(speed_m_s=15.0, turn_radius_m=30.0)
    lim = Limits(altitude_m=60.0)
    per = plan_fleet(vs, ter, veh, lim, planner="csa", uavs=2)
    assert per.mode == "per-area" and len(per.tours) == 2
    assert sorted(sum((list(t.order) for t in per.tours), [])) == list(range(6))
    one = plan_fleet(vs, ter, veh, lim, planner="csa", uavs=1)
    assert one.mode == "single" and sorted(one.tours[0].order) == list(range(6))
    with pytest.raises(InputError, match="too large"):
        plan_fleet(vs, ter, FixedWing(turn_radius_m=5000.0), lim, planner="csa", uavs=1)
