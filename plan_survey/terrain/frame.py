"""Local metric frame: a UTM zone picked for the area, east-north in metres.

The planners never see lon/lat; only loaders and writers cross this boundary.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pyproj import CRS, Transformer
from pyproj.aoi import AreaOfInterest
from pyproj.database import query_utm_crs_info


@dataclass(frozen=True)
class LocalFrame:
    """A projected CRS (UTM on WGS84) with forward and inverse transforms.

    ``to_local(lon_deg, lat_deg) -> (x_m, y_m)`` and ``to_wgs84(x_m, y_m) -> (lon_deg, lat_deg)``
    work on scalars or numpy arrays; axis order is always x/lon first (``always_xy=True``).
    """

    crs: CRS
    _fwd: Transformer = field(repr=False, compare=False)
    _inv: Transformer = field(repr=False, compare=False)

    @classmethod
    def for_lonlat_bounds(
        cls, west_deg: float, south_deg: float, east_deg: float, north_deg: float
    ) -> "LocalFrame":
        """The UTM zone that pyproj's database picks for the bounds' centre."""
        lon_c = (west_deg + east_deg) / 2.0
        lat_c = (south_deg + north_deg) / 2.0
        infos = query_utm_crs_info(
            datum_name="WGS 84",
            area_of_interest=AreaOfInterest(lon_c, lat_c, lon_c, lat_c),
        )
        if infos:
            crs = CRS.from_epsg(int(infos[0].code))
        else:  # polar regions are outside UTM: fall back to a local azimuthal equidistant
            crs = CRS.from_proj4(f"+proj=aeqd +lat_0={lat_c} +lon_0={lon_c} +datum=WGS84 +units=m")
        return cls.from_crs(crs)

    @classmethod
    def from_crs(cls, crs: CRS) -> "LocalFrame":
        wgs84 = CRS.from_epsg(4326)
        return cls(
            crs=crs,
            _fwd=Transformer.from_crs(wgs84, crs, always_xy=True),
            _inv=Transformer.from_crs(crs, wgs84, always_xy=True),
        )

    def to_local(self, lon_deg, lat_deg):
        x, y = self._fwd.transform(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        return x, y

    def to_wgs84(self, x_m, y_m):
        lon, lat = self._inv.transform(np.asarray(x_m, float), np.asarray(y_m, float))
        return lon, lat
