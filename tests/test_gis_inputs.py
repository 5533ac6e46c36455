"""Terrain from the files a GIS crew has: KML, KMZ, shapefiles (plain and zipped), GeoPackage.

Each shipped example (examples/*.geojson) is written at test time in those formats, the
shapefiles and GeoPackages in projected CRSs (MGA zone 56 on GDA94, EPSG:28356; UTM 56 S,
EPSG:32756) so that the reader must reproject, and the loaded Terrain is compared with the
GeoJSON's: the oracle is the GeoJSON loader itself, with geometries equal to 1e-6 m
(Hausdorff distance between the boundaries) in the same local frame. One example is planned
end to end through the CLI from GeoJSON and from each format: same vantage points, same
mission items. Bad files: exit 2, one line on stderr (fd level, so a GDAL message printed
by the C library would show) naming the file, nothing written.
"""
from __future__ import annotations

import json
import random
import shutil
import sqlite3
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np
import pyogrio
import pyogrio.raw
import pytest
import shapely
from pyproj import Transformer
from shapely.geometry import MultiPolygon, Point, Polygon, box, shape

from plan_survey import load_terrain
from plan_survey.cli import main
from plan_survey.errors import InputError

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "examples").glob("*.geojson"))
TOL_M = 1e-6
#: the layer (and zipped shapefile) names that give their features a role
LAYER_OF_ROLE = {"area": "area", "obstacle": "obstacles", "no-fly": "no_fly", "home": "home"}


# ------------------------------------------------------------------------- writing files


def _features(example: Path) -> list[tuple[object, dict]]:
    """(shapely geometry in lon/lat, properties) of each feature; a ``top`` becomes a
    shapely Polygon in lon/lat."""
    out = []
    for f in json.loads(example.read_text())["features"]:
        props = dict(f["properties"])
        if "top" in props:
            top = props["top"]
            props["top"] = shape(top) if isinstance(top, dict) else Polygon(top[0], top[1:])
        out.append((shape(f["geometry"]), props))
    return out


def _projector(crs: str | None):
    if crs is None or crs == "EPSG:4326":
        return lambda g: g
    t = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    return lambda g: shapely.transform(g, lambda xy: np.column_stack(t.transform(xy[:, 0],
                                                                                 xy[:, 1])))


def _write_layer(path: Path, layer: str, feats, crs: str, driver: str,
                 rename: dict | None = None, append_layer: bool = False) -> None:
    """One layer through GDAL (pyogrio.raw.write); ``top`` as WKT in ``crs``; properties
    renamed by ``rename`` (e.g. role -> kind)."""
    proj = _projector(crs)
    rename = rename or {}
    keys = []
    for _, props in feats:
        keys += [k for k in props if k not in keys]
    columns = []
    for k in keys:
        values = []
        for _, props in feats:
            v = props.get(k)
            if k == "top" and v is not None and not isinstance(v, str):
                v = shapely.to_wkt(proj(v), rounding_precision=-1)
            values.append(v)
        if k == "height_m":
            columns.append(np.array([np.nan if v is None else v for v in values], float))
        else:
            columns.append(np.array(values, dtype=object))
    geoms = np.array([shapely.to_wkb(proj(g)) for g, _ in feats], dtype=object)
    points = all(isinstance(g, Point) for g, _ in feats)
    gtype = "Point" if points else ("Polygon" if driver == "ESRI Shapefile" else "Unknown")
    pyogrio.raw.write(str(path), geoms, columns, [rename.get(k, k) for k in keys],
                      layer=layer, driver=driver, geometry_type=gtype, crs=crs)


def _by_role(feats):
    groups: dict[str, list] = {}
    for g, props in feats:
        groups.setdefault(props.get("role", "area"), []).append((g, props))
    return groups


def write_gpkg(example: Path, path: Path, crs="EPSG:32756") -> Path:
    """One layer per role, named by it; no role property (the layer name gives it)."""
    for role, feats in _by_role(_features(example)).items():
        feats = [(g, {k: v for k, v in p.items() if k != "role"}) for g, p in feats]
        _write_layer(path, LAYER_OF_ROLE[role], feats, crs, "GPKG")
    return path


def write_shp(example: Path, path: Path, crs="EPSG:28356") -> Path:
    """All polygons in one shapefile with a role field (a shapefile holds one geometry type:
    the home point is left out)."""
    feats = [(g, p) for g, p in _features(example) if not isinstance(g, Point)]
    _write_layer(path, path.stem, feats, crs, "ESRI Shapefile")
    return path


def write_shp_zip(example: Path, path: Path, crs="EPSG:28356") -> Path:
    """One shapefile per role (area.shp, obstacles.shp, no_fly.shp, home.shp), zipped, no
    role field."""
    work = path.parent / (path.stem + "-parts")
    work.mkdir()
    for role, feats in _by_role(_features(example)).items():
        feats = [(g, {k: v for k, v in p.items() if k != "role"}) for g, p in feats]
        _write_layer(work / f"{LAYER_OF_ROLE[role]}.shp", LAYER_OF_ROLE[role], feats, crs,
                     "ESRI Shapefile")
    with zipfile.ZipFile(path, "w") as z:
        for part in sorted(work.iterdir()):
            z.write(part, part.name)
    shutil.rmtree(work)
    return path


def _kml_coords(coords) -> str:
    return " ".join(f"{x!r},{y!r},0" for x, y in coords)


def _kml_geometry(g) -> str:
    if isinstance(g, Point):
        return f"<Point><coordinates>{g.x!r},{g.y!r}</coordinates></Point>"
    if isinstance(g, MultiPolygon):
        return "<MultiGeometry>" + "".join(_kml_geometry(p) for p in g.geoms) + \
            "</MultiGeometry>"
    inner = "".join(f"<innerBoundaryIs><LinearRing><coordinates>{_kml_coords(r.coords)}"
                    "</coordinates></LinearRing></innerBoundaryIs>" for r in g.interiors)
    return (f"<Polygon><outerBoundaryIs><LinearRing><coordinates>"
            f"{_kml_coords(g.exterior.coords)}</coordinates></LinearRing></outerBoundaryIs>"
            f"{inner}</Polygon>")


def kml_text(feats, folders: bool = True, role_in_data: bool = True) -> str:
    """KML written by hand: a Folder per role (named by it), ExtendedData for the
    properties (``top`` as GeoJSON coordinates text), coordinates at full precision."""
    groups = _by_role(feats) if folders else {"": feats}
    body = []
    for role, items in groups.items():
        marks = []
        for g, props in items:
            data = []
            for k, v in props.items():
                if k == "role" and not role_in_data:
                    continue
                if k == "top":
                    v = json.dumps(shapely.geometry.mapping(v)["coordinates"])
                data.append(f'<Data name="{k}"><value>{escape(str(v))}</value></Data>')
            marks.append(f"<Placemark><ExtendedData>{''.join(data)}</ExtendedData>"
                         f"{_kml_geometry(g)}</Placemark>")
        name = LAYER_OF_ROLE.get(role, "features")
        body.append(f"<Folder><name>{name}</name>{''.join(marks)}</Folder>")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2">'
            f"<Document>{''.join(body)}</Document></kml>\n")


def write_kml(example: Path, path: Path) -> Path:
    path.write_text(kml_text(_features(example)), encoding="utf-8")
    return path


def write_kmz(example: Path, path: Path) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("doc.kml", kml_text(_features(example)))
    return path


WRITERS = {"gpkg": write_gpkg, "shp": write_shp, "zip": write_shp_zip, "kml": write_kml,
           "kmz": write_kmz}


# -------------------------------------------------------------------------------- oracle


def _same_polygon(a, b) -> bool:
    return (shapely.hausdorff_distance(a.boundary, b.boundary) <= TOL_M
            and abs(a.area - b.area) <= 1e-6 * max(a.area, 1.0))


def assert_same_terrain(got, want, *, home: bool = True) -> None:
    assert got.frame.crs == want.frame.crs
    assert len(got.areas) == len(want.areas)
    for a, b in zip(got.areas, want.areas):
        assert _same_polygon(a, b)
    assert len(got.no_fly) == len(want.no_fly)
    for a, b in zip(got.no_fly, want.no_fly):
        assert _same_polygon(a, b)
    assert len(got.obstacles) == len(want.obstacles)
    for a, b in zip(got.obstacles, want.obstacles):
        assert a.height_m == b.height_m
        assert _same_polygon(a.footprint, b.footprint)
        assert _same_polygon(a.top, b.top)
    if home:
        assert Point(got.home_xy_m).distance(Point(want.home_xy_m)) <= TOL_M


def _has_home(example: Path) -> bool:
    return any(isinstance(g, Point) for g, _ in _features(example))


# ------------------------------------------------------------------ every example, every format


@pytest.mark.parametrize("fmt", sorted(WRITERS))
@pytest.mark.parametrize("example", EXAMPLES, ids=[e.stem for e in EXAMPLES])
def test_every_example_in_every_format_loads_as_the_geojson(tmp_path, example, fmt):
    path = WRITERS[fmt](example, tmp_path / f"{example.stem}.{fmt}")
    got = load_terrain(path)
    want = load_terrain(example)
    # the shapefile has no home point: compare home only where both take the default
    assert_same_terrain(got, want, home=fmt != "shp" or not _has_home(example))
    assert got.source == str(path)


def test_reprojection_really_happens(tmp_path):
    """The shapefile's coordinates are metres in EPSG:28356, not degrees: read as lon/lat
    they would be out of range; the loaded areas equal the GeoJSON's (oracle above)."""
    example = REPO / "examples" / "katoomba-700x900.geojson"
    path = write_shp(example, tmp_path / "k.shp")
    _, _, geoms, _ = pyogrio.raw.read(str(path))
    x, y = shapely.get_coordinates(shapely.from_wkb(geoms)).T
    assert x.min() > 1e5 and y.min() > 1e6  # easting, northing in metres
    assert pyogrio.read_info(str(path))["crs"] == "EPSG:28356"
    assert_same_terrain(load_terrain(path), load_terrain(example), home=False)


def test_suffix_that_lies_is_read_by_content(tmp_path):
    example = REPO / "examples" / "holed-area.geojson"
    gpkg = write_gpkg(example, tmp_path / "real.gpkg")
    lying = tmp_path / "terrain.geojson"
    shutil.copy(gpkg, lying)
    assert_same_terrain(load_terrain(lying), load_terrain(example))
    kmz = write_kmz(example, tmp_path / "real.kmz")
    shutil.copy(kmz, tmp_path / "terrain.zip")
    assert_same_terrain(load_terrain(tmp_path / "terrain.zip"), load_terrain(example))
    json_as_kml = tmp_path / "terrain.kml"
    shutil.copy(example, json_as_kml)
    assert_same_terrain(load_terrain(json_as_kml), load_terrain(example))


# ----------------------------------------------------------------- role and height fields


def test_role_and_height_from_custom_fields(tmp_path):
    example = REPO / "examples" / "urban-block.geojson"
    feats = _features(example)
    path = tmp_path / "city.gpkg"
    polys = [(g, p) for g, p in feats if not isinstance(g, Point)]
    homes = [(g, p) for g, p in feats if isinstance(g, Point)]
    rename = {"role": "kind", "height_m": "hoehe"}
    _write_layer(path, "block", polys, "EPSG:32756", "GPKG", rename=rename)
    _write_layer(path, "launch", homes, "EPSG:32756", "GPKG", rename=rename)
    got = load_terrain(path, role_field="kind", height_field="hoehe")
    assert_same_terrain(got, load_terrain(example))
    # the same file read with the default fields: buildings become areas, the point has no role
    with pytest.raises(InputError, match=r"layer 'launch': feature 0: Point feature has no "
                                         r"properties\.role"):
        load_terrain(path)
    # a GeoJSON with the renamed properties, read with the same flags
    data = json.loads(example.read_text())
    for f in data["features"]:
        f["properties"] = {rename.get(k, k): v for k, v in f["properties"].items()}
    gj = tmp_path / "renamed.geojson"
    gj.write_text(json.dumps(data))
    assert_same_terrain(load_terrain(gj, role_field="kind", height_field="hoehe"),
                        load_terrain(example))


def test_kml_heights_are_text_and_read_as_numbers(tmp_path):
    example = REPO / "examples" / "thesis-occlusion-20x20.geojson"
    path = write_kml(example, tmp_path / "t.kml")
    assert '<Data name="height_m"><value>3' in path.read_text()
    got = load_terrain(path)
    assert sorted(o.height_m for o in got.obstacles) == sorted(
        o.height_m for o in load_terrain(example).obstacles)


def test_obstacles_and_no_fly_from_extra_files(tmp_path):
    """urban-block split three ways: area and home in GeoJSON, the buildings in two
    shapefiles (EPSG:28356, no role field, names that are not roles), the courtyard in a KML
    whose features even say role 'area': the flags' roles win."""
    example = REPO / "examples" / "urban-block.geojson"
    feats = _features(example)
    base = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": p, "geometry": shapely.geometry.mapping(g)}
        for g, p in feats if p.get("role") in ("area", "home")]}
    base_path = tmp_path / "block.geojson"
    base_path.write_text(json.dumps(base))
    buildings = [(g, {k: v for k, v in p.items() if k != "role"})
                 for g, p in feats if p.get("role") == "obstacle"]
    _write_layer(tmp_path / "buildings_a.shp", "buildings_a", buildings[:5], "EPSG:28356",
                 "ESRI Shapefile")
    _write_layer(tmp_path / "buildings_b.shp", "buildings_b", buildings[5:], "EPSG:28356",
                 "ESRI Shapefile")
    zones = [(g, {**p, "role": "area"}) for g, p in feats if p.get("role") == "no-fly"]
    (tmp_path / "zones.kml").write_text(kml_text(zones, folders=False))
    got = load_terrain(base_path, obstacles=[tmp_path / "buildings_a.shp",
                                             tmp_path / "buildings_b.shp"],
                       no_fly=tmp_path / "zones.kml")
    assert_same_terrain(got, load_terrain(example))


# ------------------------------------------------------------------------ CLI end to end


def _cli_plan(terrain: Path, out: Path, *extra: str) -> None:
    code = main([str(terrain), "--fov", "90", "--altitude", "120", "--out", str(out),
                 "--quiet", *extra])
    assert code == 0


def _waypoints(out: Path) -> list[list[list[float]]]:
    return [[[float(v) for v in line.split("\t")] for line in p.read_text().splitlines()[1:]]
            for p in sorted(out.glob("uav-*.waypoints"))]


@pytest.fixture(scope="module")
def geojson_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "geojson"
    _cli_plan(REPO / "examples" / "two-areas-600x600.geojson", out)
    return out


@pytest.mark.parametrize("fmt", ["gpkg", "zip", "kmz"])
def test_cli_plan_from_gis_file_equals_the_geojson_plan(tmp_path, geojson_plan, fmt):
    example = REPO / "examples" / "two-areas-600x600.geojson"
    path = WRITERS[fmt](example, tmp_path / f"terrain.{fmt}")
    out = tmp_path / "out"
    _cli_plan(path, out)
    want = json.loads((geojson_plan / "report.json").read_text())
    got = json.loads((out / "report.json").read_text())
    assert got["terrain"] == str(path)
    assert got["vantage_point_count"] == want["vantage_point_count"] > 0
    assert got["area_m2"] == pytest.approx(want["area_m2"], abs=1e-3)
    # vantage points and tours as written in plan.geojson
    gp = json.loads((out / "plan.geojson").read_text())["features"]
    wp = json.loads((geojson_plan / "plan.geojson").read_text())["features"]
    assert [f["geometry"]["type"] for f in gp] == [f["geometry"]["type"] for f in wp]
    for a, b in zip(gp, wp):
        np.testing.assert_allclose(shapely.get_coordinates(shape(a["geometry"])),
                                   shapely.get_coordinates(shape(b["geometry"])),
                                   rtol=0, atol=1e-9)  # degrees: ~0.1 mm
    # every mission item: same command, frame, parameters
    gw, ww = _waypoints(out), _waypoints(geojson_plan)
    assert len(gw) == len(ww) >= 1
    for a, b in zip(gw, ww):
        assert len(a) == len(b) > 2
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=0, atol=1e-7)


# ---------------------------------------------------------------------------- bad input


def _run_bad(capfd, tmp_path, argv, names, match: str) -> None:
    out = tmp_path / "never"
    capfd.readouterr()
    code = main([*map(str, argv), "--out", str(out)])
    cap = capfd.readouterr()
    lines = cap.err.strip().splitlines()
    assert code == 2, cap.err
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"plan-survey: {names}"), lines[0]
    matches = (match,) if isinstance(match, str) else match
    assert any(m in lines[0] for m in matches), lines[0]
    assert "Traceback" not in cap.err and cap.out == ""
    assert not out.exists()


def _square_layer(path: Path, crs, driver="GPKG", xy0=(251000.0, 6267000.0), size=300.0):
    x0, y0 = xy0
    geoms = np.array([shapely.to_wkb(box(x0, y0, x0 + size, y0 + size))], dtype=object)
    pyogrio.raw.write(str(path), geoms, [np.array(["area"], dtype=object)], ["role"],
                      driver=driver, geometry_type="Polygon", crs=crs)
    return path


def _copy_shp(src: Path, dst: Path, prj: str | None) -> Path:
    for ext in (".shp", ".shx", ".dbf"):
        shutil.copy(src.with_suffix(ext), dst.with_suffix(ext))
    if prj is not None:
        dst.with_suffix(".prj").write_text(prj)
    return dst


def _no_layer_gpkg(path: Path) -> Path:
    """A GeoPackage written by GDAL whose only layer was then dropped."""
    _square_layer(path, "EPSG:32756")
    db = sqlite3.connect(path)
    db.executescript(f"DROP TABLE {path.stem}; DELETE FROM gpkg_contents; "
                     "DELETE FROM gpkg_geometry_columns; DELETE FROM gpkg_ogr_contents;")
    db.commit()
    db.close()
    return path


POINTS_ONLY_KML = ('<?xml version="1.0"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
                   "<Folder><name>sites</name><Placemark><Point><coordinates>150.31,-33.71"
                   "</coordinates></Point></Placemark><Placemark><Point><coordinates>"
                   "150.32,-33.71</coordinates></Point></Placemark></Folder></Document></kml>")


def _bad_cases(tmp_path: Path):
    """name -> (file to pass, text the one line must contain)."""
    ok = _square_layer(tmp_path / "ok.shp", "EPSG:28356", driver="ESRI Shapefile")
    assert load_terrain(ok).area_m2 == pytest.approx(90_000.0, rel=1e-3)  # the base is good
    cases = {}
    for suffix in (".gpkg", ".kml", ".kmz", ".shp", ".zip"):
        empty = tmp_path / f"empty{suffix}"
        empty.write_bytes(b"")
        cases[f"empty{suffix}"] = (empty, "file is empty")
    cases["gpkg no layers"] = (_no_layer_gpkg(tmp_path / "none.gpkg"), "has no layers")
    attr = tmp_path / "attr.gpkg"
    pyogrio.raw.write(str(attr), None, [np.array(["x"], dtype=object)], ["name"], driver="GPKG")
    cases["gpkg attribute table only"] = (attr, "has geometry")
    junk = tmp_path / "junk.shp"
    junk.write_bytes(random.Random(7).randbytes(400))
    cases["corrupt shp"] = (junk, "GDAL cannot read it")
    cut = _copy_shp(ok, tmp_path / "cut.shp", (tmp_path / "ok.prj").read_text())
    cut.write_bytes(cut.read_bytes()[:110])
    # GDAL reports the short read, or (depending on its error state) returns no geometry
    cases["truncated shp"] = (cut, ("GDAL cannot read the layer: Error in fread()",
                                    "feature 0: feature has no geometry"))
    no_shx = _copy_shp(ok, tmp_path / "noshx.shp", None)
    no_shx.with_suffix(".shx").unlink()
    cases["shp without shx"] = (no_shx, "GDAL cannot read it")
    pts = tmp_path / "points.kml"
    pts.write_text(POINTS_ONLY_KML)
    cases["kml only points"] = (pts, "Point feature has no properties.role")
    broken = tmp_path / "broken.kml"
    broken.write_text(POINTS_ONLY_KML[:120])
    cases["kml cut short"] = (broken, "GDAL cannot read it")
    cases["shp without prj"] = (_copy_shp(ok, tmp_path / "noprj.shp", None),
                                "has no coordinate reference system")
    cases["unknown crs"] = (_copy_shp(ok, tmp_path / "badprj.shp", 'GEOGCS["nonsense",FOO'),
                            "unknown coordinate reference system")
    local = ('LOCAL_CS["site grid",LOCAL_DATUM["site",0],UNIT["metre",1],'
             'AXIS["X",EAST],AXIS["Y",NORTH]]')
    cases["engineering crs"] = (_copy_shp(ok, tmp_path / "local.shp", local),
                                "cannot be transformed to WGS 84")
    cases["planetary crs"] = (_square_layer(tmp_path / "mars.gpkg", "IAU_2015:49910"),
                              "cannot be transformed to WGS 84")
    cases["unprojectable"] = (_square_layer(tmp_path / "far.gpkg", "EPSG:28356",
                                            xy0=(1e30, 1e30)),
                              "cannot be transformed to WGS 84 lon/lat")
    nohigh = tmp_path / "noheight.gpkg"
    _square_layer(nohigh, "EPSG:28356")
    _write_layer(nohigh, "obstacles", [(box(150.3105, -33.7105, 150.3106, -33.7104), {})],
                 "EPSG:4326", "GPKG")
    cases["obstacle without height"] = (
        Path(f"{nohigh}: layer 'obstacles': feature 0"), "obstacle needs properties.height_m")
    top = tmp_path / "badtop.gpkg"
    _square_layer(top, "EPSG:28356")
    _write_layer(top, "obstacles", [(box(150.3105, -33.7105, 150.3106, -33.7104),
                                     {"height_m": 4.0, "top": "LINESTRING (0 0, 1 1)"})],
                 "EPSG:4326", "GPKG")
    cases["top not a polygon"] = (Path(f"{top}: layer 'obstacles': feature 0"),
                                  "obstacle 'top' must be a Polygon")
    return cases


def test_bad_gis_files_exit_2_with_one_line_naming_the_file(tmp_path, capfd):
    for name, (path, match) in _bad_cases(tmp_path).items():
        file_arg = str(path).split(": layer")[0]
        try:
            _run_bad(capfd, tmp_path, [file_arg], path, match)
        except AssertionError as exc:
            raise AssertionError(f"{name}: {exc}") from None


def test_bad_extra_files_and_flags_name_the_file_or_flag(tmp_path, capfd):
    example = REPO / "examples" / "holed-area.geojson"
    pts = tmp_path / "points.kml"
    pts.write_text(POINTS_ONLY_KML)
    _run_bad(capfd, tmp_path, [example, "--obstacles", pts], Path(f"{pts}: feature 0"),
             "obstacle must be a Polygon or MultiPolygon, not a Point")
    # a no-fly file (a second one, after a good one) covering the whole area
    area = load_terrain(example)
    lon0, lat0, lon1, lat1 = (*area.frame.to_wgs84(*area.region.bounds[:2]),
                              *area.frame.to_wgs84(*area.region.bounds[2:]))
    small = tmp_path / "small.kml"
    small.write_text(kml_text([(box(lon0, lat0, lon0 + 1e-4, lat0 + 1e-4), {})], False))
    cover = tmp_path / "cover.kml"
    cover.write_text(kml_text([(box(lon0 - 0.01, lat0 - 0.01, lon1 + 0.01, lat1 + 0.01), {})],
                              False))
    _run_bad(capfd, tmp_path, [example, "--no-fly", small, "--no-fly", cover],
             Path(f"{cover}: feature 0"), "no-fly zone covers the whole area")
    _run_bad(capfd, tmp_path, [example, "--obstacles", tmp_path / "missing.shp"],
             tmp_path / "missing.shp", "file not found")
    # --height-field reaches the loader: the obstacle's height is looked up under that name
    city = REPO / "examples" / "urban-block.geojson"
    _run_bad(capfd, tmp_path, [city, "--height-field", "storeys_m"], Path(f"{city}: feature 1"),
             "obstacle needs properties.storeys_m")
    _run_bad(capfd, tmp_path, [city, "--role-field", " "], Path("--role-field"),
             "must name a property")
    _run_bad(capfd, tmp_path, [city, "--role-field", "kind"], f"{city}: feature ",
             "feature has no properties.kind")


def test_feature_limit_is_checked_while_reading(tmp_path, monkeypatch):
    """Above MAX_FEATURES the file is refused naming the limit (read stops one past it)."""
    from plan_survey.io import vector_in

    monkeypatch.setattr(vector_in, "MAX_FEATURES", 3)
    path = tmp_path / "many.gpkg"
    squares = [(box(150.31 + k * 1e-3, -33.71, 150.3105 + k * 1e-3, -33.7095), {})
               for k in range(5)]
    _write_layer(path, "area", squares, "EPSG:4326", "GPKG")
    with pytest.raises(InputError, match=r"many\.gpkg: more than 3 features, above the limit"):
        load_terrain(path)
