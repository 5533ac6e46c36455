"""The sortie lower bound (mission/sortie_bound.py) never exceeds the optimum: on tiny
instances every partition of the points into sorties is tried, each sortie's shortest closed
walk from its best launch point found over all orders, and the fewest sorties within the
walk budget (and the least total time of any feasible plan) compared with the bound."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from plan_survey.mission.sortie_bound import sortie_lower_bound
from plan_survey.mission.tours.multirotor.velocity import rest_to_rest_time_s
from plan_survey.models import Limits, Multirotor

LIMITS = Limits(min_alt_m=20.0, max_alt_m=40.0)


def _shortest_walk(points, home, subset):
    best = math.inf
    for perm in itertools.permutations(subset):
        path = [home] + [points[i] for i in perm] + [home]
        best = min(best, sum(math.dist(a, b) for a, b in zip(path, path[1:])))
    return best


def _optimum(points, homes, vehicle, usable_s):
    """(fewest sorties, least total o + L/v over every feasible plan), by brute force; a
    sortie is feasible when o + the rest-to-rest time of its walk at (v_hor, a_hor) fits
    (the walk starts and ends at rest)."""
    v = vehicle.v_hor_m_s
    o = (rest_to_rest_time_s(LIMITS.min_alt_m, vehicle.v_ver_m_s, vehicle.a_ver_m_s2)
         + rest_to_rest_time_s(10.0, vehicle.v_ver_m_s, vehicle.a_ver_m_s2))
    n = len(points)
    time_of = {}
    for mask in range(1, 1 << n):
        subset = [i for i in range(n) if mask >> i & 1]
        walk = min(_shortest_walk(points, h, subset) for h in homes)
        if o + rest_to_rest_time_s(walk, v, vehicle.a_hor_m_s2) <= usable_s:
            time_of[mask] = o + walk / v
    # fewest sorties / least total time covering every point once: DP over masks
    full = (1 << n) - 1
    fewest = [math.inf] * (1 << n)
    least = [math.inf] * (1 << n)
    fewest[0] = least[0] = 0.0
    for mask in range(1, full + 1):
        low = mask & -mask            # the sortie holding the lowest point of the mask
        sub = mask
        while sub:
            if sub & low and sub in time_of:
                rest = mask ^ sub
                fewest[mask] = min(fewest[mask], fewest[rest] + 1)
                least[mask] = min(least[mask], least[rest] + time_of[sub])
            sub = (sub - 1) & mask
    return fewest[full], least[full]


@pytest.mark.parametrize("seed", range(16))
def test_bound_is_at_most_the_brute_force_optimum(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 7))
    points = [tuple(p) for p in rng.uniform(0, 600, (n, 2))]
    homes = [tuple(rng.uniform(0, 600, 2)) for _ in range(1 + seed % 2)]
    vehicle = Multirotor()
    far = max(min(math.dist(p, h) for h in homes) for p in points)
    # a budget between the farthest out-and-back and a little more than one tour
    usable = 40.0 + (2 * far + rng.uniform(0.05, 1.5) * far) / vehicle.v_hor_m_s
    fewest, least = _optimum(points, homes, vehicle, usable)
    assert math.isfinite(fewest)
    b = sortie_lower_bound(np.array(points), np.array(homes), vehicle, LIMITS, usable_s=usable)
    assert b.reachable
    assert 1 <= b.sorties <= fewest
    assert b.total_time_s <= least + 1e-6


def test_bound_charges_the_transits_to_far_points():
    """A ring of points far from home: the area bound alone says few sorties; every sortie
    there pays ~2R of transit, and the bound sees it."""
    vehicle = Multirotor()
    ang = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    r = 2000.0
    pts = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    usable = 500.0          # walk cap ≈ 4.9 km: 2R = 4 km of it is transit
    b = sortie_lower_bound(pts, np.array([[0.0, 0.0]]), vehicle, LIMITS, usable_s=usable)
    ring_m = 2 * np.pi * r
    area_only = math.ceil((ring_m + 2 * r) / b.walk_cap_m)
    assert b.rho_m > 0
    assert b.sorties > area_only
    # and it is still achievable by arcs: each of length cap − 2R along the ring
    assert b.sorties <= math.ceil(ring_m / (b.walk_cap_m - 2 * r)) + 1


def test_a_point_out_of_reach_is_unreachable():
    b = sortie_lower_bound(np.array([[0.0, 5000.0]]), np.array([[0.0, 0.0]]), Multirotor(),
                           LIMITS, usable_s=300.0)
    assert not b.reachable


def test_planned_sorties_respect_the_bound_and_its_overhead(tmp_path):
    """On a planned schedule: every written sortie spends at least the bound's o climbing
    and landing (timed from its items), and there are at least as many sorties as the
    bound says."""
    from plan_survey import load_terrain, plan_survey
    from plan_survey.mission.flight_time import mission_flight_time
    from plan_survey.mission.sortie_bound import overhead_s
    from plan_survey.models import Camera
    from terrain_files import box_m, collection, feature, point, polygon, write

    path = write(tmp_path, collection(feature(polygon(box_m(0, 0, 300, 200)), role="area"),
                                      feature(point(-10, -10), role="home")))
    terrain = load_terrain(path)
    vehicle = Multirotor(v_hor_m_s=8.0, endurance_s=180.0, reserve_fraction=0.2)
    plan = plan_survey(terrain, camera=Camera(fov_deg=90.0), vehicle=vehicle, limits=LIMITS,
                       swap_s=60.0)
    low = float(plan.vantage.alt_m.min())
    o = overhead_s(vehicle, LIMITS, climb_m=low, descend_m=low)
    for m in plan.missions:
        ft = mission_flight_time(m, terrain, vehicle)
        assert ft.takeoff_s + ft.landing_s >= o - 1e-9
    b = sortie_lower_bound(plan.vantage.xy_m, terrain.launches_xy_m, vehicle, LIMITS,
                           climb_m=low, descend_m=low)
    assert 1 < b.sorties <= len(plan.fleet.sorties)
    assert b.total_time_s <= sum(s.duration_s for s in plan.fleet.sorties)


@pytest.mark.parametrize("seed", range(24))
def test_ring_bound_is_at_most_the_brute_force_optimum(seed):
    """The rings' bound alone (any grid of radii), on instances with points spread in
    radius around home and budgets tight enough that several sorties are needed: never
    more sorties than the optimum, never more walk than the least total walk."""
    from plan_survey.mission.sortie_bound import overhead_s, ring_bound, walk_cap_m

    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 7))
    ang = rng.uniform(0, 2 * np.pi, n)
    rad = rng.uniform(20, 700, n)
    points = [(float(r * np.cos(a)), float(r * np.sin(a))) for r, a in zip(rad, ang)]
    homes = [(0.0, 0.0)] if seed % 3 else [(0.0, 0.0), tuple(rng.uniform(-400, 400, 2))]
    vehicle = Multirotor()
    far = max(min(math.dist(p, h) for h in homes) for p in points)
    usable = 40.0 + (2 * far + rng.uniform(0.05, 1.0) * far) / vehicle.v_hor_m_s + 5.0
    fewest, least = _optimum(points, homes, vehicle, usable)
    assert math.isfinite(fewest)
    o = overhead_s(vehicle, LIMITS)
    cap = walk_cap_m(vehicle, usable - o)
    radii = np.sort(rng.uniform(0, min(far, cap / 2), int(rng.integers(1, 9))))
    k, length = ring_bound(np.array(points), np.array(homes), cap, radii)
    assert 1 <= k <= fewest
    # every feasible plan has at least fewest sorties, so its walk is at most
    # (time − fewest·o)·v; the least-time plan's walk bounds V(0) from above
    assert length <= (least - fewest * o) * vehicle.v_hor_m_s + 1e-6


def test_walk_cap_is_the_rest_to_rest_length():
    """walk_cap_m inverts rest_to_rest_time_s (closed form against bisection)."""
    from plan_survey.mission.sortie_bound import walk_cap_m

    vehicle = Multirotor()
    for t in (0.5, 3.0, 9.9, 10.0, 10.1, 60.0, 1000.0):
        lo, hi = 0.0, vehicle.v_hor_m_s * t
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if rest_to_rest_time_s(mid, vehicle.v_hor_m_s, vehicle.a_hor_m_s2) <= t:
                lo = mid
            else:
                hi = mid
        assert walk_cap_m(vehicle, t) == pytest.approx(lo, rel=1e-9, abs=1e-9)
