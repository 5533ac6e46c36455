"""The UTM zone of a local frame is named without pyproj's database query when the area's
centre is well inside a zone (a start-up cost of ~0.15 s, issue 12 item 12) and is then the
zone the database itself would pick. Oracle: pyproj's ``query_utm_crs_info``."""
from __future__ import annotations

import numpy as np
import pytest
from pyproj.aoi import AreaOfInterest
from pyproj.database import query_utm_crs_info

from plan_survey.terrain.frame import UTM_EDGE_MARGIN_DEG, LocalFrame, utm_epsg_inside_zone


def _db_pick(lon: float, lat: float):
    infos = query_utm_crs_info(datum_name="WGS 84",
                               area_of_interest=AreaOfInterest(lon, lat, lon, lat))
    return int(infos[0].code) if infos else None


def test_every_database_utm_area_is_the_standard_zone_within_the_margin():
    """Each WGS 84 UTM CRS in the installed database covers its standard 6° zone (equator to
    84° N, or 80° S to the equator) up to less than the margin, and there is no other: so a
    point that far inside a zone intersects that zone's area of use and no other."""
    infos = query_utm_crs_info(datum_name="WGS 84")
    codes = sorted(int(i.code) for i in infos)
    assert codes == list(range(32601, 32661)) + list(range(32701, 32761))
    for info in infos:
        code = int(info.code)
        zone, south = code % 100, code > 32700
        std = (-180.0 + 6 * (zone - 1), -80.0 if south else 0.0,
               -180.0 + 6 * zone, 0.0 if south else 84.0)
        a = info.area_of_use
        got = (a.west, a.south, a.east, a.north)
        assert max(abs(g - s) for g, s in zip(got, std)) < UTM_EDGE_MARGIN_DEG, (code, got)


def test_the_fast_zone_is_the_database_pick_inside_zones_and_none_at_edges():
    rng = np.random.default_rng(12)
    points = [(150.31, -33.71), (-84.25, 36.55), (2.35, 48.85), (-0.1, 51.5),
              (174.8, -41.3), (-12.0 + 0.06, 10.0), (-6.0 - 0.06, 83.9)]
    points += [(float(lon), float(lat)) for lon, lat in
               zip(rng.uniform(-180, 180, 12), rng.uniform(-80, 84, 12))]
    checked = 0
    for lon, lat in points:
        fast = utm_epsg_inside_zone(lon, lat)
        if fast is not None:
            assert fast == _db_pick(lon, lat), (lon, lat)
            checked += 1
    assert checked >= 12
    for lon, lat in [(150.0, -33.7), (150.02, -33.7), (149.99, 10.0), (10.0, 0.01),
                     (10.0, 83.99), (10.0, -79.98), (179.99, 5.0), (-180.0, 5.0),
                     (10.0, 86.0), (10.0, -85.0), (float("nan"), 5.0)]:
        assert utm_epsg_inside_zone(lon, lat) is None, (lon, lat)


@pytest.mark.parametrize("bounds", [(150.3, -33.72, 150.32, -33.70), (-84.3, 36.5, -84.2, 36.6),
                                    (149.99, -33.7, 150.01, -33.69)])
def test_local_frame_crs_is_unchanged(bounds):
    w, s, e, n = bounds
    lon, lat = (w + e) / 2, (s + n) / 2
    assert LocalFrame.for_lonlat_bounds(*bounds).crs.to_epsg() == _db_pick(lon, lat)
