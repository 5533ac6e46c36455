"""Read KML/KMZ, ESRI shapefiles (``.shp`` or zipped) and GeoPackages into GeoJSON features.

GDAL does the reading (through pyogrio, whose wheels bundle GDAL with its KML/LIBKML,
ESRI Shapefile and GPKG drivers); pyproj carries every layer from its own CRS to WGS 84
lon/lat. The result is the list of GeoJSON Feature dicts that
:func:`plan_survey.io.geojson_in.terrain_from_geojson` validates, so roles, heights, sizes,
limits and their one-line errors are the GeoJSON loader's (docs/terrain-input.md).

- Every layer with geometry is read (a GeoPackage's tables, a KML's folders, the shapefiles
  of a zip), in the file's order; attribute-only tables are skipped.
- The role of a feature: its ``role_field`` property; where that is missing or empty, the
  layer's name when it names a role (``area``/``areas``, ``obstacle``/``obstacles``,
  ``no-fly`` (also ``no_fly``, ``nofly``, ``no-fly zones``), ``home``); else the GeoJSON
  default (polygons are areas). ``role=`` (CLI ``--obstacles FILE``, ``--no-fly FILE``)
  gives every feature of the file that role, whatever its properties say.
- An obstacle's height: the ``height_field`` property; text that is a number (KML's
  ExtendedData is text) is read as that number, a null as missing.
- An obstacle's ``top`` face: text holding WKT or GeoJSON (a Polygon geometry or its
  coordinates) in the layer's CRS.
- Z and M values are dropped; a GeometryCollection of polygons (KML MultiGeometry) is read
  as a MultiPolygon.

Errors (file missing or empty, GDAL cannot open it, no layers, no CRS, a CRS pyproj does not
know or cannot carry to WGS 84, coordinates it cannot transform) raise :class:`InputError`
naming the file (and the layer where there are several).
"""
from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, shape

from ..errors import InputError
from .geojson_in import MAX_FEATURES, MAX_FILE_BYTES

#: file suffixes read by this module (anything else goes to the GeoJSON reader, unless its
#: first bytes say otherwise: see :func:`sniff_format`)
SUFFIXES = (".kml", ".kmz", ".shp", ".zip", ".gpkg")

#: layer names (lower case, ``_`` and spaces read as ``-``) that give their features a role
LAYER_ROLES = {
    "area": "area", "areas": "area",
    "obstacle": "obstacle", "obstacles": "obstacle",
    "no-fly": "no-fly", "nofly": "no-fly", "no-fly-zone": "no-fly", "no-fly-zones": "no-fly",
    "home": "home",
}

_WGS84 = "EPSG:4326"


def sniff_format(path) -> str | None:
    """'gpkg', 'zip', 'shp', 'kml' or 'geojson' from the file's first bytes and its suffix;
    None when neither tells (the caller then reads GeoJSON, with its messages)."""
    head = b""
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
    except OSError:
        pass
    if head.startswith(b"SQLite format 3\x00"):
        return "gpkg"
    if head.startswith(b"PK\x03\x04"):
        return "zip"
    if head[:4] == b"\x00\x00\x27\x0a":  # the shapefile main header's file code, 9994
        return "shp"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith(b"<") and b"<kml" in head.lower():
        return "kml"
    if text.startswith(b"{"):
        return "geojson"
    suffix = Path(str(path)).suffix.lower()
    if suffix in (".geojson", ".json"):
        return "geojson"
    if suffix in SUFFIXES:
        return {".kmz": "zip"}.get(suffix, suffix[1:])
    return None


def read_vector_features(path, *, role_field: str = "role", height_field: str = "height_m",
                         role: str | None = None) -> list[tuple[dict, str, int]]:
    """The features of every layer of the GIS file at ``path`` as GeoJSON Feature dicts in
    WGS 84 lon/lat, each with the label of where it came from (the file, or ``FILE: layer
    'NAME'`` when the file has several layers) and its 0-based index in that layer."""
    source = str(path)
    _check_file(source)
    try:
        import pyogrio
        import pyogrio.raw
    except ImportError as exc:
        raise InputError(source, f"reading {Path(source).suffix or 'this'} files needs pyogrio "
                         f"(pip install pyogrio): {exc}") from None
    gdal_path = _gdal_path(source)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # GDAL's warnings (pyogrio raises them as warnings)
        try:
            layers = [(str(n), g) for n, g in pyogrio.list_layers(gdal_path)]
        except Exception as exc:  # pyogrio.errors.DataSourceError, and GDAL's others
            if sniff_format(source) == "gpkg" and _empty_geopackage(source):
                layers = []
            else:
                raise InputError(source, f"GDAL cannot read it: {_one_line(exc, source)}") \
                    from None
        if not layers:
            raise InputError(source, "has no layers (no features to read)")
        spatial = [(n, g) for n, g in layers if g is not None]
        if not spatial:
            raise InputError(source, f"none of its {len(layers)} layer(s) has geometry "
                             "(attribute tables only)")
        out: list[tuple[dict, str, int]] = []
        for name, _ in spatial:
            label = source if len(spatial) == 1 else f"{source}: layer {name!r}"
            out.extend(_read_layer(pyogrio, gdal_path, name, label, role_field, height_field,
                                   role, MAX_FEATURES + 1 - len(out)))
            if len(out) > MAX_FEATURES:
                raise InputError(source, f"more than {MAX_FEATURES:,} features, above the "
                                 "limit; split the survey into several files")
    return out


# ----------------------------------------------------------------------------- file level


def _check_file(source: str) -> None:
    if not os.path.exists(source):
        raise InputError(source, "file not found")
    if os.path.isdir(source):
        raise InputError(source, "is a directory, not a terrain file")
    size = os.path.getsize(source)
    if size == 0:
        raise InputError(source, "file is empty")
    if size > MAX_FILE_BYTES:
        raise InputError(source, f"file is {size / 1e6:,.0f} MB, above the "
                         f"{MAX_FILE_BYTES / 1e6:,.0f} MB limit for a terrain file")


def _empty_geopackage(source: str) -> bool:
    """A GeoPackage whose gpkg_contents lists no table (GDAL will not open it read-only)."""
    import sqlite3
    from contextlib import closing

    try:
        with closing(sqlite3.connect(f"file:{os.path.abspath(source)}?mode=ro",
                                     uri=True)) as db:
            return db.execute("SELECT count(*) FROM gpkg_contents").fetchone()[0] == 0
    except sqlite3.Error:
        return False


def _gdal_path(source: str) -> str:
    """A zip that is not a .kmz (a zipped shapefile, or a KMZ under another name) is read
    through GDAL's /vsizip/; LIBKML opens a .kmz itself."""
    suffix = Path(source).suffix.lower()
    if suffix != ".kmz" and sniff_format(source) == "zip":
        return "/vsizip/" + os.path.abspath(source)
    return source


def _one_line(exc: BaseException, source: str, limit: int = 160) -> str:
    """GDAL's message, one short line, without the file name it often repeats."""
    text = " ".join(str(exc).split())
    for prefix in (f"'{source}' ", f"{source}: ", f"{source} "):
        text = text.replace(prefix, "")
    text = text.split("; It might help")[0].strip().rstrip(".;") or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ---------------------------------------------------------------------------- layer level


def _read_layer(pyogrio, gdal_path, name, label, role_field, height_field, role, max_features):
    try:  # at most one feature past the limit is read: enough to refuse the file
        meta, _, geometries, field_data = pyogrio.raw.read(
            gdal_path, layer=name, force_2d=True, datetime_as_string=True,
            max_features=max_features)
    except Exception as exc:
        what = ("unknown coordinate reference system" if type(exc).__name__ == "CRSError"
                else "GDAL cannot read the layer")
        raise InputError(label, f"{what}: {_one_line(exc, gdal_path)}") from None
    fields = [str(f) for f in meta["fields"]]
    columns = [np.asarray(col).tolist() for col in field_data]
    to_wgs84 = _transformer(meta.get("crs"), label) if len(geometries) else None
    layer_role = LAYER_ROLES.get(name.strip().lower().replace("_", "-").replace(" ", "-"))
    features = []
    for i, wkb in enumerate(geometries):
        props = {f: col[i] for f, col in zip(fields, columns)}
        _normalise_properties(props, role_field, height_field, role or None, layer_role)
        if "top" in props and isinstance(props["top"], str):
            props["top"] = _top_coordinates(props["top"], to_wgs84, label, i)
        geometry = None
        if wkb is not None:
            geometry = _to_geojson(shapely.from_wkb(wkb), to_wgs84, label, i)
        features.append(({"type": "Feature", "properties": props, "geometry": geometry},
                         label, i))
    return features


def _normalise_properties(props: dict, role_field: str, height_field: str,
                          forced_role: str | None, layer_role: str | None) -> None:
    value = props.get(role_field)
    if isinstance(value, str):
        value = value.strip() or None
    if forced_role is not None:
        value = forced_role
    elif value is None:
        value = layer_role
    if value is None:
        props.pop(role_field, None)
    else:
        props[role_field] = value
    h = props.get(height_field)
    if isinstance(h, float) and math.isnan(h):  # a null in a numeric column
        props[height_field] = None
    elif isinstance(h, str):
        text = h.strip()
        if not text:
            props[height_field] = None
        else:
            try:
                props[height_field] = float(text)
            except ValueError:
                pass  # left as text: the GeoJSON checks say it is not a number


def _transformer(crs_text, label: str):
    """A function (x, y) -> (lon, lat) arrays for the layer's CRS; None for WGS 84 itself."""
    if not crs_text:
        raise InputError(label, "has no coordinate reference system (a shapefile needs its "
                         ".prj file); cannot place it on the ground")
    from pyproj import CRS, Transformer
    from pyproj.exceptions import CRSError, ProjError

    try:
        crs = CRS.from_user_input(crs_text)
    except CRSError:
        raise InputError(label, f"unknown coordinate reference system "
                         f"{_cut(str(crs_text))}") from None
    if crs == CRS.from_user_input(_WGS84):
        return None
    name = crs.name or "unnamed"
    try:
        if "engineering" in crs.type_name.lower():
            raise ProjError("engineering CRS")
        transformer = Transformer.from_crs(crs, _WGS84, always_xy=True)
    except (CRSError, ProjError):
        raise InputError(label, f"its CRS {_cut(name)} cannot be transformed to WGS 84 "
                         "(a local, engineering or planetary CRS?)") from None

    def to_wgs84(x, y):
        return transformer.transform(x, y, errcheck=False)

    return to_wgs84


def _cut(text: str, limit: int = 60) -> str:
    text = " ".join(text.split())
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def _project(geom, to_wgs84, label: str, index: int):
    if to_wgs84 is None or geom.is_empty:
        out = geom
    else:
        def fn(xy):
            lon, lat = to_wgs84(xy[:, 0], xy[:, 1])
            return np.column_stack([lon, lat])
        try:
            out = shapely.transform(geom, fn)
        except Exception as exc:  # pyproj raising for a point outside its domain
            raise InputError(label, f"coordinates cannot be transformed to WGS 84 lon/lat: "
                             f"{_one_line(exc, label)}", index) from None
    coords = shapely.get_coordinates(out)
    finite = np.isfinite(coords).all(axis=1)
    if not finite.all():
        x, y = shapely.get_coordinates(geom)[~finite][0]
        raise InputError(label, f"coordinates [{x:g}, {y:g}] cannot be transformed to WGS 84 "
                         "lon/lat (outside the CRS's domain?)", index)
    return out


def _to_geojson(geom, to_wgs84, label: str, index: int) -> dict:
    if isinstance(geom, shapely.GeometryCollection) and not geom.is_empty:
        parts = [p for g in geom.geoms for p in getattr(g, "geoms", [g])]
        if all(isinstance(p, Polygon) for p in parts):
            geom = MultiPolygon(parts) if len(parts) > 1 else parts[0]
    return json.loads(shapely.to_geojson(_project(geom, to_wgs84, label, index)))


def _top_coordinates(text: str, to_wgs84, label: str, index: int):
    """An obstacle's ``top`` given as WKT or GeoJSON text in the layer's CRS -> Polygon
    coordinates in lon/lat."""
    geom = None
    stripped = text.strip()
    try:
        if stripped[:1] in "[{":
            obj = json.loads(stripped)
            if isinstance(obj, list):
                obj = {"type": "Polygon", "coordinates": obj}
            geom = shape(obj)
        else:
            geom = shapely.from_wkt(stripped)
    except Exception:
        geom = None
    if not isinstance(geom, Polygon) or geom.is_empty:
        raise InputError(label, "obstacle 'top' must be a Polygon, as WKT or GeoJSON text in "
                         f"the layer's CRS (got {_cut(text, 40)})", index)
    return json.loads(shapely.to_geojson(_project(geom, to_wgs84, label, index)))["coordinates"]
