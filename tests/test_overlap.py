"""--overlap FRONT SIDE (issue 14 item 6): rectangle footprints shrunk by the overlaps.

Oracles, built without the planner's rectangle code: the footprints as shapely boxes rotated
with shapely.affinity (the full ones from the camera's footprint size, the shrunk ones from
that × (1 − overlap)); the union of the shrunk ones covers the area, and every two photos
whose shrunk footprints meet overlap, in the footprints' own frame, by at least
side % of the width and front % of the height.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import box
from shapely.ops import unary_union

from plan_survey.cli import main
from plan_survey.errors import InputError
from plan_survey.mission.coverage.rect import certify_rectangles
from plan_survey.mission.vantage.rect_lattice import rect_lattice_vantage_set
from plan_survey.models import Limits, Multirotor, catalogue_camera
from plan_survey.pipeline import certified_rect_vantage_set, plan_survey
from terrain_files import box_m, collection, feature, polygon, write
from test_rect_footprints import _terrain, areas

BASE = catalogue_camera("phantom-4-rtk")


def _with(front, side):
    return BASE.model_copy(update={"overlap_front_pct": front, "overlap_side_pct": side})


def _oracle(vs, front, side):
    full, shrunk = [], []
    for (x, y), h, yaw in zip(vs.xy_m, vs.alt_m, vs.yaw_deg):
        w = h * BASE.sensor_width_mm / BASE.focal_length_mm
        l = h * BASE.sensor_height_mm / BASE.focal_length_mm
        for out, (a, b) in ((full, (w, l)), (shrunk, (w * (1 - side / 100),
                                                      l * (1 - front / 100)))):
            out.append(affinity.rotate(box(x - a / 2, y - b / 2, x + a / 2, y + b / 2), -yaw,
                                       origin=(x, y)))
    return full, shrunk, w, l


def _check_overlaps(vs, front, side, poly):
    full, shrunk, w, l = _oracle(vs, front, side)
    # the shrunk footprints cover the area (up to GEOS rounding)
    assert poly.difference(unary_union(shrunk)).area <= 1e-6 * poly.area
    yaw = float(vs.yaw_deg[0])
    pairs = 0
    for i in range(len(vs)):
        for j in range(i + 1, len(vs)):
            if not shrunk[i].intersects(shrunk[j]):
                continue
            pairs += 1
            both = affinity.rotate(full[i].intersection(full[j]), yaw, origin=(0, 0))
            x0, y0, x1, y1 = both.bounds
            assert x1 - x0 >= side / 100 * w * (1 - 1e-6) - 1e-6
            assert y1 - y0 >= front / 100 * l * (1 - 1e-6) - 1e-6
    return pairs


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(poly=areas(), alt=st.floats(30.0, 120.0), front=st.floats(0.0, 85.0),
       side=st.floats(0.0, 85.0), yaw=st.one_of(st.none(), st.floats(0.0, 359.0)))
def test_overlap_lattice_is_certified_and_neighbours_overlap(poly, alt, front, side, yaw):
    terrain = _terrain(poly)
    cam = _with(front, side)
    vs = rect_lattice_vantage_set(terrain, cam, Limits(altitude_m=alt), yaw_deg=yaw)
    cert = certify_rectangles(vs, terrain, cam)
    assert cert.certified
    assert cert.method == ("exact-rectangle-union-overlap" if cam.has_overlap
                           else "exact-rectangle-union")
    pairs = _check_overlaps(vs, front, side, poly)
    if len(vs) > 1:
        assert pairs >= len(vs) - 1          # the photos' overlap graph can be connected


def test_overlap_needs_more_photos_and_survives_delta():
    terrain = _terrain(box(251000, 6267000, 251400, 6267300))
    lim = Limits(min_alt_m=20, max_alt_m=80)
    plain, _ = certified_rect_vantage_set(terrain, BASE, lim, vehicle=Multirotor(), yaw_deg=0)
    cam = _with(70.0, 60.0)
    vs, cert = certified_rect_vantage_set(terrain, cam, lim, vehicle=Multirotor(), yaw_deg=0)
    assert cert.certified and cert.delta_robust_m == lim.delta_m
    # shrunk by 0.3 × 0.4: at least ~1/0.12 as many photos, give or take the edges
    assert len(vs) > 5 * len(plain)
    _check_overlaps(vs, 70.0, 60.0, terrain.region)
    # a photo δ away (sideways and down) keeps the shrunk cover
    from dataclasses import replace
    rng = np.random.default_rng(2)
    ang = rng.uniform(0, 2 * math.pi, len(vs))
    moved = replace(vs, xy_m=vs.xy_m + lim.delta_m * np.column_stack([np.cos(ang),
                                                                      np.sin(ang)]),
                    alt_m=vs.alt_m - lim.delta_m)
    assert certify_rectangles(moved, terrain, cam).certified


def test_overlap_with_the_cone_footprint_is_refused():
    with pytest.raises(InputError) as e:
        plan_survey(_terrain(box(0, 0, 100, 80)), camera=_with(60.0, 30.0), planner="etsp")
    assert e.value.source == "footprint"


def _small(tmp_path):
    return str(write(tmp_path, collection(feature(polygon(box_m(0, 0, 160, 110))))))


def test_cli_overlap_reports_it(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([_small(tmp_path), "--out", str(out), "--camera", "phantom-4-rtk",
                 "--footprint", "rectangle", "--yaw", "0", "--overlap", "75", "65",
                 "--max-alt", "60", "--planner", "etsp", "--quiet"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["certificate_method"] == "exact-rectangle-union-overlap"
    assert report["coverage_fraction"] == 1.0
    assert (report["camera"]["overlap_front_pct"], report["camera"]["overlap_side_pct"]) == \
        (75.0, 65.0)


@pytest.mark.parametrize("flags", [
    ["--camera", "phantom-4-rtk", "--overlap", "70", "60"],                    # cone footprint
    ["--camera", "phantom-4-rtk", "--footprint", "rectangle", "--overlap", "100", "60"],
    ["--camera", "phantom-4-rtk", "--footprint", "rectangle", "--overlap", "-1", "60"],
    ["--camera", "phantom-4-rtk", "--footprint", "rectangle", "--overlap", "nan", "60"],
])
def test_bad_overlap_exits_2(tmp_path, capsys, flags):
    out = tmp_path / "out"
    assert main([_small(tmp_path), "--out", str(out), "--quiet", *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--overlap" in err[0] and not out.exists()


def test_html_map_draws_rectangle_footprints():
    from shapely.geometry import Polygon
    from plan_survey.io.html_map import map_data
    terrain = _terrain(box(251000, 6267000, 251200, 6267150))
    cam = _with(60.0, 30.0)
    plan = plan_survey(terrain, camera=cam, planner="etsp", footprint="rectangle",
                       yaw_deg=30.0, limits=Limits(max_alt_m=50))
    data = map_data(plan)
    assert len(data["vantage"]) == len(plan.vantage)
    full, _, w, l = _oracle(plan.vantage, 60.0, 30.0)
    for entry, oracle in zip(data["vantage"], full):
        lon, lat = zip(*[(b, a) for a, b in entry["rect"]])
        x, y = terrain.frame.to_local(np.array(lon), np.array(lat))
        drawn = Polygon(np.column_stack([x, y]))
        # the whole footprint (not the overlap-shrunk one), where the oracle puts it
        assert drawn.symmetric_difference(oracle).area <= 1e-3 * oracle.area
        assert drawn.area == pytest.approx(w * l, rel=1e-4)
    # a cone plan keeps its circles
    cone = map_data(plan_survey(terrain, planner="etsp"))
    assert all("rect" not in e for e in cone["vantage"])
