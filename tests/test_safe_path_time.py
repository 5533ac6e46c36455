"""What a safe path costs in time: detours that join the tour further out, rounded corners as
the autopilot flies them, and short visibility paths — with the path certificate (and a dense
oracle) still the judge of every repaired leg.

Oracles: point-to-segment distances computed here with numpy (not the repair's code), the
path certificate (its own code path), and the repair with its wider windows switched off.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st
from shapely.geometry import box

from plan_survey.mission.items import build_missions
from plan_survey.mission.safety import repair as R
from plan_survey.mission.safety.certificate import certify_paths
from plan_survey.mission.tours.multirotor.velocity import speed_profile
from plan_survey.mission.types import Tour, TourWaypoint
from plan_survey.models import Limits, Multirotor

from occlusion_cases import terrain


def seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point p (n, 3) to the segment a-b."""
    d = b - a
    L2 = float(d @ d)
    t = np.clip(((p - a) @ d) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(p))
    return np.linalg.norm(p - (a[None] + t[:, None] * d[None]), axis=1)


coord = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(pts=st.lists(st.tuples(coord, coord, st.floats(0, 20)), min_size=3, max_size=6),
       r=st.floats(0.2, 5.0))
def test_rounded_corners_pass_within_half_the_acceptance_radius(pts, r):
    """Every sample of the rounded polyline is within r/2 of the polyline, and every corner
    is passed within r/2 (the corner rule of the flight-time model and the simulator)."""
    chain = [np.array(p, float) for p in pts]
    keep = [chain[0]]
    for p in chain[1:]:
        if np.linalg.norm(p - keep[-1]) > 0.5:
            keep.append(p)
    chain = keep
    if len(chain) < 3:
        return
    path = R.rounded_polyline(chain, r)
    d_poly = np.min([seg_dist(path, a, b) for a, b in zip(chain[:-1], chain[1:])], axis=0)
    assert d_poly.max() <= r / 2 + 1e-6
    for v in chain[1:-1]:
        # the dense path is sampled every ≤ 1 m: its closest sample lies within r/2 plus
        # half a sample step of the corner; the curve's own apex within r/2
        near = np.min(np.linalg.norm(path - v, axis=1))
        assert near <= r / 2 + 0.5 + 1e-6
    assert np.allclose(path[0], chain[0]) and np.allclose(path[-1], chain[-1])


@settings(max_examples=40, deadline=None)
@given(boxes=st.lists(st.tuples(st.floats(10, 90), st.floats(-40, 40), st.floats(3, 15),
                                st.floats(3, 15)), min_size=1, max_size=6),
       ya=st.floats(-30, 30), yb=st.floats(-30, 30))
def test_visibility_path_clears_every_polygon(boxes, ya, yb):
    """The incremental visibility path (round the polygons the line meets, then those its
    path meets) never enters any polygon, and it is found whenever the graph over all of
    them finds one; it is never shorter than that (shortest) path."""
    polys = [box(x - w, y - h, x + w, y + h) for x, y, w, h in boxes]
    a, b = np.array([0.0, ya]), np.array([100.0, yb])
    union = shapely.union_all(polys)
    if union.intersects(shapely.Point(a)) or union.intersects(shapely.Point(b)):
        return
    full = R._around_2d_all(a, b, polys)
    got = R._around_2d(a, b, polys)
    assert (full is None) == (got is None)
    if got is None:
        return
    line = shapely.LineString(got)
    assert not line.intersects(union.buffer(-1e-3))
    length = lambda p: float(np.sum(np.linalg.norm(np.diff(np.asarray(p), axis=0), axis=1)))  # noqa: E731
    assert length(got) >= length(full) - 1e-6


def straight_tour(t, lim: Limits, alt_m: float, step_m: float = 5.0):
    """A tour along y = 50 from x = 10 to x = 190 at ``alt_m`` AGL: vantage waypoints at both
    ends and every 60 m, shaping waypoints every ``step_m`` between (as a curve sampler
    leaves them), its path sampled every 0.5 m and timed by the velocity model."""
    xs = np.arange(10.0, 190.0 + 1e-9, step_m)
    wps, vi = [], 0
    for x in xs:
        is_v = abs((x - 10.0) % 60.0) < 1e-9
        wps.append(TourWaypoint(x_m=float(x), y_m=50.0, alt_m=alt_m,
                                vantage_index=vi if is_v else None))
        vi += is_v
    hx, hy = t.home_xy_m
    corners = [np.array([hx, hy, alt_m])] + [np.array([w.x_m, w.y_m, alt_m]) for w in wps] \
        + [np.array([hx, hy, alt_m])]
    path = [corners[0][None]]
    for p, q in zip(corners[:-1], corners[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(q - p) / 0.5)))
        path.append(p + (q - p) * (np.arange(1, n + 1) / n)[:, None])
    path = np.vstack(path)
    v = Multirotor()
    return Tour(path_m=path, waypoints=wps, order=list(range(vi)),
                length_m=float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))),
                time_s=speed_profile(path, v).time_s, planner="test")


def test_wider_detour_window_is_certified_keeps_vantage_points_and_is_quicker(monkeypatch):
    """A building across a tour of closely spaced shaping waypoints: the repair replaces
    several of them (a wider window), keeps every vantage waypoint in order, the written
    mission is certified, and it is no slower than the repair confined to the blocked leg."""
    t = terrain(box(0, 0, 200, 100), [(box(95, 40, 110, 60), None, 30.0)], home=(10.0, 10.0))
    lim = Limits(max_alt_m=60)
    v = Multirotor()
    tour = straight_tour(t, lim, alt_m=20.0)
    ko = R.KeepOut.build(t, v, lim)
    raw = certify_paths(build_missions([tour], t, v, lim), t, v, lim)
    assert not raw.certified
    fixed, rep = R.repair_tour(tour, t.home_xy_m, ko, v)
    assert not rep.unrepaired and rep.replaced_waypoints > 0
    cert = certify_paths(build_missions([fixed], t, v, lim), t, v, lim)
    assert cert.certified and cert.min_clearance_m >= lim.clearance_m - 1e-6
    before = [(w.vantage_index, w.x_m, w.y_m) for w in tour.waypoints if w.vantage_index is not None]
    after = [(w.vantage_index, w.x_m, w.y_m) for w in fixed.waypoints if w.vantage_index is not None]
    assert after == before
    monkeypatch.setattr(R, "DETOUR_WINDOW_WAYPOINTS", 0)
    narrow, rep0 = R.repair_tour(tour, t.home_xy_m, ko, v)
    assert rep0.replaced_waypoints == 0 and not rep0.unrepaired
    assert certify_paths(build_missions([narrow], t, v, lim), t, v, lim).certified
    assert fixed.time_s <= narrow.time_s + 1e-6


@pytest.mark.parametrize("height_m", [12.0, 30.0])
def test_detour_choice_is_the_quickest_spliced_candidate(height_m):
    """The chosen replacement of a blocked leg (the one leg of a tour through vantage
    waypoints only) is, timed on the whole spliced path, no slower than any other safe
    candidate the repair considered (the climbs, the detours at every berth)."""
    t = terrain(box(0, 0, 200, 100), [(box(95, 40, 110, 60), None, height_m)],
                home=(10.0, 10.0))
    lim = Limits(max_alt_m=60)
    v = Multirotor()
    tour = straight_tour(t, lim, alt_m=10.0, step_m=60.0)
    assert all(w.vantage_index is not None for w in tour.waypoints)
    ko = R.KeepOut.build(t, v, lim)
    fixed, rep = R.repair_tour(tour, t.home_xy_m, ko, v)
    assert not rep.unrepaired and rep.replaced_waypoints == 0
    assert certify_paths(build_missions([fixed], t, v, lim), t, v, lim).certified
    # every candidate spliced alone is no quicker than the repaired tour
    path0 = np.asarray(tour.path_m)
    tried = 0
    for k in range(len(tour.waypoints) - 1):
        a = R._amsl(ko, tour.waypoints[k])
        b = R._amsl(ko, tour.waypoints[k + 1])
        block = R.check_leg(a, b, ko)
        if not block.blocked:
            continue
        for kind, chain in R._detour_shapes(a, b, ko, block):
            if not (R._under_ceiling(chain, ko) and R._chain_safe(chain, ko)):
                continue
            tried += 1
            idx = R._path_indices(path0, np.array([[w.x_m, w.y_m, w.alt_m]
                                                   for w in tour.waypoints]))
            bounds = [0, *idx, len(path0) - 1]
            spliced = R._splice_windows(path0, bounds, {(k + 1, k + 2): chain[1:-1]}, ko)
            t_alone = tour.time_s + speed_profile(spliced, v).time_s \
                - speed_profile(path0, v).time_s
            assert fixed.time_s <= t_alone + 0.05, kind
    assert tried >= 2


def strip_terrain():
    """A 100 m x 120 m area split by a no-fly strip x ∈ [48, 52] with a gap north of y = 100
    (the strip runs far south, so the only way round is north)."""
    return terrain(box(0, 0, 100, 120), [], no_fly=(box(48, -500, 52, 100),), home=(2.0, 2.0))


def test_crossing_penalty_is_the_detour_round_the_strip():
    """Zero for a leg the strip does not cut; for one it cuts, at least the extra length of
    the shortest way round the strip itself (through its north corners, computed here) at
    v_hor, and symmetric."""
    t = strip_terrain()
    v, lim = Multirotor(), Limits(max_alt_m=60)
    home = np.array([2.0, 2.0, 20.0])
    pts = np.array([[30.0, 10.0, 20.0], [70.0, 10.0, 20.0], [30.0, 60.0, 20.0]])
    pen = R.crossing_penalty_s(pts, home, t, v, lim)
    assert pen.shape == (4, 4) and np.allclose(pen, pen.T)
    assert pen[1, 3] == 0.0 and pen[0, 1] == 0.0          # same side of the strip
    a, b = pts[0, :2], pts[1, :2]
    round_m = (np.linalg.norm(a - [48, 100]) + 4.0 + np.linalg.norm(b - [52, 100]))
    assert pen[1, 2] >= (round_m - np.linalg.norm(a - b)) / v.v_hor_m_s - 1e-9
    assert R.crossing_penalty_s(pts, home, terrain(box(0, 0, 100, 120), [], home=(2.0, 2.0)),
                                v, lim) is None


def test_som_order_with_crossing_penalty_crosses_less():
    """The SOM planner given the penalties chooses an order whose legs add no more detour
    time (by the same matrix) than the order it chooses without them, and says so."""
    from plan_survey.mission.tours.multirotor.som import plan_som

    t = strip_terrain()
    v, lim = Multirotor(), Limits(max_alt_m=60)
    home = np.array([2.0, 2.0, 20.0])
    xs, ys = [10.0, 30.0, 70.0, 90.0], [10.0, 40.0, 70.0]
    pts = np.array([[x, y, 20.0 + 2.0 * (k % 3)] for k, (x, y) in
                    enumerate((x, y) for x in xs for y in ys)])
    pen = R.crossing_penalty_s(pts, home, t, v, lim)
    plain = plan_som(pts, home, v, lim, seed=0)
    aware = plan_som(pts, home, v, lim, seed=0, leg_penalty_s=pen)

    def cost(tour):
        o = np.concatenate([[0], np.asarray(tour.order) + 1])
        return float(pen[o, np.roll(o, -1)].sum())

    assert cost(aware) <= cost(plain) + 1e-9
    assert aware.notes["leg_penalty_s"] == pytest.approx(cost(aware))
    assert sorted(aware.order) == list(range(len(pts)))
    with pytest.raises(ValueError):
        plan_som(pts, home, v, lim, leg_penalty_s=pen[:-1, :-1])
