"""Sweep petals (mission/sorties.py sweep_routes, _polish_route): every point in exactly one
route, every route's estimate within the budget, and the corner-aware local search's cost
is the python estimate (_route_estimate_s, recomputed independently) and never worse."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plan_survey.mission.sorties import (_polish_route, _route_estimate_s, corner_penalty_s,
                                         leg_estimate_s, sweep_routes)
from plan_survey.models import Multirotor

VEHICLE = Multirotor()


def _instance(seed, n, homes=1):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-800, 800, (n, 2))
    p = np.column_stack([xy, rng.uniform(60, 100, n)])
    launches = [(0.0, 0.0)] + [tuple(rng.uniform(-600, 600, 2)) for _ in range(homes - 1)]
    # out and back: climb 36 s and the straight leg at cruise (a stand-in with the right shape)
    d = np.array([np.hypot(p[:, 0] - hx, p[:, 1] - hy) for hx, hy in launches])
    t_out = 36.0 + d / VEHICLE.v_hor_m_s
    t_back = 40.0 + d / VEHICLE.v_hor_m_s
    return p, t_out, t_back, launches


def _estimate_by_hand(r, p, t_out_h, t_back_h, per_leg_s):
    """The estimate written out again: out, each leg, the corners at inner points, back."""
    t = t_out_h[r[0]] + t_back_h[r[-1]]
    for a, b in zip(r, r[1:]):
        t += float(leg_estimate_s(p[a], p[b], VEHICLE)[0]) + per_leg_s
    for k in range(1, len(r) - 1):
        t += corner_penalty_s(p[r[k - 1]], p[r[k]], p[r[k + 1]], VEHICLE)
    return t


@pytest.mark.parametrize("seed,homes", [(0, 1), (1, 1), (2, 2), (3, 3)])
def test_sweep_partitions_the_points_within_the_budget(seed, homes):
    p, t_out, t_back, launches = _instance(seed, 90, homes)
    budget = float(np.max(t_out + t_back)) + 150.0
    routes = sweep_routes(p, t_out, t_back, launches, VEHICLE, 0.1, budget, starts=4)
    seen = sorted(v for _, r in routes for v in r)
    assert seen == list(range(len(p)))
    for h, r in routes:
        est = _estimate_by_hand(r, p, t_out[h], t_back[h], 0.1)
        assert est <= budget + 1e-6
        assert est == pytest.approx(_route_estimate_s(r, h, p, t_out, t_back, VEHICLE, 0.1))
    # each point flies from a launch point that serves it cheapest
    for h, r in routes:
        for v in r:
            assert t_out[h, v] + t_back[h, v] <= np.min(t_out[:, v] + t_back[:, v]) + 1e-9
    # more than one route, and not one per point: the budget binds and the wedges are full
    assert 1 < len(routes) < len(p) / 3


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 25))
def test_polish_never_worsens_and_reports_the_estimate(seed, n):
    p, t_out, t_back, _ = _instance(seed, n)
    r0 = list(np.random.default_rng(seed).permutation(n))
    before = _estimate_by_hand(r0, p, t_out[0], t_back[0], 0.2)
    r1, est = _polish_route(r0, p, t_out[0], t_back[0], VEHICLE, 0.2)
    assert sorted(r1) == sorted(r0)
    assert est == pytest.approx(_estimate_by_hand(r1, p, t_out[0], t_back[0], 0.2))
    assert est <= before + 1e-6


def test_polish_straightens_a_zigzag():
    """Points on a line visited out of order: the polished route flies them in order (no
    corners), which is the estimate's optimum."""
    xs = np.arange(1, 9) * 150.0
    p = np.column_stack([xs, np.zeros(8), np.full(8, 100.0)])
    t_out = 36.0 + xs / 10.0
    t_back = 40.0 + xs / 10.0
    r1, est = _polish_route([0, 2, 1, 4, 3, 6, 5, 7], p, t_out, t_back, VEHICLE, 0.0)
    # out to the nearest, along the line, back from the farthest — or the reverse
    assert r1 in (list(range(8)), list(range(7, -1, -1)))
    assert math.isclose(est, _estimate_by_hand(list(range(8)), p, t_out, t_back, 0.0),
                        abs_tol=1e-6)
