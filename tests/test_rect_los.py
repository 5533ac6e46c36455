"""Rectangle footprints with line of sight (issue 14 item 2): the rectangular camera's pyramid
in the occlusion-aware certificate, its generator and the CLI.

Oracle: on hypothesis-generated small scenes (flat ground with box buildings, or a small
DEM), each cell is judged by brute force, sharing no code with the certificate:

* **pyramid membership by angles**: the direction to the cell in the camera's axes (built
  from the yaw as unit vectors), its angles off nadir across and along against half the
  camera's published-formula fields of view (``hfov_deg``/``vfov_deg``);
* **line of sight by ray marching**: points every ε along the segment tested against the
  boxes (or the DEM surface), once with every box grown by ε (the ground raised) and once
  shrunk (lowered). Grown-clear proves the true segment clear, shrunk-blocked proves it
  blocked; cells in between (and cells within 1e-7 rad of a pyramid face) are ambiguous and
  not compared.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import box

from occlusion_cases import EXAMPLES, terrain
from plan_survey.mission.coverage.los import camera_pyramid, certify_los
from plan_survey.mission.types import VantageSet
from plan_survey.models import Camera, Limits, Multirotor, catalogue_camera
from plan_survey.terrain.dem import Dem
from plan_survey.terrain.visibility import (build_occluders, cell_grid, cells_seen_from,
                                            in_pyramid, robust_in_pyramid, vantage_amsl_m)

AREA = box(0.0, 0.0, 40.0, 30.0)
RES = 1.0
ANGLE_TOL = 1e-7
CAMERAS = ["phantom-4-rtk", "zenmuse-p1-35mm", "sony-rx1r-ii"]


def _camera_axes(yaw_deg):
    psi = math.radians(yaw_deg)
    fwd = np.array([math.sin(psi), math.cos(psi), 0.0])     # the top of the image
    right = np.array([math.cos(psi), -math.sin(psi), 0.0])
    return right, fwd, np.array([0.0, 0.0, -1.0])


def _pyramid_oracle(p, g, camera: Camera, yaw_deg):
    """(inside, ambiguous) per cell by the angles off nadir across and along."""
    right, fwd, down = _camera_axes(yaw_deg)
    d = g - p[None, :]
    depth = d @ down
    a_u = np.arctan2(np.abs(d @ right), depth)
    a_v = np.arctan2(np.abs(d @ fwd), depth)
    lim_u, lim_v = math.radians(camera.hfov_deg) / 2, math.radians(camera.vfov_deg) / 2
    inside = (depth > 0) & (a_u <= lim_u) & (a_v <= lim_v)
    amb = (np.abs(a_u - lim_u) < ANGLE_TOL) | (np.abs(a_v - lim_v) < ANGLE_TOL)
    return inside, amb


def _segments_meet_box(p, g, x0, y0, x1, y1, top):
    """Closed form (slab clipping): does the segment p→g[i], p + t(g − p) with t ∈ [0, 1],
    meet the closed box [x0, x1] × [y0, y1] × (−∞, top]? Per axis the t where the segment is
    inside the slab is an interval; the segment meets the box iff the intervals overlap."""
    lo = np.zeros(len(g))
    hi = np.ones(len(g))
    for axis, a0, a1 in ((0, x0, x1), (1, y0, y1), (2, -math.inf, top)):
        d = g[:, axis] - p[axis]
        flat = d == 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (a0 - p[axis]) / d
            tb = (a1 - p[axis]) / d
        t0 = np.where(flat, np.where((a0 <= p[axis]) & (p[axis] <= a1), -np.inf, np.inf),
                      np.minimum(ta, tb))
        t1 = np.where(flat, np.where((a0 <= p[axis]) & (p[axis] <= a1), np.inf, -np.inf),
                      np.maximum(ta, tb))
        lo = np.maximum(lo, t0)
        hi = np.minimum(hi, t1)
    return lo <= hi


def _boxes_oracle(p, g, boxes, eps):
    """(blocked, ambiguous) per segment p→g[i] against the boxes (x0, y0, x1, y1, top):
    blocked when the segment meets a box shrunk by ε, ambiguous when it meets the box grown
    by ε but no shrunk one (exact slab clipping per box, not the planner's polygon tests)."""
    blocked = np.zeros(len(g), bool)
    grown = np.zeros(len(g), bool)
    if not boxes or not len(g):
        return blocked, grown
    for x0, y0, x1, y1, top in boxes:
        blocked |= _segments_meet_box(p, g, x0 + eps, y0 + eps, x1 - eps, y1 - eps, top - eps)
        grown |= _segments_meet_box(p, g, x0 - eps, y0 - eps, x1 + eps, y1 + eps, top + eps)
    return blocked, grown & ~blocked


def _scene_boxes(data):
    boxes = []
    for _ in range(data.draw(st.integers(0, 2))):
        x0 = data.draw(st.floats(3.0, 30.0))
        y0 = data.draw(st.floats(3.0, 22.0))
        w = data.draw(st.floats(1.5, 8.0))
        h = data.draw(st.floats(1.5, 6.0))
        top = data.draw(st.floats(2.0, 15.0))
        fp = box(x0, y0, min(x0 + w, 38.0), min(y0 + h, 28.0))
        if any(fp.intersects(box(*b[:4])) for b in boxes):
            continue
        boxes.append((*fp.bounds, top))
    return boxes


def _points(data, boxes, k):
    pts, yaws = [], []
    for _ in range(k):
        x = data.draw(st.floats(0.0, 40.0))
        y = data.draw(st.floats(0.0, 30.0))
        floor = max([b[4] for b in boxes if b[0] <= x <= b[2] and b[1] <= y <= b[3]],
                    default=0.0)
        pts.append((x, y, floor + data.draw(st.floats(4.0, 30.0))))
        yaws.append(data.draw(st.floats(0.0, 360.0)))
    return np.array(pts), np.array(yaws)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_pyramid_certificate_agrees_with_brute_force_over_boxes(data):
    camera = catalogue_camera(data.draw(st.sampled_from(CAMERAS)))
    boxes = _scene_boxes(data)
    t = terrain(AREA, [(box(*b[:4]), None, b[4]) for b in boxes])
    occ = build_occluders(t)
    grid = cell_grid(t, RES, occ=occ)
    pts, yaws = _points(data, boxes, data.draw(st.integers(1, 3)))
    g = np.column_stack([grid.x_m, grid.y_m, grid.z_m])
    seen_any = np.zeros(len(grid), bool)
    amb_any = np.zeros(len(grid), bool)
    eps = 0.02
    compared = 0
    for (x, y, alt), yaw in zip(pts, yaws):
        p = vantage_amsl_m(np.array([[x, y]]), np.array([alt]), occ)[0]
        ours = np.zeros(len(grid), bool)
        ours[cells_seen_from(p, grid, occ, camera.half_angle_tan,
                             pyramid=camera_pyramid(camera, yaw))] = True
        inside, amb = _pyramid_oracle(p, g, camera, yaw)
        oracle = inside.copy()
        c = np.nonzero(inside & ~amb)[0]
        blocked, unsure = _boxes_oracle(p, g[c], boxes, eps)
        oracle[c] = ~blocked
        amb[c] |= unsure
        sure = ~amb
        np.testing.assert_array_equal(ours[sure], oracle[sure])
        compared += int(sure.sum())
        seen_any |= oracle & sure
        amb_any |= amb
    assert compared >= 0.9 * len(pts) * len(grid)    # the ambiguous band is thin
    # the whole certificate: its unseen squares are exactly the cells no point sees
    vs = VantageSet(xy_m=pts[:, :2], alt_m=pts[:, 2], footprint_radius_m=np.ones(len(pts)),
                    method="test", yaw_deg=yaws)
    cert = certify_los(vs, t, camera, resolution_m=RES, occ=occ, grid=grid)
    assert cert.method == "raster-los-rectangle"
    unseen = (shapely.contains_xy(cert.uncovered, grid.x_m, grid.y_m)
              if cert.uncovered is not None else np.zeros(len(grid), bool))
    ok = ~amb_any | seen_any
    np.testing.assert_array_equal(~unseen[ok], seen_any[ok])


def _smooth_dem(data) -> Dem:
    """A 46 × 36 m DEM (1 m posts) of a few Gaussian hills and ridges."""
    xs, ys = np.meshgrid(np.arange(-3.0, 43.0), np.arange(-3.0, 33.0))
    z = np.full(xs.shape, 100.0)
    for _ in range(data.draw(st.integers(1, 3))):
        cx, cy = data.draw(st.floats(0, 40)), data.draw(st.floats(0, 30))
        sx, sy = data.draw(st.floats(2.0, 6.0)), data.draw(st.floats(2.0, 6.0))
        amp = data.draw(st.floats(5.0, 20.0))
        z += amp * np.exp(-((xs - cx) / sx) ** 2 - ((ys - cy) / sy) ** 2)
    return Dem(z_m=z, x0_m=-3.0, y0_m=-3.0, res_m=1.0, source="test-hills")


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_pyramid_certificate_agrees_with_brute_force_on_a_dem(data):
    """The terrain test is raster line of sight (samples every half post spacing, the cell's
    own half-post facet not tested): the oracle marches the bilinear surface every 2 cm over
    the same span, the ground raised by slope × 2 cm (so clear means clear at every sample),
    and calls a ray blocked only when it is below the ground by more than the raster's
    worst miss at the nearest sample ((slope + ray slope) × step / 2)."""
    camera = catalogue_camera(data.draw(st.sampled_from(CAMERAS)))
    dem = _smooth_dem(data)
    t = terrain(AREA, dem=dem)
    occ = build_occluders(t)
    grid = cell_grid(t, RES, occ=occ)
    assert grid.res_m == dem.res_m
    k = data.draw(st.integers(1, 3))
    pts = np.array([(data.draw(st.floats(0, 40)), data.draw(st.floats(0, 30)),
                     data.draw(st.floats(3.0, 20.0))) for _ in range(k)])
    yaws = np.array([data.draw(st.floats(0.0, 360.0)) for _ in range(k)])
    zy, zx = np.gradient(dem.z_m, dem.res_m)
    slope = float(np.hypot(zx, zy).max()) * 1.5 + 1e-6     # bilinear facets: a safe bound
    g = np.column_stack([grid.x_m, grid.y_m, grid.z_m])
    step = 0.5 * dem.res_m
    fine = 0.02
    seen_any = np.zeros(len(grid), bool)
    amb_any = np.zeros(len(grid), bool)
    compared = 0
    for (x, y, alt), yaw in zip(pts, yaws):
        p = vantage_amsl_m(np.array([[x, y]]), np.array([alt]), occ)[0]
        ours = np.zeros(len(grid), bool)
        ours[cells_seen_from(p, grid, occ, camera.half_angle_tan,
                             pyramid=camera_pyramid(camera, yaw))] = True
        inside, amb = _pyramid_oracle(p, g, camera, yaw)
        oracle = inside.copy()
        cc = np.nonzero(inside & ~amb)[0]
        d = np.hypot(g[cc, 0] - p[0], g[cc, 1] - p[1])
        end = d - 0.5 * dem.res_m           # the cell's own half-post facet is not tested
        live = cc[end > 0]
        d, end = d[end > 0], end[end > 0]
        for i in range(0, len(live), 100):
            sl = slice(i, i + 100)
            s = np.arange(0.0, end[sl].max() + fine, fine)[None, :]
            inside_span = s <= end[sl, None]
            tt = s / d[sl, None]
            gl = g[live[sl]]
            sx = p[0] + tt * (gl[:, 0:1] - p[0])
            sy = p[1] + tt * (gl[:, 1:2] - p[1])
            ray = p[2] + tt * (gl[:, 2:3] - p[2])
            ground = dem.elevation(sx, sy)
            clear = ~np.any(inside_span & (ground + slope * fine > ray), axis=1)
            last = np.floor(end[sl] / step) * step
            band = (slope + (p[2] - gl[:, 2]) / d[sl]) * step / 2
            span = (s >= step - 1e-9) & (s <= last[:, None] + 1e-9)
            blocked = np.any(span & (ground - band[:, None] > ray), axis=1)
            oracle[live[sl]] = clear
            amb[live[sl]] |= ~clear & ~blocked
        sure = ~amb
        np.testing.assert_array_equal(ours[sure], oracle[sure])
        compared += int(sure.sum())
        seen_any |= oracle & sure
        amb_any |= amb
    assert compared >= 0.8 * k * len(grid)
    vs = VantageSet(xy_m=pts[:, :2], alt_m=pts[:, 2], footprint_radius_m=np.ones(k),
                    method="test", yaw_deg=yaws)
    cert = certify_los(vs, t, camera, resolution_m=RES, occ=occ, grid=grid)
    unseen = (shapely.contains_xy(cert.uncovered, grid.x_m, grid.y_m)
              if cert.uncovered is not None else np.zeros(len(grid), bool))
    ok = ~amb_any | seen_any
    np.testing.assert_array_equal(~unseen[ok], seen_any[ok])


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(CAMERAS), st.floats(0, 360), st.floats(5, 80), st.floats(0.5, 4.0),
       st.booleans(), st.floats(-0.5, 2.5), st.floats(-0.9, 0.9), st.booleans(),
       st.integers(0, 2**32 - 1))
@example(name="phantom-4-rtk", yaw=0.0, h=5.0, delta=2.0, across=False, k=2.0, frac=0.0,
         flip=False, seed=0)  # CI: the cell crossed the axis (k·δ√(1 + t²) > h·t)
def test_robust_pyramid_holds_for_every_camera_position_in_the_delta_ball(
        name, yaw, h, delta, across, k, frac, flip, seed):
    """δ-robust membership against camera positions sampled in the ball (the pyramid by
    angles). The cell is placed near one face: k·δ inside it (in units of δ√(1 + t²)), the
    other coordinate a fraction of the way to the other face. Robust ⇒ inside from every
    sample; clearly not robust (and inside at p) ⇒ some sample is out."""
    camera = catalogue_camera(name)
    pyr = camera_pyramid(camera, yaw)
    t_near, t_far = (pyr.tan_across, pyr.tan_along) if across else (pyr.tan_along,
                                                                    pyr.tan_across)
    near = (h * t_near - k * delta * math.hypot(1, t_near)) * (-1 if flip else 1)
    far = frac * h * t_far
    u, v = (near, far) if across else (far, near)
    right, fwd, down = _camera_axes(yaw)
    p = np.array([0.0, 0.0, h])
    g = np.array([u * right + v * fwd])
    g[0, 2] = 0.0
    robust = bool(robust_in_pyramid(p, g[:, 0], g[:, 1], g[:, 2], pyr, delta)[0])
    rng = np.random.default_rng(seed)
    b = rng.normal(size=(20000, 3))
    b /= np.linalg.norm(b, axis=1)[:, None]
    b = np.vstack([b * delta, b[:200] * delta * rng.uniform(0, 1, (200, 1))])
    # the angles test for every camera position q = p + b at once (the cell fixed)
    d = g[0][None, :] - (p[None, :] + b)
    depth = d @ down
    inside = ((depth > 0)
              & (np.arctan2(np.abs(d @ right), depth) <= math.radians(camera.hfov_deg) / 2)
              & (np.arctan2(np.abs(d @ fwd), depth) <= math.radians(camera.vfov_deg) / 2))
    if robust:
        assert inside.all()
    elif k < 0.98 and abs(frac) < 0.9 - delta / h:
        assert not inside.all()
    # the closed form per axis: each coordinate's margin to its nearer face less δ√(1 + t²)
    # (when k·δ√(1 + t²) > h·t the cell has crossed the axis and the opposite face is nearer)
    near_margin = h * t_near - abs(near) - delta * math.hypot(1, t_near)
    far_margin = h * t_far - abs(far) - delta * math.hypot(1, t_far)
    if abs(near_margin) > 1e-6 and abs(far_margin) > 1e-6:
        assert robust == (near_margin > 0 and far_margin > 0)
    # and robust implies the plain test at p
    assert not robust or in_pyramid(p, g[:, 0], g[:, 1], g[:, 2], pyr)[0]


def _brute_unseen(vs, t, camera, res):
    """Cells no vantage point sees by the oracle (ambiguous ones left out)."""
    boxes = [(*ob.footprint.bounds, ob.height_m) for ob in t.obstacles]
    occ = build_occluders(t)
    grid = cell_grid(t, res, occ=occ)
    g = np.column_stack([grid.x_m, grid.y_m, grid.z_m])
    eyes = vantage_amsl_m(vs.xy_m, vs.alt_m, occ)
    seen = np.zeros(len(grid), bool)
    amb = np.zeros(len(grid), bool)
    for p, yaw in zip(eyes, vs.yaw_deg):
        inside, a = _pyramid_oracle(p, g, camera, yaw)
        amb |= a
        c = np.nonzero(inside & ~a & ~seen)[0]
        blocked, unsure = _boxes_oracle(p, g[c], boxes, 0.02)
        seen[c] |= ~blocked & ~unsure
        amb[c] |= unsure
    return ~seen & ~amb


@pytest.mark.parametrize("robust", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_rectangle_plan_with_obstacles_is_certified_and_the_oracle_agrees(robust):
    from plan_survey.pipeline import certified_rect_vantage_set
    area = box(0.0, 0.0, 60.0, 45.0)
    obs = [(box(15, 10, 25, 18), None, 12.0), (box(35, 25, 48, 30), None, 20.0)]
    t = terrain(area, obs, home=(-5.0, -5.0))
    camera = catalogue_camera("phantom-4-rtk")
    # one altitude: the candidate pool of one level (a 25–50 m band took 2–3x longer)
    lim = Limits(altitude_m=40, robust_los=robust)
    vs, cert = certified_rect_vantage_set(t, camera, lim, vehicle=Multirotor(), yaw_deg=30.0)
    assert cert.certified and cert.method == "raster-los-rectangle"
    assert vs.yaw_deg is not None and np.all(vs.yaw_deg == 30.0)
    assert (cert.delta_robust_m == lim.delta_m) if robust else cert.delta_robust_m is None
    assert not _brute_unseen(vs, t, camera, cert.resolution_m).any()
    # the pyramid matters: the same points as inscribed cones leave cells unseen
    cone = certify_los(VantageSet(xy_m=vs.xy_m, alt_m=vs.alt_m,
                                  footprint_radius_m=vs.footprint_radius_m, method="test"),
                       t, camera, resolution_m=cert.resolution_m)
    assert cone.method == "raster-los" and cone.fraction_seen < 1.0


@pytest.mark.slow
def test_rectangle_plan_on_a_dem_is_certified():
    from plan_survey.pipeline import certified_rect_vantage_set
    from occlusion_cases import jacksboro_dem
    dem = jacksboro_dem(4.0, rows=slice(40, 62), cols=slice(40, 62))
    area = box(8.0, 8.0, 76.0, 76.0)
    t = terrain(area, dem=dem, home=(4.0, 4.0))
    camera = catalogue_camera("zenmuse-p1-35mm")
    vs, cert = certified_rect_vantage_set(t, camera, Limits(min_alt_m=30, max_alt_m=80),
                                          vehicle=Multirotor(), yaw_deg=0.0)
    assert cert.certified and cert.method == "raster-los-rectangle"
    # recomputed from the set alone (its yaws), at the same cells, the certificate agrees
    again = certify_los(vs, t, camera, resolution_m=cert.resolution_m)
    assert again.certified and again.method == "raster-los-rectangle"


@pytest.mark.slow
def test_cli_rectangles_on_urban_block_fly_to_full_photo_coverage(tmp_path, capsys):
    """δ-robust (``--robust-los``): photos are taken where the aircraft passes within δ of
    each point; with the certificate at the points only, the flown photos of this plan saw
    0.99696 of the cells (measured), as the cone's did before issue 14 item 5."""
    import json

    from pymavlink.dialects.v20 import common

    from plan_survey.cli import main
    out = tmp_path / "out"
    assert main([str(EXAMPLES / "urban-block.geojson"), "--camera", "phantom-4-rtk",
                 "--footprint", "rectangle", "--yaw", "0", "--altitude", "60", "--robust-los",
                 "--planner", "etsp", "--simulate", "--speedup", "200", "--quiet",
                 "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["certificate_method"] == "raster-los-rectangle"
    n = report["vantage_point_count"]
    items = json.loads((out / "uav-1.plan").read_text())["mission"]["items"]
    shots = [k for k, it in enumerate(items)
             if it["command"] == common.MAV_CMD_IMAGE_START_CAPTURE]
    assert len(shots) == n
    yaw = report["camera"]["footprint_yaw_deg"]
    for k in shots:
        assert items[k - 1]["params"][3] == pytest.approx(yaw % 360.0)
    flown = report["flown"]
    assert flown["camera_image_captured_received"] == n
    assert flown["coverage_method"] == "raster-los-rectangle"
    assert flown["coverage_fraction"] == 1.0


@pytest.mark.slow
def test_cli_rectangles_with_a_dem(tmp_path):
    import json

    from plan_survey.cli import main
    out = tmp_path / "out"
    assert main([str(EXAMPLES / "mountain-jacksboro.geojson"), "--dem",
                 str(EXAMPLES / "jacksboro-dem.tif"), "--camera", "phantom-4-rtk",
                 "--footprint", "rectangle", "--alt-frame", "amsl", "--quiet",
                 "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["certificate_method"] == "raster-los-rectangle"
    assert report["coverage_fraction"] == 1.0
