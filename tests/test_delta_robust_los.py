"""δ-robust line of sight (issue 14 item 5): a cell counts for a vantage point only if it is
seen from every camera position within δ of it.

Oracle: the point test (:func:`visible` with δ = 0, the code every earlier certificate used)
from camera positions sampled in the δ-ball — the ball's surface, its axis points and random
interior points; the robust seen-set must be a subset of what each of them sees.
"""
from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box

from occlusion_cases import terrain
from plan_survey.mission.coverage.los import certify_los, repair_los
from plan_survey.mission.types import VantageSet
from plan_survey.models import Camera, Limits
from plan_survey.terrain.dem import Dem
from plan_survey.terrain.visibility import (build_occluders, cell_grid, cells_seen_from,
                                            in_cone, vantage_amsl_m, visible)

DELTA = 2.0


def _ball_samples(p: np.ndarray, delta: float, rng: np.random.Generator, n: int = 16):
    axes = np.vstack([np.eye(3), -np.eye(3)]) * delta
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    surface = u * delta
    inner = u * delta * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    return np.vstack([p, p + axes, p + surface, p + inner])


def _vs(xy, alt) -> VantageSet:
    xy = np.asarray(xy, float).reshape(-1, 2)
    alt = np.asarray(alt, float).reshape(-1)
    return VantageSet(xy_m=xy, alt_m=alt, footprint_radius_m=alt * 0.5, method="test")


def test_a_cell_seen_from_the_point_but_not_from_a_delta_offset_is_not_counted():
    # a 20 m building west of x = 0; the cell 0.3 m east of its wall; the camera 0.5 m
    # further east at 60 m sees past the roof edge, one 2 m west of it does not
    t = terrain(box(0, -20, 40, 20), [(box(-10, -10, 0, 10).exterior.coords, None, 20.0)])
    occ = build_occluders(t)
    cam = Camera(fov_deg=90)
    g = np.array([0.3]), np.array([0.0]), np.array([0.0])
    p = np.array([0.8, 0.0, 60.0])
    q = p + np.array([-DELTA, 0.0, 0.0])
    assert visible(p, *g, occ, cam.half_angle_tan)[0]                 # from the point
    assert not visible(q, *g, occ, cam.half_angle_tan)[0]             # not from δ west
    assert not visible(p, *g, occ, cam.half_angle_tan, delta_m=DELTA)[0]
    # the certificate: the same cell, alone, credited at the point and not δ-robustly
    grid = cell_grid(t, 0.6, occ=occ)
    k = int(np.argmin(np.hypot(grid.x_m - 0.3, grid.y_m)))
    pt = np.array([grid.x_m[k] + 0.5, grid.y_m[k], 60.0])
    assert k in set(cells_seen_from(pt, grid, occ, cam.half_angle_tan))
    assert k not in set(cells_seen_from(pt, grid, occ, cam.half_angle_tan, delta_m=DELTA))
    vs = _vs([pt[:2]], [60.0])
    plain = certify_los(vs, t, cam, resolution_m=0.6, occ=occ, grid=grid)
    robust = certify_los(vs, t, cam, resolution_m=0.6, occ=occ, grid=grid, delta_m=DELTA)
    assert plain.delta_robust_m is None and robust.delta_robust_m == DELTA
    assert robust.uncovered_area_m2 > plain.uncovered_area_m2
    assert robust.uncovered.contains(box(grid.x_m[k] - 0.1, -0.1, grid.x_m[k] + 0.1, 0.1))


def _cases():
    buildings = [(box(30, 30, 50, 60).exterior.coords, None, 25.0),
                 (box(70, 20, 90, 35).exterior.coords, None, 12.0),
                 # a frustum: a 40 m tower narrowing to a smaller roof
                 (box(20, 75, 45, 95).exterior.coords, box(26, 80, 39, 90).exterior.coords,
                  40.0)]
    flat = terrain(box(0, 0, 120, 110), buildings)
    # hills with slopes up to ~1.8 and a ridge that hides the valley floor from oblique rays
    dem = Dem.from_function(lambda x, y: 45.0 * np.sin(x / 25.0) * np.cos(y / 40.0)
                            + 0.15 * x, (0.0, 0.0, 150.0, 150.0), 2.0, source="hills")
    hills = terrain(box(10, 10, 140, 140), [], dem=dem)
    return {"obstacles": flat, "dem": hills}


@pytest.mark.parametrize("case,fov", [("obstacles", 80), ("dem", 110)])
def test_robust_seen_set_is_seen_from_everywhere_in_the_delta_ball(case, fov):
    t = _cases()[case]
    occ = build_occluders(t)
    grid = cell_grid(t, 2.0, occ=occ)
    cam = Camera(fov_deg=fov)     # 110°: rays flatter than the hills' steepest slopes
    rng = np.random.default_rng(3)
    xmin, ymin, xmax, ymax = t.region.bounds
    robust_total = plain_total = occluded = 0
    for _ in range(4):
        xy = rng.uniform([xmin, ymin], [xmax, ymax])
        p = vantage_amsl_m(xy[None], np.array([rng.uniform(45, 90)]), occ)[0]
        robust = cells_seen_from(p, grid, occ, cam.half_angle_tan, delta_m=DELTA)
        plain = cells_seen_from(p, grid, occ, cam.half_angle_tan)
        occluded += int(np.count_nonzero(in_cone(p, grid.x_m, grid.y_m, grid.z_m,
                                                 cam.half_angle_tan))) - len(plain)
        assert set(robust) <= set(plain)
        robust_total += len(robust)
        plain_total += len(plain)
        for q in _ball_samples(p, DELTA, rng):
            seen_q = visible(q, grid.x_m[robust], grid.y_m[robust], grid.z_m[robust], occ,
                             cam.half_angle_tan)
            assert seen_q.all(), (case, p, q, robust[~seen_q][:5])
    # not vacuous: something was occluded, and the robust sets are most of the point's
    assert occluded > 0 and robust_total > 0.8 * plain_total


def test_repair_gives_a_delta_robust_certificate_that_photos_within_delta_keep():
    t = _cases()["obstacles"]
    cam = Camera(fov_deg=80)
    limits = Limits(min_alt_m=30, max_alt_m=90, delta_m=DELTA)
    empty = VantageSet(xy_m=np.zeros((0, 2)), alt_m=np.zeros(0),
                       footprint_radius_m=np.zeros(0), method="test")
    vs, cert = repair_los(empty, t, cam, limits, resolution_m=3.0, robust=True)
    assert cert.certified and cert.delta_robust_m == DELTA
    # photos taken δ away from every point, in random directions (the oracle: the point
    # certificate at the photo positions)
    rng = np.random.default_rng(7)
    for _ in range(3):
        u = rng.normal(size=(len(vs), 3))
        u *= DELTA / np.linalg.norm(u, axis=1, keepdims=True)
        moved = _vs(vs.xy_m + u[:, :2], vs.alt_m + u[:, 2])
        photos = certify_los(moved, t, cam, resolution_m=3.0)
        assert photos.certified and photos.delta_robust_m is None


@pytest.mark.slow
def test_cli_robust_los_flag_makes_the_certificate_delta_robust(tmp_path):
    """Off by default (the certificate says it holds at the points only); --robust-los
    certifies from the whole δ-ball and report.json says so."""
    import json

    from plan_survey.cli import main
    from terrain_files import box_m, collection, feature, point, polygon, write
    src = write(tmp_path, collection(
        feature(polygon(box_m(0, 0, 60, 45)), role="area"),
        feature(polygon(box_m(25, 15, 35, 30)), role="obstacle", height_m=12.0),
        feature(point(-10, -10), role="home")))
    got = {}
    for flags in ((), ("--robust-los",)):
        out = tmp_path / ("robust" if flags else "plain")
        # at 60 m two points see the block round the obstacle: the flag's wiring is tested
        # here, the δ-ball seen-sets themselves by the tests above (at 40 m: 135 s)
        assert main([str(src), "--fov", "90", "--altitude", "60", "--planner", "etsp",
                     "--quiet", "--out", str(out), *flags]) == 0
        got[flags] = json.loads((out / "report.json").read_text())
    assert got[()]["certificate_delta_robust_m"] is None
    assert got[("--robust-los",)]["certificate_delta_robust_m"] == 2.0
    assert got[("--robust-los",)]["coverage_fraction"] == 1.0
