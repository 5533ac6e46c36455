"""Flown-track coverage and separation, against closed forms."""
from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box

from plan_survey.mission.coverage.flat import certify_flat
from plan_survey.mission.coverage.flown import (flown_certificate, flown_vantage_set,
                                       min_pairwise_separation_m, resample_track)
from plan_survey.models import Camera
from plan_survey.terrain.frame import LocalFrame
from plan_survey.terrain.model import Terrain

FRAME = LocalFrame.for_lonlat_bounds(150.30, -33.72, 150.32, -33.70)


def _terrain(width=100.0):
    return Terrain(source="t", frame=FRAME, areas=[box(0, 0, width, 20)], home_xy_m=(0.0, 0.0))


def _straight_track(alt_m, y_m=10.0, width=100.0, speed=5.0):
    x = np.linspace(-30, width + 30, 200)
    t = (x - x[0]) / speed
    return np.column_stack([t, x, np.full_like(x, y_m), np.full_like(x, alt_m)])


def test_resample_spacing_and_endpoints():
    tr = _straight_track(50.0)
    r = resample_track(tr, 0.7)
    steps = np.linalg.norm(np.diff(r[:, 1:4], axis=0), axis=1)
    assert steps.max() <= 0.7 + 1e-9
    np.testing.assert_allclose(r[[0, -1]], tr[[0, -1]])


@pytest.mark.parametrize("fov_deg", [60.0, 90.0])
def test_a_sweep_covers_the_strip_iff_the_swath_is_wide_enough(fov_deg):
    cam = Camera(fov_deg=fov_deg)
    half_width_needed = np.hypot(10.0, 0.0)  # strip 20 m wide, track on its centre line
    alt_ok = 1.01 * half_width_needed / cam.half_angle_tan
    alt_short = 0.9 * half_width_needed / cam.half_angle_tan
    t = _terrain()
    ok = flown_certificate([_straight_track(alt_ok)], t, cam, certify_flat,
                           min_alt_m=1.0, spacing_m=0.5)
    short = flown_certificate([_straight_track(alt_short)], t, cam, certify_flat,
                              min_alt_m=1.0, spacing_m=0.5)
    assert ok.certified and ok.fraction_seen == 1.0
    assert not short.certified and short.uncovered_area_m2 > 0


def test_samples_below_min_alt_do_not_count():
    cam = Camera(fov_deg=90)
    v = flown_vantage_set([_straight_track(5.0), _straight_track(40.0)], cam, min_alt_m=10.0,
                          spacing_m=1.0)
    assert len(v) > 0 and np.all(v.alt_m >= 10.0)
    np.testing.assert_allclose(v.footprint_radius_m, v.alt_m * cam.half_angle_tan)


def test_separation_of_parallel_and_crossing_tracks():
    a = _straight_track(30.0, y_m=0.0)
    b = _straight_track(30.0, y_m=7.0)
    assert min_pairwise_separation_m([a, b], dt_s=0.05) == pytest.approx(7.0)
    # head-on on the same line at the same speed: they meet mid-way (distance ~0)
    c = a.copy()
    c[:, 1] = a[::-1, 1]
    assert min_pairwise_separation_m([a, c], dt_s=0.01) < 0.5
    # one UAV still on the ground (alt 0) is excluded by min_alt_m
    g = a.copy()
    g[:, 3] = 0.0
    assert min_pairwise_separation_m([a, g], min_alt_m=1.0) == float("inf")
