"""Read a terrain GeoJSON file (RFC 7946, WGS84 lon/lat) into a :class:`Terrain`.

The contract (DESIGN.md): features by ``properties.role``

- ``area``: Polygon or MultiPolygon to survey (the default role for polygons). A MultiPolygon
  is split into its polygons; areas that overlap or touch are merged, so ``Terrain.areas``
  are pairwise disjoint. Holes stay holes: they are not surveyed.
- ``obstacle``: Polygon footprint G_i with ``height_m`` (metres above the ground, >= 0) and
  an optional ``top`` (Polygon coordinates, or a Polygon geometry, of the top face E_i;
  default the footprint). An obstacle must meet the outer boundary of some area (one
  standing in a hole is fine: it still occludes).
- ``no-fly``: Polygon or MultiPolygon where no waypoint or path may lie.
- ``home``: a Point, the launch/return position; it may lie outside the area, but not in an
  obstacle footprint or a no-fly zone, nor more than 50 km from the areas. Default: the
  first area's centroid if it is in the area and free of obstacles and no-fly zones, else
  the nearest free point of that area (5 m inside the free part where it is wide enough).

Everything is projected into one :class:`LocalFrame` (UTM zone of the centre of all
coordinates), metres east/north. Every problem raises :class:`InputError` naming the file,
the 0-based feature index and the problem in one line; nothing is guessed silently.
"""
from __future__ import annotations

import difflib
import json
import math
import os
import re
import reprlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LinearRing, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points, unary_union

from ..errors import InputError
from ..terrain.frame import LocalFrame
from ..terrain.model import Obstacle, Terrain

#: an area (or what obstacles leave of it) smaller than this, in m², is an error: a few
#: collinear points or a sliver is a mistake, not a survey
MIN_AREA_M2 = 1.0
#: an area whose mean width 2·area/perimeter is below this (m) is an error (a sliver)
MIN_WIDTH_M = 0.1

#: size limits of one terrain file (docs/terrain-input.md, "Limits"): beyond them the
#: planners' time grows past what one run should take; refused with the limit named
MAX_FEATURES = 10_000
MAX_VERTICES = 200_000
MAX_AREA_POLYGONS = 200
MAX_OBSTACLES = 1_000

#: a home Point farther than this (m) from every area is refused: the local frame would
#: distort the survey, and a far home is nearly always a typo in its coordinates
MAX_HOME_DISTANCE_M = 50_000.0
#: two ``role: home`` launch points closer than this are one place given twice
MIN_LAUNCH_SPACING_M = 1.0
#: the default home keeps this far (m) from obstacle footprints and no-fly zones when the
#: area's centroid is blocked and the free part of the area is wide enough
HOME_MARGIN_M = 5.0

#: areas above this need ``force=True`` (CLI ``--force``): a typo in the coordinates, or a
#: job that should be tiled, is far more likely than a genuine single survey this large.
MAX_AREA_KM2 = 2500.0

#: terrain files above this size are refused before parsing (64 MB of GeoJSON is ~1.5·10^6
#: vertices, beyond the vertex and feature limits below)
MAX_FILE_BYTES = 64_000_000

ROLES = ("area", "obstacle", "no-fly", "home")
_POLYGONAL = ("Polygon", "MultiPolygon")

#: tolerance (m) for "the top face lies within its footprint": the round trip through
#: lon/lat decimals moves shared vertices by far less than this.
_TOP_TOLERANCE_M = 1e-3


def load_terrain(path, *, force: bool = False, dem_path=None) -> Terrain:
    """Read ``path`` (terrain GeoJSON) and, optionally, a DEM; return the Terrain.

    ``force`` lifts the 2,500 km² area limit. ``dem_path`` is read by
    :func:`plan_survey.io.dem.load_dem` in the terrain's local frame; without it the ground
    is flat at 0 m AMSL. Raises :class:`InputError` for any bad input. (Other formats, role
    and height fields, extra obstacle/no-fly files: :func:`plan_survey.io.terrain_in.load_terrain`.)
    """
    source = str(path)
    data = _read_json(source)
    terrain = terrain_from_geojson(data, source=source, force=force)
    return attach_dem(terrain, dem_path)


def attach_dem(terrain: Terrain, dem_path) -> Terrain:
    """``terrain`` with the DEM at ``dem_path`` read in its frame (unchanged if None)."""
    if dem_path is None:
        return terrain
    elevation, resolution_m = _load_dem(dem_path, terrain.frame, terrain.region)
    return Terrain(
        source=terrain.source,
        frame=terrain.frame,
        areas=terrain.areas,
        home_xy_m=terrain.home_xy_m,
        obstacles=terrain.obstacles,
        no_fly=terrain.no_fly,
        ground_amsl_m=terrain.ground_amsl_m,
        elevation=elevation,
        dem_resolution_m=resolution_m,
        launch_points_xy_m=terrain.launch_points_xy_m,
    )


def read_features(path) -> list:
    """The ``features`` list of the GeoJSON FeatureCollection at ``path`` (file, JSON and
    collection-level checks only; each feature is checked by :func:`terrain_from_geojson`)."""
    source = str(path)
    return _features(_read_json(source), source)


# ----------------------------------------------------------------------------- file level


def _read_json(source: str) -> Any:
    if not os.path.exists(source):
        raise InputError(source, "file not found")
    if os.path.isdir(source):
        raise InputError(source, "is a directory, not a GeoJSON file")
    try:
        with open(source, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(source, f"cannot read file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")  # a BOM is common in files saved on Windows
    except UnicodeDecodeError as exc:
        raise InputError(source, f"not UTF-8 text (byte {exc.start}); GeoJSON is UTF-8") from None
    if not text.strip():
        raise InputError(source, "file is empty")
    if len(raw) > MAX_FILE_BYTES:
        raise InputError(source, f"file is {len(raw) / 1e6:,.0f} MB, above the "
                         f"{MAX_FILE_BYTES / 1e6:,.0f} MB limit for a terrain file")
    try:
        # long integer literals become floats (a 401-digit number is then inf and is
        # refused as "not a finite number" where a number is needed), so no integer ever
        # hits Python's 4300-digit conversion limit or an int -> float OverflowError
        return json.loads(text, parse_int=_parse_int)
    except json.JSONDecodeError as exc:
        raise InputError(
            source, f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise InputError(source, "JSON is nested too deeply (GeoJSON needs at most "
                         "a few levels)") from None


def _parse_int(text: str):
    return int(text) if len(text) <= 18 else float(text)


def _load_dem(dem_path, frame: LocalFrame, region):
    """Thin bridge to the DEM reader, which owns formats, nodata, resampling and the check
    that the DEM covers ``region``. Its ``Dem`` is itself the elevation function (callable
    on local x, y); it is passed whole so visibility code can use the grid."""
    from . import dem as dem_module
    dem = dem_module.load_dem(dem_path, frame, area=region)
    return dem, float(dem.res_m)


# -------------------------------------------------------------------------- document level


def terrain_from_geojson(data: Any, *, source: str = "<geojson>", force: bool = False,
                         role_field: str = "role", height_field: str = "height_m") -> Terrain:
    """Build a flat-ground Terrain from an already parsed GeoJSON object (see module doc).

    ``role_field`` and ``height_field`` name the properties holding each feature's role and an
    obstacle's height in metres (CLI ``--role-field``, ``--height-field``)."""
    features = _features(data, source)
    if len(features) > MAX_FEATURES:
        raise InputError(source, f"{len(features):,} features, above the {MAX_FEATURES:,} "
                         "limit; split the survey into several files")
    parsed = [_parse_feature(f, i, source, role_field) for i, f in enumerate(features)]
    _check_counts(parsed, source)

    areas_raw = [(i, polys) for i, role, polys, _ in parsed if role == "area"]
    if not areas_raw:
        raise InputError(
            source, f"no area to survey: add a Polygon feature (properties.{role_field} 'area' "
            "or no role)"
        )
    homes = [i for i, role, _, _ in parsed if role == "home"]

    frame = _frame_for(parsed)

    def local_polygon(rings_deg, index: int, what: str) -> Polygon:
        return _local_polygon(rings_deg, frame, source, index, what)

    # areas ------------------------------------------------------------------------------
    area_polys: list[tuple[int, Polygon]] = []
    for index, polys in areas_raw:
        for k, rings in enumerate(polys):
            what = "area" if len(polys) == 1 else f"area polygon {k}"
            area_polys.append((index, local_polygon(rings, index, what)))
    total_km2 = sum(p.area for _, p in area_polys) / 1e6
    if total_km2 > MAX_AREA_KM2 and not force:
        largest = max(area_polys, key=lambda ip: ip[1].area)
        raise InputError(
            source,
            f"area is {total_km2:,.1f} km², above the {MAX_AREA_KM2:,.0f} km² limit "
            "(check the coordinates, or use --force to plan it anyway)",
            largest[0] if largest[1].area / 1e6 > MAX_AREA_KM2 else None,
        )
    areas = _disjoint_areas([p for _, p in area_polys])

    # no-fly zones -----------------------------------------------------------------------
    no_fly: list[tuple[int, Polygon]] = []
    for index, role, polys, _ in parsed:
        if role == "no-fly":
            for k, rings in enumerate(polys):
                what = "no-fly zone" if len(polys) == 1 else f"no-fly polygon {k}"
                no_fly.append((index, local_polygon(rings, index, what)))
    _check_no_fly(no_fly, area_polys, areas, source)

    # obstacles --------------------------------------------------------------------------
    shells = unary_union([Polygon(a.exterior) for a in areas])
    obstacles: list[Obstacle] = []
    for index, role, polys, props in parsed:
        if role != "obstacle":
            continue
        height_m = _obstacle_height(props, source, index, height_field)
        top_rings = _top_rings(props, polys, source, index)
        for k, rings in enumerate(polys):
            what = "obstacle" if len(polys) == 1 else f"obstacle polygon {k}"
            footprint = local_polygon(rings, index, what)
            if not footprint.intersects(shells):
                raise InputError(source, "obstacle lies outside every area", index)
            top = footprint
            if top_rings is not None:
                top = local_polygon(top_rings, index, "obstacle top face")
                if not footprint.buffer(_TOP_TOLERANCE_M).covers(top):
                    raise InputError(
                        source, "obstacle top face ('top') is not inside its footprint", index
                    )
            obstacles.append(
                Obstacle(footprint=footprint, top=top, height_m=height_m, feature_index=index)
            )

    _check_ground_left(obstacles, area_polys, areas, source)

    # home -------------------------------------------------------------------------------
    # several ``role: home`` points are launch points sorties may fly from (the first is
    # home; docs/endurance.md)
    launches: list[tuple[float, float]] = []
    for k in homes:
        lon, lat = parsed[k][2]
        x, y = frame.to_local(lon, lat)
        xy = (float(x), float(y))
        _check_home(Point(xy), k, areas, obstacles, no_fly, source)
        for k0, xy0 in zip(homes, launches):
            if math.hypot(xy[0] - xy0[0], xy[1] - xy0[1]) < MIN_LAUNCH_SPACING_M:
                raise InputError(source, f"home points of features {k0} and {k} are less "
                                 f"than {MIN_LAUNCH_SPACING_M:g} m apart; give one", k)
        launches.append(xy)
    if homes:
        home_xy = launches[0]
    else:
        home_xy = _default_home(area_polys[0][1], obstacles, no_fly, source)

    return Terrain(
        source=source,
        frame=frame,
        areas=tuple(areas),
        home_xy_m=home_xy,
        obstacles=tuple(obstacles),
        no_fly=tuple(p for _, p in no_fly),
        launch_points_xy_m=tuple(launches) if len(launches) > 1 else (),
    )


def _features(data: Any, source: str) -> list:
    if not isinstance(data, dict):
        raise InputError(
            source, f"not a GeoJSON FeatureCollection (top level is a JSON {_json_kind(data)})"
        )
    kind = data.get("type")
    if kind != "FeatureCollection":
        hint = "; wrap it in a FeatureCollection" if kind in ("Feature", *_POLYGONAL) else ""
        raise InputError(
            source, f"not a GeoJSON FeatureCollection (type is {_short(kind)}){hint}"
        )
    _check_crs(data.get("crs"), source)
    features = data.get("features")
    if not isinstance(features, list):
        raise InputError(source, "FeatureCollection has no 'features' list")
    return features


#: the legacy ``crs`` names read as WGS84 lon/lat (compared whole, case-insensitive)
_WGS84_NAMES = re.compile(
    r"(urn:ogc:def:crs:ogc:(1\.3)?:crs84|ogc:crs84|crs84"
    r"|https?://www\.opengis\.net/def/crs/ogc/1\.3/crs84"
    r"|urn:ogc:def:crs:epsg:[0-9.]*:4326|epsg:4326"
    r"|https?://www\.opengis\.net/def/crs/epsg/0/4326)",
    re.IGNORECASE,
)


def _check_crs(crs: Any, source: str) -> None:
    """A pre-RFC 7946 ``crs`` member is accepted only when it names WGS84 lon/lat exactly:
    OGC CRS84 or EPSG:4326 in their URN, URL or short spellings (``EPSG:43260`` is not)."""
    if crs is None:
        return
    props = crs.get("properties") if isinstance(crs, dict) else None
    name = props.get("name") if isinstance(props, dict) else None
    if not isinstance(crs, dict) or crs.get("type") != "name" or not isinstance(name, str):
        raise InputError(source, "the legacy 'crs' member must be "
                         '{"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}'
                         " (or be left out: RFC 7946 GeoJSON is WGS84 lon/lat)")
    if not _WGS84_NAMES.fullmatch(name.strip()):
        raise InputError(source, "coordinates must be WGS84 lon/lat (RFC 7946); file declares "
                         f"crs {_short(name)}")


def _short(value: Any, limit: int = 40) -> str:
    """repr of ``value`` cut to ``limit`` characters, for messages that quote the file."""
    r = reprlib.Repr()
    r.maxstring = r.maxother = limit
    r.maxlist = r.maxdict = 4
    r.maxlevel = 2
    try:
        text = r.repr(value)
    except (RecursionError, ValueError):
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 2 * limit else text[: 2 * limit] + "..."


def _check_counts(parsed, source: str) -> None:
    """The size limits (docs/terrain-input.md, "Limits"), counted before any geometry is
    built: positions in the file, area polygons, obstacles."""
    vertices = 0
    areas = obstacles = 0
    for _, role, payload, _ in parsed:
        if role == "home":
            continue
        vertices += sum(len(ring) for rings in payload for ring in rings)
        if role == "area":
            areas += len(payload)
        elif role == "obstacle":
            obstacles += len(payload)
    for count, limit, what in ((vertices, MAX_VERTICES, "positions (vertices)"),
                               (areas, MAX_AREA_POLYGONS, "area polygons"),
                               (obstacles, MAX_OBSTACLES, "obstacle polygons")):
        if count > limit:
            raise InputError(source, f"{count:,} {what}, above the limit of {limit:,}; "
                             "simplify the shapes or split the survey into several files")


def _json_kind(value: Any) -> str:
    return {list: "array", str: "string", bool: "boolean", type(None): "null"}.get(
        type(value), "number"
    )


# --------------------------------------------------------------------------- feature level


def _parse_feature(feature: Any, index: int, source: str, role_field: str = "role"):
    """-> (index, role, payload, properties); payload is a list of polygons, each a list of
    rings of (lon, lat) tuples, or (lon, lat) for home. Only structure and ranges here;
    geometry validity is checked in the local frame."""
    if not isinstance(feature, dict) or feature.get("type") != "Feature":
        raise InputError(source, "not a GeoJSON Feature object", index)
    props = feature.get("properties")
    if props is None:
        props = {}
    if not isinstance(props, dict):
        raise InputError(source, "'properties' must be an object", index)
    geom = feature.get("geometry")
    if not isinstance(geom, dict) or "type" not in geom:
        raise InputError(source, "feature has no geometry", index)
    gtype = geom.get("type")
    if not (isinstance(gtype, str) and gtype.isidentifier() and len(gtype) <= 40):
        gtype = _short(gtype)  # quoted in messages: keep them one short line
    role = props.get(role_field)
    if role is None:
        if gtype in _POLYGONAL:
            role = "area"
        else:
            hint = " (use 'home' for the launch point)" if gtype == "Point" else ""
            raise InputError(
                source, f"{gtype} feature has no properties.{role_field}{hint}; "
                f"roles are {', '.join(ROLES)}", index,
            )
    if role not in ROLES:
        close = (difflib.get_close_matches(role.lower().replace("_", "-"), ROLES, n=1)
                 if isinstance(role, str) and len(role) <= 40 else [])
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InputError(
            source, f"unknown role {_short(role)}{hint}; expected one of {', '.join(ROLES)}", index
        )
    coords = geom.get("coordinates")
    if role == "home":
        if gtype != "Point":
            raise InputError(source, f"home must be a Point, not a {gtype}", index)
        lon, lat = _position(coords, source, index, "home")
        return index, role, (lon, lat), props
    if gtype not in _POLYGONAL:
        raise InputError(
            source, f"{role} must be a Polygon or MultiPolygon, not a {gtype}", index
        )
    if role == "obstacle" and gtype == "MultiPolygon" and props.get("top") is not None:
        raise InputError(
            source, "obstacle 'top' needs a Polygon footprint, not a MultiPolygon", index
        )
    if gtype == "Polygon":
        polys = [_rings(coords, source, index, role)]
    else:
        if not isinstance(coords, list) or not coords:
            raise InputError(source, f"{role} MultiPolygon has no polygons", index)
        polys = [
            _rings(p, source, index, f"{role} polygon {k}") for k, p in enumerate(coords)
        ]
    return index, role, polys, props


def _rings(coords: Any, source: str, index: int, what: str) -> list[list[tuple[float, float]]]:
    if not isinstance(coords, list) or not coords:
        raise InputError(source, f"{what} has no rings", index)
    rings = []
    for r, ring in enumerate(coords):
        label = f"{what} {'outer ring' if r == 0 else f'hole {r}'}"
        if not isinstance(ring, list):
            hint = ("; Polygon coordinates are a list of rings, each a list of [lon, lat]"
                    if isinstance(ring, (int, float)) else "")
            raise InputError(source, f"{label} is not a list of positions{hint}", index)
        if ring and not isinstance(ring[0], list):
            raise InputError(
                source, f"{label} is not a list of positions; Polygon coordinates are a list "
                "of rings, each a list of [lon, lat] (one level of [] is missing)", index,
            )
        pts = [_position(p, source, index, f"{label} vertex {v}") for v, p in enumerate(ring)]
        if len(pts) >= 2 and pts[0] != pts[-1]:
            raise InputError(
                source, f"{label} is not closed: the last position must repeat the first", index
            )
        if len(pts) < 4:
            raise InputError(
                source, f"{label} has {len(pts)} positions; a closed ring needs at least 4",
                index,
            )
        rings.append(pts)
    return rings


def _position(p: Any, source: str, index: int, what: str) -> tuple[float, float]:
    if not isinstance(p, list) or len(p) < 2:
        raise InputError(source, f"{what}: a position must be [lon, lat]", index)
    lon, lat = p[0], p[1]
    for v in (lon, lat):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(source, f"{what}: coordinate {_short(v)} is not a finite number", index)
    lon, lat = float(lon), float(lat)
    if abs(lat) > 90.0 or abs(lon) > 180.0:
        if abs(lon) <= 90.0 and abs(lat) <= 180.0:
            raise InputError(
                source,
                f"{what}: [{lon:g}, {lat:g}] is out of range; lat/lon look swapped "
                "(GeoJSON order is [lon, lat])",
                index,
            )
        raise InputError(
            source,
            f"{what}: [{lon:g}, {lat:g}] is out of range (lon must be in [-180, 180], "
            "lat in [-90, 90])",
            index,
        )
    return lon, lat


# ----------------------------------------------------------------------------- geometry


def _frame_for(parsed) -> LocalFrame:
    lons: list[float] = []
    lats: list[float] = []
    for _, role, payload, _ in parsed:
        if role == "home":
            lons.append(payload[0])
            lats.append(payload[1])
        else:
            for rings in payload:
                for ring in rings:
                    for lon, lat in ring:
                        lons.append(lon)
                        lats.append(lat)
    return LocalFrame.for_lonlat_bounds(min(lons), min(lats), max(lons), max(lats))


def _local_polygon(rings_deg, frame: LocalFrame, source: str, index: int, what: str) -> Polygon:
    """Project rings to the local frame and insist on a valid, non-degenerate polygon."""
    local = []
    for r, ring in enumerate(rings_deg):
        arr = np.asarray(ring, float)
        x, y = frame.to_local(arr[:, 0], arr[:, 1])
        xy = np.column_stack([x, y])
        label = what if len(rings_deg) == 1 else (
            f"{what} {'outer ring' if r == 0 else f'hole {r}'}"
        )
        if np.linalg.matrix_rank(xy - xy.mean(axis=0), tol=1e-6) < 2:
            raise InputError(source, f"{label} has zero area (all vertices on one line)", index)
        if not LinearRing(xy).is_simple:
            raise InputError(
                source, f"{label} is self-intersecting{_near(LinearRing(xy), frame)}", index
            )
        local.append(xy)
    poly = Polygon(local[0], holes=local[1:])
    if poly.area <= 0.0:
        raise InputError(source, f"{what} has zero area", index)
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        raise InputError(source, f"{what} is not a valid polygon: {_readable(reason)}", index)
    if what.startswith("area"):
        if poly.area < MIN_AREA_M2:
            raise InputError(source, f"{what} is {poly.area:.3g} m², below the "
                             f"{MIN_AREA_M2:g} m² minimum (nearly collinear vertices?)", index)
        width_m = 2.0 * poly.area / poly.length
        if width_m < MIN_WIDTH_M:
            raise InputError(source, f"{what} is a sliver: its mean width (2·area/perimeter) "
                             f"is {width_m:.3g} m, below the {MIN_WIDTH_M:g} m minimum", index)
    return orient(poly, sign=1.0)  # exterior counter-clockwise, holes clockwise


def _near(ring: LinearRing, frame: LocalFrame) -> str:
    reason = shapely.is_valid_reason(Polygon(ring))
    loc = _location(reason)
    if loc is None:
        return ""
    lon, lat = frame.to_wgs84(*loc)
    return f" near [{float(lon):.6f}, {float(lat):.6f}]"


def _location(reason: str) -> tuple[float, float] | None:
    if "[" not in reason:
        return None
    try:
        x, y = reason[reason.index("[") + 1 : reason.index("]")].split()[:2]
        return float(x), float(y)
    except ValueError:
        return None


def _readable(reason: str) -> str:
    text = reason.split("[")[0].strip()
    return {
        "Hole lies outside shell": "a hole lies outside the outer ring",
        "Nested holes": "a hole lies inside another hole",
        "Interior is disconnected": "holes cut the polygon into pieces",
        "Self-intersection": "rings cross each other",
        "Too few points": "too few distinct points",
    }.get(text, text or reason)


def _disjoint_areas(polys: Sequence[Polygon]) -> list[Polygon]:
    """Merge overlapping or touching areas so the result is pairwise disjoint."""
    merged = unary_union(list(polys))
    parts = list(merged.geoms) if hasattr(merged, "geoms") else [merged]
    parts = [orient(p, sign=1.0) for p in parts if isinstance(p, Polygon) and p.area > 0]
    if len(parts) == len(polys):
        return list(polys)  # already disjoint: keep the file's order
    return parts


def _check_no_fly(no_fly, area_polys, areas, source: str) -> None:
    """An area entirely inside no-fly zones has nowhere to put a waypoint over it."""
    if not no_fly:
        return
    union = unary_union([p for _, p in no_fly])
    for area in areas:
        if not union.buffer(_TOP_TOLERANCE_M).covers(area):
            continue
        single = [i for i, p in no_fly if p.buffer(_TOP_TOLERANCE_M).covers(area)]
        area_index = next(
            (i for i, p in area_polys if p.intersects(area.representative_point())), None
        )
        if single:
            raise InputError(
                source, f"no-fly zone covers the whole area (feature {area_index})", single[0]
            )
        raise InputError(source, "no-fly zones together cover the whole area", area_index)


def _check_home(home: Point, index: int, areas, obstacles, no_fly, source: str) -> None:
    """A given home must not stand in an obstacle footprint or a no-fly zone (take-off would
    climb through the building or start inside the zone), nor farther than
    MAX_HOME_DISTANCE_M from the areas (one local frame must serve both)."""
    for ob in obstacles:
        if ob.footprint.intersects(home):
            raise InputError(source, f"home lies inside obstacle (feature {ob.feature_index}); "
                             "move it outside every obstacle footprint", index)
    for k, zone in no_fly:
        if zone.intersects(home):
            raise InputError(source, f"home lies inside no-fly zone (feature {k})", index)
    distance_m = unary_union(list(areas)).distance(home)
    if distance_m > MAX_HOME_DISTANCE_M:
        raise InputError(source, f"home is {distance_m / 1000:,.1f} km from the area, above the "
                         f"{MAX_HOME_DISTANCE_M / 1000:g} km limit (a typo in its coordinates?)",
                         index)


def _default_home(first: Polygon, obstacles, no_fly, source: str) -> tuple[float, float]:
    """The default home: the first area's centroid when it lies in the area and outside
    every obstacle footprint and no-fly zone; else the point of the *free* part of that area
    (area minus footprints and no-fly zones, shrunk by HOME_MARGIN_M where that leaves
    something) nearest to the centroid. Raises InputError when no free point is left."""
    c = first.centroid
    blocked = unary_union([ob.footprint for ob in obstacles] + [z for _, z in no_fly])
    free = first.difference(blocked) if not blocked.is_empty else first
    if free.contains(c):
        return float(c.x), float(c.y)
    if free.is_empty:
        raise InputError(source, "no free point for the default home: the first area is "
                         "covered by obstacles and no-fly zones; add a home Point")
    inner = free.buffer(-HOME_MARGIN_M)
    target = inner if not inner.is_empty else free
    p = nearest_points(target, c)[0]
    if not free.contains(p):  # on the boundary of an unshrunk sliver: a point surely inside
        p = free.representative_point()
    return float(p.x), float(p.y)


def _check_ground_left(obstacles, area_polys, areas, source: str) -> None:
    """An area whose ground is all under obstacle footprints has nothing left to survey
    (the survey sees the ground; roofs are not surveyed): refuse it, naming the area."""
    if not obstacles:
        return
    roofs = unary_union([ob.footprint for ob in obstacles])
    for area in areas:
        if area.difference(roofs).area >= MIN_AREA_M2:
            continue
        area_index = next(
            (i for i, p in area_polys if p.intersects(area.representative_point())), None
        )
        covering = [ob.feature_index for ob in obstacles if ob.footprint.covers(area)]
        if covering:
            what, index = f"obstacle covers the whole area (feature {area_index})", covering[0]
        else:
            what, index = "obstacles together cover the whole area", area_index
        raise InputError(
            source, f"{what}: no ground is left to survey (roofs are not surveyed; less "
            f"than {MIN_AREA_M2:g} m² of ground remains)", index,
        )


def _obstacle_height(props: dict, source: str, index: int, field: str = "height_m") -> float:
    if field not in props or props[field] is None:
        raise InputError(
            source, f"obstacle needs properties.{field} (metres above the ground)", index
        )
    h = props[field]
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h):
        raise InputError(source, f"obstacle {field} {_short(h)} is not a finite number", index)
    if h < 0:
        raise InputError(source, f"obstacle {field} is {h:g}; it must be >= 0", index)
    return float(h)


def _top_rings(props: dict, polys, source: str, index: int):
    top = props.get("top")
    if top is None:
        return None
    if isinstance(top, dict):  # a Polygon geometry object is accepted as well
        if top.get("type") != "Polygon":
            raise InputError(source, "obstacle 'top' must be Polygon coordinates", index)
        top = top.get("coordinates")
    if len(polys) != 1:
        raise InputError(
            source, "obstacle 'top' needs a Polygon footprint, not a MultiPolygon", index
        )
    return _rings(top, source, index, "obstacle top face")
