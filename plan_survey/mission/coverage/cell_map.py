"""How many vantage points see each cell of a grid over the area: the coverage map.

This is a *view* (for plots and reviews), not the certificate: the certificate
(mission/coverage/flat.py, coverage_los.py) is exact or uses its own raster. Frame: the terrain's
local frame, x east, y north, metres; cell centres at ``x_m[j], y_m[i]``.

On flat ground without obstacles a vantage point sees exactly the disk of radius
``footprint_radius_m`` beneath it, so the count is a sum of disk indicators. With obstacles or
a DEM, a line-of-sight module (plan_survey.terrain.visibility) is used when it is present;
otherwise the disk count is returned with ``method = "footprint-disks"`` so a caller can say
that occlusion was not modelled.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from ...terrain.model import Terrain
from ..types import VantageSet


@dataclass(frozen=True)
class CoverageMap:
    """``count[i, j]``: vantage points seeing cell (x_m[j], y_m[i]); ``inside[i, j]``: the cell
    centre is in the area (outside cells have count 0 and should not be shown)."""

    x_m: np.ndarray
    y_m: np.ndarray
    count: np.ndarray
    inside: np.ndarray
    resolution_m: float
    method: str
    #: per vantage point, the flat indices (into ``count.ravel()``) of the cells it sees
    seen_cells: tuple = ()

    def seen_area_m2(self, k: int) -> float:
        """Ground area (m², at the map's resolution) that vantage point k sees."""
        return float(len(self.seen_cells[k]) * self.resolution_m ** 2)

    def sole_area_m2(self, k: int) -> float:
        """Ground area (m²) that only vantage point k sees: what is lost without it."""
        idx = self.seen_cells[k]
        return float(np.count_nonzero(self.count.ravel()[idx] == 1) * self.resolution_m ** 2)

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) of the cells, for matplotlib's imshow."""
        h = self.resolution_m / 2.0
        return (self.x_m[0] - h, self.x_m[-1] + h, self.y_m[0] - h, self.y_m[-1] + h)

    @property
    def unseen_fraction(self) -> float:
        n = int(self.inside.sum())
        return float(((self.count == 0) & self.inside).sum() / n) if n else 0.0


def grid_for(terrain: Terrain, max_cells: int = 400, resolution_m: float | None = None):
    """Cell-centre coordinates covering the area's bounding box, at most ``max_cells`` a side."""
    minx, miny, maxx, maxy = terrain.region.bounds
    if resolution_m is None:
        resolution_m = max(maxx - minx, maxy - miny, 1e-9) / max_cells
    nx = max(1, int(np.ceil((maxx - minx) / resolution_m)))
    ny = max(1, int(np.ceil((maxy - miny) / resolution_m)))
    x = minx + (np.arange(nx) + 0.5) * resolution_m
    y = miny + (np.arange(ny) + 0.5) * resolution_m
    return x, y, float(resolution_m)


def view_resolution_m(terrain: Terrain, certificate=None, max_cells: int = 400,
                      finest_cells: int = 600) -> float:
    """Cell size (m) for a coverage map: the certificate's own cells when it has them (so the
    map and the certificate count the same cells), but no finer than ``finest_cells`` a
    side; otherwise ``max_cells`` a side."""
    minx, miny, maxx, maxy = terrain.region.bounds
    extent = max(maxx - minx, maxy - miny, 1e-9)
    res = getattr(certificate, "resolution_m", None)
    if res:
        return float(max(res, extent / finest_cells))
    return float(extent / max_cells)


def disk_cells(x_m: np.ndarray, y_m: np.ndarray, cx: float, cy: float, r: float) -> np.ndarray:
    """Flat indices (row-major, rows = y) of the grid cells whose centre is within r of c.

    Only the window of cells around the disk is examined, so the cost is the footprint's
    area in cells, not the whole grid.
    """
    if len(x_m) == 0 or len(y_m) == 0:
        return np.zeros(0, np.intp)
    res_x = x_m[1] - x_m[0] if len(x_m) > 1 else 1.0
    res_y = y_m[1] - y_m[0] if len(y_m) > 1 else 1.0
    j0 = max(0, int(np.floor((cx - r - x_m[0]) / res_x)))
    j1 = min(len(x_m), int(np.ceil((cx + r - x_m[0]) / res_x)) + 1)
    i0 = max(0, int(np.floor((cy - r - y_m[0]) / res_y)))
    i1 = min(len(y_m), int(np.ceil((cy + r - y_m[0]) / res_y)) + 1)
    if j0 >= j1 or i0 >= i1:
        return np.zeros(0, np.intp)
    dx = x_m[j0:j1] - cx
    dy = y_m[i0:i1, None] - cy
    ii, jj = np.nonzero(dx * dx + dy * dy <= r * r)
    return (ii + i0) * len(x_m) + (jj + j0)


def disk_counts(x_m: np.ndarray, y_m: np.ndarray, centres_m: np.ndarray,
                radii_m: np.ndarray) -> np.ndarray:
    """count[i, j] = #{k : |(x_j, y_i) − c_k| ≤ r_k} on a regular grid."""
    count = np.zeros(len(y_m) * len(x_m), dtype=np.int32)
    for (cx, cy), r in zip(np.asarray(centres_m, float).reshape(-1, 2),
                           np.asarray(radii_m, float)):
        count[disk_cells(x_m, y_m, cx, cy, r)] += 1
    return count.reshape(len(y_m), len(x_m))


def _line_of_sight_counts(terrain: Terrain, vantage: VantageSet, camera, resolution_m: float):
    """Counts by line of sight (plan_survey.terrain.visibility) on a grid of ``resolution_m``
    cells over the surveyed region (areas minus obstacle footprints).
    Returns (x, y, count, inside)."""
    from ...terrain import visibility as vis

    occ = vis.build_occluders(terrain)
    grid = vis.cell_grid(terrain, resolution_m, occ=occ)
    tan_half = float(camera.half_angle_tan)
    eyes = vis.vantage_amsl_m(vantage.xy_m, vantage.alt_m, occ)
    ny, nx = grid.index_map.shape
    x = grid.x0_m + grid.res_m * np.arange(nx)
    y = grid.y0_m + grid.res_m * np.arange(ny)
    inside = grid.index_map >= 0
    flat_of_cell = np.flatnonzero(inside.ravel())  # cell number -> flat grid index
    count = np.zeros(ny * nx, dtype=np.int32)
    seen = []
    from .los import camera_pyramid, uses_pyramid
    yaws = (np.asarray(vantage.yaw_deg, float) if uses_pyramid(vantage, camera)
            else [None] * len(eyes))
    for p, yaw in zip(eyes, yaws):
        # rectangle footprints: the camera's pyramid at the point's yaw, as the certificate
        pyr = None if yaw is None else camera_pyramid(camera, yaw)
        cells = flat_of_cell[vis.cells_seen_from(p, grid, occ, tan_half, pyramid=pyr)]
        count[cells] += 1
        seen.append(cells)
    return x, y, count.reshape(ny, nx), inside, tuple(seen)


def coverage_map(terrain: Terrain, vantage: VantageSet, camera=None, *, max_cells: int = 400,
                 resolution_m: float | None = None) -> CoverageMap:
    """The coverage map of ``vantage`` over ``terrain`` (see the module docstring).

    ``camera`` is needed for line of sight (obstacles or a DEM); without it, or without the
    visibility module, the flat-ground footprint disks are counted.
    """
    x, y, res = grid_for(terrain, max_cells=max_cells, resolution_m=resolution_m)
    if camera is not None and (terrain.obstacles or not terrain.is_flat):
        got = _line_of_sight_counts(terrain, vantage, camera, res)
        if got is not None:
            gx, gy, count, inside, seen = got
            return CoverageMap(x_m=gx, y_m=gy, count=count, inside=inside, resolution_m=res,
                               method="line-of-sight", seen_cells=seen)
    X, Y = np.meshgrid(x, y)
    inside = shapely.contains_xy(terrain.region, X, Y).ravel()
    count = np.zeros(len(y) * len(x), dtype=np.int32)
    seen = []
    for (cx, cy), r in zip(vantage.xy_m, vantage.footprint_radius_m):
        cells = disk_cells(x, y, float(cx), float(cy), float(r))
        cells = cells[inside[cells]]  # ground outside the area is not part of the map
        count[cells] += 1
        seen.append(cells)
    return CoverageMap(x_m=x, y_m=y, count=count.reshape(len(y), len(x)),
                       inside=inside.reshape(len(y), len(x)), resolution_m=res,
                       method="footprint-disks", seen_cells=tuple(seen))
