"""Loading terrain GeoJSON: examples, MultiPolygon split, holes, home, obstacles, round trip.

Oracles: the shapes drawn in metres (the examples' generator and tests/terrain_files.py),
geodesic areas and distances from pyproj.Geod (ellipsoidal, no projection involved), and
the UTM areal scale factor from pyproj's own Proj.get_factors.
"""
from __future__ import annotations

import importlib.util
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from geometries import AREAS
from hypothesis import example, given, settings
from hypothesis import strategies as st
from pyproj import Geod, Proj
from shapely.affinity import translate
from shapely.geometry import Point, Polygon
from terrain_files import (
    FRAME,
    box_m,
    collection,
    feature,
    local_xy,
    point,
    polygon,
    ring,
    write,
)

from plan_survey.io.geojson_in import load_terrain, terrain_from_geojson
from plan_survey.terrain.frame import LocalFrame

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
GEOD = Geod(ellps="WGS84")


def _generator():
    spec = importlib.util.spec_from_file_location("make_examples", EXAMPLES / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GEN = _generator()


def _drawn(points_m, origin, holes=()):
    return translate(Polygon(points_m, holes), origin[0], origin[1])


# ------------------------------------------------------------------------------ examples


def test_katoomba_example_is_the_drawn_700x900_shape():
    t = load_terrain(EXAMPLES / "katoomba-700x900.geojson")
    assert t.frame.crs.to_epsg() == 32756  # UTM 56 S for the Blue Mountains
    assert len(t.areas) == 1
    drawn = _drawn(GEN.KATOOMBA_RING, GEN.ORIGIN_M)
    area = t.areas[0]
    assert area.hausdorff_distance(drawn) < 1e-3  # 9 decimals of a degree ~ 0.1 mm
    x0, y0, x1, y1 = area.bounds
    assert x1 - x0 == pytest.approx(700.0, abs=1e-3)
    assert y1 - y0 == pytest.approx(900.0, abs=1e-3)
    assert not area.equals(area.convex_hull)  # the notch makes it concave
    assert area.area < 0.9 * 700 * 900
    # home lies on the southern edge, as drawn
    assert Point(t.home_xy_m).distance(area.exterior) < 1e-3
    assert Point(t.home_xy_m).distance(
        Point(GEN.ORIGIN_M[0] + GEN.KATOOMBA_HOME[0], GEN.ORIGIN_M[1] + GEN.KATOOMBA_HOME[1])
    ) < 1e-3
    assert t.is_flat and t.obstacles == () and t.no_fly == ()


def test_example_area_matches_geodesic_area_times_utm_scale():
    """Independent of our projection code: ellipsoidal area of the lon/lat ring, scaled by
    the UTM areal scale factor at the centroid, equals the planar area in the frame."""
    import json

    data = json.loads((EXAMPLES / "katoomba-700x900.geojson").read_text())
    lonlat = np.array(data["features"][0]["geometry"]["coordinates"][0])
    geodesic_m2 = abs(GEOD.polygon_area_perimeter(lonlat[:, 0], lonlat[:, 1])[0])
    t = load_terrain(EXAMPLES / "katoomba-700x900.geojson")
    factors = Proj(t.frame.crs).get_factors(lonlat[:, 0].mean(), lonlat[:, 1].mean())
    assert t.areas[0].area == pytest.approx(geodesic_m2 * factors.areal_scale, rel=1e-5)


def test_two_areas_multipolygon_is_split_into_disjoint_areas_inside_600x600():
    t = load_terrain(EXAMPLES / "two-areas-600x600.geojson")
    assert len(t.areas) == 2
    a, b = t.areas
    assert a.is_valid and b.is_valid and a.disjoint(b)
    origin = (GEN.ORIGIN_M[0] + 3000.0, GEN.ORIGIN_M[1])
    for got, drawn in zip(t.areas, GEN.TWO_AREAS):
        assert got.hausdorff_distance(_drawn(drawn, origin)) < 1e-3
    x0, y0, x1, y1 = t.region.bounds
    assert (x1 - x0, y1 - y0) == pytest.approx((600.0, 600.0), abs=1e-3)
    # no home feature: home is the first area's centroid (it is convex, so inside)
    c = a.centroid
    assert t.home_xy_m == pytest.approx((c.x, c.y), abs=1e-9)
    assert a.contains(Point(t.home_xy_m))


def test_holed_example_keeps_holes_as_not_surveyed():
    t = load_terrain(EXAMPLES / "holed-area.geojson")
    assert len(t.areas) == 1
    area = t.areas[0]
    assert len(area.interiors) == 2
    origin = (GEN.ORIGIN_M[0], GEN.ORIGIN_M[1] + 4000.0)
    drawn = _drawn(GEN.HOLED_SHELL, origin, GEN.HOLED_HOLES)
    assert area.symmetric_difference(drawn).area < 1.0  # m², 0.1 mm slivers at most
    assert t.area_m2 == pytest.approx(drawn.area, rel=1e-6)
    for hole in GEN.HOLED_HOLES:
        centre = translate(Polygon(hole), *origin).representative_point()
        assert not t.region.contains(centre)
    assert area.contains(Point(t.home_xy_m))


# --------------------------------------------------------------------- features in detail


def test_home_defaults_to_a_point_inside_when_centroid_falls_outside():
    # a U shape: its centroid lies in the gap between the arms
    u = [(0, 0), (300, 0), (300, 300), (200, 300), (200, 100), (100, 100), (100, 300), (0, 300)]
    t = terrain_from_geojson(collection(feature(polygon(u))))
    area = t.areas[0]
    assert not area.contains(area.centroid)
    assert area.contains(Point(t.home_xy_m))


def test_home_may_lie_outside_the_area(tmp_path):
    data = collection(
        feature(polygon(box_m(0, 0, 200, 200)), role="area"),
        feature(point(-500, -50), role="home"),
    )
    t = load_terrain(write(tmp_path, data))
    assert t.home_xy_m == pytest.approx(local_xy(-500, -50), abs=1e-6)
    assert not t.region.contains(Point(t.home_xy_m))


def test_several_area_features_and_default_role(tmp_path):
    data = collection(
        feature(polygon(box_m(0, 0, 100, 100))),  # no role: a polygon is an area
        feature(polygon(box_m(300, 0, 400, 100)), role="area"),
        feature(polygon(box_m(0, 300, 100, 400)), name="no role, other properties"),
    )
    t = load_terrain(write(tmp_path, data))
    assert len(t.areas) == 3
    assert t.area_m2 == pytest.approx(3 * 100 * 100, rel=1e-3)  # UTM scale ~ 1.0004²


def test_overlapping_areas_are_merged_into_disjoint_ones():
    data = collection(
        feature(polygon(box_m(0, 0, 200, 100))),
        feature(polygon(box_m(100, 0, 300, 100))),
        feature(polygon(box_m(500, 0, 600, 100))),
    )
    t = terrain_from_geojson(data)
    assert len(t.areas) == 2
    for i, a in enumerate(t.areas):
        for b in t.areas[i + 1:]:
            assert a.disjoint(b)
    x0, _, x1, _ = max(t.areas, key=lambda p: p.area).bounds
    assert x1 - x0 == pytest.approx(300.0, abs=1e-3)


def test_multipolygon_with_holes_split_and_holes_kept():
    mp = {
        "type": "MultiPolygon",
        "coordinates": [
            [ring(box_m(0, 0, 200, 200)), ring(box_m(50, 50, 100, 100))],
            [ring(box_m(400, 0, 600, 200))],
        ],
    }
    t = terrain_from_geojson(collection(feature(mp, role="area")))
    assert [len(a.interiors) for a in t.areas] == [1, 0]
    assert t.area_m2 == pytest.approx(200 * 200 - 50 * 50 + 200 * 200, rel=1e-3)


def test_obstacles_with_and_without_top_and_no_fly(tmp_path):
    data = collection(
        feature(polygon(box_m(0, 0, 400, 300)), role="area"),
        feature(polygon(box_m(50, 50, 90, 80)), role="obstacle", height_m=12.5),
        feature(polygon(box_m(200, 100, 260, 160)), role="obstacle", height_m=30,
                top=[ring(box_m(215, 115, 245, 145))]),
        # an obstacle standing partly outside the area is fine (it meets the area)
        feature(polygon(box_m(380, 280, 420, 320)), role="obstacle", height_m=0),
        feature(polygon(box_m(300, 0, 350, 50)), role="no-fly"),
        feature(point(0, 0), role="home"),
    )
    t = load_terrain(write(tmp_path, data))
    assert [o.feature_index for o in t.obstacles] == [1, 2, 3]
    assert [o.height_m for o in t.obstacles] == [12.5, 30.0, 0.0]
    plain, frustum, _ = t.obstacles
    assert plain.top.equals(plain.footprint)
    assert frustum.top.area == pytest.approx(30 * 30, rel=1e-3)
    assert frustum.footprint.contains(frustum.top)
    assert len(t.no_fly) == 1
    assert t.no_fly[0].area == pytest.approx(50 * 50, rel=1e-3)
    assert t.home_xy_m == pytest.approx(local_xy(0, 0), abs=1e-6)


def test_top_given_as_polygon_geometry_and_obstacle_in_a_hole():
    data = collection(
        feature(polygon(box_m(0, 0, 400, 300), box_m(100, 100, 200, 200)), role="area"),
        # the hole is a building: it is not surveyed but it still occludes
        feature(polygon(box_m(110, 110, 190, 190)), role="obstacle", height_m=8,
                top=polygon(box_m(120, 120, 180, 180))),
    )
    t = terrain_from_geojson(data)
    (obstacle,) = t.obstacles
    assert obstacle.top.area == pytest.approx(60 * 60, rel=1e-3)
    assert not t.region.intersects(obstacle.footprint.buffer(-1.0))


def test_third_coordinate_is_ignored():
    shell = [p + [950.0] for p in ring(box_m(0, 0, 100, 100))]
    t = terrain_from_geojson(collection(feature({"type": "Polygon", "coordinates": [shell]})))
    assert not t.areas[0].has_z
    assert t.area_m2 == pytest.approx(100 * 100, rel=1e-3)


def test_dem_path_goes_through_the_dem_module(tmp_path, monkeypatch):
    path = write(tmp_path, collection(feature(polygon(box_m(0, 0, 100, 100)))))
    calls = []

    class FakeDem:  # the contract of plan_survey.terrain.dem.Dem that the loader uses
        res_m = 30.0

        def __call__(self, x_m, y_m):
            return np.full(np.shape(x_m), 900.0)

    def load_dem(dem_path, frame, *, area=None):
        calls.append((dem_path, frame, area))
        return FakeDem()

    fake = types.ModuleType("plan_survey.io.dem")
    fake.load_dem = load_dem
    monkeypatch.setitem(sys.modules, "plan_survey.io.dem", fake)
    import plan_survey.io as io_pkg

    monkeypatch.setattr(io_pkg, "dem", fake, raising=False)
    t = load_terrain(path, dem_path="dem.tif")
    assert calls and calls[0][0] == "dem.tif" and calls[0][1] is t.frame
    assert calls[0][2].equals(t.region)  # the DEM reader checks it covers the area
    assert isinstance(t.elevation, FakeDem)  # passed whole: visibility code uses the grid
    assert not t.is_flat and t.dem_resolution_m == 30.0
    assert t.ground_amsl(*local_xy(50, 50)) == pytest.approx(900.0)


# --------------------------------------------------------------------------- round trip


def _geodesic_error_m(lon0, lat0, lon1, lat1) -> float:
    return float(np.max(GEOD.inv(lon0, lat0, lon1, lat1)[2]))


# 30 generated examples, not 100: most of the derandomized ones sit on a zone edge or the
# equator (lon or lat ≈ 0), where the frame asks pyproj's database (~0.2 s each); the
# explicit examples pin both polar fallbacks, the antimeridian, a zone edge and a zone's
# interior, so every kind of frame is still round-tripped with the same 1 cm oracle
@settings(max_examples=30, deadline=None)
@given(
    lon=st.floats(-179.9, 179.9),
    lat=st.floats(-89.5, 89.5),
    dx=st.lists(st.floats(-0.02, 0.02), min_size=1, max_size=8),
    dy=st.lists(st.floats(-0.02, 0.02), min_size=1, max_size=8),
)
@example(lon=10.0, lat=89.5, dx=[0.02, -0.02, 0.0], dy=[0.0, -0.01, 0.02])
@example(lon=-120.0, lat=-89.5, dx=[-0.02, 0.015], dy=[0.02, 0.0])
@example(lon=179.9, lat=12.0, dx=[0.02, -0.02], dy=[0.01, -0.01])
@example(lon=-179.9, lat=-45.0, dx=[-0.02, 0.02], dy=[0.0, 0.02])
@example(lon=6.0, lat=0.01, dx=[-0.02, 0.02, 0.001], dy=[-0.02, 0.02, 0.0])
@example(lon=151.3, lat=-33.7, dx=[0.0, 0.02], dy=[0.0, 0.02])
def test_projection_round_trip_under_1cm(lon, lat, dx, dy):
    """lon/lat -> local metres -> lon/lat returns within 1 cm (geodesic), in every UTM zone
    and in the polar fallback frame."""
    n = min(len(dx), len(dy))
    lons = np.clip(lon + np.array(dx[:n]), -180.0, 180.0)
    lats = np.clip(lat + np.array(dy[:n]), -90.0, 90.0)
    frame = LocalFrame.for_lonlat_bounds(lons.min(), lats.min(), lons.max(), lats.max())
    x, y = frame.to_local(lons, lats)
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(y))
    back_lon, back_lat = frame.to_wgs84(x, y)
    assert _geodesic_error_m(lons, lats, back_lon, back_lat) < 0.01
    # and the metric is real metres: local distances match geodesic ones to UTM scale
    if n >= 2:
        planar = math.hypot(x[1] - x[0], y[1] - y[0])
        geodesic = GEOD.inv(lons[0], lats[0], lons[1], lats[1])[2]
        if geodesic > 1.0:
            assert planar == pytest.approx(geodesic, rel=2e-3)


@settings(max_examples=40, deadline=None)
@given(lon=st.floats(-179.0, 179.0), lat=st.floats(-79.0, 83.0),
       w_deg=st.floats(0.001, 0.05), h_deg=st.floats(0.001, 0.05))
def test_loaded_area_round_trips_to_the_file_coordinates(lon, lat, w_deg, h_deg):
    coords = [[lon, lat], [lon + w_deg, lat], [lon + w_deg, lat + h_deg], [lon, lat + h_deg]]
    coords.append(coords[0])
    t = terrain_from_geojson(
        collection(feature({"type": "Polygon", "coordinates": [coords]}, role="area"))
    )
    xy = np.asarray(t.areas[0].exterior.coords)
    back_lon, back_lat = t.frame.to_wgs84(xy[:, 0], xy[:, 1])
    assert len(xy) == len(coords)
    # every file vertex comes back within 1 cm of some loaded vertex (orientation may differ)
    for a, b in coords:
        assert np.min(GEOD.inv(np.full(len(xy), a), np.full(len(xy), b),
                               back_lon, back_lat)[2]) < 0.01


def test_frame_is_utm_zone_of_the_centre():
    t = terrain_from_geojson(collection(feature(polygon(box_m(0, 0, 100, 100)))))
    assert t.frame.crs.to_epsg() == FRAME.crs.to_epsg() == 32756


@pytest.mark.parametrize("name, geom", AREAS.items(), ids=list(AREAS))
def test_shared_awkward_geometries_load_as_drawn(name, geom):
    """Each shared test geometry (metres), written as lon/lat and loaded, comes back as
    drawn: same polygons, same holes, to a tenth of a millimetre of Hausdorff distance."""
    parts = list(geom.geoms) if hasattr(geom, "geoms") else [geom]
    features = [
        feature(polygon(list(p.exterior.coords)[:-1],
                        *[list(h.coords)[:-1] for h in p.interiors]), role="area")
        for p in parts
    ]
    t = terrain_from_geojson(collection(*features))
    assert len(t.areas) == len(parts)
    for got, drawn in zip(t.areas, parts):
        expected = translate(drawn, *local_xy(0, 0))
        assert len(got.interiors) == len(drawn.interiors)
        assert got.hausdorff_distance(expected) < 1e-4
        assert got.area == pytest.approx(expected.area, rel=1e-6, abs=1e-6)


def test_dem_geotiff_through_the_real_dem_reader(tmp_path):
    """A GeoTIFF (EPSG:4326) whose elevation is a plane in latitude, read through the real
    DEM module: the ground under home equals the plane, to resampling accuracy."""
    pytest.importorskip("plan_survey.io.dem")
    rasterio = pytest.importorskip("rasterio")
    from affine import Affine

    north, west, step_deg, n = -33.69, 150.30, 0.0005, 60
    rows = np.arange(n, dtype=float)[:, None] * np.ones((1, n))
    z = 1000.0 + 2.0 * rows  # 2 m per row, rising southwards; pixel centres at row + 0.5
    dem_path = tmp_path / "plane.tif"
    with rasterio.open(dem_path, "w", driver="GTiff", height=n, width=n, count=1,
                       dtype="float32", crs="EPSG:4326",
                       transform=Affine(step_deg, 0, west, 0, -step_deg, north)) as dst:
        dst.write(z.astype("float32"), 1)
    t = load_terrain(EXAMPLES / "katoomba-700x900.geojson", dem_path=dem_path)
    assert not t.is_flat and t.dem_resolution_m > 0
    _, home_lat = t.frame.to_wgs84(*t.home_xy_m)
    expected = 1000.0 + 2.0 * ((north - float(home_lat)) / step_deg - 0.5)
    assert t.home_ground_amsl_m == pytest.approx(expected, abs=0.5)
