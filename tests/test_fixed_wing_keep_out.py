"""Fixed-wing tours chosen clear of no-fly zones (tours/fixedwing/keep_out.py and the DTSPN
search that uses it): the compiled clearance of a Dubins leg's written legs against shapely
on the waypoints ``dubins.path_waypoints`` writes, the table penalties against a brute
force without the ellipse shortcut, and the tours themselves against shapely and against the
independent path certificate."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from plan_survey.mission.tours.fixedwing import dubins
from plan_survey.mission.tours.fixedwing.keep_out import LegKeepOut
from plan_survey.models import FixedWing, Limits

# a concave zone with a hole: the even-odd rule and the edges of every ring
ZONE = Polygon([(0, 0), (40, 0), (40, 40), (20, 15), (0, 40)],
               holes=[[(10, 4), (30, 4), (30, 8), (10, 8)]])


def written_chain(q0, q1, rho, word=None, segs=None):
    """The straight legs the tour writes along the Dubins path q0 → q1 (``word`` with
    segment lengths ``segs``, default the shortest), as a polyline: its ends, the junctions
    and every ≤ 30° along the arcs (docs/fixed-wing.md's rule)."""
    if word is None:
        p = dubins.shortest_path(q0, q1, rho)
        word, segs = dubins.WORDS.index(p.word), p.segments_m
    x, y, h = (float(v) for v in q0)
    out = [(x, y)]
    for turn, seg in zip(dubins.segment_turns(word), segs):
        if seg <= 1e-9:
            continue
        sub = 1 if turn == 0 else max(1, math.ceil(seg / rho / math.radians(30.0) - 1e-9))
        for j in range(1, sub + 1):
            out.append(dubins._advance(x, y, h, turn, seg * j / sub, rho)[:2])
        x, y, h = dubins._advance(x, y, h, turn, seg, rho)
    out[-1] = tuple(np.asarray(q1, float)[:2])
    return np.array(out)


def written_clearance(q0, q1, rho, zone):
    """shapely's distance from ``zone`` to the written legs; when words tie for the shortest
    (within 1e-6 m: which one is written is a matter of rounding) the least of theirs."""
    segs = dubins.all_words(np.asarray(q0, float), np.asarray(q1, float), rho)
    tot = segs.sum(axis=1)
    d = math.inf
    for w in np.flatnonzero(tot <= tot.min() + 1e-6):
        chain = written_chain(q0, q1, rho, int(w), segs[w])
        geom = shapely.LineString(chain) if len(chain) > 1 else shapely.Point(chain[0])
        d = min(d, float(shapely.distance(geom, zone)))
    return d


pose = st.tuples(st.floats(-120, 160), st.floats(-120, 160), st.floats(0, 2 * math.pi))


@settings(max_examples=60, deadline=None)
@given(q0=pose, q1=pose, rho=st.floats(5.0, 60.0), clear=st.floats(0.5, 12.0))
def test_clearance_is_the_shapely_distance_of_the_written_legs(q0, q1, rho, clear):
    # the helper writes what the tours write (dubins.path_waypoints) for the shortest word
    sh, _ = dubins.path_waypoints(q0, q1, rho)
    ref = np.vstack([np.asarray(q0)[None, :2], sh.reshape(-1, 2), np.asarray(q1)[None, :2]])
    mine = written_chain(q0, q1, rho)
    if np.hypot(*(ref[-1] - ref[-2])) > 1e-6 * max(1.0, rho):   # path_waypoints drops a
        assert mine == pytest.approx(ref, abs=1e-6)             # point on the end itself
    ko = LegKeepOut.from_polygons([ZONE], clear)
    got = float(ko.clearance(np.array(q0), np.array(q1), rho)[0, 0])
    assert got == pytest.approx(min(written_clearance(q0, q1, rho, ZONE), clear), abs=1e-6)


def test_table_penalties_match_a_brute_force_without_the_ellipse_shortcut():
    """Every pair of a small state grid: penalised exactly when shapely finds the written
    legs within the clearance, by the stated amount."""
    from plan_survey.mission.tours.fixedwing import _dtsp_kernels as K
    from plan_survey.mission.tours.fixedwing.dtsp import DTSPNSolver

    rho, clear = 25.0, 6.0
    centres = np.array([[-30.0, 20.0], [70.0, 20.0], [20.0, -40.0], [20.0, 80.0]])
    solver = DTSPNSolver(centres, np.full(4, 3.0), rho)
    states, _ = solver.grid_states(6, 2)
    table = K.build_dense_table(states, solver.geo)
    lengths = table.copy()
    ko = LegKeepOut.from_polygons([ZONE], clear, penalty_m=1000.0)
    n = ko.penalise(table, states, np.zeros((len(states), 0), np.int64), rho)
    count = 0
    for i in range(len(states)):
        for j in range(len(states)):
            if i == j:
                continue
            for s in range(states.shape[1]):
                for r in range(states.shape[1]):
                    a, b = states[i, s], states[j, r]
                    d = written_clearance(a, b, rho, ZONE)
                    want = 0.0 if d >= clear else 1000.0 * (2.0 - d / clear)
                    count += d < clear
                    assert table[i, j, s, r] - lengths[i, j, s, r] == \
                        pytest.approx(want, abs=1e-6)
    assert n == count > 0


def test_best_tour_keeps_its_written_legs_clear_of_a_zone_its_plain_tour_crosses():
    """14 random points, a 16 m zone put on the plain tour's path (25 m from every vantage
    point): the tour planned with the keep-out writes no leg within its clearance (shapely on
    the written waypoints, home to home), still passes within δ of every point, and is
    within 1.10× of the plain tour's length."""
    from plan_survey.mission.tours.fixedwing.planners import plan_best
    from plan_survey.mission.types import PlannerStatus

    v, lim = FixedWing(), Limits()
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(0, 240, 14), rng.uniform(0, 180, 14), np.full(14, 60.0)])
    home = np.array([-100.0, 0.0, 60.0])
    plain = plan_best(pts, home, v, lim)
    P = plain.path_m[:, :2]
    far = np.min(np.hypot(*(P[:, None, :] - pts[None, :, :2]).transpose(2, 0, 1)), axis=1) > 25
    inside = (P[:, 0] > 30) & (P[:, 0] < 210) & (P[:, 1] > 30) & (P[:, 1] < 150)
    c = P[np.flatnonzero(far & inside)[0]]
    zone = box(c[0] - 8, c[1] - 8, c[0] + 8, c[1] + 8)
    clear = 5.0
    ko = LegKeepOut.from_polygons([zone], clear)

    def written(t):
        xy = np.vstack([home[:2], [[w.x_m, w.y_m] for w in t.waypoints], home[:2]])
        return shapely.LineString(xy)

    assert shapely.distance(written(plain), zone) == 0.0          # the plain tour crosses it
    aware = plan_best(pts, home, v, lim, keep_out=ko)
    assert shapely.distance(written(aware), zone) >= clear - 1e-9
    assert aware.notes["keep_out_legs"] == 0
    assert aware.status is PlannerStatus.EXACT
    assert aware.length_m <= 1.10 * plain.length_m


def test_fixed_wing_survey_with_a_no_fly_zone_certifies_without_a_detour():
    """A 200 m × 150 m block with a 20 m no-fly square (the plain fixed-wing plan's path
    enters its corridor): planned with the path repair on, the tour is chosen clear of it, the
    independent path certificate accepts the written mission, nothing had to be re-routed,
    and the mission time is within 1.10× of the plain plan's."""
    from plan_survey.pipeline import plan_survey
    from plan_survey.terrain.frame import LocalFrame
    from plan_survey.terrain.model import Terrain

    frame = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
    t = Terrain(source="block", frame=frame, areas=[box(0, 0, 200, 150)], home_xy_m=(5.0, 5.0),
                obstacles=(), no_fly=(box(90, 65, 110, 85),))
    kw = dict(vehicle=FixedWing(), limits=Limits(max_alt_m=50), require_safe_path=False)
    plain = plan_survey(t, repair_paths=False, **kw)
    safe = plan_survey(t, repair_paths=True, **kw)
    assert not plain.path_safety.certified                  # not vacuous: it needed avoiding
    assert safe.path_safety.certified
    assert all(not (tr.path_repair or {}).get("detours") for tr in safe.tours)
    time_of = lambda p: sum(tr.time_s for tr in p.tours)   # noqa: E731
    assert time_of(safe) <= 1.10 * time_of(plain)


def test_launch_heading_keeps_the_landing_turn_clear_of_a_no_fly_zone():
    """A small zone put on the turn that the preferred launch heading would fly at the top of
    its climb (onto the landing glide): the heading chosen instead keeps that turn's written
    legs w + margin clear of it (shapely), and its climb clear too."""
    from plan_survey.mission.safety.repair import KeepOut, safe_take_off_heading_rad
    from plan_survey.terrain.frame import LocalFrame
    from plan_survey.terrain.model import Terrain

    v, lim = FixedWing(), Limits()
    climb_agl = 40.0
    run = climb_agl * v.speed_m_s / v.v_ver_m_s
    top0 = (run, 0.0, 0.0)                                    # preferred heading 0: east
    sh, _ = dubins.path_waypoints(top0, (run, 0.0, math.pi), v.min_turn_radius_m)
    c = sh[len(sh) // 2]                                      # the far side of the turn
    zone = box(c[0] - 5, c[1] - 5, c[0] + 5, c[1] + 5)
    frame = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
    t = Terrain(source="launch", frame=frame, areas=[box(-50, -50, 50, 50)],
                home_xy_m=(0.0, 0.0), obstacles=(), no_fly=(zone,))
    ko = KeepOut.build(t, v, lim)
    ahead0 = shapely.LineString([(0.0, 0.0), (run + v.min_turn_radius_m, 0.0)])
    assert shapely.distance(ahead0, zone) > ko.w_m + ko.margin_m + 1.0   # only the turn meets it
    h = safe_take_off_heading_rad((0.0, 0.0), climb_agl, 0.0, ko, v)
    assert h != 0.0
    top = np.array([run * math.cos(h), run * math.sin(h)])
    sh, _ = dubins.path_waypoints((*top, h), (*top, h + math.pi), v.min_turn_radius_m)
    turn = shapely.LineString(np.vstack([top, sh, top]))
    assert shapely.distance(turn, zone) >= ko.w_m + ko.margin_m
    climb = shapely.LineString([(0.0, 0.0), top + v.min_turn_radius_m *
                                np.array([math.cos(h), math.sin(h)])])
    assert shapely.distance(climb, zone) >= ko.w_m + ko.margin_m
