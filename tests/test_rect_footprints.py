"""Rectangle footprints on flat ground: the rectangular lattice and its exact certificate.

Independent oracles: rectangles built another way (shapely.affinity on a box: rotate about
the centre, clockwise for a compass yaw) and their union; and sample points tested against
every rectangle in its own frame with numpy (|across| ≤ w/2, |along| ≤ h/2).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common
from shapely import affinity
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from plan_survey.cli import main
from plan_survey.mission.coverage.rect import certify_rectangles
from plan_survey.mission.vantage.rect_lattice import rect_lattice_vantage_set
from plan_survey.models import Camera, Limits, catalogue_camera
from plan_survey.terrain.model import Terrain

from terrain_files import box_m, collection, feature, polygon, write

CAM = Camera(sensor_width_mm=13.2, sensor_height_mm=8.8, focal_length_mm=8.8,
             image_width_px=5472, image_height_px=3648)


def _terrain(poly) -> Terrain:
    from plan_survey.terrain.frame import LocalFrame
    frame = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
    c = poly.centroid
    return Terrain(source="test", areas=[poly], frame=frame, home_xy_m=(c.x, c.y))


def _oracle_rects(vs, camera):
    out = []
    for (x, y), h, yaw in zip(vs.xy_m, vs.alt_m, vs.yaw_deg):
        w, l = camera.footprint_size_m(h)
        # width across (east at yaw 0), height along (north at yaw 0); compass yaw turns it
        # clockwise, shapely's positive angle is counter-clockwise
        out.append(affinity.rotate(box(x - w / 2, y - l / 2, x + w / 2, y + l / 2), -yaw,
                                   origin=(x, y)))
    return out


def _inside_any(pts, vs, camera, shrink=0.0) -> np.ndarray:
    hit = np.zeros(len(pts), bool)
    for (x, y), h, yaw in zip(vs.xy_m, vs.alt_m, vs.yaw_deg):
        w, l = camera.footprint_size_m(h)
        psi = math.radians(yaw)
        d = pts - (x, y)
        across = d[:, 0] * math.cos(psi) - d[:, 1] * math.sin(psi)
        along = d[:, 0] * math.sin(psi) + d[:, 1] * math.cos(psi)
        hit |= (np.abs(across) <= w / 2 * (1 - shrink)) & (np.abs(along) <= l / 2 * (1 - shrink))
    return hit


def _sample(poly, n, rng):
    x0, y0, x1, y1 = poly.bounds
    p = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])
    return p[shapely.contains_xy(poly, p[:, 0], p[:, 1])]


@st.composite
def areas(draw):
    """Star-shaped polygons of 3-9 vertices, 60-400 m across, somewhere in UTM."""
    n = draw(st.integers(3, 9))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n,
                                  unique=True)))
    radii = draw(st.lists(st.floats(30.0, 200.0), min_size=n, max_size=n))
    cx, cy = 251000.0 + draw(st.floats(-500, 500)), 6267000.0 + draw(st.floats(-500, 500))
    poly = Polygon([(cx + r * math.cos(a), cy + r * math.sin(a))
                    for a, r in zip(angles, radii)]).buffer(0)
    if poly.geom_type != "Polygon" or poly.area < 500.0:
        poly = box(cx - 60, cy - 40, cx + 60, cy + 40)
    return poly


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(poly=areas(), alt=st.floats(30.0, 120.0),
       yaw=st.one_of(st.none(), st.floats(0.0, 359.0)))
def test_rect_lattice_is_certified_and_the_oracles_agree(poly, alt, yaw):
    terrain = _terrain(poly)
    vs = rect_lattice_vantage_set(terrain, CAM, Limits(altitude_m=alt), yaw_deg=yaw)
    cert = certify_rectangles(vs, terrain, CAM)
    assert cert.fraction_seen == 1.0 and cert.uncovered_area_m2 == 0.0
    if yaw is not None:
        assert np.allclose(vs.yaw_deg, yaw)
    # independent union of differently built rectangles covers the area (up to rounding)
    rest = poly.difference(unary_union(_oracle_rects(vs, CAM)))
    assert rest.area <= 1e-6 * poly.area
    # and every sampled point of the area lies in a rectangle, tested in its own frame
    pts = _sample(poly, 4000, np.random.default_rng(0))
    assert _inside_any(pts, vs, CAM).all()
    # vantage points are over the area (constraint 5.2)
    assert shapely.covers(poly.buffer(1e-6), shapely.points(vs.xy_m)).all()


@settings(max_examples=8, deadline=None)
@given(poly=areas(), alt=st.floats(30.0, 120.0), drop=st.integers(0, 10_000))
def test_certificate_sees_the_hole_of_a_missing_rectangle(poly, alt, drop):
    from dataclasses import replace
    terrain = _terrain(poly)
    vs = rect_lattice_vantage_set(terrain, CAM, Limits(altitude_m=alt))
    if len(vs) < 2:
        return
    k = drop % len(vs)
    keep = np.arange(len(vs)) != k
    less = replace(vs, xy_m=vs.xy_m[keep], alt_m=vs.alt_m[keep],
                   footprint_radius_m=vs.footprint_radius_m[keep], yaw_deg=vs.yaw_deg[keep])
    cert = certify_rectangles(less, terrain, CAM)
    assert cert.fraction_seen < 1.0        # the prune left no redundant rectangle
    # a point of what the certificate calls unseen is in no remaining rectangle (oracle)
    p = cert.uncovered.representative_point()
    assert not _inside_any(np.array([[p.x, p.y]]), less, CAM)[0]


def test_rectangles_beat_the_inscribed_cone_on_katoomba():
    from plan_survey.io.geojson_in import load_terrain
    from plan_survey.mission.vantage.lattice import lattice_vantage_set
    terrain = load_terrain("examples/katoomba-700x900.geojson")
    lim = Limits(altitude_m=60.0)
    rect = rect_lattice_vantage_set(terrain, CAM, lim)
    cone = lattice_vantage_set(terrain, CAM, lim)
    assert certify_rectangles(rect, terrain, CAM).fraction_seen == 1.0
    assert len(rect) < len(cone)


def _small(tmp_path):
    return str(write(tmp_path, collection(feature(polygon(box_m(0, 0, 160, 110))))))


@pytest.mark.parametrize("flags, flag_named", [
    (["--footprint", "rectangle"], "--footprint"),                       # cone camera
    (["--camera", "phantom-4-rtk", "--yaw", "30"], "--yaw"),
    (["--camera", "phantom-4-rtk", "--footprint", "rectangle", "--yaw", "inf"], "--yaw"),
])
def test_bad_footprint_flags_exit_2(tmp_path, capsys, flags, flag_named):
    out = tmp_path / "out"
    assert main([_small(tmp_path), "--out", str(out), "--quiet", *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag_named in err[0] and not out.exists()


def test_rectangle_plan_writes_yaw_and_flies_to_full_photo_coverage(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([_small(tmp_path), "--out", str(out), "--camera", "phantom-4-rtk",
                 "--gsd-cm", "1.5", "--footprint", "rectangle", "--yaw", "30",
                 "--planner", "etsp", "--simulate", "--speedup", "200"]) == 0
    text = capsys.readouterr().out
    assert "footprint model: rectangle, yaw 30.0°" in text
    report = json.loads((out / "report.json").read_text())
    assert report["certificate_method"] == "exact-rectangle-union"
    assert report["camera"]["footprint_model"] == "rectangle"
    doc = json.loads((out / "uav-1.plan").read_text())
    items = doc["mission"]["items"]
    shots = [k for k, it in enumerate(items)
             if it["command"] == common.MAV_CMD_IMAGE_START_CAPTURE]
    assert len(shots) == report["vantage_point_count"]
    for k in shots:      # the waypoint before each capture faces the footprint's yaw
        assert items[k - 1]["command"] == common.MAV_CMD_NAV_WAYPOINT
        assert items[k - 1]["params"][3] == pytest.approx(30.0)
    flown = report["flown"]
    assert flown["coverage_fraction"] == 1.0 and flown["coverage_method"] == \
        "exact-rectangle-union"
    assert flown["camera_image_captured_received"] == report["vantage_point_count"]


def test_rect_plan_is_delta_robust():
    """Every vantage point moved by δ sideways and δ down (worst directions sampled) still
    sees the certified area: the δ-robust altitude shift covers rectangles too."""
    from dataclasses import replace
    from plan_survey.pipeline import certified_rect_vantage_set
    from plan_survey.models import Multirotor
    terrain = _terrain(box(251000, 6267000, 251300, 6267200))
    lim = Limits(min_alt_m=20, max_alt_m=80)
    vs, cert = certified_rect_vantage_set(terrain, CAM, lim, vehicle=Multirotor())
    assert cert.certified
    rng = np.random.default_rng(1)
    for _ in range(5):
        ang = rng.uniform(0, 2 * math.pi, len(vs))
        moved = replace(vs, xy_m=vs.xy_m + lim.delta_m * np.column_stack([np.cos(ang),
                                                                          np.sin(ang)]),
                        alt_m=vs.alt_m - lim.delta_m)
        assert certify_rectangles(moved, terrain, CAM).fraction_seen == 1.0
    assert catalogue_camera("phantom-4-rtk").footprint_model == "inscribed cone"


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 30), st.integers(0, 6)), min_size=1, max_size=5),
       st.integers(1, 8))
def test_interval_cover_is_optimal_against_brute_force(raw, length):
    """The per-strip 1-D cover: as few segments as the exact optimum over integer starts
    (integer ends: an optimal cover with integer starts exists), found by an integer
    programme (scipy's MILP: one 0/1 variable per start, every integer and half-integer
    point of every interval covered at least once), and it covers every interval."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    from plan_survey.mission.vantage.rect_lattice import _interval_cover
    iv = np.array([(a, a + d) for a, d in raw], float)
    starts = _interval_cover(iv, float(length))
    xs = np.unique(np.concatenate([np.arange(a, b + 0.25, 0.5) for a, b in iv]))
    for x in xs:        # covered: every integer and half-integer point of every interval
        assert any(s - 1e-9 <= x <= s + length + 1e-9 for s in starts)
    lo, hi = int(iv[:, 0].min()), int(iv[:, 1].max())
    cand = np.arange(lo - length, hi + 1, dtype=float)
    a_cover = ((cand[None, :] <= xs[:, None]) & (xs[:, None] <= cand[None, :] + length))
    best = milp(np.ones(len(cand)), integrality=np.ones(len(cand)), bounds=Bounds(0, 1),
                constraints=LinearConstraint(a_cover.astype(float), lb=1.0))
    assert best.success
    assert len(starts) == round(best.fun)


@pytest.mark.parametrize("swap", [False, True])
def test_strip_cover_certifies_and_the_oracle_agrees(swap):
    """A strip cover (own offset per row) at an oblique yaw on a skewed area: the exact
    certificate and the in-frame sample oracle both find it covers the area."""
    from plan_survey.mission.vantage.rect_lattice import dp_strip_cover, strip_cover
    poly = Polygon([(0, 0), (300, 40), (260, 230), (40, 180)])
    terrain = _terrain(poly)
    alt = 40.0
    w, h = CAM.footprint_size_m(alt)
    for pts in (strip_cover(poly, CAM, alt, 23.0, 5.0, swap),
                dp_strip_cover(poly, CAM, alt, 23.0, swap)):
        from plan_survey.mission.types import VantageSet
        n = len(pts)
        vs = VantageSet(xy_m=pts, alt_m=np.full(n, alt), footprint_radius_m=np.ones(n),
                        method="test", yaw_deg=np.full(n, 23.0))
        assert certify_rectangles(vs, terrain, CAM).fraction_seen == 1.0
        psi = math.radians(23.0)
        right = np.array([math.cos(psi), -math.sin(psi)])
        fwd = np.array([math.sin(psi), math.cos(psi)])
        xs, ys = np.meshgrid(np.linspace(0, 300, 121), np.linspace(0, 230, 93))
        s = np.column_stack([xs.ravel(), ys.ravel()])
        s = s[shapely.contains_xy(poly, s[:, 0], s[:, 1])]
        d = s[:, None, :] - pts[None, :, :]
        inside = (np.abs(d @ right) <= w / 2) & (np.abs(d @ fwd) <= h / 2)
        assert inside.any(axis=1).all()
