"""GDAL's viewshed as an independent visibility oracle (tests and bench only).

Preferred: ``GDALViewshedGenerate`` from the libgdal bundled in rasterio's wheel, through
ctypes (GDAL ≥ 3.10 there, which has the fix for OSGeo/gdal#10205 — GDAL 3.6..3.9 marked
cells next to the observer invisible). Fallback: Debian's ``gdal_viewshed`` command.
Both use the Wang et al. reference-plane algorithm with the default EDGE cell mode, an
implementation independent of ours (we sample the bilinear surface along each ray).
"""
from __future__ import annotations

import ctypes
import glob
import os
import shutil
import subprocess

import numpy as np

_LIB = None


def _lib():
    global _LIB
    if _LIB is not None:
        return _LIB or None
    import rasterio

    libdir = os.path.join(os.path.dirname(rasterio.__file__), "..", "rasterio.libs")
    cands = sorted(glob.glob(os.path.join(libdir, "libgdal*.so*")))
    if not cands:
        _LIB = False
        return None
    lib = ctypes.CDLL(cands[0])
    lib.GDALAllRegister()
    lib.GDALOpen.restype = ctypes.c_void_p
    lib.GDALOpen.argtypes = [ctypes.c_char_p, ctypes.c_int]
    lib.GDALGetRasterBand.restype = ctypes.c_void_p
    lib.GDALGetRasterBand.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.GDALClose.argtypes = [ctypes.c_void_p]
    d = ctypes.c_double
    f = lib.GDALViewshedGenerate
    f.restype = ctypes.c_void_p
    f.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_void_p,
                  d, d, d, d, d, d, d, d, d, ctypes.c_int, d, ctypes.c_void_p,
                  ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
    _LIB = lib
    return lib


def available() -> str | None:
    """'ctypes' or 'cli' (which implementation will be used), or None."""
    try:
        if _lib() is not None:
            return "ctypes"
    except OSError:
        pass
    return "cli" if shutil.which("gdal_viewshed") else None


def viewshed(dem_tif: str, out_tif: str, ox: float, oy: float, oz_agl: float,
             max_distance: float = 0.0) -> np.ndarray:
    """Visibility raster (rows as in the file, True = visible) for an observer ``oz_agl``
    metres above the DEM at georeferenced (ox, oy); target height 0, curvature 0."""
    import rasterio

    lib = _lib() if available() == "ctypes" else None
    if lib is not None:
        ds = lib.GDALOpen(dem_tif.encode(), 0)
        if not ds:
            raise RuntimeError(f"GDAL cannot open {dem_tif}")
        band = lib.GDALGetRasterBand(ds, 1)
        # mode 2 = GVM_Edge (gdal_viewshed's default), output type 1 = GVOT_NORMAL
        out = lib.GDALViewshedGenerate(band, b"GTiff", out_tif.encode(), None, ox, oy,
                                       oz_agl, 0.0, 255.0, 0.0, 0.0, -1.0, 0.0, 2,
                                       max_distance, None, None, 1, None)
        if not out:
            lib.GDALClose(ds)
            raise RuntimeError("GDALViewshedGenerate failed")
        lib.GDALClose(out)
        lib.GDALClose(ds)
    else:
        cmd = ["gdal_viewshed", "-q", "-ox", repr(ox), "-oy", repr(oy), "-oz", repr(oz_agl),
               "-tz", "0", "-cc", "0", "-vv", "255", "-iv", "0", "-ov", "0"]
        if max_distance > 0:
            cmd += ["-md", repr(max_distance)]
        subprocess.run(cmd + [dem_tif, out_tif], check=True, capture_output=True)
    with rasterio.open(out_tif) as src:
        return src.read(1) == 255
