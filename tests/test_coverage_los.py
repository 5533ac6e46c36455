"""Line-of-sight certificate and repair: 1.0 on every example and on random obstacle
layouts, safety of every waypoint, cross-checks with the flat exact certificate, bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from shapely.geometry import Point, box

from occlusion_cases import EXAMPLES, jacksboro_dem, terrain
from plan_survey.errors import InputError
from plan_survey.io.geojson_in import load_terrain
from plan_survey.mission.coverage.flat import certify_flat
from plan_survey.mission.coverage.los import certify_los, repair_los
from plan_survey.mission.types import PlannerStatus, VantageSet
from plan_survey.mission.vantage.colouring import colouring_vantage_set
from plan_survey.models import Camera, Limits
from plan_survey.terrain.visibility import (build_occluders, cell_grid, in_cone,
                                            vantage_amsl_m, visible)
from test_colouring import THESIS_LIMITS, obstacle_layouts


def _independent_safety(vs: VantageSet, t, limits: Limits) -> None:
    """Re-derive eq. 5.4 with plain shapely: clearance, ceiling, separation, never inside."""
    ground = t.ground_amsl(vs.xy_m[:, 0], vs.xy_m[:, 1])
    z = ground + vs.alt_m
    assert np.all(vs.alt_m >= limits.min_alt_m - 1e-9)
    assert np.all(vs.alt_m <= limits.max_alt_m + 1e-9)
    for (x, y), zz, g in zip(vs.xy_m, z, ground):
        assert t.region.buffer(1e-6).contains(Point(x, y))
        assert zz - g >= limits.clearance_m - 1e-9
        for ob in t.obstacles:
            # obstacle solid ⊆ footprint × [.., base_max + height]; distance to it ≥ c2
            fp_ground = t.ground_amsl(*np.asarray(ob.footprint.exterior.coords).T)
            top = float(np.max(fp_ground)) + ob.height_m
            d2 = ob.footprint.distance(Point(x, y))
            dist = d2 if zz <= top else math.hypot(d2, zz - top)
            assert dist >= limits.clearance_m - 1e-6
    p = np.column_stack([vs.xy_m, z])
    if len(p) > 1:
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        np.fill_diagonal(d, np.inf)
        assert d.min() >= limits.separation_m - 1e-9


def _check(vs, t, cam, limits, resolution_m=None):
    cert = vs.notes["certificate"]
    assert cert.method == "raster-los"
    assert cert.fraction_seen == 1.0 and cert.certified
    assert vs.status == PlannerStatus.EXACT
    # recomputed from scratch, not taken from the generator's book-keeping (δ-robustly when
    # the limits ask for it: --robust-los)
    delta = limits.delta_m if limits.robust_los else 0.0
    assert cert.delta_robust_m == (limits.delta_m if limits.robust_los else None)
    again = certify_los(vs, t, cam, resolution_m=cert.resolution_m, delta_m=delta)
    assert again.fraction_seen == 1.0 and again.delta_robust_m == cert.delta_robust_m
    _independent_safety(vs, t, limits)


def test_thesis_example_file():
    t = load_terrain(str(EXAMPLES / "thesis-occlusion-20x20.geojson"))
    assert [len(ob.footprint.exterior.coords) - 1 for ob in t.obstacles] == [3, 4, 4]
    cam = Camera(fov_deg=90)
    vs = colouring_vantage_set(t, cam, THESIS_LIMITS)
    _check(vs, t, cam, THESIS_LIMITS)
    assert len(set(np.round(vs.alt_m, 3))) > 1      # varying altitudes


def test_urban_block_example_file():
    t = load_terrain(str(EXAMPLES / "urban-block.geojson"))
    assert len(t.obstacles) >= 10
    # the δ-robust pipeline, at one altitude (free altitudes: ~6x the time, same checks)
    cam, lim = Camera(fov_deg=60), Limits(robust_los=True, altitude_m=60.0)
    vs = colouring_vantage_set(t, cam, lim, resolution_m=1.5)
    _check(vs, t, cam, lim)
    for x, y in vs.xy_m:
        assert not t.no_fly_union.contains(Point(x, y))


def test_mountain_example_on_the_jacksboro_dem():
    t = load_terrain(str(EXAMPLES / "mountain-jacksboro.geojson"),
                     dem_path=str(EXAMPLES / "jacksboro-dem.tif"))
    cam, lim = Camera(fov_deg=90), Limits()
    vs = colouring_vantage_set(t, cam, lim, resolution_m=40.0)
    _check(vs, t, cam, lim)
    # real relief under the certificate's cells (the 3" DEM is too smooth to hide cells
    # from 120 m up at this scale; the steeper case below does)
    grid = cell_grid(t, 40.0, occ=build_occluders(t))
    assert np.ptp(grid.z_m) > 200


def _hidden_in_cones(vs, t, cam, res):
    occ = build_occluders(t)
    grid = cell_grid(t, res, occ=occ)
    hidden = 0
    for p in vantage_amsl_m(vs.xy_m, vs.alt_m, occ):
        cone = in_cone(p, grid.x_m, grid.y_m, grid.z_m, cam.half_angle_tan)
        seen = visible(p, grid.x_m, grid.y_m, grid.z_m, occ, cam.half_angle_tan)
        hidden += int(np.sum(cone & ~seen))
    return hidden


@settings(max_examples=8, deadline=None)
@given(obstacle_layouts())
def test_random_obstacle_layouts_certify_and_stay_safe(obs):
    t = terrain(box(0, 0, 30, 30), obs)
    cam = Camera(fov_deg=70)
    lim = Limits(min_alt_m=4, max_alt_m=14, delta_m=0.25, separation_m=1, clearance_m=0.5)
    vs = colouring_vantage_set(t, cam, lim, resolution_m=0.5)
    _check(vs, t, cam, lim)


def test_los_certificate_agrees_with_the_exact_flat_certificate():
    t = terrain(box(0, 0, 100, 60))
    cam = Camera(fov_deg=60)
    rng = np.random.default_rng(2)
    xy = rng.uniform((0, 0), (100, 60), (12, 2))
    alt = rng.uniform(15, 40, 12)
    vs = VantageSet(xy_m=xy, alt_m=alt, footprint_radius_m=alt * cam.half_angle_tan,
                    method="test")
    exact = certify_flat(vs, t, cam)
    los = certify_los(vs, t, cam, resolution_m=0.5)
    # cell sampling of the same disks: fractions within one ring of boundary cells
    assert abs(los.fraction_seen - exact.fraction_seen) < 0.01
    assert los.uncovered_area_m2 == pytest.approx(exact.uncovered_area_m2, rel=0.05)


def _empty_set() -> VantageSet:
    return VantageSet(xy_m=np.zeros((0, 2)), alt_m=np.zeros(0), footprint_radius_m=np.zeros(0),
                      method="test")


def test_repair_from_nothing_and_prune_leaves_no_redundant_point():
    t = terrain(box(0, 0, 40, 40), [(box(15, 15, 22, 25), None, 8.0)])
    cam = Camera(fov_deg=60)
    lim = Limits(min_alt_m=5, max_alt_m=30, delta_m=0.3, separation_m=1, clearance_m=0.5)
    empty = _empty_set()
    vs, cert = repair_los(empty, t, cam, lim, resolution_m=0.5)
    assert cert.fraction_seen == 1.0
    _independent_safety(vs, t, lim)
    # pruned: dropping any single point loses (δ-robust) coverage
    for k in range(len(vs)):
        keep = np.arange(len(vs)) != k
        sub = VantageSet(xy_m=vs.xy_m[keep], alt_m=vs.alt_m[keep],
                         footprint_radius_m=vs.footprint_radius_m[keep], method="test")
        assert certify_los(sub, t, cam, resolution_m=0.5,
                           delta_m=lim.delta_m).fraction_seen < 1.0


def _lowered(vs: VantageSet, k: int, alt_m: float) -> VantageSet:
    alt = vs.alt_m.copy()
    alt[k] = alt_m
    return VantageSet(xy_m=vs.xy_m, alt_m=alt, footprint_radius_m=alt, method="test")


def test_repair_flies_each_point_as_low_as_its_coverage_allows():
    """Best resolution at the minimal count (§5.2): on open ground (seen cells grow with
    altitude) no repaired point can go 5 % of its way down to Z_min without a hole; with an
    obstacle the same points are kept, none higher and some lower than the greedy chose."""
    t = terrain(box(0, 0, 20, 20), [(box(8, 8, 11, 12), None, 3.0)])
    cam = Camera(fov_deg=90)
    lim = Limits(min_alt_m=4, max_alt_m=120, delta_m=0.4, separation_m=1, clearance_m=0.5)
    empty = _empty_set()
    vs, cert = repair_los(empty, t, cam, lim, resolution_m=0.25)
    high, _ = repair_los(empty, t, cam, lim, resolution_m=0.25, descend=False)
    assert cert.fraction_seen == 1.0 and len(vs) == len(high)
    assert np.array_equal(vs.xy_m, high.xy_m)
    assert np.all(vs.alt_m <= high.alt_m + 1e-9) and np.any(vs.alt_m < high.alt_m - 1.0)
    # independent check of the certificate with the returned points
    assert certify_los(vs, t, cam, resolution_m=0.25).fraction_seen == 1.0

    flat = terrain(box(0, 0, 30, 30))
    vs, cert = repair_los(empty, flat, cam, lim, resolution_m=0.25)
    assert cert.fraction_seen == 1.0
    tested = 0
    for k in range(len(vs)):
        drop = 0.05 * (vs.alt_m[k] - lim.min_alt_m)
        if drop < 0.2:
            continue
        tested += 1
        lower = _lowered(vs, k, vs.alt_m[k] - drop)
        assert certify_los(lower, flat, cam, resolution_m=0.25,
                           delta_m=lim.delta_m).fraction_seen < 1.0
    assert tested >= 1


def test_occlusion_on_a_dem_needs_more_than_the_flat_plan():
    dem = jacksboro_dem(10.0, rows=slice(150, 230), cols=slice(150, 230))
    area = box(100, 100, 700, 700)
    t = terrain(area, dem=dem)
    cam, lim = Camera(fov_deg=90), Limits(max_alt_m=120)
    vs = colouring_vantage_set(t, cam, lim, resolution_m=20.0)
    _check(vs, t, cam, lim)
    assert build_occluders(t).dem is dem
    # the terrain really occludes here: cells inside some cone are hidden
    assert _hidden_in_cones(vs, t, cam, 20.0) > 0


def test_bad_obstacles_are_input_errors():
    cam = Camera(fov_deg=60)
    lim = Limits(max_alt_m=50, clearance_m=3)
    tall = terrain(box(0, 0, 100, 100), [(box(40, 40, 50, 50), None, 47.5)])
    with pytest.raises(InputError) as e:
        colouring_vantage_set(tall, cam, lim)
    assert "see over" in str(e.value) and "feature 1" in str(e.value)
    assert "\n" not in str(e.value)
    outside = terrain(box(0, 0, 100, 100), [(box(40, 40, 50, 50), box(45, 45, 55, 49), 10.0)])
    with pytest.raises(InputError, match="top face is not inside its footprint"):
        colouring_vantage_set(outside, cam, lim)
    # an obstacle the ceiling allows to see over is fine
    ok = terrain(box(0, 0, 100, 100), [(box(40, 40, 50, 50), None, 46.9)])
    vs = colouring_vantage_set(ok, cam, lim, resolution_m=2.0)
    assert vs.notes["certificate"].fraction_seen == 1.0
    assert shapely.Point(0, 0).within(box(-1, -1, 1, 1))


# -- bad terrain input through the CLI: exit 2 and one line ---------------------------------

def _cli(argv, capsys):
    from plan_survey.cli import main

    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def _katoomba_dem(path, x0_off, nodata_block=False):
    import rasterio
    from rasterio.transform import from_origin

    from terrain_files import FRAME, ORIGIN_M

    z = np.full((60, 60), 950.0, dtype="float32")
    if nodata_block:
        z[20:40, 20:40] = -32768
    with rasterio.open(path, "w", driver="GTiff", width=60, height=60, count=1,
                       dtype="float32", crs=FRAME.crs.to_wkt(), nodata=-32768,
                       transform=from_origin(ORIGIN_M[0] + x0_off, ORIGIN_M[1] + 500, 10, 10)
                       ) as dst:
        dst.write(z, 1)


@pytest.mark.parametrize("case", ["corrupt", "not-covering", "all-nodata", "tall-obstacle",
                                  "top-outside"])
def test_bad_terrain_input_exits_2_with_one_line(tmp_path, capsys, case):
    from terrain_files import box_m, collection, feature, polygon, write

    feats = [feature(polygon(box_m(100, 100, 300, 300)), role="area")]
    if case == "tall-obstacle":
        feats.append(feature(polygon(box_m(150, 150, 170, 170)), role="obstacle", height_m=118))
    if case == "top-outside":
        feats.append(feature(polygon(box_m(150, 150, 170, 170)), role="obstacle", height_m=10,
                             top=polygon(box_m(160, 160, 180, 165))["coordinates"]))
    terrain_path = write(tmp_path, collection(*feats))
    argv = [str(terrain_path), "--out", str(tmp_path / "out"), "--quiet"]
    dem = tmp_path / "dem.tif"
    if case == "corrupt":
        dem.write_bytes(b"II*\x00" + b"\xff" * 300)
        argv += ["--dem", str(dem)]
    elif case == "not-covering":
        _katoomba_dem(dem, x0_off=200.0)   # raster starts inside the area
        argv += ["--dem", str(dem)]
    elif case == "all-nodata":
        _katoomba_dem(dem, x0_off=0.0, nodata_block=True)
        argv = [str(write(tmp_path, collection(
            feature(polygon(box_m(215, 215, 385, 285)), role="area")), "small.geojson")),
            "--out", str(tmp_path / "out"), "--quiet", "--dem", str(dem)]
    code, err = _cli(argv, capsys)
    assert code == 2, err
    assert len(err) == 1 and "Traceback" not in err[0]
    expected = {"corrupt": "DEM", "not-covering": "does not cover",
                "all-nodata": "all nodata", "tall-obstacle": "see over",
                "top-outside": "not inside its footprint"}[case]
    assert expected in err[0], err[0]
    assert not (tmp_path / "out").exists()


def test_touching_obstacles_fall_back_to_repair_and_still_certify():
    # one obstacle touches the boundary at a vertex, two touch each other at a corner
    t = terrain(box(0, 0, 30, 30), [([(0, 15), (6, 12), (6, 18)], None, 4.0),
                                    ([(10, 10), (14, 10), (14, 14), (10, 14)], None, 3.0),
                                    ([(14, 14), (18, 14), (18, 18)], None, 5.0)])
    cam = Camera(fov_deg=70)
    lim = Limits(min_alt_m=4, max_alt_m=15, delta_m=0.25, separation_m=1, clearance_m=0.5)
    vs = colouring_vantage_set(t, cam, lim, resolution_m=0.5)
    assert vs.notes["pieces_not_coloured"] == 1
    _check(vs, t, cam, lim)


def test_fixed_altitude_lattice_inside_a_building_is_made_safe_by_the_pipeline():
    from plan_survey.mission.vantage.lattice import lattice_vantage_set
    from plan_survey.pipeline import certify_and_repair

    t = terrain(box(0, 0, 80, 60), [(box(30, 20, 50, 40), None, 12.0)])
    cam = Camera(fov_deg=60)
    lim = Limits(altitude_m=10, min_alt_m=5, max_alt_m=60, delta_m=0.3, separation_m=1,
                 clearance_m=0.5)
    lat = lattice_vantage_set(t, cam, lim)
    # the flat-ground lattice knows no buildings: some point is inside the 12 m block
    assert any(box(30, 20, 50, 40).contains(Point(x, y)) for x, y in lat.xy_m)
    vs, cert = certify_and_repair(lat, t, cam, lim)
    assert cert.fraction_seen == 1.0
    _independent_safety(vs, t, lim)
    # the flown path keeps c2 + δ (+ the planners' margin) from a footprint, or c2 above it
    from plan_survey.terrain.checks import PATH_MARGIN_M
    reach = lim.clearance_m + lim.delta_m + PATH_MARGIN_M
    over = np.array([box(30, 20, 50, 40).buffer(reach).contains(Point(x, y))
                     for x, y in vs.xy_m])
    roof = np.array([box(30, 20, 50, 40).contains(Point(x, y)) for x, y in vs.xy_m])
    assert np.all(vs.alt_m[~over] == pytest.approx(10.0))   # the fixed altitude …
    assert np.all(vs.alt_m[roof] >= 12.5 - 1e-9)            # … except over the roof
    assert np.all(vs.alt_m[over] >= 12.5 - 1e-9)            # and within c2 + δ of its edge
