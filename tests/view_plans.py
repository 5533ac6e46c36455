"""Hand-made SurveyPlans for the view tests (plot, HTML map, summary), built without the
vantage generator so these tests check the views, not the planners.

The vantage set is a square grid of spacing 1.3·R (a square grid of disks of radius R covers
the plane for spacing ≤ √2·R); points are split between UAVs by x and each part gets a
straight-leg ETSP tour; the certificate is computed here with shapely from 256-gon disks
(inscribed, so conservative).
"""
from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from plan_survey.mission.items import build_missions
from plan_survey.mission.tours.registry import plan_etsp_waypoints
from plan_survey.mission.types import CoverageCertificate, FleetPlan, VantageSet
from plan_survey.models import Camera, Limits, Multirotor
from plan_survey.mission.types import home_pose_m
from plan_survey.plan import SurveyPlan
from plan_survey.terrain.frame import LocalFrame
from plan_survey.terrain.model import Obstacle, Terrain


def make_terrain(*, obstacles: bool = False, dem: bool = False, no_fly: bool = False) -> Terrain:
    frame = LocalFrame.for_lonlat_bounds(150.30, -33.72, 150.32, -33.70)
    x0, y0 = (float(v) for v in frame.to_local(150.31, -33.71))
    area = Polygon([(x0, y0), (x0 + 400, y0), (x0 + 400, y0 + 260), (x0 + 150, y0 + 300),
                    (x0, y0 + 300)],
                   holes=[[(x0 + 250, y0 + 60), (x0 + 320, y0 + 60), (x0 + 320, y0 + 130),
                           (x0 + 250, y0 + 130)]])
    obs = []
    if obstacles:
        obs = [Obstacle(footprint=box(x0 + 60, y0 + 60, x0 + 100, y0 + 110),
                        top=box(x0 + 60, y0 + 60, x0 + 100, y0 + 110), height_m=25.0),
               Obstacle(footprint=box(x0 + 150, y0 + 180, x0 + 190, y0 + 210),
                        top=box(x0 + 150, y0 + 180, x0 + 190, y0 + 210), height_m=8.0)]
    elevation = None
    if dem:
        def elevation(x, y):  # a smooth hill, 60 m high, AMSL metres
            return 900.0 + 60.0 * np.exp(-(((x - x0 - 200) / 120) ** 2
                                           + ((y - y0 - 150) / 90) ** 2))
    zones = [box(x0 + 330, y0 + 200, x0 + 380, y0 + 240)] if no_fly else []
    return Terrain(source="tests/hand-made.geojson", frame=frame, areas=[area],
                   home_xy_m=(x0 + 10.0, y0 + 10.0), obstacles=obs, no_fly=zones,
                   ground_amsl_m=900.0, elevation=elevation,
                   dem_resolution_m=5.0 if dem else None)


def grid_vantage(terrain: Terrain, camera: Camera, alt_m: float = 50.0,
                 drop: int | None = None) -> VantageSet:
    """Square grid of vantage points, altitudes alternating alt_m, alt_m + 10 by row (spacing
    from the lower one). ``drop`` removes one point (to leave ground uncovered)."""
    r = camera.footprint_radius_m(alt_m)
    s = 1.3 * r
    minx, miny, maxx, maxy = terrain.region.bounds
    xs = np.arange(minx + s / 2, maxx + s / 2, s)
    ys = np.arange(miny + s / 2, maxy + s / 2, s)
    X, Y = np.meshgrid(xs, ys)
    rows = np.broadcast_to(np.arange(len(ys))[:, None], X.shape)
    alt = np.where(rows % 2 == 0, alt_m, alt_m + 10.0).ravel()
    xy = np.column_stack([X.ravel(), Y.ravel()])
    radius = np.array([camera.footprint_radius_m(a) for a in alt])
    keep = shapely.intersects(terrain.region, shapely.buffer(shapely.points(xy), radius))
    xy, alt, radius = xy[keep], alt[keep], radius[keep]
    if drop is not None:
        xy, alt, radius = (np.delete(a, drop, axis=0) for a in (xy, alt, radius))
    return VantageSet(xy_m=xy, alt_m=alt, footprint_radius_m=radius, method="test-grid")


def certificate_of(terrain: Terrain, vantage: VantageSet) -> CoverageCertificate:
    disks = shapely.union_all(shapely.buffer(shapely.points(vantage.xy_m),
                                             vantage.footprint_radius_m, quad_segs=64))
    region = terrain.region
    rest = region.difference(disks)
    area = region.area
    # a stated resolution (as a raster certificate has) keeps the views' line-of-sight maps
    # coarse, hence quick, on the DEM/obstacle fixtures
    res = 2.0 if (terrain.obstacles or not terrain.is_flat) else None
    return CoverageCertificate(fraction_seen=1.0 - rest.area / area, uncovered_area_m2=rest.area,
                               area_m2=area, method="test-disk-union", uncovered=rest,
                               resolution_m=res)


def make_plan(*, uavs: int = 2, drop: int | None = None, **terrain_kw) -> SurveyPlan:
    terrain = make_terrain(**terrain_kw)
    camera, vehicle, limits = Camera(fov_deg=90.0), Multirotor(), Limits()
    v = grid_vantage(terrain, camera, drop=drop)
    home = home_pose_m(terrain, v)
    parts = np.array_split(np.argsort(v.xy_m[:, 0], kind="stable"), uavs)
    tours = []
    for idx in parts:
        tour = plan_etsp_waypoints(v.points_m[idx], home, vehicle, limits)
        # back to the indices of the whole vantage set
        from dataclasses import replace
        wps = [replace(w, vantage_index=int(idx[w.vantage_index])) for w in tour.waypoints]
        tours.append(replace(tour, waypoints=wps, order=[int(idx[i]) for i in tour.order]))
    fleet = FleetPlan(tours=tours, mode="partition" if uavs > 1 else "single",
                      start_offsets_s=[0.0] * uavs)
    missions = build_missions(tours, terrain, vehicle, limits)
    return SurveyPlan(terrain=terrain, camera=camera, vehicle=vehicle, limits=limits,
                      vantage=v, certificate=certificate_of(terrain, v), fleet=fleet,
                      missions=missions, planning_time_s=0.0)
