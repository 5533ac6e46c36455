"""Planned paths are safe end to end: the pipeline repairs what its tour planners cut
through, the written `.waypoints` pass an independent dense check, and what cannot be made
safe ends in exit 3 with nothing written.

The dense check (``dense_unsafe``) re-reads the QGC WPL 110 text itself, rebuilds the legs as
autopilots fly them (vertical take-off over home, straight legs, RTL straight home at the last
altitude) and samples them every 10 cm against the footprints and no-fly polygons.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from plan_survey import write_plan
from plan_survey.cli import main
from plan_survey.errors import PathNotCertified
from plan_survey.models import Camera, Limits, Multirotor
from plan_survey.pipeline import plan_survey

from occlusion_cases import EXAMPLES, terrain

STEP_M = 0.1


def read_wpl(path: Path) -> list[list[float]]:
    rows = []
    for line in Path(path).read_text().splitlines()[1:]:
        f = line.split("\t")
        rows.append([float(v) for v in f])
    return rows


def flown_legs(rows, t) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """(a, b, kind) in local x, y and altitude above home ground (flat terrains)."""
    hx, hy = t.home_xy_m
    legs, pos = [], None
    for r in rows[1:]:                        # line 0 is home
        cmd, frame = int(r[3]), int(r[2])
        if cmd == 22:                         # NAV_TAKEOFF: vertical over home, or a fixed
            x, y = t.frame.to_local(r[9], r[8])   # wing's straight climb to its position
            pos = np.array([float(x), float(y), r[10]]) if r[8] or r[9] else \
                np.array([hx, hy, r[10]])
            legs.append((np.array([hx, hy, 0.0]), pos, "takeoff"))
        elif cmd == 21:                       # NAV_LAND: a fixed wing's straight glide
            x, y = t.frame.to_local(r[9], r[8])
            legs.append((pos, np.array([float(x), float(y), 0.0]), "landing"))
        elif cmd == 16:
            assert frame in (3, 6), frame     # relative to home
            x, y = t.frame.to_local(r[9], r[8])
            q = np.array([float(x), float(y), r[10]])
            legs.append((pos, q, "leg"))
            pos = q
        elif cmd == 20:                       # RTL: straight home at the last altitude
            legs.append((pos, np.array([hx, hy, pos[2]]), "return"))
    return legs


def dense_unsafe(legs, t, lim: Limits) -> list[str]:
    bad = []
    for k, (a, b, kind) in enumerate(legs):
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / STEP_M)) + 1)
        p = a[None] + (b - a)[None] * np.linspace(0, 1, n)[:, None]
        pts = shapely.points(p[:, :2])
        for j, zone in enumerate(t.no_fly):
            if np.any(shapely.distance(pts, zone) < lim.delta_m - 0.02):
                bad.append(f"leg {k} ({kind}) in no-fly {j}")
        for j, ob in enumerate(t.obstacles):
            d = shapely.distance(pts, ob.footprint)
            if np.any((d < lim.clearance_m + lim.delta_m - 0.02)
                      & (p[:, 2] < ob.height_m + lim.clearance_m - 0.02)):
                bad.append(f"leg {k} ({kind}) at obstacle {j}")
        if kind not in ("takeoff", "landing") and np.any(p[:, 2] < lim.clearance_m - 0.02):
            bad.append(f"leg {k} ({kind}) near the ground")
    return bad


def block_with_strip(home=(20.0, 60.0)):
    """A 220 m x 120 m block: two buildings, and a no-fly strip that splits it but for a
    gap along the south edge."""
    area = box(0, 0, 220, 120)
    buildings = [(box(40, 70, 70, 100), None, 30.0), (box(150, 20, 175, 45), None, 22.0)]
    strip = box(100, 20, 112, 120)
    return terrain(area, buildings, no_fly=(strip,), home=home)


FAST = dict(camera=Camera(fov_deg=90), limits=Limits(max_alt_m=60))


@pytest.mark.parametrize("uavs,fleet", [(1, "shared-loop"), (2, "shared-loop"),
                                         (2, "partition")])
def test_no_fly_strip_forces_detours_and_certifies(uavs, fleet, tmp_path):
    t = block_with_strip()
    raw = plan_survey(t, uavs=uavs, fleet=fleet, repair_paths=False,
                      require_safe_path=False, **FAST)
    plan = plan_survey(t, uavs=uavs, fleet=fleet, **FAST)
    assert plan.path_safety.certified
    # the unrepaired tours of the same vantage set do cut the strip or a building
    assert not raw.path_safety.certified
    repairs = [tour.path_repair for tour in plan.tours]
    assert any(r and (r["detours"] or r["climbs"]) for r in repairs)
    write_plan(plan, tmp_path)
    page = (tmp_path / "plan.html").read_text()
    assert 'id="path-safety">certified safe' in page and "worst-leg" in page
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["path_safety"]["certified"] and report["path_safety"]["unsafe_legs"] == 0
    for m in plan.missions:
        legs = flown_legs(read_wpl(tmp_path / f"uav-{m.uav_id}.waypoints"), t)
        assert dense_unsafe(legs, t, plan.limits) == []
    # repaired time is in the tour time
    for tour, r in zip(plan.tours, repairs):
        if r:
            assert r["added_time_s"] > 0


def test_dense_oracle_sees_what_the_planner_cut(tmp_path):
    """The oracle itself can fail: on the unrepaired plan it finds the unsafe legs."""
    t = block_with_strip()
    raw = plan_survey(t, repair_paths=False, require_safe_path=False, **FAST)
    write_plan(raw, tmp_path)
    legs = flown_legs(read_wpl(tmp_path / "uav-1.waypoints"), t)
    assert dense_unsafe(legs, t, raw.limits) != []


def test_enclosed_home_is_exit_3_and_nothing_written(tmp_path):
    """Home in a courtyard ringed by a no-fly zone: no safe path out of it."""
    ring = box(0, 0, 60, 60).difference(box(20, 20, 40, 40))
    t = terrain(box(100, 0, 250, 120), no_fly=(ring,), home=(30.0, 30.0))
    with pytest.raises(PathNotCertified) as exc:
        plan_survey(t, **FAST)
    assert "no-fly zone 0" in str(exc.value)
    assert "uav-1" in str(exc.value)


def _geojson(t, path: Path, *, home_xy):
    def ring(r):
        x, y = r.coords.xy
        lon, lat = t.frame.to_wgs84(np.asarray(x), np.asarray(y))
        return [list(map(float, p)) for p in zip(lon, lat)]

    def rings(poly):
        return [ring(poly.exterior)] + [ring(h) for h in poly.interiors]
    feats = [{"type": "Feature", "properties": {"role": "area"},
              "geometry": {"type": "Polygon", "coordinates": rings(a)}} for a in t.areas]
    for z in t.no_fly:
        feats.append({"type": "Feature", "properties": {"role": "no-fly"},
                      "geometry": {"type": "Polygon", "coordinates": rings(z)}})
    for ob in t.obstacles:
        feats.append({"type": "Feature", "properties": {"role": "obstacle",
                                                         "height_m": ob.height_m},
                      "geometry": {"type": "Polygon", "coordinates": rings(ob.footprint)}})
    hlon, hlat = t.frame.to_wgs84(*home_xy)
    feats.append({"type": "Feature", "properties": {"role": "home"},
                  "geometry": {"type": "Point", "coordinates": [float(hlon), float(hlat)]}})
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))


def test_cli_enclosed_home_exit_3(tmp_path, capsys):
    ring = Polygon([(0, 0), (60, 0), (60, 60), (0, 60)], [[(20, 20), (40, 20), (40, 40),
                                                           (20, 40)]])
    t = terrain(box(100, 0, 250, 120), no_fly=(ring,), home=(30.0, 30.0))
    src = tmp_path / "enclosed.geojson"
    _geojson(t, src, home_xy=(30.0, 30.0))
    out = tmp_path / "out"
    code = main([str(src), "--fov", "90", "--max-alt", "60", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert "flight path not certified safe" in err and "no-fly zone" in err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
@pytest.mark.parametrize("extra", [["--fov", "90", "--max-alt", "60"], []])
def test_shipped_urban_example_certified_and_dense_check_agrees(extra, tmp_path):
    out = tmp_path / "out"
    code = main([str(EXAMPLES / "urban-block.geojson"), *extra, "--out", str(out), "--quiet"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["path_safety"]["certified"] is True
    assert report["path_safety"]["min_clearance_m"] >= 3.0 - 1e-6
    from plan_survey.io.geojson_in import load_terrain
    t = load_terrain(str(EXAMPLES / "urban-block.geojson"))
    lim = Limits(**report["limits"])
    legs = flown_legs(read_wpl(out / "uav-1.waypoints"), t)
    assert dense_unsafe(legs, t, lim) == []


@pytest.mark.slow
@pytest.mark.parametrize("extra", [["--fov", "90", "--max-alt", "60"], [],
                                   ["--uavs", "2"], ["--uavs", "2", "--fleet", "partition"]])
def test_shipped_urban_example_fixed_wing_certified_and_dense_check_agrees(extra, tmp_path):
    """A plane of ρ = 57 m in a 240 m x 180 m block with a no-fly zone 20 m from home: it is
    launched on a heading whose straight climb-out clears the buildings, its tours start and
    end on top of that climb, and it lands along the same line; every leg is certified."""
    out = tmp_path / "out"
    code = main([str(EXAMPLES / "urban-block.geojson"), "--vehicle", "fixed-wing", *extra,
                 "--out", str(out), "--quiet"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["path_safety"]["certified"] is True
    from plan_survey.io.geojson_in import load_terrain
    t = load_terrain(str(EXAMPLES / "urban-block.geojson"))
    lim = Limits(**report["limits"])
    for uav in report["uavs"]:
        rows = read_wpl(out / f"uav-{uav['id']}.waypoints")
        assert int(rows[1][3]) == 22 and int(rows[-1][3]) == 21   # take-off ... land
        legs = flown_legs(rows, t)
        assert legs[0][1][:2] == pytest.approx(legs[-1][0][:2], abs=0.5)  # glide retraces it
        assert dense_unsafe(legs, t, lim) == []


def test_dem_ridge_between_vantage_points_forces_a_raised_leg():
    """Two areas either side of a ridge that rises above the survey band: the leg across it
    is climbed over, and the certificate (DEM cell maxima) agrees."""
    from plan_survey.terrain.dem import Dem
    from plan_survey.mission.safety.repair import KeepOut, check_leg, repair_tour
    from plan_survey.mission.types import Tour, TourWaypoint

    ridge = lambda x, y: 100.0 + 50.0 * np.exp(-((x - 100.0) / 10.0) ** 2)  # noqa: E731
    dem = Dem.from_function(ridge, (-50, -50, 250, 250), 5.0)
    t = terrain(box(0, 0, 200, 100), dem=dem, home=(20.0, 50.0))
    lim = Limits(max_alt_m=120)
    ko = KeepOut.build(t, Multirotor(), lim)
    wps = [TourWaypoint(x_m=30.0, y_m=50.0, alt_m=25.0, vantage_index=0),
           TourWaypoint(x_m=170.0, y_m=50.0, alt_m=25.0, vantage_index=1)]
    path = np.array([[20.0, 50, 25], [30, 50, 25], [170, 50, 25], [20, 50, 25]])
    tour = Tour(path_m=path, waypoints=wps, order=[0, 1], length_m=300.0, time_s=60.0,
                planner="test")
    a = np.array([30.0, 50, 125.0])
    b = np.array([170.0, 50, 125.0])
    assert check_leg(a, b, ko).terrain
    fixed, rep = repair_tour(tour, t.home_xy_m, ko, Multirotor())
    assert rep.climbs >= 1 and not rep.unrepaired
    assert fixed.time_s > tour.time_s
    from plan_survey.mission.items import build_missions
    from plan_survey.mission.safety.certificate import certify_paths
    before = certify_paths(build_missions([tour], t, Multirotor(), lim), t, Multirotor(), lim)
    after = certify_paths(build_missions([fixed], t, Multirotor(), lim), t, Multirotor(), lim)
    assert not before.certified and any(v.hazard == "terrain" for v in before.violations)
    assert after.certified


def test_flown_track_check_against_a_building_and_a_zone():
    """The simulator's sample-wise check: a track through a roof or a no-fly zone fails it,
    one that keeps c2 - δ passes; the numbers are plain distances."""
    from plan_survey.mission.safety.certificate import certify_flown_tracks

    t = block_with_strip()
    lim = Limits()
    x = np.linspace(0, 90, 200)
    clear = np.column_stack([x, np.full_like(x, 85.0), np.full_like(x, 34.0)])  # 4 m over roof
    low = clear.copy()
    low[:, 2] = 30.5                                       # 0.5 m over the 30 m roof: < c2 - δ
    through = np.column_stack([np.linspace(90, 130, 50), np.full(50, 60.0), np.full(50, 50.0)])
    ok = certify_flown_tracks([clear], t, lim)
    assert ok["certified"] and ok["min_clearance_m"] == pytest.approx(4.0, abs=1e-6)
    bad = certify_flown_tracks([low], t, lim)
    assert not bad["certified"] and bad["min_clearance_m"] == pytest.approx(0.5, abs=1e-6)
    zone = certify_flown_tracks([through], t, lim)
    assert not zone["certified"] and zone["worst_sample"]["no_fly"]


@pytest.mark.slow
def test_simulated_flight_keeps_clear_of_buildings_and_the_strip(tmp_path):
    t = block_with_strip()
    src = tmp_path / "block.geojson"
    _geojson(t, src, home_xy=t.home_xy_m)
    out = tmp_path / "out"
    code = main([str(src), "--fov", "90", "--max-alt", "60", "--uavs", "2", "--simulate",
                 "--speedup", "200", "--out", str(out), "--quiet"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    flown = report["flown"]["path_safety"]
    lim = Limits(**report["limits"])
    assert flown["certified"] and flown["samples_checked"] > 1000
    assert flown["min_clearance_m"] >= lim.clearance_m - lim.delta_m


def test_link_timeout_reaches_the_simulator(tmp_path, capsys):
    """--link-timeout bounds the simulator's uploads too: a deadline no upload can meet ends
    the run with exit 4 naming the vehicle, and nothing is written."""
    t = block_with_strip()
    src = tmp_path / "block.geojson"
    _geojson(t, src, home_xy=t.home_xy_m)
    out = tmp_path / "out"
    code = main([str(src), "--fov", "90", "--max-alt", "60", "--simulate",
                 "--link-timeout", "0.001", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 4, err
    assert "uav-1" in err and "deadline" in err and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def test_partition_parts_are_repaired_before_the_split_is_chosen(monkeypatch):
    """The partition repairs each candidate's parts before comparing the splits, so its
    tours need nothing from the pipeline's own repair: with that repair switched off the
    independent path certificate still holds."""
    import plan_survey.pipeline as pipeline
    monkeypatch.setattr(pipeline, "repair_fleet", lambda fleet_plan, *a, **k: fleet_plan)
    plan = plan_survey(block_with_strip(), uavs=2, fleet="partition", **FAST)
    assert plan.path_safety.certified
    assert any(t.path_repair and (t.path_repair["detours"] or t.path_repair["climbs"])
               for t in plan.tours)


def test_partition_returns_the_finished_parts():
    """``finish_part`` is applied to every part of every candidate, and what it returns is
    what the partition compares and returns: a constant added to every part's time moves
    the chosen makespan by exactly that constant."""
    from dataclasses import replace

    from plan_survey.mission.fleet import partition
    from plan_survey.mission.tours.registry import resolve_planner
    vehicle = Multirotor()
    lim = Limits()
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0, 300, 14), rng.uniform(0, 200, 14),
                           np.full(14, 50.0)])
    home = np.array([0.0, 0.0, 0.0])
    _, plan_one = resolve_planner(vehicle, "etsp")
    seen = []

    def finish(tour, part_points_m):
        seen.append(len(part_points_m))
        return replace(tour, time_s=tour.time_s + 7.0)
    plain = partition(pts, home, 2, plan_one, vehicle, lim)
    finished = partition(pts, home, 2, plan_one, vehicle, lim, finish_part=finish)
    assert finished.revisit_period_s == pytest.approx(plain.revisit_period_s + 7.0)
    assert len(seen) >= 2 and sum(seen) % 14 == 0     # whole candidates, every part
    assert sorted(i for t in finished.tours for i in t.order) == list(range(14))
