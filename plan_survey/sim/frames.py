"""Local frames for the simulator: lon/lat degrees <-> x east / y north metres.

The simulator accepts any object with ``to_local(lon_deg, lat_deg) -> (x_m, y_m)`` and
``to_wgs84(x_m, y_m) -> (lon_deg, lat_deg)`` (e.g. terrain.frame.LocalFrame, a UTM zone), so
that tracks come out in the planner's frame exactly. Without one it uses the tangent plane
below, which is accurate to well under a centimetre per kilometre near its origin.
"""
from __future__ import annotations

import math

_A_M = 6378137.0               # WGS84 semi-major axis
_E2 = 6.69437999014e-3         # WGS84 first eccentricity squared


class TangentPlaneFrame:
    """Equirectangular projection about (lon0, lat0) with the WGS84 radii of curvature there."""

    def __init__(self, lon0_deg: float, lat0_deg: float):
        self.lon0 = float(lon0_deg)
        self.lat0 = float(lat0_deg)
        phi = math.radians(self.lat0)
        w = 1.0 - _E2 * math.sin(phi) ** 2
        self._m_per_deg_lat = math.radians(1.0) * _A_M * (1.0 - _E2) / w ** 1.5
        self._m_per_deg_lon = math.radians(1.0) * _A_M / math.sqrt(w) * math.cos(phi)

    def to_local(self, lon_deg, lat_deg):
        return ((lon_deg - self.lon0) * self._m_per_deg_lon,
                (lat_deg - self.lat0) * self._m_per_deg_lat)

    def to_wgs84(self, x_m, y_m):
        return (self.lon0 + x_m / self._m_per_deg_lon,
                self.lat0 + y_m / self._m_per_deg_lat)


class ScalarFrame:
    """Wraps a frame whose transforms return numpy 0-d arrays so they return floats."""

    def __init__(self, frame):
        self._f = frame

    def to_local(self, lon_deg, lat_deg):
        x, y = self._f.to_local(lon_deg, lat_deg)
        return float(x), float(y)

    def to_wgs84(self, x_m, y_m):
        lon, lat = self._f.to_wgs84(x_m, y_m)
        return float(lon), float(lat)
