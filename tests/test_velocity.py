"""Velocity profile: closed forms, and limits checked by finite differences in time."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from plan_survey.mission.tours.multirotor.bezier import control_points, headings_from_angles, sample_chain
from plan_survey.mission.tours.multirotor.velocity import (finite_difference_geometry, rest_to_rest_time_s,
                                          speed_profile, straight_leg_time_s)
from plan_survey.models import Multirotor


def _line(L, k=4001, direction=(1.0, 0.0, 0.0)):
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    s = np.linspace(0.0, L, k)
    return s[:, None] * u[None, :], np.tile(u, (k, 1)), np.zeros((k, 3))


def _closed_form(L, v, a):
    # independent of the module: bang-bang if v is never reached, else bang-coast-bang
    return 2 * math.sqrt(L / a) if L <= v * v / a else L / v + v / a


@settings(max_examples=40, deadline=None)
@given(L=st.floats(0.05, 80.0), v=st.floats(0.3, 15.0), a=st.floats(0.2, 5.0))
def test_straight_rest_to_rest_matches_closed_form(L, v, a):
    veh = Multirotor(v_hor_m_s=v, a_hor_m_s2=a, v_ver_m_s=1.0, a_ver_m_s2=1.0)
    p, t, c = _line(L)
    prof = speed_profile(p, veh, tangents=t, curvature=c)
    assert prof.time_s == pytest.approx(_closed_form(L, v, a), rel=2e-3)
    assert prof.speed_m_s[0] == 0.0 and prof.speed_m_s[-1] == 0.0
    assert rest_to_rest_time_s(L, v, a) == pytest.approx(_closed_form(L, v, a), rel=1e-12)


@pytest.mark.parametrize("L", [0.5, 3.0, 40.0])
def test_vertical_line_uses_vertical_limits(L):
    veh = Multirotor(v_hor_m_s=5.0, a_hor_m_s2=3.0, v_ver_m_s=0.5, a_ver_m_s2=0.4)
    p, t, c = _line(L, direction=(0, 0, 1))
    prof = speed_profile(p, veh, tangents=t, curvature=c)
    assert prof.time_s == pytest.approx(_closed_form(L, 0.5, 0.4), rel=2e-3)
    # and by finite differences of the geometry (no analytic input)
    prof2 = speed_profile(p, veh)
    assert prof2.time_s == pytest.approx(_closed_form(L, 0.5, 0.4), rel=2e-3)
    assert straight_leg_time_s(p[0], p[-1], veh) == pytest.approx(_closed_form(L, 0.5, 0.4))


def test_sloped_line_is_limited_by_the_binding_axis():
    veh = Multirotor(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5, a_ver_m_s2=0.5)
    d = np.array([3.0, 4.0, 5.0])      # |h| = 5, z = 5: the vertical limits bind
    L = float(np.linalg.norm(d))
    p, t, c = _line(L, direction=d)
    prof = speed_profile(p, veh, tangents=t, curvature=c)
    uz = 5.0 / L
    assert prof.time_s == pytest.approx(_closed_form(L, 0.5 / uz, 0.5 / uz), rel=2e-3)


@settings(max_examples=25, deadline=None)
@given(r=st.floats(0.3, 60.0), v=st.floats(0.5, 15.0), a=st.floats(0.3, 5.0))
def test_circle_speed_is_min_of_vmax_and_sqrt_ar(r, v, a):
    veh = Multirotor(v_hor_m_s=v, a_hor_m_s2=a, v_ver_m_s=1.0, a_ver_m_s2=1.0)
    th = np.linspace(0.0, 2 * math.pi, 721)
    p = np.column_stack([r * np.cos(th), r * np.sin(th), np.full_like(th, 7.0)])
    tang = np.column_stack([-np.sin(th), np.cos(th), np.zeros_like(th)])
    curv = -p.copy() / r**2
    curv[:, 2] = 0.0
    prof = speed_profile(p, veh, tangents=tang, curvature=curv, periodic=True)
    expect = min(v, math.sqrt(a * r))
    assert np.allclose(prof.speed_m_s, expect, rtol=1e-6)
    assert prof.time_s == pytest.approx(2 * math.pi * r / expect, rel=1e-4)
    # finite-difference curvature gives the same steady state
    prof_fd = speed_profile(p, veh, periodic=True)
    assert np.allclose(prof_fd.speed_m_s, expect, rtol=2e-3)


def test_tilted_helix_vertical_radial_limit():
    # a vertical circle (in x-z): the vertical part of the radial acceleration binds
    r = 2.0
    veh = Multirotor(v_hor_m_s=10.0, a_hor_m_s2=10.0, v_ver_m_s=10.0, a_ver_m_s2=0.5)
    th = np.linspace(0, 2 * math.pi, 2001)
    p = np.column_stack([r * np.cos(th), np.zeros_like(th), 10 + r * np.sin(th)])
    prof = speed_profile(p, veh, periodic=True)
    # at the top/bottom the radial acceleration is vertical: v ≤ √(a_ver·r)
    top = np.argmax(p[:, 2])
    assert prof.speed_m_s[top] <= math.sqrt(0.5 * r) * (1 + 2e-3)


def _fd_check(pos, prof, veh, tol=0.03, min_chord_m=1e-3):
    """Speed and acceleration by finite differences in time on the sampled trajectory.

    Accelerations are judged where both chords of the difference are at least
    ``min_chord_m`` long: at a near-cusp of a random Bézier chain (curvature ~10⁴ /m) the
    samples crowd to a few µm apart and a second difference of them is rounding noise
    (seeds 2208 and 9942 of the test below: 2.0 m/s² "measured" there, within the limit on
    chords ≥ 1 mm either side)."""
    t = prof.t_s
    dt = np.diff(t)
    ok = dt > 1e-9
    vel = np.diff(pos, axis=0)[ok] / dt[ok, None]
    vh = np.linalg.norm(vel[:, :2], axis=1)
    vz = np.abs(vel[:, 2])
    assert vh.max() <= veh.v_hor_m_s * (1 + 1e-3)   # chord vs tangent: sampling error
    assert vz.max() <= veh.v_ver_m_s * (1 + 1e-3)
    # acceleration between consecutive interval mid-times
    tm = 0.5 * (t[1:] + t[:-1])[ok]
    acc = np.diff(vel, axis=0) / np.diff(tm)[:, None]
    chord = np.linalg.norm(np.diff(pos, axis=0), axis=1)[ok]
    judged = (chord[1:] >= min_chord_m) & (chord[:-1] >= min_chord_m)
    assert judged.mean() > 0.9      # the exclusion is for a few crowded samples only
    ah = np.linalg.norm(acc[:, :2], axis=1)[judged]
    az = np.abs(acc[:, 2])[judged]
    assert ah.max() <= veh.a_hor_m_s2 * (1 + tol)
    assert az.max() <= veh.a_ver_m_s2 * (1 + tol)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_random_bezier_chain_respects_limits_numerically(seed):
    rng = np.random.default_rng(seed)
    n = 5
    w = np.column_stack([rng.uniform(0, 20, (n, 2)), rng.uniform(2, 8, n)])
    h = headings_from_angles(rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.4, 0.4, n))
    la, lb = rng.uniform(0.5, 4.0, n), rng.uniform(0.5, 4.0, n)
    ch = sample_chain(control_points(w, h, la, lb), 600)
    veh = Multirotor(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5, a_ver_m_s2=0.5)
    prof = speed_profile(ch["pos"], veh, tangents=ch["tang"], curvature=ch["curv"])
    _fd_check(ch["pos"], prof, veh)


def test_finite_difference_geometry_of_a_circle():
    r = 5.0
    th = np.linspace(0, 2 * math.pi, 400, endpoint=False)
    p = np.column_stack([r * np.cos(th), r * np.sin(th), np.zeros_like(th)])
    tang, curv = finite_difference_geometry(p, closed=True)
    assert np.allclose(np.linalg.norm(curv, axis=1), 1 / r, rtol=1e-3)
    assert np.allclose(np.abs(np.sum(tang * p, axis=1)), 0.0, atol=1e-9)
