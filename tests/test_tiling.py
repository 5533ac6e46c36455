"""Tiled planning over Dask (issue 16 item 2; docs/tiling.md).

Oracles: the whole area's certificate is recomputed here by the flat certifier on the
union, and independently by dense sampling with a k-d tree (tests/coverage_oracle.py, no
code shared with the certifier); the untiled plan of the same area is the count baseline.
"""
from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from coverage_oracle import terrain_of, uncovered_samples
from plan_survey.mission import tiling
from plan_survey.mission.coverage.flat import certify_flat
from plan_survey.models import Camera, Limits
from plan_survey.pipeline import certified_vantage_set, plan_survey, tiled_vantage_set
from plan_survey.terrain.dem import Dem
from plan_survey.terrain.model import Obstacle

CAMERA = Camera()
LIMITS = Limits(altitude_m=80.0)
AREA = box(0.0, 0.0, 900.0, 900.0)  # four tiles of 450 m, ~200 points in all


@pytest.fixture(scope="module")
def tiled_and_untiled():
    terrain = terrain_of(AREA)
    tiled = tiled_vantage_set(terrain, CAMERA, LIMITS, tile_m=450.0, workers=2,
                              processes=False)
    untiled = certified_vantage_set(terrain, CAMERA, LIMITS)
    return terrain, tiled, untiled


def test_tiled_plan_certifies_the_whole_area_including_the_seams(tiled_and_untiled):
    terrain, (vantage, certificate), _ = tiled_and_untiled
    tiles = vantage.notes["tiling"]["tiles"]
    assert len(tiles) == 4 and all(t["kept"] > 0 for t in tiles)
    assert certificate.certified and certificate.fraction_seen == 1.0
    assert certificate.area_m2 == pytest.approx(AREA.area)   # the whole area's, not a tile's
    # recomputed on the union, and by an oracle sharing no code with the certifier
    assert certify_flat(vantage, terrain, CAMERA).certified
    miss = uncovered_samples(terrain.region, vantage.xy_m, vantage.footprint_radius_m, 2.0)
    assert len(miss) == 0
    # the seams are really crossed: points on both sides of x = 450 and y = 450 near them
    r = float(vantage.footprint_radius_m.max())
    for axis in (0, 1):
        d = vantage.xy_m[:, axis] - 450.0
        assert ((d < 0) & (d > -r)).any() and ((d >= 0) & (d < r)).any()
    # every point over the area, at the altitude asked for
    assert shapely.covers(AREA, shapely.points(vantage.xy_m)).all()
    assert np.all(vantage.alt_m == LIMITS.altitude_m)
    # waypoint separation c1 holds across the seams too
    from scipy.spatial import cKDTree
    assert not cKDTree(vantage.xy_m).query_pairs(LIMITS.separation_m)
    assert vantage.notes["tiling"]["seams"]["close_pairs"] == 0


def test_tiled_count_within_two_percent_of_the_untiled_plan(tiled_and_untiled):
    _, (vantage, _), (untiled, untiled_cert) = tiled_and_untiled
    assert untiled_cert.certified
    assert len(vantage) <= 1.02 * len(untiled), (len(vantage), len(untiled))


def test_seam_repair_fills_a_gap_and_certifies_the_whole_area(tiled_and_untiled):
    """The seam repair on its own: the tiled set with the points near the seam x = 450
    removed is repaired by the existing greedy repair in windows around the gaps, pruned,
    and certified over the whole area (checked again by the sampling oracle)."""
    from dataclasses import replace

    from plan_survey.pipeline import delta_robust_altitude_shift_m

    terrain, (vantage, _), _ = tiled_and_untiled
    r = float(vantage.footprint_radius_m.max())
    keep = np.abs(vantage.xy_m[:, 0] - 450.0) > 0.6 * r
    holed = replace(vantage, xy_m=vantage.xy_m[keep], alt_m=vantage.alt_m[keep],
                    footprint_radius_m=vantage.footprint_radius_m[keep])
    assert not certify_flat(holed, terrain, CAMERA).certified
    shift = delta_robust_altitude_shift_m(CAMERA, LIMITS)
    low = LIMITS.model_copy(update={"altitude_m": LIMITS.altitude_m - shift,
                                    "min_alt_m": LIMITS.min_alt_m - shift,
                                    "max_alt_m": LIMITS.max_alt_m - shift})
    fixed, cert, record = tiling.repair_seams(holed, terrain, CAMERA, LIMITS,
                                              certify=certify_flat, los=False,
                                              low_limits=low)
    assert cert.certified and record["rounds"] >= 1 and record["added"] > 0
    assert certify_flat(fixed, terrain, CAMERA).certified
    assert len(uncovered_samples(terrain.region, fixed.xy_m, fixed.footprint_radius_m,
                                 2.0)) == 0
    # the added points fly at the set's altitude, with its certified radius
    assert np.all(fixed.alt_m == LIMITS.altitude_m)
    assert np.allclose(fixed.footprint_radius_m, vantage.footprint_radius_m[0])
    # a strip's worth of points, not a re-plan: greedy disks in a strip are less dense than
    # the lattice (measured: 24 for the 13 removed), but no more than twice
    assert len(fixed) - len(holed) <= 2 * (len(vantage) - len(holed))


def test_same_seed_same_set_whatever_the_workers():
    import io

    from plan_survey.progress import PlainReporter

    terrain = terrain_of(box(0.0, 0.0, 700.0, 500.0))
    limits = Limits(altitude_m=100.0)
    log = io.StringIO()
    one, _ = tiled_vantage_set(terrain, CAMERA, limits, tile_m=250.0, workers=1,
                               processes=False, progress=PlainReporter(log))
    # progress across tiles: the step's start, its 10 % lines and its end
    lines = log.getvalue().splitlines()
    assert any("vantage tiles: started (6)" in line for line in lines)
    assert any("vantage tiles: 100 % (6/6)" in line for line in lines)
    three, _ = tiled_vantage_set(terrain, CAMERA, limits, tile_m=250.0, workers=3,
                                 processes=False)
    assert len(one.notes["tiling"]["tiles"]) == 6
    assert np.array_equal(one.xy_m, three.xy_m) and np.array_equal(one.alt_m, three.alt_m)


@pytest.mark.slow
def test_seams_repaired_with_obstacles_and_no_fly():
    """Line of sight (obstacles): each tile runs the pipeline's own generator; the seams
    between tiles' independent plans are repaired, and the WHOLE area's line-of-sight
    certificate is 1.0."""
    from plan_survey.mission.coverage.los import certify_los

    area = box(0.0, 0.0, 400.0, 300.0)
    base = terrain_of(area, no_fly=[box(180.0, 120.0, 215.0, 160.0)])
    obstacles = tuple(Obstacle(footprint=box(x, y, x + 12, y + 12), top=box(x, y, x + 12, y + 12),
                               height_m=15.0) for x, y in ((60, 60), (195, 20), (300, 200),
                                                           (140, 230)))
    from dataclasses import replace
    terrain = replace(base, obstacles=obstacles)
    limits = Limits(altitude_m=50.0)
    vantage, certificate = tiled_vantage_set(terrain, CAMERA, limits, tile_m=200.0,
                                             workers=2, processes=False)
    assert len(vantage.notes["tiling"]["tiles"]) == 4
    # the per-tile generator, the seams and their repair: the same with one worker
    again, _ = tiled_vantage_set(terrain, CAMERA, limits, tile_m=200.0, workers=1,
                                 processes=False)
    assert np.array_equal(again.xy_m, vantage.xy_m) and np.array_equal(again.alt_m,
                                                                        vantage.alt_m)
    assert certificate.method == "raster-los" and certificate.certified
    assert certify_los(vantage, terrain, CAMERA).certified
    # the neighbours' overlapping seam points are pruned on the certificate's own raster;
    # tiles of ~5 points still pay for their seams (measured: 19 against 17 untiled)
    untiled, _ = certified_vantage_set(terrain, CAMERA, limits)
    assert vantage.notes["tiling"]["seams"]["seam_pruned"] > 0
    assert len(vantage) <= 1.25 * len(untiled)
    assert not shapely.intersects(terrain.no_fly_union, shapely.points(vantage.xy_m)).any()


def test_tiles_own_the_area_and_carry_what_they_need():
    region = box(0.0, 0.0, 1000.0, 650.0)
    obstacles = [Obstacle(box(900, 600, 910, 610), box(900, 600, 910, 610), 10.0),
                 Obstacle(box(10, 10, 20, 20), box(10, 10, 20, 20), 10.0)]
    dem = Dem.from_function(lambda x, y: 300.0 + 0.01 * x + 0.02 * y,
                            (-200.0, -200.0, 1200.0, 900.0), 10.0)
    from dataclasses import replace
    terrain = replace(terrain_of(region), obstacles=obstacles, elevation=dem,
                      no_fly=[box(480, 300, 520, 340)])
    tiles = tiling.make_tiles(terrain, 400.0, 100.0)
    assert [t.index for t in tiles] == [0, 1, 2, 3, 4, 5]    # 3 columns x 2 rows
    owned = shapely.union_all([t.square for t in tiles])
    assert owned.covers(region)
    seeds = {tiling.tile_seed(0, t.index) for t in tiles}
    assert len(seeds) == len(tiles) and tiling.tile_seed(0, 3) == tiling.tile_seed(0, 3)
    for t in tiles:
        reach = t.square.buffer(100.0 + 100.0, join_style="mitre")
        want = {id(o) for o in obstacles if reach.intersects(o.footprint)}
        have = {id(o) for o in t.terrain.obstacles}
        assert want <= have   # every obstacle near the tile is in its terrain
        assert t.terrain.region.covers(region.intersection(t.square))
        # the cropped DEM answers as the whole one inside the tile's window
        x0, y0, x1, y1 = t.terrain.region.bounds
        xs, ys = np.meshgrid(np.linspace(x0, x1, 7), np.linspace(y0, y1, 7))
        assert np.allclose(t.terrain.ground_amsl(xs, ys), terrain.ground_amsl(xs, ys))
        assert t.terrain.elevation.z_m.size < dem.z_m.size
    # the no-fly zone at the middle meets tiles 1 and 4 (and their neighbours' margins)
    assert all(len(t.terrain.no_fly) == 1 for t in tiles if t.index in (1, 4))


def test_default_tile_holds_a_few_hundred_points():
    side = tiling.default_tile_m(CAMERA, Limits())
    r = CAMERA.footprint_radius_m(120.0)
    per_tile = side ** 2 / (1.5 * np.sqrt(3.0) * r * r)
    assert 250 <= per_tile <= 350


def test_plan_survey_entry_tiled():
    terrain = terrain_of(box(0.0, 0.0, 500.0, 400.0))
    plan = plan_survey(terrain, limits=Limits(altitude_m=100.0), tile_m=250.0, workers=2,
                       processes=False, planner="etsp")
    assert plan.certificate.certified and plan.path_safety.certified
    assert len(plan.vantage.notes["tiling"]["tiles"]) == 4
    # the tour planned per tile on Dask and joined: every vantage point exactly once
    (tour,) = plan.fleet.tours
    assert tour.planner == "etsp-tiled"
    assert sorted(tour.order) == list(range(len(plan.vantage)))
    assert len(plan.missions) == 1


def _cli(tmp_path, name, *extra):
    from plan_survey.cli import main
    from terrain_files import small_area_file

    # about 600 m x 480 m near Katoomba: four tiles of 0.3 km
    area = small_area_file(tmp_path, d=0.0032)
    out = tmp_path / name
    code = main([str(area), "--altitude", "100", "--planner", "etsp", "--quiet",
                 "--out", str(out), *extra])
    return code, out


@pytest.mark.slow
def test_one_and_four_workers_write_identical_files(tmp_path):
    """Through the CLI and its default LocalCluster (worker processes): the same files."""
    code1, out1 = _cli(tmp_path, "w1", "--tile-km", "0.3", "--workers", "1")
    code4, out4 = _cli(tmp_path, "w4", "--tile-km", "0.3", "--workers", "4")
    assert code1 == 0 and code4 == 0
    import json
    report = json.loads((out1 / "report.json").read_text())
    assert report["coverage_fraction"] == 1.0
    assert report["tiling"]["tile_count"] >= 4
    assert report["tiling"]["seams"]["close_pairs"] == 0
    for name in ("uav-1.plan", "uav-1.waypoints"):
        assert (out1 / name).read_bytes() == (out4 / name).read_bytes(), name


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "no-such-host::x"])
def test_bad_scheduler_address_is_one_line_and_exit_2(tmp_path, capfd, address):
    code, out = _cli(tmp_path, "bad", "--tiles", "auto", "--scheduler", address)
    err = capfd.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plan-survey: --scheduler:"), err
    assert "Traceback" not in err and not out.exists()


@pytest.mark.parametrize("flags, flag", [(["--tile-km", "0"], "--tile-km"),
                                         (["--tiles", "off", "--tile-km", "1"], "--tile-km"),
                                         (["--workers", "2"], "--workers"),
                                         (["--tiles", "auto", "--workers", "0"], "--workers")])
def test_bad_tiling_flags(tmp_path, capfd, flags, flag):
    code, out = _cli(tmp_path, "bad", *flags)
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith(f"plan-survey: {flag}:")
    assert not out.exists()


@pytest.mark.parametrize("fleet", ["partition", "shared-loop"])
def test_tiled_tours_for_several_uavs(fleet):
    terrain = terrain_of(box(0.0, 0.0, 500.0, 400.0))
    plan = plan_survey(terrain, limits=Limits(altitude_m=100.0), tile_m=250.0, workers=2,
                       processes=False, planner="etsp", uavs=2, fleet=fleet)
    assert plan.certificate.certified and plan.path_safety.certified
    assert len(plan.missions) == 2 and plan.fleet.mode == fleet
    if fleet == "partition":   # two regions of neighbouring tiles: each point once
        visits = sorted(i for t in plan.fleet.tours for i in t.order)
        assert visits == list(range(len(plan.vantage)))
        assert all(abs(len(t.order) - len(plan.vantage) / 2) <= 1 for t in plan.fleet.tours)
    else:                      # one joined loop, shared
        assert all(sorted(t.order) == list(range(len(plan.vantage)))
                   for t in plan.fleet.tours)


def test_a_running_scheduler_gives_the_same_plan():
    """--scheduler ADDRESS: the same tasks on a cluster started elsewhere (here a scheduler
    and two workers on loopback) give the same set as the default local cluster."""
    import logging

    from distributed import LocalCluster

    terrain = terrain_of(box(0.0, 0.0, 700.0, 500.0))
    limits = Limits(altitude_m=100.0)
    local, _ = tiled_vantage_set(terrain, CAMERA, limits, tile_m=250.0, workers=2,
                                 processes=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp://",
                      host="127.0.0.1", dashboard_address=None,
                      silence_logs=logging.CRITICAL) as cluster:
        remote, cert = tiled_vantage_set(terrain, CAMERA, limits, tile_m=250.0,
                                         scheduler=cluster.scheduler_address)
    assert cert.certified and np.array_equal(remote.xy_m, local.xy_m)


@pytest.mark.slow
def test_tiles_over_a_dem_certify_the_whole_area():
    """A DEM: each tile plans with its cropped DEM window; the whole area's line-of-sight
    certificate (on the full DEM) is 1.0, the count as untiled's within 10 %."""
    from dataclasses import replace

    from plan_survey.mission.coverage.los import certify_los

    dem = Dem.from_function(lambda x, y: 400 + 20 * np.sin(x / 60.0) + 0.05 * y,
                            (-200.0, -200.0, 600.0, 500.0), 5.0)
    terrain = replace(terrain_of(box(0.0, 0.0, 400.0, 300.0)), elevation=dem,
                      dem_resolution_m=5.0)
    limits = Limits(altitude_m=60.0)
    vantage, certificate = tiled_vantage_set(terrain, CAMERA, limits, tile_m=200.0,
                                             workers=2, processes=False)
    assert len(vantage.notes["tiling"]["tiles"]) == 4
    assert certificate.certified and certify_los(vantage, terrain, CAMERA).certified
    untiled, _ = certified_vantage_set(terrain, CAMERA, limits)
    assert len(vantage) <= 1.10 * len(untiled)   # measured: 20 and 20


def test_an_input_error_in_a_worker_process_reaches_the_caller_as_itself():
    import pickle

    from plan_survey.errors import InputError, PathNotCertified
    from plan_survey.mission.dask_map import dask_client, map_in_order
    from plan_survey.pipeline import plan_tile

    for error in (InputError("min_alt_m", "too low", 3), PathNotCertified("uav-1 leg 2", 4)):
        back = pickle.loads(pickle.dumps(error))
        assert type(back) is type(error) and str(back) == str(error)
        assert back.exit_code == error.exit_code and back.__dict__ == error.__dict__
    # a tile whose limits are refused inside the task (min_alt below the δ-robust shift)
    terrain = terrain_of(box(0.0, 0.0, 100.0, 100.0))
    with dask_client(None, 1, processes=True) as client:
        with pytest.raises(InputError) as info:
            map_in_order(plan_tile, [(terrain, CAMERA, Limits(min_alt_m=4.0), "lattice", 0)],
                         client=client)
    assert info.value.source == "min_alt_m" and info.value.exit_code == 2


def test_a_scheduler_without_workers_is_refused(monkeypatch):
    import logging

    from distributed import LocalCluster

    from plan_survey.errors import InputError
    from plan_survey.mission import dask_map

    monkeypatch.setattr(dask_map, "WORKER_WAIT_S", 1.0)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.CRITICAL) as cluster:
        with pytest.raises(InputError, match="has no workers") as info:
            tiled_vantage_set(terrain_of(box(0.0, 0.0, 300.0, 300.0)), CAMERA, LIMITS,
                              tile_m=150.0, scheduler=cluster.scheduler_address)
    assert info.value.source == "scheduler"
