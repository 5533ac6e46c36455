"""plan.png and the coverage map behind its second panel."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plan_survey.io.palette import UNCOVERED_COLOUR, uav_colour
from plan_survey.io.plot import write_plot
from plan_survey.mission.coverage.cell_map import (_line_of_sight_counts, coverage_map, disk_counts,
                                              grid_for)
from plan_survey.mission.types import FleetPlan
from view_plans import make_plan, make_terrain


def _rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[k:k + 2], 16) for k in (1, 3, 5)]) / 255.0


def _pixels_near(img: np.ndarray, hex_colour: str, tol: float = 10 / 255) -> int:
    return int(np.all(np.abs(img[..., :3] - _rgb(hex_colour)) <= tol, axis=-1).sum())


def _render(plan, tmp_path, name="plan.png"):
    import matplotlib.image as mpimg

    path = write_plot(plan, tmp_path / name)
    return path, mpimg.imread(path)


@pytest.fixture(scope="module")
def plan2():
    return make_plan(uavs=2)


@pytest.fixture(scope="module")
def full_png(plan2, tmp_path_factory):
    """plan2 rendered once: (path, RGBA float image)."""
    return _render(plan2, tmp_path_factory.mktemp("png"))


def test_png_has_the_stated_size_and_is_not_blank(full_png):
    path, img = full_png
    assert path.stat().st_size > 20_000
    assert img.shape[:2] == (8 * 110, 17 * 110)  # figsize × dpi
    grey = img[..., :3].mean(axis=-1)
    assert grey.std() > 0.05
    assert (grey < 0.95).mean() > 0.05  # a real share of the page is drawn on


def test_each_tour_is_drawn_in_its_own_colour(plan2, full_png, tmp_path):
    """Differential oracle: the same plan rendered without tours has (almost) none of the
    tour colours; with tours each colour covers many pixels."""
    _, with_tours = full_png
    bare = dataclasses.replace(plan2, fleet=FleetPlan(tours=[], mode="partition"))
    _, without = _render(bare, tmp_path, "b.png")
    for k in range(2):
        c = uav_colour(k)
        assert _pixels_near(with_tours, c) > 500, c
        assert _pixels_near(without, c) < 0.05 * _pixels_near(with_tours, c), c


def test_uncovered_ground_is_red_only_when_there_is_some(full_png, tmp_path):
    _, full = full_png
    holed = make_plan(uavs=2, drop=5)
    assert holed.certificate.uncovered_area_m2 > 100
    _, gap = _render(holed, tmp_path, "gap.png")
    # the colour bar always shows red for "0 seen"; the map adds red only where ground is missed
    assert _pixels_near(gap, UNCOVERED_COLOUR) > _pixels_near(full, UNCOVERED_COLOUR) + 300


def test_obstacles_dem_and_no_fly_render_with_hillshade(tmp_path):
    flat = make_plan(uavs=1, obstacles=True, no_fly=True)
    hilly = make_plan(uavs=3, obstacles=True, dem=True, no_fly=True)
    _, img_flat = _render(flat, tmp_path, "flat.png")
    path, img_hill = _render(hilly, tmp_path, "hill.png")
    assert path.exists() and img_hill[..., :3].std() > 0.05

    def mid_greys(img):  # the hillshade is grey: r = g = b, neither white nor black
        rgb = img[..., :3]
        return int(((np.ptp(rgb, axis=-1) < 0.02) & (rgb.mean(-1) > 0.3)
                    & (rgb.mean(-1) < 0.85)).sum())
    assert mid_greys(img_hill) > 3 * mid_greys(img_flat) + 1000
    for k in range(3):
        assert _pixels_near(img_hill, uav_colour(k)) > 200


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-20, 120), st.floats(-20, 80), st.floats(0.5, 40)),
                min_size=0, max_size=12))
def test_disk_counts_match_brute_force(disks):
    x = np.linspace(0.25, 99.75, 200)
    y = np.linspace(0.5, 59.5, 60)
    centres = np.array([(a, b) for a, b, _ in disks], float).reshape(-1, 2)
    radii = np.array([r for *_, r in disks], float)
    X, Y = np.meshgrid(x, y)
    brute = np.zeros(X.shape, int)
    for (cx, cy), r in zip(centres, radii):
        brute += (X - cx) ** 2 + (Y - cy) ** 2 <= r * r
    np.testing.assert_array_equal(disk_counts(x, y, centres, radii), brute)


def test_line_of_sight_map_equals_disks_on_open_flat_ground(plan2):
    """With nothing to block a ray, line of sight is the cone: the footprint disks."""
    t, v = plan2.terrain, plan2.vantage
    x, y, res = grid_for(t, max_cells=150)
    gx, gy, los, inside, seen = _line_of_sight_counts(t, v, plan2.camera, res)
    disks = coverage_map(t, v, plan2.camera, resolution_m=res)
    assert disks.method == "footprint-disks"
    np.testing.assert_allclose(gx, disks.x_m)
    np.testing.assert_allclose(gy, disks.y_m)
    # only cells whose centre lies (to rounding) on the area's edge or a footprint's rim differ
    assert (inside != disks.inside).mean() < 1e-3
    both = inside & disks.inside
    assert ((los != disks.count) & both).mean() < 1e-3


def test_occlusion_only_removes_views():
    plan = make_plan(uavs=1, obstacles=True)
    los = coverage_map(plan.terrain, plan.vantage, plan.camera, max_cells=150)
    assert los.method == "line-of-sight"
    disks = coverage_map(dataclasses.replace(plan.terrain, obstacles=()), plan.vantage,
                         plan.camera, resolution_m=los.resolution_m)
    both = los.inside & disks.inside
    assert np.all(los.count[both] <= disks.count[both])
    assert (los.count[both] < disks.count[both]).sum() > 50  # the 25 m block hides ground
    # obstacle footprints are not ground to be seen
    ob = plan.terrain.obstacles[0].footprint.centroid
    j = int(np.argmin(abs(los.x_m - ob.x)))
    i = int(np.argmin(abs(los.y_m - ob.y)))
    assert not los.inside[i, j]
    # per-vantage areas add up to the map
    total = sum(los.seen_area_m2(k) for k in range(len(plan.vantage)))
    assert total == pytest.approx(los.count.sum() * los.resolution_m ** 2)


def test_sole_area_is_what_is_lost_without_the_point(plan2):
    cov = coverage_map(plan2.terrain, plan2.vantage, plan2.camera, max_cells=150)
    k = 7
    fewer = dataclasses.replace(
        plan2.vantage, xy_m=np.delete(plan2.vantage.xy_m, k, 0),
        alt_m=np.delete(plan2.vantage.alt_m, k), footprint_radius_m=np.delete(
            plan2.vantage.footprint_radius_m, k))
    without = coverage_map(plan2.terrain, fewer, plan2.camera, resolution_m=cov.resolution_m)
    lost = ((cov.count > 0) & (without.count == 0) & cov.inside).sum() * cov.resolution_m ** 2
    assert cov.sole_area_m2(k) == pytest.approx(lost)


def test_planning_modules_do_not_import_matplotlib_or_rich():
    code = ("import sys, plan_survey.cli, plan_survey.pipeline, plan_survey.io.report, "
            "plan_survey.io.html_map, plan_survey.io.summary, plan_survey.progress; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'matplotlib', 'rich'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def test_terrain_fixture_is_what_the_tests_think():
    t = make_terrain(obstacles=True, dem=True)
    assert len(t.areas[0].interiors) == 1 and len(t.obstacles) == 2 and not t.is_flat
