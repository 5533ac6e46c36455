"""Several UAVs: shared loop (spacing, separation, revisit) and time-balanced partition."""
import numpy as np
import pytest

from plan_survey.mission import fleet
from plan_survey.mission.tours.multirotor.som import plan_som
from plan_survey.mission.types import PlannerStatus
from plan_survey.models import FixedWing, Limits, Multirotor

VEH = Multirotor(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5, a_ver_m_s2=0.5)
LIM = Limits(min_alt_m=4, delta_m=0.5, separation_m=1.1, clearance_m=0.6)


def _instance(seed, n, side=30.0):
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(0, side, (n, 2)), rng.uniform(4, 8, n)])
    return pts, np.array([0.0, 0.0, 5.0])


@pytest.fixture(scope="module")
def loop():
    pts, home = _instance(1, 16)
    return pts, home, plan_som(pts, home, VEH, LIM)


def _position(tour, t):
    lp, lt = tour.notes["loop_path_m"], tour.notes["loop_t_s"]
    T = lt[-1]
    tt = np.mod(t, T)
    return np.column_stack([np.interp(tt, lt, lp[:, a]) for a in range(3)])


@pytest.mark.parametrize("m", [2, 3, 5])
def test_shared_loop_spacing_and_separation(loop, m):
    pts, home, tour = loop
    fp = fleet.shared_loop(tour, m, VEH, LIM)
    assert fp.mode == "shared-loop" and len(fp.tours) == m
    T = fp.tours[0].notes["loop_period_s"]
    t = np.linspace(0, 2 * T, 6001)
    pos = np.stack([_position(tr, t) for tr in fp.tours])
    dmin = min(np.linalg.norm(pos[i] - pos[j], axis=1).min()
               for i in range(m) for j in range(i + 1, m))
    assert dmin >= LIM.separation_m
    assert all(tr.status == PlannerStatus.EXACT for tr in fp.tours)
    # independent spacing check: the times at which the UAVs pass closest to each
    # vantage point, one lap, are T/m apart (cyclically) within 5 %
    tl = np.linspace(0, T, 20001, endpoint=False)
    for p in pts:
        passes = []
        for tr in fp.tours:
            d = np.linalg.norm(_position(tr, tl) - p, axis=1)
            passes.append(tl[np.argmin(d)])
        passes = np.sort(passes)
        gaps = np.diff(np.concatenate([passes, [passes[0] + T]]))
        assert np.all(np.abs(gaps - T / m) <= 0.05 * T / m + 2 * T / len(tl))
    assert fp.revisit_period_s == pytest.approx(T / m, rel=0.05)
    # every UAV: from home and back, sees every vantage point, starts at its offset
    for k, tr in enumerate(fp.tours):
        assert np.allclose(tr.path_m[0], home) and np.allclose(tr.path_m[-1], home)
        assert sorted(w.vantage_index for w in tr.waypoints
                      if w.vantage_index is not None) == list(range(len(pts)))
        assert tr.notes["start_offset_s"] == pytest.approx(fp.start_offsets_s[k])
        assert tr.time_s >= T


def test_shared_loop_one_uav_is_the_tour(loop):
    _, _, tour = loop
    fp = fleet.shared_loop(tour, 1, VEH, LIM)
    assert fp.tours[0] is tour and fp.revisit_period_s == tour.time_s


def _makespan_bound(pts, home, one_time, m, vehicle, transits=1):
    return 1.1 * one_time / m + transits * fleet.longest_transit_s(pts, home, vehicle)


@pytest.mark.parametrize("seed,m,corner", [(0, 2, False), (1, 3, False), (2, 4, False),
                                           (3, 2, True), (2, 4, True)])
def test_partition_balanced_multirotor(seed, m, corner):
    # home at the area's centre (the CLI default: the area centroid). From a corner the
    # acceptance bound with one transit can be unattainable (a tour reaching the
    # farthest point takes two transits), so there the bound counts out and back.
    pts, home = _instance(seed, 24, side=40)
    if not corner:
        home = np.array([20.0, 20.0, 5.0])
    fp = fleet.partition(pts, home, m, plan_som, VEH, LIM, seed)
    assert fp.mode == "partition" and len(fp.tours) == m
    one = plan_som(pts, home, VEH, LIM, seed=seed)
    makespan = max(t.time_s for t in fp.tours)
    assert makespan <= _makespan_bound(pts, home, one.time_s, m, VEH, 2 if corner else 1)
    seen = sorted(i for t in fp.tours for i in t.order)
    assert seen == list(range(len(pts)))
    for t in fp.tours:
        for w in t.waypoints:
            if w.vantage_index is not None:   # indices refer to the full vantage set
                d = np.linalg.norm(np.array([w.x_m, w.y_m, w.alt_m]) - pts[w.vantage_index])
                assert d <= LIM.delta_m + 1e-9


def test_partition_works_with_a_fixed_wing_planner():
    from plan_survey.mission.tours.registry import plan_etsp_waypoints
    pts, _ = _instance(5, 30, side=600)
    home = np.array([300.0, 300.0, 60.0])
    pts[:, 2] = 60.0
    fw = FixedWing(speed_m_s=18.0, turn_radius_m=40.0)
    lim = Limits(delta_m=2.0)
    fp = fleet.partition(pts, home, 3, plan_etsp_waypoints, fw, lim, 0)
    one = plan_etsp_waypoints(pts, home, fw, lim)
    assert max(t.time_s for t in fp.tours) <= _makespan_bound(pts, home, one.time_s, 3, fw)
    assert sorted(i for t in fp.tours for i in t.order) == list(range(30))


def test_partition_more_uavs_than_points():
    pts, home = _instance(3, 2)
    fp = fleet.partition(pts, home, 4, plan_som, VEH, LIM, 0)
    assert len(fp.tours) == 4
    assert sorted(i for t in fp.tours for i in t.order) == [0, 1]


@pytest.mark.parametrize("transit", ["loop", "straight"])
def test_shared_loop_deployment(loop, transit):
    pts, home, tour = loop
    m = 3
    fp = fleet.shared_loop(tour, m, VEH, LIM, transit=transit)
    base = tour.path_m
    for k, tr in enumerate(fp.tours):
        q = tr.notes["loop_path_m"][0]
        if k == 0:
            assert np.allclose(q, home)
            continue
        h = tr.loop_slot.hold_at_waypoint_index
        w = tr.waypoints[h]
        assert np.allclose([w.x_m, w.y_m, w.alt_m], q)          # hold at the start point
        assert all(x.vantage_index is None for x in tr.waypoints[:h])
        if transit == "loop":   # the whole flown path lies on the planned loop
            d = np.min(np.linalg.norm(tr.path_m[:, None, :] - base[None, ::3, :], axis=2), axis=1)
            assert d.max() < 0.5
        assert tr.time_s == pytest.approx(tr.notes["transit_in_s"] + tr.notes["lap_from_hover_s"]
                                          + tr.notes["transit_out_s"])
    if transit == "loop":
        assert fp.tours[0].notes["transit_min_separation_m"] >= LIM.separation_m


def test_shared_loop_too_crowded_is_approximate():
    # 12 UAVs on a loop of a few metres cannot stay c1 = 1.1 m apart: say so
    pts = np.array([[2.0, 0.0, 5.0], [2.0, 2.0, 5.0], [0.0, 2.0, 5.0]])
    home = np.array([0.0, 0.0, 5.0])
    tour = plan_som(pts, home, VEH, LIM)
    fp = fleet.shared_loop(tour, 12, VEH, LIM)
    assert all(t.status == PlannerStatus.APPROXIMATE for t in fp.tours)
    assert fp.tours[0].notes["min_separation_m"] < LIM.separation_m


def test_partition_is_deterministic():
    pts, _ = _instance(9, 18, side=40)
    home = np.array([20.0, 20.0, 5.0])
    a = fleet.partition(pts, home, 3, plan_som, VEH, LIM, 4)
    b = fleet.partition(pts, home, 3, plan_som, VEH, LIM, 4)
    assert [t.order for t in a.tours] == [t.order for t in b.tours]
    assert [t.time_s for t in a.tours] == [t.time_s for t in b.tours]
