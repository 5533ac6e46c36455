"""The repair's batched checks give the per-leg answers: ``legs_blocked`` against
``check_leg`` one leg at a time (the reference the planner used before), and the index
search against a brute-force nearest-sample scan.

Oracles: ``check_leg`` called per leg; a plain argmin over the rest of the path written here.
"""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from shapely.geometry import box

from plan_survey.mission.safety import repair as R
from plan_survey.mission.types import TourWaypoint
from plan_survey.models import Limits, Multirotor
from plan_survey.terrain.dem import Dem

from occlusion_cases import terrain

xy = st.floats(-10, 110, allow_nan=False)
z = st.floats(0, 50, allow_nan=False)
leg = st.tuples(xy, xy, z, xy, xy, z, st.booleans())


@settings(max_examples=40, deadline=None)
@given(boxes=st.lists(st.tuples(st.floats(5, 85), st.floats(5, 85), st.floats(2, 15),
                                st.floats(2, 15), st.floats(3, 40)), max_size=5),
       strip=st.booleans(), hilly=st.booleans(), legs=st.lists(leg, min_size=1, max_size=25))
def test_legs_blocked_is_check_leg_per_leg(boxes, strip, hilly, legs):
    """Buildings, an optional no-fly strip, flat ground or a DEM; legs of any length
    (zero, vertical, long), the odd one a copy of the previous one's end (a waypoint)."""
    obstacles = [(box(x, y, x + w, y + h), None, top) for x, y, w, h, top in boxes]
    dem = None
    if hilly:
        dem = Dem.from_function(lambda x, y: 5.0 * np.sin(x / 17.0) + 3.0 * np.cos(y / 11.0),
                                (-50, -50, 160, 160), 4.0)
    t = terrain(box(0, 0, 100, 100), obstacles, dem=dem, home=(1.0, 1.0),
                no_fly=(box(48, -20, 52, 80),) if strip else ())
    ko = R.KeepOut.build(t, Multirotor(), Limits(max_alt_m=60))
    A = np.array([[x0, y0, z0] for x0, y0, z0, *_ in legs], float)
    B = np.array([[x1, y1, z1] if not same else [x0, y0, z0]
                  for x0, y0, z0, x1, y1, z1, same in legs], float)
    for terrain_check in (True, False):
        got = R.legs_blocked(A, B, ko, terrain_check=terrain_check)
        want = [R.check_leg(a, b, ko, terrain_check=terrain_check).blocked
                for a, b in zip(A, B)]
        assert got.tolist() == want
    P, n = R._samples_many(A, B)
    assert np.array_equal(P, np.vstack([R._samples(a, b) for a, b in zip(A, B)]))
    assert n.tolist() == [len(R._samples(a, b)) for a, b in zip(A, B)]


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 600), picks=st.lists(st.integers(0, 599), min_size=1, max_size=20),
       jitter=st.booleans(), seed=st.integers(0, 9))
def test_path_indices_is_the_first_nearest_sample_onwards(n, picks, jitter, seed):
    """For each point in turn: the first sample nearest to it at or after the previous
    point's index (exact hits and off-path points alike), over paths that revisit places."""
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(0, 1, (n, 3)), axis=0)
    path[n // 2:] = path[: n - n // 2] if seed % 2 else path[n // 2:]   # a second pass
    pts = path[sorted(p % n for p in picks)]
    if jitter:
        pts = pts + rng.normal(0, 0.3, pts.shape)
    got = R._path_indices(path, pts)
    start, want = 0, []
    for p in pts:
        d = np.sum((path[start:] - p) ** 2, axis=1)
        start += int(np.flatnonzero(d == d.min())[0])
        want.append(start)
    assert got == want


def test_amsl_many_is_amsl_per_waypoint():
    dem = Dem.from_function(lambda x, y: 0.1 * x + 2.0 * np.sin(y / 9.0), (-10, -10, 110, 110),
                            5.0)
    for d in (None, dem):
        t = terrain(box(0, 0, 100, 100), [], dem=d, home=(1.0, 1.0), ground_amsl_m=12.0)
        ko = R.KeepOut.build(t, Multirotor(), Limits())
        rng = np.random.default_rng(1)
        wps = [TourWaypoint(x_m=float(x), y_m=float(y), alt_m=float(a))
               for x, y, a in rng.uniform([0, 0, 5], [100, 100, 80], (50, 3))]
        assert np.array_equal(R._amsl_many(ko, wps), np.array([R._amsl(ko, w) for w in wps]))
        assert R._amsl_many(ko, []).shape == (0, 3)


def back_by_walk(path, i, dist_m, lo=0, hi=None):
    """The arc-length walk sample by sample (what ``_back_by`` computed before)."""
    hi = len(path) - 1 if hi is None else hi
    step = -1 if dist_m > 0 else 1
    k, s = i, 0.0
    while lo < k < hi and s < abs(dist_m):
        s += float(np.linalg.norm(path[k + step] - path[k]))
        k += step
    return k


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 700), seed=st.integers(0, 10_000), scale=st.sampled_from([0.01, 0.5, 3.0]),
       dist=st.floats(-90, 90), exact=st.booleans(), bounded=st.booleans())
def test_back_by_is_the_walk(n, seed, scale, dist, exact, bounded):
    """Same sample as walking the arc step by step, either way, within [lo, hi], also when
    the distance is exactly an arc length reached at a sample."""
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.uniform(-1, 1, (n, 3)) * scale, axis=0)
    i = int(rng.integers(0, n))
    lo = int(rng.integers(0, i + 1)) if bounded else 0
    hi = int(rng.integers(i, n)) if bounded else None
    if exact and i > 1:
        dist = float(np.sum(np.linalg.norm(np.diff(path[max(0, i - 5):i + 1], axis=0), axis=1)))
    assert R._back_by(path, i, dist, lo, hi) == back_by_walk(path, i, dist, lo, hi)


def test_under_ceiling_is_the_sampled_rule():
    """A chain over a DEM is under the ceiling exactly when no sample of any of its legs is
    more than Z_max above the ground beneath (samples and ground computed per leg here)."""
    dem = Dem.from_function(lambda x, y: 0.2 * x, (-10, -10, 110, 110), 5.0)
    t = terrain(box(0, 0, 100, 100), [], dem=dem, home=(1.0, 1.0))
    lim = Limits(max_alt_m=40)
    ko = R.KeepOut.build(t, Multirotor(), lim)
    rng = np.random.default_rng(3)
    for _ in range(60):
        chain = list(rng.uniform([0, 0, 0], [100, 100, 70], (int(rng.integers(2, 6)), 3)))
        want = all(not np.any(s[:, 2] - dem.elevation(s[:, 0], s[:, 1]) > 40 + 1e-6)
                   for s in (R._samples(p, q) for p, q in zip(chain[:-1], chain[1:])))
        assert R._under_ceiling(chain, ko) == want
