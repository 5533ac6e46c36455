"""Regenerate the occlusion examples (obstacles at varying heights, §5.3).

Shapes are drawn in metres in the local UTM frame near Katoomba, NSW (as in
``make_examples.py``) and written as WGS84 lon/lat with 9 decimals (~0.1 mm).

* ``thesis-occlusion-20x20.geojson`` — the thesis scenario of §5.3.3 (Fig. 5.10a): a
  20 m × 20 m area with i = 3 obstacles of n_1 = 3, n_2 = 4, n_3 = 4 vertices. The thesis
  gives neither the obstacles' shapes nor their heights; ours are 3 m, 5 m and 4 m tall,
  and the third is a frustum (a hipped roof: its top face is smaller than its footprint).
* ``urban-block.geojson`` — a 240 m × 180 m city block with 12 buildings from 6 m to 42 m
  (two with set-back top floors), a no-fly courtyard and a home point on the street.

Run: ``python examples/make_occlusion_examples.py``.
"""
from __future__ import annotations

import json
from pathlib import Path

from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from plan_survey.terrain.frame import LocalFrame

HERE = Path(__file__).resolve().parent
KATOOMBA_LON, KATOOMBA_LAT = 150.31, -33.71
FRAME = LocalFrame.for_lonlat_bounds(KATOOMBA_LON, KATOOMBA_LAT, KATOOMBA_LON, KATOOMBA_LAT)
_x, _y = FRAME.to_local(KATOOMBA_LON, KATOOMBA_LAT)
ORIGIN_M = (round(float(_x), -3), round(float(_y), -3))

THESIS_ORIGIN = (6000.0, 0.0)           # 6 km east of the Katoomba origin
THESIS_AREA = [(0, 0), (20, 0), (20, 20), (0, 20)]
THESIS_OBSTACLES = [
    # (footprint, top face or None, height_m)
    ([(3.2, 3.1), (8.1, 4.0), (4.5, 8.3)], None, 3.0),
    ([(11.2, 2.5), (16.8, 3.1), (16.1, 7.9), (11.6, 7.2)], None, 5.0),
    ([(6.3, 11.4), (13.7, 12.1), (13.1, 16.8), (5.8, 16.2)],
     [(7.3, 12.4), (12.7, 13.1), (12.1, 15.8), (6.8, 15.2)], 4.0),
]
THESIS_HOME = (1.0, 1.0)

URBAN_ORIGIN = (6000.0, 1000.0)
URBAN_AREA = [(0, 0), (240, 0), (240, 180), (0, 180)]
URBAN_BUILDINGS = [
    ([(10, 10), (50, 10), (50, 40), (10, 40)], None, 12.0),
    ([(60, 10), (95, 10), (95, 35), (60, 35)], None, 24.0),
    ([(110, 8), (150, 8), (150, 45), (110, 45)],
     [(118, 16), (142, 16), (142, 37), (118, 37)], 42.0),
    ([(165, 10), (230, 10), (230, 30), (165, 30)], None, 9.0),
    ([(10, 60), (35, 60), (35, 110), (10, 110)], None, 18.0),
    ([(170, 45), (230, 45), (230, 80), (170, 80)], None, 30.0),
    ([(10, 125), (60, 125), (60, 170), (10, 170)], None, 15.0),
    ([(75, 135), (120, 135), (120, 170), (75, 170)],
     [(82, 142), (113, 142), (113, 163), (82, 163)], 36.0),
    ([(135, 140), (165, 140), (165, 172), (135, 172)], None, 6.0),
    ([(180, 100), (230, 100), (230, 170), (180, 170)], None, 27.0),
    ([(50, 60), (80, 65), (75, 100), (45, 95)], None, 21.0),      # a skewed block
    ([(140, 95), (160, 110), (145, 125), (125, 110)], None, 14.0),  # a diamond tower
]
URBAN_NO_FLY = [(90, 70), (115, 70), (115, 95), (90, 95)]   # e.g. a hospital courtyard
URBAN_HOME = (100.0, 50.0)


def _ring(origin, pts):
    ox, oy = ORIGIN_M[0] + origin[0], ORIGIN_M[1] + origin[1]
    ring = list(orient(Polygon(pts), 1.0).exterior.coords)
    out = []
    for x, y in ring:
        lon, lat = FRAME.to_wgs84(ox + x, oy + y)
        out.append([round(float(lon), 9), round(float(lat), 9)])
    return out


def _point(origin, p):
    lon, lat = FRAME.to_wgs84(ORIGIN_M[0] + origin[0] + p[0], ORIGIN_M[1] + origin[1] + p[1])
    return [round(float(lon), 9), round(float(lat), 9)]


def _collection(name, origin, area, obstacles, home, no_fly=None):
    feats = [{"type": "Feature", "properties": {"role": "area", "name": name},
              "geometry": {"type": "Polygon", "coordinates": [_ring(origin, area)]}}]
    for k, (fp, top, h) in enumerate(obstacles):
        props = {"role": "obstacle", "height_m": h, "name": f"obstacle {k + 1}"}
        if top is not None:
            props["top"] = [_ring(origin, top)]
        feats.append({"type": "Feature", "properties": props,
                      "geometry": {"type": "Polygon", "coordinates": [_ring(origin, fp)]}})
    if no_fly is not None:
        feats.append({"type": "Feature", "properties": {"role": "no-fly"},
                      "geometry": {"type": "Polygon", "coordinates": [_ring(origin, no_fly)]}})
    feats.append({"type": "Feature", "properties": {"role": "home"},
                  "geometry": {"type": "Point", "coordinates": _point(origin, home)}})
    return {"type": "FeatureCollection", "name": name, "features": feats}


def main() -> None:
    docs = {
        "thesis-occlusion-20x20.geojson": _collection(
            "thesis 5.3 scenario, 20 m x 20 m, 3 obstacles", THESIS_ORIGIN, THESIS_AREA,
            THESIS_OBSTACLES, THESIS_HOME),
        "urban-block.geojson": _collection(
            "urban block 240 m x 180 m, 12 buildings", URBAN_ORIGIN, URBAN_AREA,
            URBAN_BUILDINGS, URBAN_HOME, URBAN_NO_FLY),
    }
    for name, doc in docs.items():
        (HERE / name).write_text(json.dumps(doc, indent=1) + "\n")
        print("wrote", HERE / name)


if __name__ == "__main__":
    main()
