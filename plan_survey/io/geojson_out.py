"""plan.geojson: areas, obstacles, no-fly zones, home, vantage points and one tour per UAV.

Coordinates are WGS84 lon/lat (RFC 7946). Vantage points carry ``alt_m`` (above the terrain
surface beneath), ``footprint_radius_m`` and ``index``; tours carry ``uav`` and altitude above
ground as the third coordinate.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np
import shapely
from shapely.geometry import mapping

from ..mission.types import Tour, VantageSet
from ..terrain.model import Terrain


def _to_lonlat(terrain: Terrain, geom):
    def fn(xy: np.ndarray) -> np.ndarray:
        lon, lat = terrain.frame.to_wgs84(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])
    return shapely.transform(geom, fn)


def _feature(geometry: dict, **props) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def plan_feature_collection(terrain: Terrain, vantage: VantageSet, tours: Sequence[Tour]) -> dict:
    feats = [_feature(mapping(_to_lonlat(terrain, a)), role="area") for a in terrain.areas]
    for ob in terrain.obstacles:
        feats.append(_feature(mapping(_to_lonlat(terrain, ob.footprint)), role="obstacle",
                              height_m=ob.height_m))
    feats += [_feature(mapping(_to_lonlat(terrain, z)), role="no-fly") for z in terrain.no_fly]
    feats.append(_feature(mapping(_to_lonlat(terrain, terrain.home)), role="home"))
    if len(vantage):
        lon, lat = terrain.frame.to_wgs84(vantage.xy_m[:, 0], vantage.xy_m[:, 1])
        for i in range(len(vantage)):
            feats.append(_feature({"type": "Point", "coordinates": [float(lon[i]), float(lat[i])]},
                                  role="vantage", index=i, alt_m=float(vantage.alt_m[i]),
                                  footprint_radius_m=float(vantage.footprint_radius_m[i])))
    for k, tour in enumerate(tours):
        p = np.asarray(tour.path_m, float)
        lon, lat = terrain.frame.to_wgs84(p[:, 0], p[:, 1])
        coords = [[float(a), float(b), float(c)] for a, b, c in zip(lon, lat, p[:, 2])]
        extra = ({"sortie": int(tour.notes["sortie"])} if tour.notes.get("sortie") is not None
                 else {})   # one of a UAV's several flights (mission/sorties.py)
        feats.append(_feature({"type": "LineString", "coordinates": coords}, role="tour",
                              uav=int(tour.notes.get("uav", k)) + 1, planner=tour.planner,
                              length_m=tour.length_m, mission_time_s=tour.time_s, **extra))
    return {"type": "FeatureCollection", "features": feats}


def write_plan_geojson(path: Path, terrain: Terrain, vantage: VantageSet,
                       tours: Sequence[Tour]) -> None:
    Path(path).write_text(json.dumps(plan_feature_collection(terrain, vantage, tours)) + "\n")
