"""Hostile and near-legal input (issue 12, items 3, 7, 8, 11): every case ends with exit 2,
exactly one line on stderr naming the file or flag and the problem, no traceback, nothing
written; the size limits are checked before memory is spent (proved under RLIMIT_AS in a
subprocess); and what should be accepted is, with a free default home and δ-derived margins.

Terrain files are drawn in metres near Katoomba (tests/terrain_files.py); DEMs are written
with rasterio into tmp_path.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import rasterio
from rasterio.transform import Affine, from_origin
from shapely.geometry import Point
from terrain_files import box_m, collection, feature, lonlat, point, polygon, write

from plan_survey.cli import main
from plan_survey.io.geojson_in import HOME_MARGIN_M, load_terrain

AREA = feature(polygon(box_m(0, 0, 400, 300)), role="area")
SMALL = feature(polygon(box_m(0, 0, 100, 80)), role="area")
FAST = ["--fov", "90", "--altitude", "60", "--planner", "etsp"]


def _with_number(doc: dict, literal: str, where) -> str:
    """JSON text of ``doc`` with the value at path ``where`` replaced by ``literal`` verbatim
    (numbers json.dumps cannot write: 401 or 5000 digits)."""
    doc = json.loads(json.dumps(doc))
    node = doc
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = "@@N@@"
    return json.dumps(doc).replace('"@@N@@"', literal)


def _dem(tmp_path: Path, name: str, z, crs, transform, **kw) -> Path:
    path = tmp_path / name
    z = np.asarray(z, np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0],
                       count=1, dtype="float32", crs=crs, transform=transform, **kw) as dst:
        dst.write(z, 1)
    return path


def _empty_dem(tmp_path: Path, name: str, width: int, height: int, transform) -> Path:
    """A sparse tiled GeoTIFF: the header says width × height, the file holds no tiles."""
    path = tmp_path / name
    with rasterio.open(path, "w", driver="GTiff", width=width, height=height, count=1,
                       dtype="float32", crs="EPSG:4326", transform=transform, tiled=True,
                       blockxsize=4096, blockysize=4096, sparse_ok=True, compress="deflate",
                       BIGTIFF="YES"):
        pass
    return path


LON0, LAT0 = lonlat(0, 0)
FLAT = np.full((60, 60), 100.0)
NEAR = from_origin(LON0 - 0.004, LAT0 + 0.007, 0.0002, 0.0002)  # covers AREA


def _zigzag(n: int, radius_m: float = 300.0) -> list[tuple[float, float]]:
    """n vertices on a circle alternating ±2 % in radius: no simplification removes them."""
    return [(radius_m * (1 + 0.02 * (k % 2)) * math.cos(2 * math.pi * k / n) + 400,
             radius_m * (1 + 0.02 * (k % 2)) * math.sin(2 * math.pi * k / n) + 400)
            for k in range(n)]


def _grid_of_boxes(n: int, size_m: float, pitch_m: float, **props) -> list[dict]:
    per_row = int(math.ceil(math.sqrt(n)))
    return [feature(polygon(box_m(pitch_m * (i % per_row), pitch_m * (i // per_row),
                                  pitch_m * (i % per_row) + size_m,
                                  pitch_m * (i // per_row) + size_m)), **props)
            for i in range(n)]


# (id, terrain: JSON text/object or callable(tmp_path) -> (terrain, extra args),
#  extra CLI flags, what stderr must name ('FILE' = the terrain, 'DEM' = the DEM file),
#  words of the problem)
OB_ROOF = feature(polygon(box_m(-5, -5, 105, 85)), role="obstacle", height_m=10)
HOSTILE = [
    # ---- item 3: tracebacks before
    ("json-nested-5000-deep", '{"type": "FeatureCollection", "features": '
     + "[" * 5000 + "]" * 5000 + "}", [], "FILE", ["nested too deeply"]),
    ("integer-5000-digits", _with_number(collection(AREA), "7" * 5000,
                                         ["features", 0, "geometry", "coordinates", 0, 1, 0]),
     [], "FILE", ["not a finite number", "vertex 1"]),
    ("coordinate-401-digits", _with_number(collection(AREA), "1" * 401,
                                           ["features", 0, "geometry", "coordinates", 0, 2, 1]),
     [], "FILE", ["not a finite number", "vertex 2"]),
    ("height-401-digits", _with_number(
        collection(AREA, feature(polygon(box_m(10, 10, 20, 20)), role="obstacle", height_m=0)),
        "9" * 401, ["features", 1, "properties", "height_m"]),
     [], "FILE", ["height_m", "not a finite number"]),
    ("crs-properties-a-list", dict(collection(AREA), crs={"type": "name", "properties": [1]}),
     [], "FILE", ["'crs' member must be"]),
    ("flag-max-alt-inf", collection(AREA), ["--max-alt", "inf"], "--max-alt", ["finite"]),
    ("flag-separation-inf", collection(AREA), ["--separation", "inf"], "--separation",
     ["finite"]),
    ("flag-v-hor-inf", collection(AREA), ["--v-hor", "inf"], "--v-hor", ["finite"]),
    ("flag-max-alt-1e300", collection(AREA), ["--max-alt", "1e300"], "--max-alt",
     ["less than or equal to 10000"]),
    ("flag-seed-negative", collection(AREA), ["--seed", "-1"], "--seed", ["[0, 4294967295]"]),
    ("flag-seed-2^64+1", collection(AREA), ["--seed", "18446744073709551617"], "--seed",
     ["[0, 4294967295]"]),
    ("flag-fixed-wing-speed-1e-9", collection(AREA), ["--vehicle", "fixed-wing", "--speed",
                                                      "1e-9"], "--speed", ["greater than or equal to 1", "1e-09"]),
    ("flag-fixed-wing-turn-radius-1e-9", collection(AREA),
     ["--vehicle", "fixed-wing", "--turn-radius", "1e-9"], "--turn-radius", ["1e-09"]),
    ("flag-fixed-wing-bank-89.9", collection(AREA),
     ["--vehicle", "fixed-wing", "--speed", "2", "--bank-deg", "89.99"], "--speed",
     ["below the 1 m minimum"]),
    ("flag-speedup-inf", collection(AREA), ["--speedup", "inf"], "--speedup", ["(0, 1000]"]),
    ("force-on-a-continent", collection(feature(polygon(box_m(0, 0, 3e6, 3e6)))),
     ["--force"], "FILE", ["vantage points", "limit of 10,000"]),
    ("area-covered-by-a-roof", collection(SMALL, OB_ROOF), [], "FILE",
     ["feature 1", "obstacle covers the whole area (feature 0)", "no ground is left"]),
    ("area-covered-by-roofs", collection(
        SMALL, feature(polygon(box_m(-5, -5, 50, 85)), role="obstacle", height_m=10),
        feature(polygon(box_m(50, -5, 105, 85)), role="obstacle", height_m=12)), [], "FILE",
     ["obstacles together cover the whole area", "no ground is left"]),
    ("dem-planetary-crs", lambda t: _dem(t, "mars.tif", FLAT, "IAU_2015:49900", NEAR),
     [], "DEM", ["Mars", "cannot be transformed to WGS 84"]),
    ("dem-engineering-crs", lambda t: _dem(
        t, "local.tif", FLAT, 'LOCAL_CS["site grid",UNIT["metre",1],AXIS["Easting",EAST],'
        'AXIS["Northing",NORTH]]', from_origin(0, 1000, 10, 10)),
     [], "DEM", ["site grid", "cannot be transformed to WGS 84"]),
    ("dem-south-up", lambda t: _dem(t, "southup.tif", FLAT, "EPSG:4326",
                                    Affine(0.0002, 0, LON0 - 0.004, 0, 0.0002, LAT0 - 0.005)),
     [], "DEM", ["south-up"]),
    ("dem-rotated", lambda t: _dem(t, "rotated.tif", FLAT, "EPSG:4326",
                                   Affine(0.0002, 0.00001, LON0 - 0.004, 0.00001, -0.0002,
                                          LAT0 + 0.007)), [], "DEM", ["rotated"]),
    ("dem-sparse-10^6x10^6", lambda t: _empty_dem(
        t, "sparse.tif", 1_000_000, 1_000_000, from_origin(LON0 - 0.5, LAT0 + 0.5, 1e-6, 1e-6)),
     [], "DEM", ["cells", "8,000,000-cell limit"]),
    ("dem-20000x20000-fine", lambda t: _empty_dem(
        t, "fine.tif", 20_000, 20_000, from_origin(LON0 - 0.01, LAT0 + 0.01, 1e-7, 1e-7)),
     [], "DEM", ["0.05 m minimum"]),
    # ---- item 7: sizes
    ("polygon-10^4-jagged-vertices", collection(feature(polygon(_zigzag(10_000)))), [],
     "FILE", ["10,001 vertices", "limit of 2,000"]),
    ("obstacles-1001", collection(feature(polygon(box_m(0, 0, 700, 700))),
                                  *_grid_of_boxes(1001, 2, 20, role="obstacle", height_m=3)),
     [], "FILE", ["1,001 obstacle polygons", "limit of 1,000"]),
    ("areas-201", collection(*_grid_of_boxes(201, 5, 20, role="area")), [], "FILE",
     ["201 area polygons", "limit of 200"]),
    ("flag-uavs-1000", collection(AREA), ["--uavs", "1000"], "--uavs", ["at most 64"]),
    # ---- item 8: accepted before, refused now
    ("three-collinear-points", collection(feature(polygon([(0, 0), (100, 0), (200, 0.0001)]))),
     [], "FILE", ["m², below the 1 m² minimum"]),
    ("sliver", collection(feature(polygon(box_m(0, 0, 1000, 0.05)))), [], "FILE",
     ["sliver", "0.1 m minimum"]),
    ("crs-EPSG:43260", dict(collection(AREA), crs={"type": "name", "properties": {
        "name": "EPSG:43260"}}), [], "FILE", ["WGS84", "'EPSG:43260'"]),
    ("crs-urn-43260", dict(collection(AREA), crs={"type": "name", "properties": {
        "name": "urn:ogc:def:crs:EPSG::43260"}}), [], "FILE", ["WGS84"]),
    ("multipolygon-with-top", collection(AREA, feature(
        {"type": "MultiPolygon", "coordinates": [polygon(box_m(10, 10, 50, 50))["coordinates"]]},
        role="obstacle", height_m=4, top=polygon(box_m(20, 20, 40, 40))["coordinates"])),
     [], "FILE", ["feature 1", "'top' needs a Polygon footprint"]),
    ("home-inside-obstacle", collection(
        AREA, feature(polygon(box_m(150, 100, 250, 200)), role="obstacle", height_m=20),
        feature(point(200, 150), role="home")), [], "FILE",
     ["feature 2", "home lies inside obstacle (feature 1)"]),
    ("home-inside-no-fly", collection(
        AREA, feature(polygon(box_m(150, 100, 250, 200)), role="no-fly"),
        feature(point(200, 150), role="home")), [], "FILE",
     ["feature 2", "home lies inside no-fly zone (feature 1)"]),
    ("home-60-deg-away", collection(AREA, feature(
        {"type": "Point", "coordinates": [LON0 - 60.0, LAT0]}, role="home")), [], "FILE",
     ["feature 1", "km from the area", "50 km limit"]),
    ("home-51-km-away", collection(AREA, feature(point(51_500, 0), role="home")), [], "FILE",
     ["home is 51.1 km from the area"]),
]


def _run(tmp_path, capsys, terrain, flags):
    """main() in-process: (exit code, stderr, the terrain path, the DEM path or None)."""
    dem = None
    if callable(terrain):
        dem = terrain(tmp_path)
        terrain = collection(AREA)
    path = write(tmp_path, terrain)
    out = tmp_path / "plan-out"
    argv = [str(path), "--out", str(out), "--quiet", *flags]
    if dem is not None:
        argv += ["--dem", str(dem)]
    code = main(argv)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert not out.exists(), "nothing may be written on bad input"
    return code, captured.err, path, dem


@pytest.mark.parametrize("terrain, flags, names, words", [c[1:] for c in HOSTILE],
                         ids=[c[0] for c in HOSTILE])
def test_hostile_input_exit_2_one_line(tmp_path, capsys, terrain, flags, names, words):
    code, err, path, dem = _run(tmp_path, capsys, terrain, flags)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    line = lines[0]
    named = {"FILE": str(path), "DEM": str(dem)}.get(names, names)
    assert line.startswith(f"plan-survey: {named}"), line
    for word in words:
        assert word in line, (word, line)
    assert len(line) < 400


# ------------------------------------------------------- bounded memory, in a subprocess

_BOUNDED = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))
    from plan_survey.cli import main
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.parametrize("case", ["force-on-a-continent", "dem-sparse-10^6x10^6",
                                  "dem-20000x20000-fine", "polygon-10^4-jagged-vertices",
                                  "obstacles-1001", "flag-fixed-wing-speed-1e-9"])
def test_size_limits_hold_under_an_address_space_limit(tmp_path, case):
    """Refused before the big allocation: 1.5 GB of address space is plenty (the hostile
    inputs asked for 20 GiB to 7 TiB before), within a generous wall-clock bound."""
    terrain, flags, names, words = next(c[1:] for c in HOSTILE if c[0] == case)
    dem = terrain(tmp_path) if callable(terrain) else None
    path = write(tmp_path, collection(AREA) if dem is not None else terrain)
    out = tmp_path / "out"
    argv = [str(path), "--out", str(out), "--quiet", *flags]
    if dem is not None:
        argv += ["--dem", str(dem)]
    proc = subprocess.run([sys.executable, "-c", _BOUNDED.format(limit=1536 * 2**20), *argv],
                          capture_output=True, text=True, timeout=180, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert not out.exists()


def test_smooth_polygon_with_10_5_vertices_plans_under_a_memory_limit(tmp_path):
    """A 10⁵-vertex circle (r = 150 m) is simplified for the generator only: the plan is
    certified against the exact boundary, in bounded memory and time."""
    n = 100_000
    pts = [(150 * math.cos(2 * math.pi * k / n) + 200, 150 * math.sin(2 * math.pi * k / n) + 200)
           for k in range(n)]
    path = write(tmp_path, collection(feature(polygon(pts))))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", _BOUNDED.format(limit=1536 * 2**20),
                           str(path), "--out", str(out), "--json", *FAST],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["coverage_fraction"] == 1.0
    # the exact boundary went to the certificate: re-check with an independent oracle
    from shapely.geometry import Point as P
    from shapely.ops import unary_union

    terrain = load_terrain(path)
    assert len(terrain.areas[0].exterior.coords) == n + 1
    plan = json.loads((out / "plan.geojson").read_text())
    disks = []
    for f in plan["features"]:
        props = f.get("properties") or {}
        if f["geometry"]["type"] == "Point" and "footprint_radius_m" in props:
            x, y = terrain.frame.to_local(*f["geometry"]["coordinates"][:2])
            disks.append(P(float(x), float(y)).buffer(props["footprint_radius_m"], 256))
    assert disks
    uncovered = terrain.areas[0].difference(unary_union(disks)).area
    assert uncovered < 1e-3 * terrain.area_m2


# -------------------------------------------------------------- accepted, and how

def test_whole_world_one_degree_dem_loads(tmp_path):
    z = np.full((180, 360), 250.0)
    dem = _dem(tmp_path, "world.tif", z, "EPSG:4326", from_origin(-180, 90, 1, 1))
    terrain = load_terrain(write(tmp_path, collection(AREA)), dem_path=dem)
    x, y = terrain.areas[0].centroid.coords[0]
    assert float(terrain.ground_amsl(x, y)) == pytest.approx(250.0)


def test_crs_spellings_of_wgs84_are_accepted(tmp_path):
    for name in ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84", "EPSG:4326",
                 "urn:ogc:def:crs:EPSG::4326", "http://www.opengis.net/def/crs/OGC/1.3/CRS84"):
        doc = dict(collection(AREA), crs={"type": "name", "properties": {"name": name}})
        assert load_terrain(write(tmp_path, doc)).areas, name


@pytest.mark.parametrize("role", ["obstacle", "no-fly"])
def test_default_home_leaves_a_blocked_centroid(tmp_path, role):
    """The centroid of the area lies in a building (or a no-fly zone): the default home is
    the nearest free point, HOME_MARGIN_M clear of it, inside the area."""
    block = box_m(150, 100, 250, 200)
    extra = {"height_m": 20} if role == "obstacle" else {}
    terrain = load_terrain(write(tmp_path, collection(AREA, feature(polygon(block), role=role,
                                                                    **extra))))
    home = Point(terrain.home_xy_m)
    blocked = terrain.obstacles[0].footprint if role == "obstacle" else terrain.no_fly[0]
    assert terrain.areas[0].contains(home)
    assert blocked.distance(home) == pytest.approx(HOME_MARGIN_M, abs=1e-6)
    # the nearest such point: no free point closer to the centroid (an oracle grid search)
    c = terrain.areas[0].centroid
    free = terrain.areas[0].difference(blocked.buffer(HOME_MARGIN_M - 1e-6))
    xs, ys = np.meshgrid(np.linspace(*terrain.areas[0].bounds[0::2], 81),
                         np.linspace(*terrain.areas[0].bounds[1::2], 61))
    best = min(c.distance(Point(x, y)) for x, y in zip(xs.ravel(), ys.ravel())
               if free.contains(Point(x, y)))
    assert c.distance(home) <= best + 1e-6


def test_home_just_inside_the_distance_limit_is_fine(tmp_path):
    terrain = load_terrain(write(tmp_path, collection(AREA, feature(point(49_000, 0),
                                                                    role="home"))))
    assert terrain.areas[0].distance(Point(terrain.home_xy_m)) < 50_000


def test_one_square_metre_area_is_accepted(tmp_path):
    terrain = load_terrain(write(tmp_path, collection(feature(polygon(box_m(0, 0, 1.2, 1.2))))))
    assert terrain.area_m2 >= 1.0


# ---------------------------------------------------------------- item 11: δ defaults

def _plan_json(tmp_path, capsys, *flags):
    out = tmp_path / "out"
    code = main([str(write(tmp_path, collection(SMALL))), "--out", str(out), "--json",
                 *FAST, *flags])
    captured = capsys.readouterr()
    return code, captured.err, out


def test_delta_alone_derives_separation_and_clearance(tmp_path, capsys):
    code, err, out = _plan_json(tmp_path, capsys, "--delta", "5")
    assert code == 0, err
    assert err.strip().splitlines() == [
        "plan-survey: delta 5 m: separation set to 11 m, clearance to 6 m "
        "(c1 > 2δ, c2 > δ; give --separation/--clearance to choose)"]
    waypoints = [item for item in json.loads((out / "uav-1.plan").read_text())["mission"]
                 ["items"] if item.get("command") == 16]
    assert {w["params"][1] for w in waypoints} == {5.0}  # acceptance radius δ


def test_delta_with_separation_derives_only_clearance(tmp_path, capsys):
    code, err, _ = _plan_json(tmp_path, capsys, "--delta", "5", "--separation", "12")
    assert code == 0, err
    assert "clearance set to 6 m" in err and "separation" not in err.split("(")[0]


def test_small_delta_and_no_delta_print_no_note(tmp_path, capsys):
    for flags in ([], ["--delta", "1.5"]):
        code, err, _ = _plan_json(tmp_path, capsys, *flags)
        assert code == 0 and err == "", err


def test_delta_note_not_printed_when_another_flag_is_bad(tmp_path, capsys):
    code, err, out = _plan_json(tmp_path, capsys, "--delta", "5", "--separation", "8")
    assert code == 2 and not out.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--delta" in lines[0] and "c1 > 2δ" in lines[0]


# ------------------------------------------------------ fuzz: mutated valid GeoJSON, CLI

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from test_bad_input import _json  # noqa: E402

_BASE = collection(
    SMALL,
    feature(polygon(box_m(30, 30, 40, 40)), role="obstacle", height_m=6,
            top=polygon(box_m(32, 32, 38, 38))["coordinates"]),
    feature(polygon(box_m(70, 50, 90, 70)), role="no-fly"),
    feature(point(-20, -10), role="home"),
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


_NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                     st.floats(-1e-6, 1e-6))


def _mutate(data, doc):
    """One mutation at a random place: replace by any JSON value, by a number, delete,
    duplicate, wrap in a list, nudge a number, or stringify."""
    paths = list(_paths(doc))
    path = data.draw(st.sampled_from(paths))
    op = data.draw(st.sampled_from(["json", "number", "delete", "duplicate", "wrap", "nudge",
                                    "string"]))
    if not path:
        return data.draw(_json) if op == "json" else doc
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    value = parent[key]
    if op == "json":
        parent[key] = data.draw(_json)
    elif op == "number":
        parent[key] = data.draw(_NUMBERS)
    elif op == "delete":
        del parent[key]
    elif op == "duplicate" and isinstance(parent, list):
        parent.insert(key, json.loads(json.dumps(value)))
    elif op == "wrap":
        parent[key] = [value]
    elif op == "nudge" and isinstance(value, float):
        parent[key] = value + data.draw(st.floats(-1e-3, 1e-3))
    elif op == "string":
        parent[key] = str(value)
    return doc


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_mutated_geojson_through_the_cli(tmp_path_factory, data):
    """exit ∈ {0, 2, 3}; no traceback; stderr one line unless 0; files only on exit 0."""
    doc = json.loads(json.dumps(_BASE))
    for _ in range(data.draw(st.integers(1, 3))):
        doc = _mutate(data, doc)
    tmp = tmp_path_factory.mktemp("fuzz")
    path = tmp / "terrain.geojson"
    path.write_text(json.dumps(doc))  # NaN/inf become NaN/Infinity literals, as in the wild
    out = tmp / "out"
    import contextlib
    import io

    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        code = main([str(path), "--out", str(out), "--quiet", *FAST])
    stderr = err.getvalue()
    assert code in (0, 2, 3), (code, stderr)
    assert "Traceback" not in stderr
    if code == 0:
        assert (out / "uav-1.plan").exists()
    else:
        assert len(stderr.strip().splitlines()) == 1, stderr
        assert str(path) in stderr or stderr.startswith("plan-survey: --")
        assert not out.exists()
