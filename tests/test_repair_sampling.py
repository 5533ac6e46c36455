"""The repair's sampling: the vectorised densifier against a plain loop, and detours spliced
into a loop to be shared at the spacing the loop's own timing resamples at, so that the time
the repair adds is the time the shared loop's timing adds.

Oracles: a per-step loop written here; the path certificate (its own code path); the
fleet's periodic loop timing (:func:`plan_survey.mission.fleet.shared_loop`), which shares
no code with the repair's accounting.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from shapely.geometry import box

from plan_survey.mission import fleet
from plan_survey.mission.items import build_missions
from plan_survey.mission.safety import repair as R
from plan_survey.mission.safety.certificate import certify_paths
from plan_survey.models import Limits, Multirotor

from occlusion_cases import terrain
from test_safe_path_time import straight_tour


def densified_by_loop(p: np.ndarray, step_m: float) -> np.ndarray:
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:]):
        n = max(1, int(math.ceil(math.sqrt(float(np.sum((b - a) ** 2))) / step_m)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)


@settings(max_examples=80, deadline=None)
@given(steps=st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-5, 5)),
                      min_size=1, max_size=30),
       repeat=st.integers(0, 29), step_m=st.floats(0.1, 3.0))
def test_densified_is_the_per_step_loop(steps, repeat, step_m):
    """Same points as cutting each step in turn (repeated points kept: a zero step is one
    piece), every step of the result ≤ step_m, and every input vertex kept, in order."""
    p = np.vstack([[0.0, 0.0, 0.0], np.cumsum(np.array(steps, float), axis=0)])
    p = np.insert(p, min(repeat, len(p) - 1), p[min(repeat, len(p) - 1)], axis=0)
    got = R._densified(p, step_m)
    want = densified_by_loop(p, step_m)
    assert got.shape == want.shape
    assert np.allclose(got, want, rtol=0, atol=1e-9)
    assert np.linalg.norm(np.diff(got, axis=0), axis=1).max() <= step_m + 1e-9
    at = 0
    for v in p:   # each vertex appears at or after the previous one
        hits = np.flatnonzero(np.all(np.abs(got[at:] - v) <= 1e-9, axis=1))
        assert len(hits)
        at += int(hits[0])


def test_resampled_leaves_a_fine_path_alone():
    p = np.column_stack([np.linspace(0, 10, 21), np.zeros(21), np.full(21, 5.0)])
    assert R._resampled(p) is p or np.array_equal(R._resampled(p), p)
    coarse = p[::4]
    fine = R._resampled(coarse, 0.5)
    assert np.linalg.norm(np.diff(fine, axis=0), axis=1).max() <= 0.5 + 1e-12
    assert np.allclose(fine, p)


def lap_s(tour, v, lim) -> float:
    """The loop's own time for a lap from hover (UAV 0 of two on the shared loop)."""
    return float(fleet.shared_loop(tour, 2, v, lim, transit="straight")
                 .tours[0].notes["lap_from_hover_s"])


@pytest.mark.parametrize("height_m", [12.0, 30.0])
def test_loop_detours_cost_the_loop_what_the_repair_said(height_m):
    """A loop across a building, repaired at the loop's sample spacing: certified, its
    detour steps all within that spacing, and the time the shared loop's timing adds over
    the unrepaired loop is the repair's added time (to 0.1 s; detours sampled at 1 m and
    split by the loop's resampling into kinks once cost the loop seconds more)."""
    t = terrain(box(0, 0, 200, 100), [(box(95, 40, 110, 60), None, height_m)],
                home=(10.0, 10.0))
    lim = Limits(max_alt_m=60)
    v = Multirotor()
    tour = straight_tour(t, lim, alt_m=10.0, step_m=10.0)
    ko = R.KeepOut.build(t, v, lim)
    step = fleet.loop_sample_step_m(tour)
    assert step < 1.0   # this loop is resampled finer than the repair's default 1 m
    fixed, rep = R.repair_tour(tour, t.home_xy_m, ko, v, detour_sample_m=step)
    assert not rep.unrepaired and rep.added_time_s > 0.5
    assert certify_paths(build_missions([fixed], t, v, lim), t, v, lim).certified
    seg = np.linalg.norm(np.diff(np.asarray(fixed.path_m), axis=0), axis=1)
    assert seg.max() <= max(step, float(np.linalg.norm(
        np.diff(np.asarray(tour.path_m), axis=0), axis=1).max())) + 1e-9
    added_by_loop = lap_s(fixed, v, lim) - lap_s(tour, v, lim)
    assert added_by_loop == pytest.approx(rep.added_time_s, abs=0.1)
