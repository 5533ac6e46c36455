"""Turn matplotlib's sample DEM into a small GeoTIFF and an area on it (the mountain example).

Source: ``mpl-data/sample_data/jacksboro_fault_dem.npz`` shipped with matplotlib — 344 × 403
int16 elevations (236–1076 m), 3 arc-seconds (dx = dy = 1/1200°), around the Jacksboro
fault on the Tennessee–Kentucky border.

Geo-referencing, checked rather than guessed:

* **Row order**: the file's ``ymin`` (36.7329°) is *larger* than its ``ymax`` (36.4463°).
  matplotlib's own examples build ``y = linspace(ymin, ymax, nrows)``, so row 0 lies at
  ``ymin`` = the **northern** edge: the rows are already north-up, as a GeoTIFF wants.
* **Extent**: ``(xmax − xmin) / dx = 403.0`` and ``(ymin − ymax) / dy = 344.0`` exactly, so
  the bounds are the outer *edges* of the cells (GDAL's pixel-is-area), not the centres.
* **CRS**: geographic lon/lat (EPSG:4326). The file states no vertical datum; heights are
  taken as metres AMSL ("as stored", see docs/terrain.md).

We keep a 140 × 120 window with the strongest relief (rows 216–335, columns 184–323,
256–1076 m) as int16 with DEFLATE, ~25 kB: ``examples/jacksboro-dem.tif``; and an
irregular area of about 2.1 km × 2.4 km (3.3 km²) across its steepest slopes:
``examples/mountain-jacksboro.geojson``.

Run: ``python examples/make_dem_example.py``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROWS = slice(216, 336)
COLS = slice(184, 324)
#: the area, as fractions (u east, v north) of the window — drawn inside its middle
AREA_UV = [(0.5 + 0.45 * (u - 0.5), 0.5 + 0.45 * (v - 0.5)) for u, v in [
    (0.30, 0.30), (0.62, 0.27), (0.72, 0.45), (0.66, 0.68), (0.45, 0.74), (0.33, 0.62),
    (0.38, 0.48)]]


def load_sample():
    from matplotlib import cbook

    d = cbook.get_sample_data("jacksboro_fault_dem.npz")
    z = np.asarray(d["elevation"])
    west, east = float(d["xmin"]), float(d["xmax"])
    north, south = float(d["ymin"]), float(d["ymax"])   # sic: 'ymin' is the first (north) row
    dx, dy = float(d["dx"]), float(d["dy"])
    assert north > south and abs((east - west) / dx - z.shape[1]) < 1e-6
    assert abs((north - south) / dy - z.shape[0]) < 1e-6
    return z, west, north, dx, dy


def main() -> None:
    import rasterio
    from rasterio.transform import from_origin

    z, west, north, dx, dy = load_sample()
    win = z[ROWS, COLS].astype(np.int16)
    w0 = west + COLS.start * dx
    n0 = north - ROWS.start * dy
    transform = from_origin(w0, n0, dx, dy)
    tif = HERE / "jacksboro-dem.tif"
    with rasterio.open(tif, "w", driver="GTiff", width=win.shape[1], height=win.shape[0],
                       count=1, dtype="int16", crs="EPSG:4326", transform=transform,
                       compress="deflate", predictor=2) as dst:
        dst.write(win, 1)
        dst.update_tags(SOURCE="matplotlib sample_data/jacksboro_fault_dem.npz",
                        VERTICAL="metres, as stored (assumed AMSL)")
    width_deg = win.shape[1] * dx
    height_deg = win.shape[0] * dy
    ring = [[round(w0 + u * width_deg, 9), round(n0 - height_deg + v * height_deg, 9)]
            for u, v in AREA_UV]
    ring.append(ring[0])
    home = [round(w0 + 0.40 * width_deg, 9), round(n0 - height_deg + 0.35 * height_deg, 9)]
    doc = {"type": "FeatureCollection", "name": "mountain area on the Jacksboro DEM",
           "features": [
               {"type": "Feature", "properties": {"role": "area", "name": "Jacksboro slopes"},
                "geometry": {"type": "Polygon", "coordinates": [ring]}},
               {"type": "Feature", "properties": {"role": "home"},
                "geometry": {"type": "Point", "coordinates": home}}]}
    (HERE / "mountain-jacksboro.geojson").write_text(json.dumps(doc, indent=1) + "\n")
    print("wrote", tif, f"({tif.stat().st_size} bytes)", "and mountain-jacksboro.geojson")


if __name__ == "__main__":
    main()
