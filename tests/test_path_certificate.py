"""The path-safety certificate against a brute-force dense sampler (the independent oracle).

The oracle walks each leg every few centimetres and, at every sample, asks shapely the plain
distance to each footprint and no-fly polygon, and the bilinear DEM around it on a grid of
corridor points. It never sees the certificate's buffers, clipping or cell maxima.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st
from shapely.geometry import Polygon, box

from plan_survey.mission.safety.certificate import (Hazards, Leg, certify_paths,
                                                  leg_violations, mission_legs)
from plan_survey.mission.types import Mission, MissionItem
from plan_survey.models import FixedWing, Limits, Multirotor
from plan_survey.terrain.dem import Dem
from plan_survey.mavlink import enums as mav

from occlusion_cases import terrain

W_M = 2.0      # corridor half width (δ)
C2_M = 3.0     # clearance


def brute_force_hazards(leg: Leg, t, step_m: float = 0.02, margin_m: float = 0.0) -> set[str]:
    """Hazards a dense walk along the leg meets, judged with ``margin_m`` of slack against
    the certificate (a positive margin makes the oracle stricter)."""
    a, b = leg.a_m, leg.b_m
    n = max(2, int(math.ceil(max(np.hypot(*(b[:2] - a[:2])), abs(b[2] - a[2])) / step_m)) + 1)
    s = np.linspace(0.0, 1.0, n)
    p = a[None, :] + (b - a)[None, :] * s[:, None]
    pts = shapely.points(p[:, :2])
    found = set()
    for k, zone in enumerate(t.no_fly):
        if np.any(shapely.distance(pts, zone) < W_M + margin_m):
            found.add(f"no-fly zone {k}")
    for k, ob in enumerate(t.obstacles):
        top = float(np.max(t.ground_amsl(*np.asarray(ob.footprint.exterior.coords).T))) \
            + ob.height_m
        d = shapely.distance(pts, ob.footprint)
        if np.any((d < C2_M + W_M + margin_m) & (p[:, 2] < top + C2_M + margin_m)):
            found.add(f"obstacle {k} (feature {ob.feature_index})")
    if leg.kind not in ("takeoff", "landing"):
        ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        offs = np.concatenate([[[0.0, 0.0]], W_M * np.column_stack([np.cos(ang), np.sin(ang)]),
                               0.5 * W_M * np.column_stack([np.cos(ang), np.sin(ang)])])
        for o in offs:
            g = t.ground_amsl(p[:, 0] + o[0], p[:, 1] + o[1])
            if np.any(p[:, 2] < g + C2_M + margin_m):
                found.add("terrain")
                break
    return found


def hazards_of(leg, hz):
    return {name for name, _ in leg_violations(leg, hz)}


# --------------------------------------------------------------------------- layouts

def star(cx, cy, r_out, r_in, k, phase):
    ang = np.linspace(0, 2 * np.pi, 2 * k, endpoint=False) + phase
    r = np.where(np.arange(2 * k) % 2 == 0, r_out, r_in)
    return Polygon(np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)]))


AREA = box(0, 0, 200, 200)

footprints = st.one_of(
    st.builds(lambda x, y, w, h: box(x, y, x + w, y + h),
              st.floats(40, 140), st.floats(40, 140), st.floats(2, 40), st.floats(2, 40)),
    st.builds(lambda x, y, ro, ri, k, ph: star(x, y, ro, ri, k, ph),
              st.floats(60, 140), st.floats(60, 140), st.floats(8, 30), st.floats(2, 7),
              st.integers(3, 7), st.floats(0, 3)),
    st.builds(lambda x, y, s: Polygon([(x, y), (x + 3 * s, y), (x + 3 * s, y + s),
                                       (x + s, y + s), (x + s, y + 3 * s), (x, y + 3 * s)]),
              st.floats(40, 120), st.floats(40, 120), st.floats(4, 15)),
)


@st.composite
def layouts(draw):
    fp = draw(footprints)
    h = draw(st.floats(3, 40))
    frustum = draw(st.booleans())
    top = fp.buffer(-draw(st.floats(0.2, 1.5)), join_style="mitre") if frustum else None
    if top is not None and (top.is_empty or top.geom_type != "Polygon"):
        top = None
    nofly = draw(st.one_of(st.none(), st.builds(
        lambda x, y, w: box(x, y, x + w, y + 20), st.floats(20, 160), st.floats(20, 160),
        st.floats(3, 30))))
    t = terrain(AREA, [(fp, top, h)], no_fly=() if nofly is None else (nofly,))
    # legs: random, grazing a vertex, or along a wall at the corridor's edge
    kind = draw(st.sampled_from(["random", "graze", "wall"]))
    coords = np.asarray(fp.exterior.coords)[:-1]
    if kind == "random":
        a = np.array([draw(st.floats(0, 200)), draw(st.floats(0, 200))])
        b = np.array([draw(st.floats(0, 200)), draw(st.floats(0, 200))])
    else:
        i = draw(st.integers(0, len(coords) - 1))
        p, q = coords[i], coords[(i + 1) % len(coords)]
        d = (q - p) / (np.linalg.norm(q - p) or 1.0)
        nrm = np.array([-d[1], d[0]])
        off = C2_M + W_M + draw(st.floats(-0.3, 0.3))
        if kind == "graze":
            a = p + nrm * off - d * 30
            b = p + nrm * off + d * 5
        else:
            a = p + nrm * off - d * 5
            b = q + nrm * off + d * 5
    za = draw(st.floats(1, 60))
    zb = draw(st.floats(1, 60))
    leg = Leg(np.array([*a, za]), np.array([*b, zb]), "leg", 0, 1)
    return t, leg


@settings(max_examples=300, deadline=None)
@given(layouts())
def test_no_unsafe_sample_is_certified(case):
    """Soundness: whatever the dense walk finds unsafe, the certificate finds too."""
    t, leg = case
    hz = Hazards.build(t, W_M, C2_M)
    assert brute_force_hazards(leg, t) <= hazards_of(leg, hz)


@settings(max_examples=300, deadline=None)
@given(layouts())
def test_certificate_is_exact_for_obstacles_and_no_fly(case):
    """Exactness (flat ground): what the certificate calls unsafe, a walk judged 5 cm
    stricter finds too: it is not conservative by more than the sampling can resolve."""
    t, leg = case
    hz = Hazards.build(t, W_M, C2_M)
    flagged = {h for h in hazards_of(leg, hz) if h != "terrain"}
    assert flagged <= brute_force_hazards(leg, t, margin_m=0.05)


def test_leg_over_roof_with_clearance_is_safe_and_below_is_not():
    t = terrain(AREA, [(box(90, 90, 110, 110), None, 30.0)])
    hz = Hazards.build(t, W_M, C2_M)
    over = Leg(np.array([50.0, 100, 33.5]), np.array([150.0, 100, 33.5]), "leg", 0, 1)
    assert hazards_of(over, hz) == set()
    low = Leg(np.array([50.0, 100, 32.5]), np.array([150.0, 100, 32.5]), "leg", 0, 1)
    assert hazards_of(low, hz) == {"obstacle 0 (feature 1)"}
    # a climbing leg: low over the first wall, high enough over the second
    climb = Leg(np.array([80.0, 100, 20.0]), np.array([120.0, 100, 40.0]), "leg", 0, 1)
    assert hazards_of(climb, hz) == {"obstacle 0 (feature 1)"}


def test_dem_ridge_between_waypoints_is_caught():
    """A ridge 3 posts wide between two waypoints high above the valley floor."""
    ridge = lambda x, y: 100.0 + 60.0 * np.exp(-((x - 100.0) / 12.0) ** 2)  # noqa: E731
    dem = Dem.from_function(ridge, (0, 0, 200, 200), 10.0)
    t = terrain(AREA, dem=dem)
    hz = Hazards.build(t, W_M, C2_M)
    # 40 m above the valley at both ends; the ridge top is 160 m
    leg = Leg(np.array([20.0, 100, 140.0]), np.array([180.0, 100, 140.0]), "leg", 0, 1)
    assert "terrain" in hazards_of(leg, hz)
    assert "terrain" in brute_force_hazards(leg, t)
    high = Leg(np.array([20.0, 100, 165.0]), np.array([180.0, 100, 165.0]), "leg", 0, 1)
    assert hazards_of(high, hz) == set() and brute_force_hazards(high, t) == set()


@settings(max_examples=60, deadline=None)
@given(st.floats(0, 200), st.floats(0, 200), st.floats(0, 200), st.floats(0, 200),
       st.floats(100, 200), st.floats(100, 200), st.floats(3, 30))
def test_dem_legs_sound_against_dense_bilinear(x0, y0, x1, y1, z0, z1, seed_scale):
    rng = np.random.default_rng(int(seed_scale * 1000))
    z = 100 + rng.uniform(0, 60, size=(21, 21))
    dem = Dem(z_m=z, x0_m=0.0, y0_m=0.0, res_m=10.0)
    t = terrain(AREA, dem=dem)
    hz = Hazards.build(t, W_M, C2_M)
    leg = Leg(np.array([x0, y0, z0]), np.array([x1, y1, z1]), "leg", 0, 1)
    assert brute_force_hazards(leg, t, step_m=0.1) <= hazards_of(leg, hz)


# --------------------------------------------------------------------------- missions

def _mission(terrain_, pts_xyz, *, rtl=True, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    lon, lat = terrain_.frame.to_wgs84(*np.asarray(pts_xyz)[:, :2].T)
    hlon, hlat = terrain_.frame.to_wgs84(*terrain_.home_xy_m)
    items = [MissionItem(seq=0, frame=frame, command=mav.MAV_CMD_NAV_TAKEOFF,
                         lat_deg=float(hlat), lon_deg=float(hlon), z_m=float(pts_xyz[0][2]))]
    for (x, y, z), la, lo in zip(pts_xyz, lat, lon):
        items.append(MissionItem(seq=len(items), frame=frame, command=mav.MAV_CMD_NAV_WAYPOINT,
                                 lat_deg=float(la), lon_deg=float(lo), z_m=float(z)))
    if rtl:
        items.append(MissionItem(seq=len(items), frame=mav.MAV_FRAME_MISSION,
                                 command=mav.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    return Mission(uav_id=1, items=items, home_lat_deg=float(hlat), home_lon_deg=float(hlon),
                   home_amsl_m=0.0, vehicle_kind="multirotor", cruise_speed_m_s=10,
                   hover_speed_m_s=10)


def test_mission_legs_take_off_waypoints_and_return():
    t = terrain(AREA, home=(10.0, 10.0))
    m = _mission(t, [(50, 50, 30), (150, 50, 30), (150, 150, 40)])
    legs = mission_legs(m, t, Multirotor())
    kinds = [leg.kind for leg in legs]
    assert kinds == ["takeoff", "leg", "leg", "leg", "return", "landing"]
    np.testing.assert_allclose(legs[0].a_m, [10, 10, 0], atol=1e-6)
    np.testing.assert_allclose(legs[0].b_m, [10, 10, 30], atol=1e-6)
    np.testing.assert_allclose(legs[4].a_m, [150, 150, 40], atol=1e-3)
    np.testing.assert_allclose(legs[4].b_m, [10, 10, 40], atol=1e-3)


def test_rtl_home_leg_through_a_building_is_not_certified():
    """The straight RTL path at the last altitude is a checked leg."""
    t = terrain(AREA, [(box(60, 60, 90, 90), None, 30.0)], home=(10.0, 10.0))
    m = _mission(t, [(20, 150, 25), (150, 150, 25)])   # both legs avoid the building
    lim = Limits()
    cert = certify_paths([m], t, Multirotor(), lim)
    assert not cert.certified
    assert cert.worst_leg["kind"] == "return"
    assert cert.worst_leg["obstacle"] == "obstacle 0 (feature 1)"
    safe = _mission(t, [(20, 150, 25), (150, 150, 25), (150, 20, 25)])
    assert certify_paths([safe], t, Multirotor(), lim).certified


def test_fixed_wing_takeoff_climbs_straight_ahead_into_a_building():
    t = terrain(AREA, [(box(30, 5, 45, 15), None, 20.0)], home=(10.0, 10.0))
    m = _mission(t, [(180, 10, 40), (180, 180, 40), (10, 180, 40), (10, 60, 40)])
    fw = FixedWing(speed_m_s=18.0, turn_radius_m=30.0, v_ver_m_s=3.0)
    legs = mission_legs(m, t, fw)
    assert legs[0].kind == "takeoff" and legs[0].b_m[0] > 200 * 0 + 100  # 40 m at 1:6
    cert = certify_paths([m], t, fw, Limits())
    # within c2 of the ground the climb is "takeoff", above it "climb-out" (judged on terrain)
    assert not cert.certified and cert.violations[0].kind in ("takeoff", "climb-out")
    # the multirotor climbs vertically over home and clears it
    mr = certify_paths([m], t, Multirotor(), Limits())
    assert all(v.kind != "takeoff" for v in mr.violations)


def test_turn_deviation_closed_forms():
    from plan_survey.mission.safety.certificate import turn_deviation_m
    rho = 50.0
    assert turn_deviation_m(math.radians(30), rho) == 0.0          # the arc waypoint rule
    # 90°: overshoot ρ(1 − cos 90°) = ρ, corner cut ρ(√2 − 1)
    assert turn_deviation_m(math.pi / 2, rho) == pytest.approx(rho * math.sqrt(2))
    assert turn_deviation_m(math.pi, rho) == pytest.approx(2 * rho)
    assert turn_deviation_m(math.radians(170), rho) == pytest.approx(2 * rho)   # capped


def test_fixed_wing_sharp_turn_near_a_zone_is_widened():
    """A 90° corner 20 m from a no-fly zone: safe for the polyline (and a multirotor), not for
    a plane of ρ = 30 m, which swings up to 42 m off it."""
    t = terrain(box(0, 0, 400, 400), no_fly=(box(170, 200, 200, 230),), home=(20.0, 20.0))
    pts = [(150, 20, 40), (150, 180, 40), (20, 180, 40)]
    m = _mission(t, pts)
    fw = FixedWing(speed_m_s=18.0, turn_radius_m=30.0, v_ver_m_s=6.0)
    mr = certify_paths([m], t, Multirotor(), Limits())
    assert all("no-fly" not in v.hazard for v in mr.violations)
    legs = mission_legs(m, t, fw)
    corner = [leg for leg in legs if leg.kind == "leg" and np.allclose(leg.b_m[:2], (150, 180),
                                                                        atol=0.01)]
    assert corner and corner[0].extra_w_m == pytest.approx(30 * math.sqrt(2), rel=1e-3)
    cert = certify_paths([m], t, fw, Limits())
    assert any(v.hazard == "no-fly zone 0" for v in cert.violations)


def test_fixed_wing_takeoff_is_not_cut_short_by_a_near_first_waypoint():
    """ArduPilot and PX4 climb straight ahead until the take-off altitude, however near the
    next item: the certificate's climb runs its full length h·v/v_ver (here 240 m) towards
    the take-off item's own position, split where it is c2 above the ground."""
    t = terrain(box(0, 0, 600, 400), [(box(200, 0, 230, 40), None, 30.0)], home=(20.0, 20.0))
    fw = FixedWing(speed_m_s=18.0, turn_radius_m=30.0, v_ver_m_s=3.0)
    near = [(40, 20, 40), (60, 60, 40), (20, 100, 40)]      # first waypoint 20 m away
    m = _mission(t, near)
    legs = mission_legs(m, t, fw, clearance_m=3.0)
    climb = [leg for leg in legs if leg.kind in ("takeoff", "climb-out")]
    assert [leg.kind for leg in climb] == ["takeoff", "climb-out"]
    np.testing.assert_allclose(climb[0].a_m, [20, 20, 0], atol=1e-6)
    np.testing.assert_allclose(climb[-1].b_m, [20 + 40 * 18 / 3, 20, 40], atol=1e-3)
    np.testing.assert_allclose(climb[0].b_m[2], 3.0, atol=1e-9)     # split at c2
    # it runs through the building 180 m out (z = 30 m there < 30 + c2)
    cert = certify_paths([m], t, fw, Limits())
    assert any(v.kind == "climb-out" and v.hazard.startswith("obstacle") for v in cert.violations)
