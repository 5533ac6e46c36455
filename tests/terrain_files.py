"""Helpers to write terrain GeoJSON for tests: shapes drawn in metres near Katoomba, NSW.

``ring(points_m)`` converts local offsets (metres east/north of ORIGIN_M in FRAME, UTM 56 S)
to a closed GeoJSON ring of [lon, lat]; ``feature`` and ``collection`` build the rest.
"""
from __future__ import annotations

import json

from plan_survey.terrain.frame import LocalFrame

FRAME = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
ORIGIN_M = (251000.0, 6267000.0)


def lonlat(x_m: float, y_m: float) -> list[float]:
    lon, lat = FRAME.to_wgs84(ORIGIN_M[0] + x_m, ORIGIN_M[1] + y_m)
    return [float(lon), float(lat)]


def ring(points_m, close: bool = True) -> list[list[float]]:
    pts = [lonlat(x, y) for x, y in points_m]
    return pts + [pts[0]] if close else pts


def box_m(x0, y0, x1, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def polygon(shell_m, *holes_m) -> dict:
    return {"type": "Polygon", "coordinates": [ring(shell_m)] + [ring(h) for h in holes_m]}


def point(x_m, y_m) -> dict:
    return {"type": "Point", "coordinates": lonlat(x_m, y_m)}


def feature(geometry, **properties) -> dict:
    return {"type": "Feature", "properties": properties, "geometry": geometry}


def collection(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def write(tmp_path, data, name="terrain.geojson"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data, indent=1))
    return path


def local_xy(x_m, y_m):
    """Offsets (m) from ORIGIN_M -> absolute local coordinates in FRAME."""
    return ORIGIN_M[0] + x_m, ORIGIN_M[1] + y_m


def small_area_file(tmp, name="small.geojson", d=0.0004):
    """A 2d x 1.6d degree area (d = 0.0004: about 74 m x 71 m) near Katoomba, in WGS84: the
    small terrain the upload, capacity, progress and map tests plan quickly."""
    from pathlib import Path
    ring_ = [[150.31, -33.71], [150.31 + 2 * d, -33.71], [150.31 + 2 * d, -33.71 + 1.6 * d],
             [150.31, -33.71 + 1.6 * d], [150.31, -33.71]]
    path = Path(tmp) / name
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "area"},
         "geometry": {"type": "Polygon", "coordinates": [ring_]}}]}))
    return path
