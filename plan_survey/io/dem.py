"""DEM loader: GeoTIFF, SRTM ``.hgt`` and ESRI ASCII grids through rasterio (bundled GDAL).

The raster is resampled (bilinear) into the terrain's local frame onto a square grid of
posts; the result is a pure :class:`plan_survey.terrain.dem.Dem`. Decisions (see
docs/terrain.md):

* **nodata**: a nodata post whose value would be needed *inside the area* is an error
  (InputError) — we do not invent ground we have to prove we can see. Nodata *outside* the
  area (margins, sea, voids beyond the boundary) is filled with the nearest valid post so
  that rays and probes near the edge stay defined; ``Dem.data_mask`` records which posts
  were filled.
* **vertical datum**: SRTM heights are above the EGM96 geoid; we treat EGM96 heights as
  AMSL (MAVLink GLOBAL frames). Other files: their stated vertical CRS if any, else
  "as stored, assumed AMSL".
* **coverage**: with ``area`` given, the area must lie inside the raster's extent, else
  InputError; an area whose posts are all nodata is an error of its own.
"""
from __future__ import annotations

import math
import os
from typing import Optional

import numpy as np
from affine import Affine
from pyproj import CRS, Transformer
from shapely.geometry import box
import shapely

from ..errors import InputError
from ..terrain.dem import EGM96_AS_AMSL, Dem
from ..terrain.frame import LocalFrame

#: metres per degree of latitude (mean); only used to pick a default resolution
_M_PER_DEG = 111_320.0

# Size limits, checked from the file's header before any cell is read (docs/terrain-input.md,
# "Limits"): peak memory of a DEM load stays below ~1 GB.
#: cells of the source raster read for the area (its window), float64 while read
MAX_DEM_CELLS = 8_000_000
#: posts of the resampled grid in the local frame
MAX_DEM_POSTS = 8_000_000
#: finest post spacing (m) read from a DEM
MIN_DEM_RES_M = 0.05


def _check_transform(t, source: str) -> None:
    """Only north-up rasters without rotation: columns east, rows south."""
    if t.b != 0 or t.d != 0:
        raise InputError(source, "DEM grid is rotated (geotransform has rotation terms); "
                         "warp it north-up first (gdalwarp)")
    if not (math.isfinite(t.a) and math.isfinite(t.e) and math.isfinite(t.c)
            and math.isfinite(t.f)) or t.a == 0 or t.e == 0:
        raise InputError(source, "DEM geotransform is degenerate (zero or non-finite cell size)")
    if t.e > 0:
        raise InputError(source, "DEM is stored south-up (rows run north); only north-up "
                         "rasters are read: warp it north-up first (gdalwarp)")
    if t.a < 0:
        raise InputError(source, "DEM columns run west (negative cell width); warp it "
                         "north-up first (gdalwarp)")


def _transformable_crs(src_crs, frame: LocalFrame, source: str) -> CRS:
    """The DEM's CRS as a pyproj CRS, if points can be carried between it and the frame
    (a planetary or engineering CRS cannot: there is no operation to WGS 84)."""
    try:
        crs = CRS.from_wkt(src_crs.to_wkt())
    except Exception as exc:
        raise InputError(source, f"DEM coordinate reference system is not understood: "
                         f"{_one_line(exc)}") from None
    name = crs.name or "unnamed"
    try:
        ok = "engineering" not in crs.type_name.lower()
        Transformer.from_crs(crs, frame.crs, always_xy=True)
        Transformer.from_crs(frame.crs, crs, always_xy=True)
    except Exception:  # pyproj: "not the same celestial body", no operation found
        ok = False
    if not ok:
        raise InputError(source, f"DEM coordinate reference system '{name}' cannot be "
                         "transformed to WGS 84 (a planetary or engineering CRS?)")
    return crs


def _transform_bounds(src, dst, bounds, source: str):
    from rasterio.warp import transform_bounds

    try:
        out = transform_bounds(src, dst, *bounds, densify_pts=21)
    except Exception as exc:  # GDAL/PROJ errors (CPLE_*) are not RasterioErrors
        raise InputError(source, f"cannot transform the DEM's extent: {_one_line(exc)}") from None
    if not all(math.isfinite(v) for v in out) or out[0] >= out[2] or out[1] >= out[3]:
        raise InputError(source, "cannot transform the DEM's extent into the local frame "
                         "(the area and the DEM do not overlap in a usable region)")
    return out


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _vertical_datum(src) -> str:
    if src.driver == "SRTMHGT":
        return EGM96_AS_AMSL
    try:
        crs = CRS.from_wkt(src.crs.to_wkt())
        for sub in crs.sub_crs_list:
            if sub.is_vertical:
                name = sub.name
                return (EGM96_AS_AMSL if "EGM96" in name.upper()
                        else f"{name} (treated as AMSL)")
    except Exception:  # a CRS pyproj cannot parse: say so instead of guessing silently
        pass
    return "as stored in the file (no vertical CRS; assumed AMSL)"


def load_dem(path, frame: LocalFrame, *, area=None, margin_m: float = 200.0,
             resolution_m: Optional[float] = None) -> Dem:
    """Read a DEM file and resample it into ``frame`` (bilinear), posts in metres.

    ``area`` (shapely geometry in the local frame, optional): crop the grid to the area's
    bounds plus ``margin_m`` (clipped to the raster), and check that the DEM covers the
    area with data (:func:`check_dem_covers`). ``resolution_m`` defaults to the raster's
    native post spacing in metres. Raises InputError (one line) for unreadable/corrupt
    files, a missing CRS, an area not covered, an all-nodata area or nodata inside it.
    """
    import rasterio
    from rasterio.errors import RasterioError
    from rasterio.warp import Resampling, reproject

    source = str(path)
    if not os.path.exists(source):
        raise InputError(source, "DEM file does not exist")
    try:
        src = rasterio.open(source)
    except (RasterioError, OSError) as exc:
        raise InputError(source, f"cannot read DEM: {_one_line(exc)}") from None
    with src:
        if src.crs is None:
            raise InputError(source, "DEM has no coordinate reference system "
                             "(add a .prj file or use a GeoTIFF with a CRS)")
        if src.count < 1 or src.width < 2 or src.height < 2:
            raise InputError(source, "DEM has no elevation band of at least 2×2 cells")
        src_crs = src.crs
        src_transform = src.transform
        src_bounds = src.bounds
        _check_transform(src_transform, source)
        src_pyproj = _transformable_crs(src_crs, frame, source)
        datum = _vertical_datum(src)

        if resolution_m is None:
            rx, ry = abs(src_transform.a), abs(src_transform.e)
            if src_crs.is_geographic:
                lat_c = 0.5 * (src_bounds.bottom + src_bounds.top)
                rx = rx * _M_PER_DEG * math.cos(math.radians(lat_c))
                ry = ry * _M_PER_DEG
            resolution_m = float(min(rx, ry))
        res = float(resolution_m)
        if not (math.isfinite(res) and res >= MIN_DEM_RES_M):
            raise InputError(source, f"DEM post spacing is {res:.3g} m, below the "
                             f"{MIN_DEM_RES_M:g} m minimum; resample it coarser "
                             "(gdalwarp -tr)")

        window = None
        if area is not None:
            # coverage is judged in the source CRS, where the raster is a rectangle
            to_src = Transformer.from_crs(frame.crs, src_pyproj, always_xy=True)
            try:
                area_src = shapely.transform(
                    area, lambda c: np.column_stack(to_src.transform(c[:, 0], c[:, 1])))
            except Exception as exc:  # pyproj: a point outside the CRS's domain
                raise InputError(source, f"cannot transform the area into the DEM's CRS: "
                                 f"{_one_line(exc)}") from None
            if not np.all(np.isfinite(shapely.get_coordinates(area_src))):
                raise InputError(source, "the area lies outside the domain of the DEM's CRS")
            raster_box = box(*src_bounds)
            if not raster_box.buffer(1e-9 * max(1.0, abs(src_transform.a))).contains(area_src):
                outside = area_src.difference(raster_box)
                frac = outside.area / max(area_src.area, 1e-300)
                raise InputError(source, f"DEM does not cover the whole area "
                                 f"({100 * frac:.1f}% of the area lies outside the raster)")
            # the grid: the area's bounds plus the margin, clipped to the raster. Only this
            # box is transformed (not the whole raster: a whole-world raster has no extent
            # in a UTM zone), and only the part of the raster it needs is read (plus two
            # cells for the bilinear support): national DEM tiles need not fit in memory
            from rasterio.windows import Window, from_bounds

            axmin, aymin, axmax, aymax = area.bounds
            wxmin, wymin = axmin - margin_m, aymin - margin_m
            wxmax, wymax = axmax + margin_m, aymax + margin_m
            wb = _transform_bounds(frame.crs.to_wkt(), src_crs, (wxmin, wymin, wxmax, wymax),
                                   source)
            cb = (max(wb[0], src_bounds.left), max(wb[1], src_bounds.bottom),
                  min(wb[2], src_bounds.right), min(wb[3], src_bounds.top))
            lb = _transform_bounds(src_crs, frame.crs.to_wkt(), cb, source)
            gxmin, gymin = max(wxmin, lb[0]), max(wymin, lb[1])
            gxmax, gymax = min(wxmax, lb[2]), min(wymax, lb[3])
            w = from_bounds(*cb, transform=src_transform)
            col0 = max(0, int(math.floor(w.col_off)) - 2)
            row0 = max(0, int(math.floor(w.row_off)) - 2)
            col1 = min(src.width, int(math.ceil(w.col_off + w.width)) + 2)
            row1 = min(src.height, int(math.ceil(w.row_off + w.height)) + 2)
            if col1 - col0 >= 2 and row1 - row0 >= 2:
                window = Window(col0, row0, col1 - col0, row1 - row0)
        else:
            gxmin, gymin, gxmax, gymax = _transform_bounds(src_crs, frame.crs.to_wkt(),
                                                           tuple(src_bounds), source)

        # sizes from the header, before anything is read or allocated
        read_w, read_h = (src.width, src.height) if window is None else (
            int(window.width), int(window.height))
        if read_w * read_h > MAX_DEM_CELLS:
            raise InputError(source, f"DEM part needed for the area is {read_w:,}×{read_h:,} "
                             f"cells, above the {MAX_DEM_CELLS:,}-cell limit; resample it "
                             "coarser (gdalwarp -tr) or crop it")
        ox = oy = 0.0
        same_crs = src_pyproj == frame.crs
        if (same_crs and abs(abs(src_transform.a) - res) < 1e-9 * res
                and abs(abs(src_transform.e) - res) < 1e-9 * res
                and src_transform.b == 0 and src_transform.d == 0):
            ox = (src_transform.c + res / 2) % res
            oy = (src_transform.f - res / 2) % res
        x0 = math.floor((gxmin - ox) / res) * res + ox
        y0 = math.floor((gymin - oy) / res) * res + oy
        nx = int(math.ceil((gxmax - x0) / res)) + 1
        ny = int(math.ceil((gymax - y0) / res)) + 1
        if nx * ny > MAX_DEM_POSTS:
            raise InputError(source, f"DEM resampled at {res:.3g} m would need {nx:,}×{ny:,} "
                             f"posts, above the {MAX_DEM_POSTS:,}-post limit; crop it or "
                             "resample it coarser (gdalwarp -tr)")

        try:
            data = src.read(1, out_dtype="float64", window=window)
        except (RasterioError, OSError, ValueError) as exc:
            raise InputError(source, f"DEM is corrupt: {_one_line(exc)}") from None
        if window is not None:
            src_transform = src.window_transform(window)
        src_nodata = src.nodata
        src_valid = np.isfinite(data)
        if src_nodata is not None and not (isinstance(src_nodata, float) and
                                           math.isnan(src_nodata)):
            src_valid &= data != src_nodata
        data = np.where(src_valid, data, np.nan)

        # GDAL pixels are areas: pixel (row 0, col 0) centred on the north-west post
        dst_transform = Affine(res, 0.0, x0 - res / 2, 0.0, -res, y0 + (ny - 1) * res + res / 2)
        dst = np.full((ny, nx), np.nan)
        covered = np.zeros((ny, nx), np.uint8)
        dst_crs = frame.crs.to_wkt()
        try:
            reproject(source=data, destination=dst, src_transform=src_transform,
                      src_crs=src_crs, src_nodata=np.nan, dst_transform=dst_transform,
                      dst_crs=dst_crs, dst_nodata=np.nan, resampling=Resampling.bilinear)
            reproject(source=np.ones(data.shape, np.uint8), destination=covered,
                      src_transform=src_transform, src_crs=src_crs, src_nodata=0,
                      dst_transform=dst_transform, dst_crs=dst_crs, dst_nodata=0,
                      resampling=Resampling.nearest)
        except (RasterioError, OSError, ValueError) as exc:
            raise InputError(source, f"cannot resample DEM into the local frame: "
                             f"{_one_line(exc)}") from None

    # flip to south-to-north rows (see plan_survey.terrain.dem)
    dst = dst[::-1].copy()
    covered_mask = covered[::-1].astype(bool)
    data_mask = np.isfinite(dst)
    if not data_mask.any():
        raise InputError(source, "DEM is all nodata")
    z = _fill_nearest(dst, data_mask)
    dem = Dem(z_m=z, x0_m=float(x0), y0_m=float(y0), res_m=res, vertical_datum=datum,
              source=source, data_mask=data_mask, covered_mask=covered_mask)
    if area is not None:
        check_dem_covers(dem, area, source=source)
    return dem


def _fill_nearest(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Replace invalid posts by the nearest valid one (Euclidean in index space)."""
    if valid.all():
        return z
    from scipy.ndimage import distance_transform_edt

    idx = distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return z[tuple(idx)]


def check_dem_covers(dem: Dem, area, *, source: str = "DEM") -> None:
    """Raise InputError unless every post that bilinear queries inside ``area`` use has data.

    The posts checked are those within one post spacing of the area (the bilinear
    support of any point in it). Order of the messages: not covered, all nodata, voids.
    """
    from shapely import contains_xy

    xmin, ymin, xmax, ymax = dem.bounds
    axmin, aymin, axmax, aymax = area.bounds
    tol = 1e-6 * dem.res_m
    if axmin < xmin - tol or aymin < ymin - tol or axmax > xmax + tol or aymax > ymax + tol:
        raise InputError(source, "DEM does not cover the whole area (the area extends "
                         "beyond the resampled grid)")
    gx, gy = np.meshgrid(dem.xs_m, dem.ys_m)
    inside = contains_xy(area, gx, gy)
    near = contains_xy(area.buffer(dem.res_m * 1.5), gx, gy)
    if dem.covered_mask is not None:
        if not dem.covered_mask[inside].all():
            raise InputError(source, "DEM does not cover the whole area")
        near &= dem.covered_mask  # posts beyond the raster edge were filled, not voids
    if dem.data_mask is None:
        return
    if inside.any() and not dem.data_mask[inside].any():
        raise InputError(source, "the area is all nodata in the DEM")
    bad = (near | inside) & ~dem.data_mask
    if bad.any():
        j, i = np.argwhere(bad)[0]
        raise InputError(source, f"DEM has nodata (voids) at {int(bad.sum())} posts inside "
                         f"the area, e.g. near local x={dem.xs_m[i]:.0f} m, "
                         f"y={dem.ys_m[j]:.0f} m; fill them first (gdal_fillnodata)")
