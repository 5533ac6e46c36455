"""Dubins shortest paths: closed forms, forward integration of every word, optimality
against constructed CSC paths, sampling end points and curvature."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from plan_survey.mission.tours.fixedwing import dubins as D


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _integrate(q0, turns, segs, rho, n=20000):
    """Independent oracle: Euler-free integration of (turn, length) segments by many tiny
    exact steps of the unicycle model (x' = cos h, y' = sin h, h' = turn/ρ)."""
    x, y, h = q0
    for turn, s in zip(turns, segs):
        ds = s / n
        for _ in range(n if s > 0 else 0):
            # midpoint rule on the heading: second order, independent of the closed forms
            hm = h + 0.5 * turn * ds / rho
            x += ds * math.cos(hm)
            y += ds * math.sin(hm)
            h += turn * ds / rho
    return x, y, h


@pytest.mark.parametrize("rho", [0.5, 1.0, 3.7])
def test_half_turn_is_pi_rho(rho):
    p = D.shortest_path((0, 0, 0), (0, 2 * rho, math.pi), rho)
    assert p.length_m == pytest.approx(math.pi * rho, abs=1e-9)


def test_close_opposite_pose_is_lrl():
    p = D.shortest_path((0, 0, math.pi / 2), (1, 0, -math.pi / 2), 1.0)
    assert p.word == "LRL"
    # no CSC word can be shorter (the solver's own choice, rechecked across all words)
    segs = D.all_words((0, 0, math.pi / 2), (1, 0, -math.pi / 2), 1.0)
    assert p.length_m == pytest.approx(np.nanmin(segs.sum(axis=1)))


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0, math.pi])
def test_straight_pose_pair_is_its_distance(heading):
    d = 7.3
    q1 = (1 + d * math.cos(heading), 2 + d * math.sin(heading), heading)
    assert D.path_length((1, 2, heading), q1, 2.0) == pytest.approx(d, abs=1e-9)


def test_every_word_reaches_goal_by_independent_integration():
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(40):
        q0 = (*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi))
        q1 = (*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi))
        rho = rng.uniform(0.5, 2.0)
        segs = D.all_words(q0, q1, rho)
        for w in range(6):
            if not np.isfinite(segs[w]).all():
                continue
            x, y, h = _integrate(q0, D.segment_turns(w), segs[w], rho, n=400)
            assert math.hypot(x - q1[0], y - q1[1]) < 1e-4
            assert abs(_wrap(h - q1[2])) < 1e-6
            checked += 1
    assert checked > 100


_seg = st.floats(0.0, 2 * math.pi - 1e-3)


@settings(max_examples=300, deadline=None)
@given(t=_seg, p=st.floats(0.0, 10.0), q=_seg, turns=st.sampled_from([(1, 1), (1, -1), (-1, 1), (-1, -1)]),
       rho=st.floats(0.2, 5.0), h0=st.floats(-math.pi, math.pi))
# a pure arc written as LSL with a 1e-12 m straight: 1.3e-7 m of rounding over 9 m
@example(t=0.0, p=1e-12, q=2.0, turns=(1, 1), rho=4.5, h0=0.0)
def test_solver_never_longer_than_a_constructed_csc_path(t, p, q, turns, rho, h0):
    segs = (t * rho, p, q * rho)
    q0 = (0.3, -1.2, h0)
    q1 = D._advance(*D._advance(*D._advance(*q0, turns[0], segs[0], rho), 0, segs[1], rho),
                    turns[1], segs[2], rho)
    assert D.path_length(q0, q1, rho) <= sum(segs) + 1e-7 * max(1.0, sum(segs))


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-20, 20), y=st.floats(-20, 20), h0=st.floats(-4, 4), h1=st.floats(-4, 4),
       rho=st.floats(0.3, 6.0), step=st.floats(0.01, 1.0))
def test_sampled_path_starts_and_ends_at_requested_poses(x, y, h0, h1, rho, step):
    q0, q1 = (1.0, 2.0, h0), (x, y, h1)
    p = D.shortest_path(q0, q1, rho)
    s = p.sample(step * rho)
    assert np.allclose(s[0], q0, atol=1e-12)
    assert math.hypot(s[-1, 0] - x, s[-1, 1] - y) < 1e-6
    assert abs(_wrap(s[-1, 2] - h1)) < 1e-6
    gaps = np.hypot(*np.diff(s[:, :2], axis=0).T)
    assert gaps.max() <= step * rho + 1e-9


@settings(max_examples=100, deadline=None)
@given(x=st.floats(-10, 10), y=st.floats(-10, 10), h0=st.floats(-4, 4), h1=st.floats(-4, 4),
       rho=st.floats(0.5, 4.0))
def test_sampled_curvature_never_exceeds_one_over_rho(x, y, h0, h1, rho):
    s = D.shortest_path((0.0, 0.0, h0), (x, y, h1), rho).sample(rho / 10)
    # discrete curvature from positions only (Menger curvature of consecutive triples)
    a, b, c = s[:-2, :2], s[1:-1, :2], s[2:, :2]
    ab, bc, ca = (np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                  np.linalg.norm(a - c, axis=1))
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    ok = (ab > 1e-9) & (bc > 1e-9)
    kappa = 2 * cross[ok] / (ab[ok] * bc[ok] * ca[ok])
    assert (kappa <= 1 / rho * (1 + 1e-6) + 1e-9).all()


def test_vectorised_matches_scalar():
    rng = np.random.default_rng(5)
    q0 = np.column_stack([rng.uniform(-5, 5, (50, 2)), rng.uniform(-4, 4, 50)])
    q1 = np.column_stack([rng.uniform(-5, 5, (50, 2)), rng.uniform(-4, 4, 50)])
    many = D.lengths(q0, q1, 1.3)
    one = [D.shortest_path(a, b, 1.3).length_m for a, b in zip(q0, q1)]
    assert np.allclose(many, one)
    mat = D.lengths(q0[:, None, :], q1[None, :, :], 1.3)
    assert mat.shape == (50, 50) and np.allclose(np.diag(mat), many)


def test_length_at_least_euclidean_distance():
    rng = np.random.default_rng(7)
    q0 = np.column_stack([rng.uniform(-5, 5, (500, 2)), rng.uniform(-4, 4, 500)])
    q1 = np.column_stack([rng.uniform(-5, 5, (500, 2)), rng.uniform(-4, 4, 500)])
    d = np.hypot(*(q1[:, :2] - q0[:, :2]).T)
    assert (D.lengths(q0, q1, 0.8) >= d - 1e-9).all()


def test_bad_radius_rejected():
    with pytest.raises(ValueError):
        D.shortest_path((0, 0, 0), (1, 1, 0), 0.0)


def test_compiled_kernel_matches_numpy_forms():
    rng = np.random.default_rng(11)
    q0 = np.column_stack([rng.uniform(-6, 6, (2000, 2)), rng.uniform(-7, 7, 2000)])
    q1 = np.column_stack([rng.uniform(-6, 6, (2000, 2)), rng.uniform(-7, 7, 2000)])
    q1[:50] = q0[:50]                          # coincident poses
    q1[50:100, :2] = q0[50:100, :2]            # same place, other heading
    for rho in (0.3, 1.0, 4.0):
        assert np.allclose(D.fast_lengths(q0, q1, rho), D.lengths(q0, q1, rho), atol=1e-9)
