"""The one entry point that loads a terrain, whatever its format (CLI and Python API).

:func:`load_terrain` reads the terrain file (GeoJSON by :mod:`.geojson_in`; KML/KMZ,
shapefile, zipped shapefile, GeoPackage by :mod:`.vector_in`, chosen by the file's first
bytes, else its suffix), adds the features of the extra ``obstacles`` and ``no_fly`` files
(any of these formats; every feature gets that role), and validates them all together with
:func:`.geojson_in.terrain_from_geojson`, so every check and message is the GeoJSON one.
An error about one feature names the file (and layer) it came from and its index there.
"""
from __future__ import annotations

import os
from collections.abc import Iterable

from ..errors import InputError
from ..terrain.model import Terrain
from .geojson_in import attach_dem, read_features, terrain_from_geojson


def load_terrain(path, *, force: bool = False, dem_path=None, role_field: str = "role",
                 height_field: str = "height_m", obstacles=(), no_fly=()) -> Terrain:
    """Read the terrain at ``path`` plus the ``obstacles`` and ``no_fly`` files (a path or a
    list of paths each) into one Terrain; a DEM at ``dem_path`` if given.

    ``role_field`` / ``height_field`` name the property holding a feature's role / an
    obstacle's height in metres. Raises :class:`InputError` for any bad input."""
    _check_field("--role-field", role_field)
    _check_field("--height-field", height_field)
    source = str(path)
    entries = _read(source, role_field, height_field, None)
    for role, files in (("obstacle", obstacles), ("no-fly", no_fly)):
        for extra in _paths(files):
            entries.extend(_read(str(extra), role_field, height_field, role))
    data = {"type": "FeatureCollection", "features": [f for f, _, _ in entries]}
    try:
        terrain = terrain_from_geojson(data, source=source, force=force,
                                       role_field=role_field, height_field=height_field)
    except InputError as exc:
        if exc.feature_index is None or not 0 <= exc.feature_index < len(entries):
            raise
        _, origin, local_index = entries[exc.feature_index]
        raise InputError(origin, exc.problem, local_index) from None
    return attach_dem(terrain, dem_path)


def _read(source: str, role_field: str, height_field: str, role) -> list:
    from .vector_in import SUFFIXES, sniff_format

    kind = sniff_format(source) if os.path.isfile(source) else None
    if kind in ("gpkg", "zip", "shp", "kml") or (
            kind is None and os.path.splitext(source)[1].lower() in SUFFIXES):
        from .vector_in import read_vector_features
        return read_vector_features(source, role_field=role_field,
                                    height_field=height_field, role=role)
    features = read_features(source)
    if role is not None:
        features = [_with_role(f, role_field, role) for f in features]
    return [(f, source, i) for i, f in enumerate(features)]


def _with_role(feature, role_field: str, role: str):
    if not isinstance(feature, dict):
        return feature  # the GeoJSON checks name what is wrong with it
    props = feature.get("properties")
    if props is None:
        props = {}
    if not isinstance(props, dict):
        return feature
    return {**feature, "properties": {**props, role_field: role}}


def _paths(files) -> list:
    if files is None:
        return []
    if isinstance(files, (str, os.PathLike)):
        return [files]
    if isinstance(files, Iterable):
        return list(files)
    raise InputError("obstacles/no_fly", f"expected a path or a list of paths, not "
                     f"{type(files).__name__}")


def _check_field(flag: str, name) -> None:
    if not isinstance(name, str) or not name.strip():
        raise InputError(flag, f"must name a property, got {name!r}")
