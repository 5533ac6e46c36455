"""Every kind of bad terrain input raises InputError: one line naming the file, the problem
and (where there is one) the 0-based feature index. Bad files are written into tmp_path."""
from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from terrain_files import box_m, collection, feature, lonlat, point, polygon, ring, write

from plan_survey.errors import InputError
from plan_survey.io.geojson_in import MAX_AREA_KM2, load_terrain, terrain_from_geojson
from plan_survey.terrain.model import Terrain

AREA = feature(polygon(box_m(0, 0, 400, 300)), role="area")
BOWTIE = [(0, 0), (200, 200), (200, 0), (0, 200)]


def _raises(path, *, force=False):
    with pytest.raises(InputError) as info:
        load_terrain(path, force=force)
    err = info.value
    text = str(err)
    assert "\n" not in text, "one line only"
    assert err.source == str(path) and text.startswith(str(path))
    assert err.exit_code == 2
    return err


# (id, file content, words the message must contain, expected feature index)
CASES = [
    ("empty", "", ["empty"], None),
    ("blank", "  \n\t\n", ["empty"], None),
    ("json-array", "[1, 2]", ["not a GeoJSON FeatureCollection", "array"], None),
    ("bare-feature", collection(AREA)["features"][0], ["not a GeoJSON FeatureCollection",
                                                       "'Feature'"], None),
    ("bare-polygon", polygon(box_m(0, 0, 10, 10)), ["not a GeoJSON FeatureCollection"], None),
    ("no-features-list", {"type": "FeatureCollection"}, ["'features'"], None),
    ("no-features", collection(), ["no area"], None),
    ("only-home", collection(feature(point(0, 0), role="home")), ["no area"], None),
    ("only-obstacle", collection(feature(polygon(box_m(0, 0, 9, 9)), role="obstacle",
                                         height_m=3)), ["no area"], None),
    ("linestring-area", collection(
        AREA, feature({"type": "LineString", "coordinates": ring(box_m(0, 0, 9, 9))},
                      role="area")), ["area must be a Polygon or MultiPolygon", "LineString"], 1),
    ("point-area", collection(feature(point(0, 0), role="area")),
     ["area must be a Polygon", "Point"], 0),
    ("no-geometry", collection(AREA, {"type": "Feature", "properties": {}, "geometry": None}),
     ["no geometry"], 1),
    ("not-a-feature", collection(AREA, {"type": "Polygon"}), ["not a GeoJSON Feature"], 1),
    ("self-intersecting", collection(feature(polygon(BOWTIE))), ["self-intersecting"], 0),
    ("self-intersecting-hole", collection(
        AREA, feature(polygon(box_m(500, 0, 900, 400), [(520, 20), (700, 200), (700, 20),
                                                        (520, 200)]))),
     ["hole 1", "self-intersecting"], 1),
    ("ring-level-missing", collection(feature({"type": "Polygon", "coordinates":
                                               ring(box_m(0, 0, 100, 100))})),
     ["not a list of positions", "one level of [] is missing"], 0),
    ("unclosed", collection(feature({"type": "Polygon", "coordinates": [
        ring(box_m(0, 0, 100, 100), close=False)]})), ["not closed"], 0),
    ("too-few-positions", collection(feature({"type": "Polygon", "coordinates": [
        [lonlat(0, 0), lonlat(10, 0), lonlat(0, 0)]]})), ["3 positions", "at least 4"], 0),
    ("zero-area", collection(AREA, feature(polygon([(0, 0), (100, 0), (200, 0)]))),
     ["zero area"], 1),
    ("hole-outside-shell", collection(feature(polygon(box_m(0, 0, 100, 100),
                                                      box_m(200, 200, 250, 250)))),
     ["hole lies outside"], 0),
    ("lon-out-of-range", collection(feature({"type": "Polygon", "coordinates": [
        [[200.0, 10.0], [201.0, 10.0], [201.0, 11.0], [200.0, 10.0]]]})),
     ["out of range", "[200, 10]"], 0),
    ("lat-out-of-range", collection(feature({"type": "Polygon", "coordinates": [
        [[100.0, -95.0], [101.0, -95.0], [101.0, -94.0], [100.0, -95.0]]]})),
     ["out of range", "lat in [-90, 90]"], 0),
    ("lat-lon-swapped", collection(feature({"type": "Polygon", "coordinates": [
        [[b, a] for a, b in ring(box_m(0, 0, 100, 100))]]})), ["lat/lon look swapped"], 0),
    ("not-a-number", collection(feature({"type": "Polygon", "coordinates": [
        [[150.31, -33.71], ["150.32", -33.71], [150.32, -33.70], [150.31, -33.71]]]})),
     ["not a finite number"], 0),
    ("short-position", collection(AREA, feature(
        {"type": "Point", "coordinates": [150.31]}, role="home")), ["[lon, lat]"], 1),
    ("unknown-role", collection(AREA, feature(polygon(box_m(10, 10, 20, 20)),
                                              role="building")),
     ["unknown role 'building'", "area, obstacle, no-fly, home"], 1),
    ("misspelt-role", collection(AREA, feature(polygon(box_m(10, 10, 20, 20)),
                                               role="No_Fly")),
     ["unknown role 'No_Fly'", "did you mean 'no-fly'?"], 1),
    ("point-without-role", collection(AREA, feature(point(5, 5))), ["no properties.role",
                                                                   "home"], 1),
    ("obstacle-no-height", collection(AREA, feature(polygon(box_m(10, 10, 20, 20)),
                                                    role="obstacle")), ["height_m"], 1),
    ("obstacle-negative-height", collection(AREA, feature(polygon(box_m(10, 10, 20, 20)),
                                                          role="obstacle", height_m=-4)),
     ["height_m is -4", ">= 0"], 1),
    ("obstacle-text-height", collection(AREA, feature(polygon(box_m(10, 10, 20, 20)),
                                                      role="obstacle", height_m="tall")),
     ["height_m", "not a finite number"], 1),
    ("obstacle-outside", collection(AREA, AREA, feature(polygon(box_m(900, 900, 950, 950)),
                                                        role="obstacle", height_m=5)),
     ["outside every area"], 2),
    ("top-outside-footprint", collection(AREA, feature(
        polygon(box_m(10, 10, 50, 50)), role="obstacle", height_m=5,
        top=[ring(box_m(40, 40, 70, 70))])), ["top face", "not inside its footprint"], 1),
    ("top-self-intersecting", collection(AREA, feature(
        polygon(box_m(0, 0, 250, 250)), role="obstacle", height_m=5,
        top=[ring([(10, 10), (200, 200), (200, 10), (10, 200)])])),
     ["top face", "self-intersecting"], 1),
    ("no-fly-covers-area", collection(AREA, feature(polygon(box_m(-10, -10, 410, 310)),
                                                    role="no-fly")),
     ["no-fly zone covers the whole area", "feature 0"], 1),
    ("no-fly-zones-cover-area", collection(
        AREA, feature(polygon(box_m(-10, -10, 210, 310)), role="no-fly"),
        feature(polygon(box_m(200, -10, 410, 310)), role="no-fly")),
     ["no-fly zones together cover the whole area"], 0),
    ("home-out-of-range", collection(AREA, feature(
        {"type": "Point", "coordinates": [150.31, -133.7]}, role="home")),
     ["home", "out of range", "lat in [-90, 90]"], 1),
    ("home-swapped", collection(AREA, feature(
        {"type": "Point", "coordinates": [-33.71, 150.31]}, role="home")),
     ["home", "out of range", "lat/lon look swapped"], 1),
    ("home-not-a-point", collection(AREA, feature(polygon(box_m(0, 0, 5, 5)), role="home")),
     ["home must be a Point"], 1),
    ("two-homes-one-place", collection(AREA, feature(point(0, 0), role="home"),
                                       feature(point(0, 0.2), role="home")),
     ["home points", "features 1 and 2", "less than 1 m apart"], 2),
    ("other-crs", dict(collection(AREA), crs={"type": "name", "properties": {
        "name": "urn:ogc:def:crs:EPSG::28356"}}), ["WGS84", "28356"], None),
    ("properties-not-object", collection(
        {"type": "Feature", "properties": [1], "geometry": polygon(box_m(0, 0, 9, 9))}),
     ["'properties' must be an object"], 0),
]


@pytest.mark.parametrize("content, words, index", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_file_gives_one_clear_line(tmp_path, content, words, index):
    err = _raises(write(tmp_path, content))
    for word in words:
        assert word in err.problem, (word, str(err))
    assert err.feature_index == index
    if index is not None:
        assert f": feature {index}: " in str(err)


def test_missing_file(tmp_path):
    err = _raises(tmp_path / "nowhere.geojson")
    assert "file not found" in err.problem and err.feature_index is None


def test_directory_instead_of_file(tmp_path):
    err = _raises(tmp_path)
    assert "directory" in err.problem


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.geojson"
    path.write_bytes('{"type": "FeatureCollection", "name": "Kat\u00f6mba"}'.encode("latin-1"))
    assert "UTF-8" in _raises(path).problem


def test_invalid_json_names_line_and_column(tmp_path):
    text = json.dumps(collection(AREA), indent=1).splitlines()
    assert text[2].endswith("[")  # line 3 opens the features array
    text.insert(3, "  @,")  # line 4: a stray character where a value must be, column 3
    err = _raises(write(tmp_path, "\n".join(text)))
    assert err.problem.startswith("invalid JSON at line 4 column 3")


def test_trailing_comma_json(tmp_path):
    err = _raises(write(tmp_path, '{"type": "FeatureCollection", "features": [],}'))
    assert "invalid JSON at line 1 column" in err.problem


def _square_km(side_km: float):
    side_m = side_km * 1000.0
    return feature(polygon(box_m(0, 0, side_m, side_m)), role="area")


def test_area_above_limit_needs_force(tmp_path):
    side_km = 51.0  # 2,601 km² (UTM scale adds ~0.07 %)
    assert side_km ** 2 > MAX_AREA_KM2
    path = write(tmp_path, collection(_square_km(side_km)))
    err = _raises(path)
    assert "use --force" in err.problem and "2,500 km²" in err.problem
    assert err.feature_index == 0
    terrain = load_terrain(path, force=True)
    assert terrain.area_m2 / 1e6 == pytest.approx(side_km ** 2, rel=2e-3)


def test_area_just_below_limit_loads(tmp_path):
    path = write(tmp_path, collection(_square_km(49.9)))
    assert load_terrain(path).area_m2 / 1e6 < MAX_AREA_KM2


def test_several_areas_above_limit_together(tmp_path):
    a = feature(polygon(box_m(0, 0, 36000, 36000)), role="area")  # 1,296 km² each
    b = feature(polygon(box_m(40000, 0, 76000, 36000)), role="area")
    err = _raises(write(tmp_path, collection(a, b)))
    assert "use --force" in err.problem
    assert err.feature_index is None  # no single feature is to blame


def test_no_fly_covering_one_of_two_areas(tmp_path):
    other = feature(polygon(box_m(1000, 0, 1100, 100)), role="area")
    nofly = feature(polygon(box_m(990, -10, 1110, 110)), role="no-fly")
    err = _raises(write(tmp_path, collection(AREA, other, nofly)))
    assert "feature 1" in err.problem and err.feature_index == 2


def test_partial_no_fly_and_outside_home_are_fine(tmp_path):
    data = collection(AREA, feature(polygon(box_m(-10, -10, 200, 310)), role="no-fly"),
                      feature(point(-300, -300), role="home"))
    terrain = load_terrain(write(tmp_path, data))
    assert len(terrain.no_fly) == 1


# ------------------------------------------------------------------------------- fuzzing

_json = st.recursive(
    st.none() | st.booleans() | st.integers(-400, 400) | st.floats(allow_nan=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=5), inner,
                                                               max_size=4),
    max_leaves=20,
)


def _mostly(good, bad, tenths_good: int = 8):
    """``good`` about tenths_good/10 of the time, else ``bad``: fuzz deep, not just the top."""
    return st.integers(0, 9).flatmap(lambda k: good if k < tenths_good else bad)


_near = st.tuples(st.floats(150.300, 150.304), st.floats(-33.704, -33.700)).map(list)
_ring = st.lists(_near, min_size=0, max_size=6).map(lambda r: r + r[:1] if r else r)
_square = st.just(ring(box_m(0, 0, 400, 300)))
_poly_coords = st.lists(_mostly(_ring, _square, 6), min_size=1, max_size=3)
_coords = _mostly(_poly_coords, st.one_of(st.lists(_poly_coords, max_size=2), _near, _json))
_geometry = _mostly(st.fixed_dictionaries({
    "type": st.sampled_from(["Polygon", "Polygon", "MultiPolygon", "Point", "LineString"]),
    "coordinates": _coords}), _json, 9)
_properties = _mostly(st.fixed_dictionaries({
    "role": st.sampled_from(["area", "obstacle", "obstacle", "no-fly", "home", "x", None]),
    "height_m": _mostly(st.floats(-5, 50), _json),
    "top": st.one_of(st.none(), _poly_coords, _json)}), _json, 9)
_feature = _mostly(st.fixed_dictionaries(
    {"type": st.just("Feature"), "properties": _properties, "geometry": _geometry}), _json, 9)
_document = _mostly(st.builds(
    lambda extra, first: collection(*([AREA] if first else []), *extra),
    st.lists(_feature, max_size=4), st.booleans()), _json, 9)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_document)
def test_any_json_document_gives_a_terrain_or_one_input_error(doc):
    """Whatever the structure, the loader never fails with anything but InputError."""
    try:
        terrain = terrain_from_geojson(doc, source="fuzz.geojson")
    except InputError as err:
        assert "\n" not in str(err) and str(err).startswith("fuzz.geojson")
    else:
        assert isinstance(terrain, Terrain) and terrain.areas
        assert all(a.is_valid and a.area > 0 for a in terrain.areas)
