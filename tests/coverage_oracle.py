"""An independent coverage oracle for the tests: dense point sampling + a k-d tree.

It shares no code with the generator (clipped Voronoi cells) or the certificate (GEOS union
of footprint polygons): it samples the region on a fine grid, on every boundary vertex and
along every boundary edge, and asks scipy's cKDTree for each sample's distance to the
nearest vantage point, comparing with the true (circular) footprint radius.
"""
from __future__ import annotations

import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Polygon, box

from plan_survey.terrain.frame import LocalFrame
from plan_survey.terrain.model import Terrain

FRAME = LocalFrame.for_lonlat_bounds(150.3, -33.72, 150.32, -33.70)


def terrain_of(geom, no_fly=()) -> Terrain:
    """A flat Terrain whose areas are the polygons of ``geom`` (local metres)."""
    areas = [g for g in shapely.get_parts(geom) if isinstance(g, Polygon)]
    c = geom.representative_point()
    return Terrain(source="test", frame=FRAME, areas=areas, home_xy_m=(c.x, c.y),
                   no_fly=list(no_fly))


def region_samples(region, spacing_m: float) -> np.ndarray:
    """Grid points inside ``region`` plus its boundary vertices and points along its edges."""
    x0, y0, x1, y1 = region.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1 + spacing_m, spacing_m),
                         np.arange(y0, y1 + spacing_m, spacing_m))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    grid = grid[shapely.contains_xy(region, grid[:, 0], grid[:, 1])]
    edge = shapely.get_coordinates(shapely.segmentize(region.boundary, spacing_m / 2.0))
    return np.vstack([grid, edge])


def uncovered_samples(region, xy_m: np.ndarray, radius_m, spacing_m: float) -> np.ndarray:
    """Samples of ``region`` farther than their nearest point's radius from every point.

    ``radius_m`` is a scalar or per-point array; with per-point radii every point within the
    largest radius is checked.
    """
    s = region_samples(region, spacing_m)
    if len(xy_m) == 0:
        return s
    radius = np.broadcast_to(np.asarray(radius_m, float), (len(xy_m),))
    tree = cKDTree(xy_m)
    k = min(len(xy_m), 8)
    d, idx = tree.query(s, k=k)
    d = d.reshape(len(s), k)
    idx = idx.reshape(len(s), k)
    seen = (d <= radius[np.minimum(idx, len(xy_m) - 1)]).any(axis=1)
    return s[~seen]


__all__ = ["FRAME", "terrain_of", "region_samples", "uncovered_samples", "box"]
