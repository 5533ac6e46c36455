"""Terrains with obstacles and DEMs for the occlusion tests, built directly in metres.

``terrain(area, obstacles, dem=None)``: a Terrain in a UTM frame near Katoomba; obstacles as
(footprint, top or None, height_m) tuples. ``EXAMPLES`` points at the committed examples.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

from plan_survey.terrain.dem import Dem
from plan_survey.terrain.frame import LocalFrame
from plan_survey.terrain.model import Obstacle, Terrain

FRAME = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def terrain(area, obstacles=(), *, dem: Dem | None = None, home=None, no_fly=(),
            ground_amsl_m: float = 0.0) -> Terrain:
    obs = []
    for k, (fp, top, h) in enumerate(obstacles):
        fp = Polygon(fp) if not isinstance(fp, Polygon) else fp
        top = fp if top is None else (Polygon(top) if not isinstance(top, Polygon) else top)
        obs.append(Obstacle(footprint=fp, top=top, height_m=float(h), feature_index=k + 1))
    home = home if home is not None else tuple(area.representative_point().coords[0])
    return Terrain(source="test", frame=FRAME, areas=[area], home_xy_m=home,
                   obstacles=tuple(obs), no_fly=tuple(no_fly), ground_amsl_m=ground_amsl_m,
                   elevation=dem, dem_resolution_m=None if dem is None else dem.res_m)


def jacksboro_dem(res_m: float, rows=slice(None), cols=slice(None)) -> Dem:
    """matplotlib's sample DEM (row 0 north) as a Dem with the given post spacing."""
    from matplotlib import cbook

    z = np.asarray(cbook.get_sample_data("jacksboro_fault_dem.npz")["elevation"], float)
    z = z[rows, cols]
    return Dem(z_m=z[::-1].copy(), x0_m=0.0, y0_m=0.0, res_m=res_m, source="jacksboro")
