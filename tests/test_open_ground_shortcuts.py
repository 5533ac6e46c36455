"""The shortcuts that make a regional plan cheap (issue 16, item 1) give the answers of the
general code they skip. Oracles: Douglas–Peucker run afresh at each tolerance in plain
Python (recursive, written here); the planner's leg check and the certificate's terrain
clearance on the same flat ground given as an elevation function (which takes the general,
sampled path)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import box

from plan_survey.io.geojson_out import decimate_path, douglas_peucker
from plan_survey.mission.safety.certificate import Hazards, Leg, _terrain_clearance_m
from plan_survey.mission.safety.repair import KeepOut, check_leg
from plan_survey.models import Limits, Multirotor

from occlusion_cases import terrain


def _dp_oracle(p: np.ndarray, tol: float) -> list[int]:
    """Kept indices of textbook Douglas–Peucker (distance to the segment, first farthest)."""
    keep = {0, len(p) - 1}

    def rec(i, j):
        if j <= i + 1:
            return
        best, m = -1.0, i + 1
        for q in range(i + 1, j):
            ab, aq = p[j] - p[i], p[q] - p[i]
            den = float(ab @ ab)
            t = min(max(float(aq @ ab) / den, 0.0), 1.0) if den > 0 else 0.0
            d = float(np.sqrt(((aq - t * ab) ** 2).sum()))
            if d > best:
                best, m = d, q
        if best > tol:
            keep.add(m)
            rec(i, m)
            rec(m, j)
    rec(0, len(p) - 1)
    return sorted(keep)


coords = st.lists(st.tuples(*[st.integers(-40, 40)] * 3), min_size=3, max_size=60)


@settings(max_examples=60, deadline=None)
@given(coords, st.sampled_from([0.0, 0.3, 1.0, 4.0]))
def test_douglas_peucker_matches_the_recursive_oracle(pts, tol):
    p = np.asarray(pts, float) * 0.37     # integer grids: many equal distances (ties)
    assert douglas_peucker(p, tol).tolist() == _dp_oracle(p, tol)


@settings(max_examples=40, deadline=None)
@given(coords, st.integers(2, 20))
def test_decimation_is_the_first_doubled_tolerance_that_fits(pts, cap):
    p = np.asarray(pts, float) * 0.37
    line, tol = decimate_path(p, 0.1, cap)
    t = 0.1
    while len(_dp_oracle(p, t)) > cap:
        t *= 2.0
    assert tol == t
    assert np.array_equal(line, p[_dp_oracle(p, t)])


def _flat_and_general(ground_m: float):
    flat = terrain(box(0, 0, 200, 200), ground_amsl_m=ground_m)
    general = replace(flat, elevation=lambda x, y: np.full(np.shape(x), ground_m))
    return flat, general


ends = st.tuples(st.floats(0, 200), st.floats(0, 200), st.floats(-5, 60))


@settings(max_examples=80, deadline=None)
@given(ends, ends, st.sampled_from([0.0, 12.5]))
def test_flat_ground_leg_check_matches_the_sampled_check(a, b, ground_m):
    flat, general = _flat_and_general(ground_m)
    v, lim = Multirotor(), Limits()
    a = np.array(a) + [0, 0, ground_m]
    b = np.array(b) + [0, 0, ground_m]
    for terrain_check in (True, False):
        got = check_leg(a, b, KeepOut.build(flat, v, lim), terrain_check=terrain_check)
        want = check_leg(a, b, KeepOut.build(general, v, lim), terrain_check=terrain_check)
        assert got == want


@settings(max_examples=80, deadline=None)
@given(ends, ends, st.sampled_from([0.0, 12.5]))
def test_flat_ground_terrain_clearance_matches_the_pieces(a, b, ground_m):
    flat, general = _flat_and_general(ground_m)
    leg = Leg(np.array(a) + [0, 0, ground_m], np.array(b) + [0, 0, ground_m], "leg", 0, None)
    got = _terrain_clearance_m(leg, Hazards.build(flat, 2.0, 3.0))
    # the general path cuts nothing on a flat ground given as a function: its one piece's
    # box maximum is the ground itself
    want = _terrain_clearance_m(leg, Hazards.build(general, 2.0, 3.0))
    assert got == want
