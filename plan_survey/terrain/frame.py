"""Local metric frame: a UTM zone picked for the area, east-north in metres.

The planners never see lon/lat; only loaders and writers cross this boundary.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from pyproj import CRS, Transformer
from pyproj.aoi import AreaOfInterest
from pyproj.database import query_utm_crs_info

#: how far inside a UTM zone's EPSG area of use (6° of longitude; equator to 84° N or 80° S to
#: the equator) a point must be for the zone to be named without asking pyproj's database
UTM_EDGE_MARGIN_DEG = 0.05


def utm_epsg_inside_zone(lon_deg: float, lat_deg: float) -> Optional[int]:
    """The EPSG code of the WGS 84 UTM zone holding (lon, lat) when the point is at least
    ``UTM_EDGE_MARGIN_DEG`` inside that zone's area of use, else None (near a zone edge, the
    equator or the polar limits, where areas of use meet or end, the database decides).

    Inside a zone this is the only CRS ``query_utm_crs_info(datum_name="WGS 84")`` returns
    (tests/test_frame_utm.py checks every area of use in the installed database against the
    standard one within the margin); the database query costs ~0.15 s of every CLI run."""
    m = UTM_EDGE_MARGIN_DEG
    if not (math.isfinite(lon_deg) and math.isfinite(lat_deg)):
        return None
    if not (-80.0 + m <= lat_deg <= 84.0 - m) or abs(lat_deg) < m:
        return None
    if not (-180.0 + m <= lon_deg <= 180.0 - m):
        return None
    zone = int(math.floor((lon_deg + 180.0) / 6.0))  # 0..59
    west = -180.0 + 6.0 * zone
    if not (west + m <= lon_deg <= west + 6.0 - m):
        return None
    return (32601 if lat_deg > 0 else 32701) + zone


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
        code = utm_epsg_inside_zone(lon_c, lat_c)
        if code is not None:
            return cls.from_crs(CRS.from_epsg(code))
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
