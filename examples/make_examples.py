"""Regenerate the example terrains in this directory.

The shapes are drawn in metres in the local UTM frame (zone 56 south, the one
``LocalFrame.for_lonlat_bounds`` picks for the Blue Mountains, NSW) and converted to
WGS84 lon/lat with 9 decimals (~0.1 mm), so loading a file gives back the drawn shape to
well under a millimetre: the 700 m × 900 m example really spans 700 m × 900 m.

Run: ``python examples/make_examples.py`` (writes the .geojson files next to this script).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from plan_survey.terrain.frame import LocalFrame

HERE = Path(__file__).resolve().parent

#: Katoomba, NSW (bushfire country in the Blue Mountains); all shapes are offsets from
#: UTM points near it, rounded to whole kilometres so the drawn metres are readable.
KATOOMBA_LON, KATOOMBA_LAT = 150.31, -33.71
FRAME = LocalFrame.for_lonlat_bounds(KATOOMBA_LON, KATOOMBA_LAT, KATOOMBA_LON, KATOOMBA_LAT)
_x, _y = FRAME.to_local(KATOOMBA_LON, KATOOMBA_LAT)
ORIGIN_M = (round(float(_x), -3), round(float(_y), -3))

#: 700 m × 900 m irregular area (bounding box exactly 700 × 900), concave on the north side
#: (a gully cuts in between the two northern lobes) and with a kinked west edge.
KATOOMBA_RING = [
    (0, 60), (240, 0), (520, 30), (700, 180), (660, 430), (700, 690), (560, 900),
    (330, 840), (250, 620), (120, 880), (0, 700), (40, 380),
]
#: launch point on the southern edge, halfway along the side (0, 60)-(240, 0)
KATOOMBA_HOME = (120, 30)

#: two disjoint areas whose union has a bounding box of exactly 600 m × 600 m
TWO_AREAS = [
    [(0, 0), (260, 0), (300, 180), (150, 320), (0, 250)],
    [(330, 330), (600, 300), (600, 600), (250, 600), (280, 470), (400, 450)],
]

#: a 500 m × 400 m area with a chamfered corner and two holes (e.g. a reservoir and a
#: quarry that are not to be surveyed)
HOLED_SHELL = [(0, 0), (500, 0), (500, 300), (400, 400), (0, 400)]
HOLED_HOLES = [
    [(100, 100), (200, 100), (200, 180), (100, 180)],
    [(300, 220), (420, 240), (360, 330)],
]


def _lonlat(offset_origin_m, points_m):
    """Local offsets (m) from an origin (m in FRAME) -> closed list of [lon, lat]."""
    ox, oy = offset_origin_m
    pts = list(points_m) + [points_m[0]]
    out = []
    for x, y in pts:
        lon, lat = FRAME.to_wgs84(ox + x, oy + y)
        out.append([round(float(lon), 9), round(float(lat), 9)])
    return out


def _polygon_coords(origin, shell, holes=()):
    # GeoJSON (RFC 7946 §3.1.6): outer rings counter-clockwise, holes clockwise
    poly = orient(Polygon(shell, holes), sign=1.0)
    rings = [list(poly.exterior.coords)[:-1]] + [list(h.coords)[:-1] for h in poly.interiors]
    return [_lonlat(origin, r) for r in rings]


def _feature(geometry, **properties):
    return {"type": "Feature", "properties": properties, "geometry": geometry}


def _collection(name, features):
    return {"type": "FeatureCollection", "name": name, "features": features}


def katoomba():
    origin = ORIGIN_M
    hx, hy = KATOOMBA_HOME
    lon, lat = FRAME.to_wgs84(origin[0] + hx, origin[1] + hy)
    return _collection("katoomba-700x900", [
        _feature({"type": "Polygon", "coordinates": _polygon_coords(origin, KATOOMBA_RING)},
                 role="area", name="Katoomba escarpment block, 700 m x 900 m"),
        _feature({"type": "Point", "coordinates": [round(float(lon), 9), round(float(lat), 9)]},
                 role="home", name="launch on the southern edge"),
    ])


def two_areas():
    origin = (ORIGIN_M[0] + 3000.0, ORIGIN_M[1])  # 3 km east, towards Leura
    coords = [_polygon_coords(origin, ring) for ring in TWO_AREAS]
    return _collection("two-areas-600x600", [
        _feature({"type": "MultiPolygon", "coordinates": coords},
                 role="area", name="two disjoint blocks inside 600 m x 600 m"),
    ])


def holed_area():
    origin = (ORIGIN_M[0], ORIGIN_M[1] + 4000.0)  # 4 km north of Katoomba
    return _collection("holed-area", [
        _feature({"type": "Polygon",
                  "coordinates": _polygon_coords(origin, HOLED_SHELL, HOLED_HOLES)},
                 role="area", name="500 m x 400 m block with two excluded holes"),
    ])


EXAMPLES = {
    "katoomba-700x900.geojson": katoomba,
    "two-areas-600x600.geojson": two_areas,
    "holed-area.geojson": holed_area,
}


def main() -> None:
    assert FRAME.crs.to_epsg() == 32756, FRAME.crs  # UTM 56S
    for name, build in EXAMPLES.items():
        text = json.dumps(build(), indent=1)
        # one position per line keeps the files readable and diffs small
        text = re.sub(r"\[\s+(-?[0-9.e-]+),\s+(-?[0-9.e-]+)\s+\]", r"[\1, \2]", text)
        (HERE / name).write_text(text + "\n")
        print("wrote", HERE / name)
    # the drawn shapes themselves, for a quick look in the console
    print("katoomba area m²:", Polygon(KATOOMBA_RING).area,
          "two-areas m²:", MultiPolygon([Polygon(r) for r in TWO_AREAS]).area,
          "holed m²:", Polygon(HOLED_SHELL, HOLED_HOLES).area)


if __name__ == "__main__":
    main()
