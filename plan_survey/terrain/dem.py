"""A digital elevation model resampled into the local metric frame (pure: arrays + grid).

Grid convention: ``z_m[j, i]`` is the ground elevation (metres, see ``vertical_datum``) at the
grid post ``x = x0_m + i·res_m``, ``y = y0_m + j·res_m`` of the terrain's local frame (x east,
y north). Rows go **south to north** (row 0 is the southern edge), unlike a GeoTIFF's
north-up rows; :func:`plan_survey.io.dem.load_dem` does the flip.

A ``Dem`` is callable like the ``ElevationFn`` of :class:`plan_survey.terrain.model.Terrain`,
so a loader passes ``Terrain(elevation=dem, dem_resolution_m=dem.res_m)`` and the visibility
code can recover the grid itself with ``isinstance(terrain.elevation, Dem)``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

#: the datum we state for SRTM-like DEMs: EGM96 geoid heights, used as AMSL (docs/terrain.md)
EGM96_AS_AMSL = "EGM96 geoid heights, treated as AMSL"


@dataclass(frozen=True, eq=False)
class Dem:
    """Elevation posts on a square grid in the local frame.

    ``z_m`` (ny, nx) float64 elevations; ``x0_m, y0_m`` the local coordinates of post [0, 0]
    (south-west); ``res_m`` the post spacing in metres. ``data_mask`` (optional, same shape)
    is True where the source DEM had data (False where nodata was filled or the post lies
    outside the source raster); ``covered_mask`` True where the post lies inside the source
    raster's extent. Both are None for a synthetic DEM (all data).
    """

    z_m: np.ndarray
    x0_m: float
    y0_m: float
    res_m: float
    vertical_datum: str = EGM96_AS_AMSL
    source: str = ""
    data_mask: Optional[np.ndarray] = field(default=None, repr=False)
    covered_mask: Optional[np.ndarray] = field(default=None, repr=False)

    def __post_init__(self) -> None:
        z = np.asarray(self.z_m, dtype=float)
        if z.ndim != 2 or z.shape[0] < 2 or z.shape[1] < 2:
            raise ValueError(f"a DEM needs at least 2×2 posts, got shape {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError("DEM elevations must be finite (fill nodata first)")
        if not self.res_m > 0:
            raise ValueError("DEM resolution must be positive")
        object.__setattr__(self, "z_m", z)

    # -- grid geometry -------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.z_m.shape  # type: ignore[return-value]

    @property
    def resolution_m(self) -> float:
        return float(self.res_m)

    @property
    def xs_m(self) -> np.ndarray:
        """x of the post columns (m)."""
        return self.x0_m + self.res_m * np.arange(self.shape[1])

    @property
    def ys_m(self) -> np.ndarray:
        """y of the post rows (m), south to north."""
        return self.y0_m + self.res_m * np.arange(self.shape[0])

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the posts: where bilinear queries are interpolations."""
        ny, nx = self.shape
        return (self.x0_m, self.y0_m, self.x0_m + (nx - 1) * self.res_m,
                self.y0_m + (ny - 1) * self.res_m)

    def contains_xy(self, x_m, y_m) -> np.ndarray:
        """True where (x, y) lies inside the post extent (no extrapolation needed)."""
        xmin, ymin, xmax, ymax = self.bounds
        x = np.asarray(x_m, float)
        y = np.asarray(y_m, float)
        return (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)

    # -- queries -------------------------------------------------------------------------
    def elevation(self, x_m, y_m) -> np.ndarray:
        """Bilinear elevation (m, ``vertical_datum``) at local (x, y); same shape as x.

        Outside the post extent the query is clamped to the nearest edge (constant
        extrapolation): planners may probe a little beyond the area, and the loader has
        already checked that the DEM covers the area itself.
        """
        x = np.asarray(x_m, float)
        y = np.asarray(y_m, float)
        ny, nx = self.shape
        fx = np.clip((x - self.x0_m) / self.res_m, 0.0, nx - 1.0)
        fy = np.clip((y - self.y0_m) / self.res_m, 0.0, ny - 1.0)
        i0 = np.minimum(fx.astype(np.intp), nx - 2)
        j0 = np.minimum(fy.astype(np.intp), ny - 2)
        tx = fx - i0
        ty = fy - j0
        z = self.z_m
        z00 = z[j0, i0]
        z10 = z[j0, i0 + 1]
        z01 = z[j0 + 1, i0]
        z11 = z[j0 + 1, i0 + 1]
        return (z00 * (1 - tx) + z10 * tx) * (1 - ty) + (z01 * (1 - tx) + z11 * tx) * ty

    __call__ = elevation

    def max_within_m(self, x_m: float, y_m: float, radius_m: float) -> float:
        """Highest post of every grid cell that meets the square of half-side ``radius_m``
        around (x, y): an upper bound of the bilinear ground within ``radius_m``.

        Used for clearance checks and for Step II's "even ground" on a DEM.
        """
        r = radius_m
        ny, nx = self.shape
        i0 = int(np.clip(np.floor((x_m - r - self.x0_m) / self.res_m), 0, nx - 1))
        i1 = int(np.clip(np.ceil((x_m + r - self.x0_m) / self.res_m), 0, nx - 1))
        j0 = int(np.clip(np.floor((y_m - r - self.y0_m) / self.res_m), 0, ny - 1))
        j1 = int(np.clip(np.ceil((y_m + r - self.y0_m) / self.res_m), 0, ny - 1))
        return float(self.z_m[j0:j1 + 1, i0:i1 + 1].max())

    def max_within_many_m(self, x_m, y_m, radius_m: float) -> np.ndarray:
        """:meth:`max_within_m` for arrays of points (same result, vectorised)."""
        x = np.asarray(x_m, float).ravel()
        y = np.asarray(y_m, float).ravel()
        r = float(radius_m)
        ny, nx = self.shape
        i0 = np.clip(np.floor((x - r - self.x0_m) / self.res_m), 0, nx - 1).astype(np.intp)
        i1 = np.clip(np.ceil((x + r - self.x0_m) / self.res_m), 0, nx - 1).astype(np.intp)
        j0 = np.clip(np.floor((y - r - self.y0_m) / self.res_m), 0, ny - 1).astype(np.intp)
        j1 = np.clip(np.ceil((y + r - self.y0_m) / self.res_m), 0, ny - 1).astype(np.intp)
        kx = int((i1 - i0).max(initial=0))
        ky = int((j1 - j0).max(initial=0))
        out = np.full(x.shape, -np.inf)
        for dj in range(ky + 1):
            jj = np.minimum(j0 + dj, j1)
            for di in range(kx + 1):
                out = np.maximum(out, self.z_m[jj, np.minimum(i0 + di, i1)])
        return out.reshape(np.shape(x_m))

    @classmethod
    def from_function(cls, fn, bounds_m, res_m: float, *, source: str = "function",
                      vertical_datum: str = "AMSL") -> "Dem":
        """Sample an elevation function ``fn(x, y)`` on a grid covering ``bounds_m``."""
        xmin, ymin, xmax, ymax = bounds_m
        nx = max(2, int(np.ceil((xmax - xmin) / res_m)) + 1)
        ny = max(2, int(np.ceil((ymax - ymin) / res_m)) + 1)
        xs = xmin + res_m * np.arange(nx)
        ys = ymin + res_m * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys)
        z = np.asarray(fn(gx, gy), float)
        return cls(z_m=z, x0_m=float(xmin), y0_m=float(ymin), res_m=float(res_m),
                   vertical_datum=vertical_datum, source=source)
