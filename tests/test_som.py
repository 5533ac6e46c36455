"""SOM-Bézier multirotor planner and the TOS baseline: properties of the returned tours."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from plan_survey.errors import InputError
from plan_survey.mission.tours.multirotor.som import plan_som, plan_tos, speed_quantum_m_s
from plan_survey.mission.types import PlannerStatus
from plan_survey.mission.tours.multirotor.velocity import speed_profile
from plan_survey.models import FixedWing, Limits, Multirotor

VEH = Multirotor(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5, a_ver_m_s2=0.5)
LIM = Limits(min_alt_m=4, delta_m=0.5, separation_m=1.1, clearance_m=0.6)


def _instance(seed, n, side=20.0, z=(4.0, 8.0)):
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(0, side, (n, 2)), rng.uniform(*z, n)])
    return pts, np.array([side / 2, 0.0, z[0]])


def _dist_to_path(path, pts):
    # distance from each point to the polyline through the samples (segments, not vertices)
    a, b = path[:-1], path[1:]
    ab = b - a
    L2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    out = []
    for p in pts:
        t = np.clip(np.sum((p - a) * ab, axis=1) / L2, 0, 1)
        out.append(np.linalg.norm(a + t[:, None] * ab - p, axis=1).min())
    return np.array(out)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 14))
def test_every_delta_neighbourhood_visited_and_exact(seed, n):
    pts, home = _instance(seed, n)
    tour = plan_som(pts, home, VEH, LIM, seed=seed)
    assert tour.status == PlannerStatus.EXACT
    assert np.all(_dist_to_path(tour.path_m, pts) <= LIM.delta_m + 1e-9)
    assert np.allclose(tour.path_m[0], home) and np.allclose(tour.path_m[-1], home)
    assert sorted(tour.order) == list(range(n))
    vi = [w.vantage_index for w in tour.waypoints if w.vantage_index is not None]
    assert sorted(vi) == list(range(n))
    for w in tour.waypoints:
        if w.vantage_index is not None:
            d = np.linalg.norm(np.array([w.x_m, w.y_m, w.alt_m]) - pts[w.vantage_index])
            # accepted within its radius ⇒ still within δ of the vantage point
            assert d + w.acceptance_radius_m <= LIM.delta_m + 1e-9


def test_deterministic_for_a_seed():
    pts, home = _instance(7, 12)
    a = plan_som(pts, home, VEH, LIM, seed=3)
    b = plan_som(pts, home, VEH, LIM, seed=3)
    assert np.array_equal(a.path_m, b.path_m) and a.time_s == b.time_s
    key = [(w.x_m, w.speed_m_s) for w in a.waypoints]
    assert key == [(w.x_m, w.speed_m_s) for w in b.waypoints]


def test_speed_and_acceleration_limits_along_the_tour():
    pts, home = _instance(2, 10)
    tour = plan_som(pts, home, VEH, LIM)
    t = tour.notes["path_t_s"]
    p = tour.path_m
    dt = np.diff(t)
    ok = dt > 1e-9
    vel = np.diff(p, axis=0)[ok] / dt[ok, None]
    assert np.linalg.norm(vel[:, :2], axis=1).max() <= VEH.v_hor_m_s * (1 + 1e-3)
    assert np.abs(vel[:, 2]).max() <= VEH.v_ver_m_s * (1 + 1e-3)
    tm = 0.5 * (t[1:] + t[:-1])[ok]
    acc = np.diff(vel, axis=0) / np.diff(tm)[:, None]
    assert np.linalg.norm(acc[:, :2], axis=1).max() <= VEH.a_hor_m_s2 * 1.05
    assert np.abs(acc[:, 2]).max() <= VEH.a_ver_m_s2 * 1.05


def test_time_agrees_with_finite_difference_profile_of_the_path():
    pts, home = _instance(4, 10)
    tour = plan_som(pts, home, VEH, LIM)
    # an independent estimate: geometry from finite differences of the samples alone
    t_fd = speed_profile(tour.path_m, VEH).time_s
    assert tour.time_s == pytest.approx(t_fd, rel=0.03)
    assert tour.length_m == pytest.approx(
        np.linalg.norm(np.diff(tour.path_m, axis=0), axis=1).sum(), rel=1e-9)


def test_commanded_speeds_are_quantised_and_within_limits():
    pts, home = _instance(8, 15, side=40)
    tour = plan_som(pts, home, VEH, LIM)
    q = speed_quantum_m_s(VEH)
    speeds = [w.speed_m_s for w in tour.waypoints if w.speed_m_s is not None]
    assert speeds and tour.waypoints[0].speed_m_s is not None
    for v in speeds:
        assert 0 < v <= VEH.v_hor_m_s + 1e-9
        assert abs(v / q - round(v / q)) < 1e-6
    # only emitted where the commanded value changes
    assert all(a != b for a, b in zip(speeds, speeds[1:]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_som_faster_than_tos(seed):
    pts, home = _instance(seed, 12, side=30)
    som = plan_som(pts, home, VEH, LIM)
    tos = plan_tos(pts, home, VEH, LIM)
    assert som.time_s < tos.time_s


def test_tos_time_is_sum_of_rest_to_rest_legs():
    pts, home = _instance(3, 8)
    tos = plan_tos(pts, home, VEH, LIM)
    seq = np.vstack([home, pts[tos.order], home])
    total = 0.0
    for p, q in zip(seq[:-1], seq[1:]):
        d = q - p
        L = np.linalg.norm(d)
        uh, uz = math.hypot(d[0], d[1]) / L, abs(d[2]) / L
        v = min(1.2 / uh if uh else math.inf, 0.5 / uz if uz else math.inf)
        a = min(1.2 / uh if uh else math.inf, 0.5 / uz if uz else math.inf)
        total += 2 * math.sqrt(L / a) if L <= v * v / a else L / v + v / a
    assert tos.time_s == pytest.approx(total, rel=1e-9)
    assert tos.notes["path_t_s"][-1] == pytest.approx(tos.time_s, rel=2e-3)
    assert sorted(tos.order) == list(range(8))


def test_degenerate_inputs():
    home = np.array([0.0, 0.0, 5.0])
    empty = plan_som(np.zeros((0, 3)), home, VEH, LIM)
    assert empty.time_s == 0 and empty.waypoints == []
    one = plan_som(np.array([[10.0, 0.0, 5.0]]), home, VEH, LIM)
    assert one.status == PlannerStatus.EXACT and one.time_s > 0
    dup = plan_som(np.array([[3.0, 4.0, 6.0]] * 3 + [[0.0, 0.0, 5.0]]), home, VEH, LIM)
    assert sorted(dup.order) == [0, 1, 2, 3]
    assert np.all(_dist_to_path(dup.path_m, np.array([[3.0, 4.0, 6.0], home])) <= 0.5 + 1e-9)


def test_bad_input_is_an_input_error():
    with pytest.raises(InputError):
        plan_som(np.array([[0.0, np.nan, 1.0]]), np.zeros(3), VEH, LIM)
    with pytest.raises(InputError):
        plan_som(np.ones((2, 3)), np.zeros(3), FixedWing(turn_radius_m=20.0), LIM)


def test_altitude_never_leaves_the_band_of_its_waypoints():
    # vantage points on the ceiling and at the floor: no curve may overshoot either
    rng = np.random.default_rng(12)
    lim = Limits(min_alt_m=20.0, max_alt_m=120.0, delta_m=2.0, separation_m=5.0,
                 clearance_m=3.0)
    pts = np.column_stack([rng.uniform(0, 300, (14, 2)), rng.choice([20.0, 70.0, 120.0], 14)])
    veh = Multirotor()
    tour = plan_som(pts, np.array([150.0, 150.0, 20.0]), veh, lim)
    assert tour.path_m[:, 2].max() <= 120.0 + 1e-6
    assert tour.path_m[:, 2].min() >= 20.0 - 1e-6
    ctrl = tour.notes["ctrl_m"]
    for c in ctrl:      # each curve between its end altitudes (convex hull of controls)
        lo, hi = min(c[0, 2], c[3, 2]), max(c[0, 2], c[3, 2])
        assert lo - 1e-6 <= c[1, 2] <= hi + 1e-6 and lo - 1e-6 <= c[2, 2] <= hi + 1e-6
    assert all(20.0 - 1e-6 <= w.alt_m <= 120.0 + 1e-6 for w in tour.waypoints)


def test_footprint_preserving_neighbourhood():
    # with the camera's tan(α/2), every vantage waypoint's flat-ground footprint disk
    # contains the vantage point's own: (h + dz)·tan ≥ h·tan + d_h
    tan = math.tan(math.radians(60.0) / 2)
    lim = Limits(min_alt_m=20.0, max_alt_m=120.0, delta_m=2.0, separation_m=5.0,
                 clearance_m=3.0)
    rng = np.random.default_rng(21)
    pts = np.column_stack([rng.uniform(0, 200, (12, 2)), rng.uniform(30, 60, 12)])
    tour = plan_som(pts, np.array([100.0, 100.0, 30.0]), Multirotor(), lim, footprint_tan=tan)
    assert tour.status == PlannerStatus.EXACT
    for w in tour.waypoints:
        if w.vantage_index is None:
            continue
        p = pts[w.vantage_index]
        h = p[2]
        d_h = math.hypot(w.x_m - p[0], w.y_m - p[1])
        assert (w.alt_m) * tan >= h * tan + d_h - 1e-9
        assert math.dist((w.x_m, w.y_m, w.alt_m), p) <= lim.delta_m + 1e-9
