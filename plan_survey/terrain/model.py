"""The Terrain: everything the planners know about the world, in the local metric frame.

Frame: x east, y north, metres, in ``Terrain.frame``; z up. On flat ground (no DEM) the
ground is at ``ground_amsl_m`` metres above mean sea level everywhere.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.ops import unary_union

from .frame import LocalFrame

#: ground elevation query: (x_m, y_m arrays) -> elevation AMSL in metres (same shape)
ElevationFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Obstacle:
    """A prism or frustum standing on the ground.

    ``footprint`` is G_i (ground polygon), ``top`` is E_i (top face, inside the footprint;
    equal to it for vertical walls), ``height_m`` is the top's height above the ground.
    """

    footprint: Polygon
    top: Polygon
    height_m: float
    feature_index: Optional[int] = None


@dataclass(frozen=True)
class Terrain:
    """Survey areas, obstacles, no-fly zones and home in the local frame.

    ``areas`` are the disjoint areas to survey (holes are not surveyed). ``elevation`` is
    the DEM query (AMSL metres) or None for flat ground at ``ground_amsl_m``.
    """

    source: str
    frame: LocalFrame
    areas: Sequence[Polygon]
    home_xy_m: tuple[float, float]
    obstacles: Sequence[Obstacle] = ()
    no_fly: Sequence[Polygon] = ()
    ground_amsl_m: float = 0.0
    elevation: Optional[ElevationFn] = field(default=None, compare=False)
    dem_resolution_m: Optional[float] = None
    #: every launch point when the input has several ``role: home`` points (the first is
    #: ``home_xy_m``); empty: home is the only one
    launch_points_xy_m: tuple = ()

    @property
    def launches_xy_m(self) -> tuple:
        """The launch points sorties may fly from, home first."""
        return tuple(self.launch_points_xy_m) or (tuple(self.home_xy_m),)

    @property
    def region(self) -> MultiPolygon | Polygon:
        """The union of all areas: the ground that must be seen."""
        return unary_union(list(self.areas))

    @property
    def area_m2(self) -> float:
        return float(self.region.area)

    @property
    def no_fly_union(self):
        return unary_union(list(self.no_fly)) if self.no_fly else Polygon()

    @property
    def home(self) -> Point:
        return Point(self.home_xy_m)

    @property
    def is_flat(self) -> bool:
        return self.elevation is None

    def ground_amsl(self, x_m, y_m) -> np.ndarray:
        """Ground elevation AMSL (m) beneath local points; flat ground if no DEM."""
        x = np.asarray(x_m, float)
        if self.elevation is None:
            return np.full(x.shape, self.ground_amsl_m)
        return np.asarray(self.elevation(x, np.asarray(y_m, float)), float)

    @property
    def home_ground_amsl_m(self) -> float:
        return float(self.ground_amsl(self.home_xy_m[0], self.home_xy_m[1]))
