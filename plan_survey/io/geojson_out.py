"""plan.geojson: areas, obstacles, no-fly zones, home, vantage points and one tour per UAV.

Coordinates are WGS84 lon/lat (RFC 7946). Vantage points carry ``alt_m`` (above the terrain
surface beneath), ``footprint_radius_m`` and ``index``; tours carry ``uav`` and altitude above
ground as the third coordinate.

Tours are decimated to what a map needs: the planner's path is sampled every few
decimetres (thousands of vertices per kilometre); the LineString keeps the vertices a
Douglas–Peucker pass in 3-D (x, y, altitude, metres) needs to stay within
``TOUR_TOLERANCE_M`` = 0.25 m of it (≪ δ, the 2 m default acceptance radius), capped at
``TOUR_MAX_VERTICES`` per tour (the tolerance doubles until the cap holds). The symmetric
distance between the two lines is at most the tolerance, horizontally and in altitude. Each
tour's ``simplified`` property states the method, the tolerance used and both vertex counts;
``length_m`` is the full path's. The full path stays in the mission files. Trigger points (``role="trigger"``) are the waypoints after
which a mission takes a photo (IMAGE_START_CAPTURE), with ``uav``, ``photo`` (the capture
sequence number) and ``mission_seq`` (the waypoint's item).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np
import shapely
from shapely.geometry import Point, mapping

from ..mission.items import capture_points
from ..mission.types import Mission, Tour, VantageSet
from ..terrain.model import Terrain


#: largest distance (m) of the decimated tour line from the planned path
TOUR_TOLERANCE_M = 0.25
#: most vertices a tour LineString keeps (the tolerance grows until it holds)
TOUR_MAX_VERTICES = 20_000


def douglas_peucker(points: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Indices of the vertices of ``points`` (k, d) that Douglas–Peucker keeps: every
    dropped vertex lies within ``tolerance_m`` of the segment between the kept vertices
    around it (distance to the segment, not the line), so the two polylines are within
    ``tolerance_m`` of each other both ways. Iterative (no recursion limit), compiled."""
    p = np.ascontiguousarray(points, float)
    n = len(p)
    if n <= 2:
        return np.arange(n)
    from ._dp_kernel import split_tolerances
    return np.nonzero(split_tolerances(p, float(tolerance_m)) > tolerance_m)[0]


def decimate_path(path_m: np.ndarray, tolerance_m: float = TOUR_TOLERANCE_M,
                  max_vertices: int = TOUR_MAX_VERTICES) -> tuple[np.ndarray, float]:
    """(the kept vertices of ``path_m``, the tolerance used): Douglas–Peucker at
    ``tolerance_m``, doubled until at most ``max_vertices`` remain. One pass: the vertices
    Douglas–Peucker keeps at a larger tolerance are those whose split distance, and every
    enclosing split's, exceed it (:func:`._dp_kernel.split_tolerances`)."""
    p = np.ascontiguousarray(path_m, float)
    tol = float(tolerance_m)
    if len(p) <= 2:
        return p, tol
    from ._dp_kernel import split_tolerances
    eff = split_tolerances(p, tol)
    while True:
        keep = eff > tol
        if int(keep.sum()) <= max(2, max_vertices):
            return p[keep], tol
        tol *= 2.0


def _to_lonlat(terrain: Terrain, geom):
    def fn(xy: np.ndarray) -> np.ndarray:
        lon, lat = terrain.frame.to_wgs84(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])
    return shapely.transform(geom, fn)


def _feature(geometry: dict, **props) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def plan_feature_collection(terrain: Terrain, vantage: VantageSet, tours: Sequence[Tour],
                            missions: Sequence[Mission] = ()) -> dict:
    feats = [_feature(mapping(_to_lonlat(terrain, a)), role="area") for a in terrain.areas]
    for ob in terrain.obstacles:
        feats.append(_feature(mapping(_to_lonlat(terrain, ob.footprint)), role="obstacle",
                              height_m=ob.height_m))
    feats += [_feature(mapping(_to_lonlat(terrain, z)), role="no-fly") for z in terrain.no_fly]
    for k, xy in enumerate(terrain.launches_xy_m):   # home, and any other launch points
        feats.append(_feature(mapping(_to_lonlat(terrain, Point(xy))), role="home",
                              **({"home": k + 1} if len(terrain.launches_xy_m) > 1 else {})))
    if len(vantage):
        lon, lat = terrain.frame.to_wgs84(vantage.xy_m[:, 0], vantage.xy_m[:, 1])
        for i in range(len(vantage)):
            feats.append(_feature({"type": "Point", "coordinates": [float(lon[i]), float(lat[i])]},
                                  role="vantage", index=i, alt_m=float(vantage.alt_m[i]),
                                  footprint_radius_m=float(vantage.footprint_radius_m[i]),
                                  **({} if vantage.yaw_deg is None else
                                     {"yaw_deg": float(vantage.yaw_deg[i])})))
    for k, tour in enumerate(tours):
        full = np.asarray(tour.path_m, float)
        p, tol = decimate_path(full)
        lon, lat = terrain.frame.to_wgs84(p[:, 0], p[:, 1])
        coords = [[float(a), float(b), float(c)] for a, b, c in zip(lon, lat, p[:, 2])]
        extra = ({"sortie": int(tour.sortie_number)} if tour.sortie_number is not None
                 else {})   # one of a UAV's several flights (mission/sorties.py)
        uav = k if tour.uav_index is None else int(tour.uav_index)
        feats.append(_feature({"type": "LineString", "coordinates": coords}, role="tour",
                              uav=uav + 1, planner=tour.planner,
                              length_m=tour.length_m, mission_time_s=tour.time_s,
                              simplified={"method": "Douglas-Peucker (3-D, metres)",
                                          "tolerance_m": tol, "vertices": len(p),
                                          "path_vertices": len(full)}, **extra))
    for m in missions:
        for k, wp in enumerate(capture_points(m)):
            feats.append(_feature({"type": "Point",
                                   "coordinates": [float(wp.lon_deg), float(wp.lat_deg)]},
                                  role="trigger", uav=m.uav_id, photo=k + 1,
                                  mission_seq=wp.seq))
    return {"type": "FeatureCollection", "features": feats}


def write_plan_geojson(path: Path, terrain: Terrain, vantage: VantageSet,
                       tours: Sequence[Tour], missions: Sequence[Mission] = ()) -> None:
    Path(path).write_text(json.dumps(plan_feature_collection(terrain, vantage, tours,
                                                             missions)) + "\n")
