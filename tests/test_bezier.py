"""Cubic Bézier chains: G1 continuity, length, curvature against independent formulas."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from plan_survey.mission.tours.multirotor.bezier import (angles_from_headings, control_points, curvature,
                                        evaluate, headings_from_angles, lengths_m,
                                        sample_chain)


def _random_chain(seed, n):
    rng = np.random.default_rng(seed)
    w = rng.uniform(-20, 20, (n, 3))
    h = headings_from_angles(rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.2, 1.2, n))
    return control_points(w, h, rng.uniform(0.1, 6, n), rng.uniform(0.1, 6, n)), w


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 100_000), n=st.integers(2, 12))
def test_g1_at_every_joint(seed, n):
    ctrl, w = _random_chain(seed, n)
    _, d1, _ = evaluate(ctrl, np.array([0.0, 1.0]))
    for i in range(n):
        end_prev = d1[(i - 1) % n, 1]       # curve i-1 arriving at w_i
        start = d1[i, 0]                    # curve i leaving w_i
        cosang = end_prev @ start / (np.linalg.norm(end_prev) * np.linalg.norm(start))
        assert math.acos(min(1.0, cosang)) < 1e-6
        # C0: shared end points
        assert np.allclose(ctrl[(i - 1) % n, 3], ctrl[i, 0])
        assert np.allclose(ctrl[i, 0], w[i])


def test_g1_on_a_planned_tour():
    from plan_survey.mission.tours.multirotor.som import plan_som
    from plan_survey.models import Limits, Multirotor
    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(0, 20, (9, 2)), rng.uniform(4, 8, 9)])
    tour = plan_som(pts, np.array([0.0, 0.0, 5.0]),
                    Multirotor(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5, a_ver_m_s2=0.5),
                    Limits(min_alt_m=4, delta_m=0.5, separation_m=1.1, clearance_m=0.6))
    ctrl = tour.notes["ctrl_m"]
    _, d1, _ = evaluate(ctrl, np.array([0.0, 1.0]))
    n = len(ctrl)
    for i in range(n):
        a, b = d1[(i - 1) % n, 1], d1[i, 0]
        ang = math.acos(min(1.0, a @ b / (np.linalg.norm(a) * np.linalg.norm(b))))
        assert ang < 1e-6


def test_length_against_polyline():
    ctrl, _ = _random_chain(3, 6)
    L = lengths_m(ctrl)
    pos, _, _ = evaluate(ctrl, np.linspace(0, 1, 20001))
    poly = np.linalg.norm(np.diff(pos, axis=1), axis=2).sum(axis=1)
    assert np.allclose(L, poly, rtol=1e-6)


def test_straight_curve_has_zero_curvature_and_exact_length():
    w = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    h = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    ctrl = control_points(w, h, [2.0, 2.0], [2.0, 2.0])
    assert lengths_m(ctrl)[0] == pytest.approx(10.0, rel=1e-10)
    assert np.allclose(curvature(ctrl[:1], np.linspace(0, 1, 11)), 0.0, atol=1e-12)


def test_quarter_circle_curvature():
    # the classic cubic approximation of a quarter circle: k = 4/3·tan(π/8)
    r = 3.0
    k = 4.0 / 3.0 * math.tan(math.pi / 8)
    ctrl = np.array([[[r, 0, 0], [r, k * r, 0], [k * r, r, 0], [0, r, 0]]])
    kap = curvature(ctrl, np.linspace(0, 1, 101))[0]
    assert np.allclose(kap, 1 / r, rtol=0.025)
    # end-point curvature of a cubic: κ(0) = 2|P0P1 × P1P2| / (3|P0P1|³) = 2(1−k)/(3k²r)
    assert kap[0] == pytest.approx(2 * (1 - k) / (3 * k * k * r), rel=1e-9)
    assert lengths_m(ctrl)[0] == pytest.approx(math.pi * r / 2, rel=1e-3)


def test_sample_chain_geometry_matches_discrete_estimate():
    ctrl, _ = _random_chain(11, 4)
    ch = sample_chain(ctrl, 400)
    assert np.allclose(ch["pos"][0], ch["pos"][-1])
    assert len(ch["joint"]) == len(ctrl) + 1
    assert np.allclose(np.linalg.norm(ch["tang"], axis=1), 1.0)
    # κ from the curvature vectors = |B'×B''|/|B'|³ (a different formula)
    t = ch["t"][:-1]
    kap = np.array([curvature(ctrl[c:c + 1], [tt])[0, 0] for c, tt in zip(ch["curve"][:-1], t)])
    kv = np.linalg.norm(ch["curv"][:-1], axis=1)
    interior = np.ones(len(t), bool)
    interior[ch["joint"][:-1]] = False      # joints keep the larger of two curvatures
    assert np.allclose(kv[interior], kap[interior], rtol=1e-6, atol=1e-9)


def test_angles_roundtrip():
    rng = np.random.default_rng(0)
    th, ps = rng.uniform(-3, 3, 50), rng.uniform(-1.5, 1.5, 50)
    th2, ps2 = angles_from_headings(headings_from_angles(th, ps))
    assert np.allclose(th, th2) and np.allclose(ps, ps2)
