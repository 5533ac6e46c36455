"""plan.png: the plan on a map (left) and the coverage map (right), drawn headless.

Left, in the local frame (x east, y north, metres): DEM hillshade when there is a DEM,
areas with their holes, obstacles shaded by height, no-fly zones, vantage points coloured by
altitude AGL with their flat-ground footprints, each UAV's tour in its own colour with a start
marker and direction arrows, home, and uncovered ground in red. Right: how many vantage
points see each cell (0 in red), in the spirit of the thesis's Figures 5.7 and 5.10.

matplotlib is imported inside :func:`write_plot` (Agg backend), so planning without
``--plot`` never pays for it.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .palette import AREA_EDGE, AREA_FILL, NO_FLY_COLOUR, UNCOVERED_COLOUR, uav_colour

if TYPE_CHECKING:
    from ..plan import SurveyPlan

#: most footprint circles drawn; beyond this they are thinned (the points are all drawn)
MAX_FOOTPRINTS = 4000


def _polygons(geom):
    """The Polygons of a Polygon/MultiPolygon/GeometryCollection (empty -> [])."""
    if geom is None or geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        return [geom]
    if hasattr(geom, "geoms"):
        return [p for g in geom.geoms for p in _polygons(g)]
    return []


def _path_of(poly):
    """A matplotlib Path of a polygon with its holes (holes stay transparent)."""
    from matplotlib.path import Path as MplPath

    verts, codes = [], []
    for ring in [poly.exterior, *poly.interiors]:
        xy = np.asarray(ring.coords)
        verts.append(xy)
        codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY]
    return MplPath(np.vstack(verts), codes)


def _patch(poly, **kw):
    from matplotlib.patches import PathPatch
    return PathPatch(_path_of(poly), **kw)


def _hillshade(ax, terrain, cells: int = 300):
    """Draw the DEM as a hillshade under everything; returns the elevation range or None."""
    if terrain.is_flat:
        return None
    from matplotlib.colors import LightSource

    minx, miny, maxx, maxy = terrain.region.bounds
    pad = 0.05 * max(maxx - minx, maxy - miny)
    x = np.linspace(minx - pad, maxx + pad, cells)
    y = np.linspace(miny - pad, maxy + pad, cells)
    X, Y = np.meshgrid(x, y)
    z = terrain.ground_amsl(X.ravel(), Y.ravel()).reshape(X.shape)
    if not np.all(np.isfinite(z)):
        z = np.where(np.isfinite(z), z, np.nanmin(z))
    dx = (x[-1] - x[0]) / (cells - 1)
    dy = (y[-1] - y[0]) / (cells - 1)
    shade = LightSource(azdeg=315, altdeg=45).hillshade(z[::-1], vert_exag=1.0, dx=dx, dy=dy)
    ax.imshow(shade, cmap="gray", extent=(x[0], x[-1], y[0], y[-1]), origin="upper",
              alpha=0.55, zorder=0, interpolation="bilinear")
    return float(np.min(z)), float(np.max(z))


def _draw_tour(ax, tour, k: int, widen: int = 0, arrows: int = 8):
    """The tour's flown path; a numbered disk where the UAV starts surveying (its first
    vantage waypoint: all paths start at home), and arrows for the direction of flight.
    ``widen`` steps of extra width let tours sharing one loop show as coloured borders."""
    p = np.asarray(tour.path_m, float)
    colour = uav_colour(k)
    ax.plot(p[:, 0], p[:, 1], "-", color=colour, lw=1.6 + 2.0 * widen,
            zorder=6, solid_capstyle="round",
            label=f"uav-{k + 1}: {tour.length_m / 1000:.2f} km, {tour.time_s / 60:.1f} min")
    first = next((w for w in tour.waypoints if w.vantage_index is not None),
                 tour.waypoints[0] if len(tour.waypoints) else None)
    start = (first.x_m, first.y_m) if first is not None else (p[0, 0], p[0, 1])
    ax.plot(*start, "o", ms=11, mfc=colour, mec="black", zorder=8)
    ax.annotate(f"{k + 1}", start, color="white", fontsize=7, ha="center",
                va="center", zorder=9, fontweight="bold")
    if len(p) < 2:
        return
    seg = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return
    # arrows at evenly spaced arc lengths show the direction of flight
    for frac in (np.arange(arrows) + 0.5) / arrows:
        i = int(np.searchsorted(s, frac * s[-1], side="right") - 1)
        i = min(max(i, 0), len(seg) - 1)
        if seg[i] <= 0:
            continue
        t = (frac * s[-1] - s[i]) / seg[i]
        a = p[i, :2] + t * (p[i + 1, :2] - p[i, :2])
        d = (p[i + 1, :2] - p[i, :2]) / seg[i]
        ax.annotate("", xy=a + d * 1e-3 * s[-1], xytext=a, zorder=7,
                    arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.2, mutation_scale=14))


def _draw_plan_panel(fig, ax, plan):
    from matplotlib.collections import EllipseCollection, PatchCollection

    t, v = plan.terrain, plan.vantage
    elev = _hillshade(ax, t)
    for area in t.areas:
        ax.add_patch(_patch(area, facecolor=AREA_FILL, edgecolor="none",
                            alpha=0.35 if elev else 0.6, zorder=1))
        ax.add_patch(_patch(area, facecolor="none", edgecolor=AREA_EDGE, lw=1.4, zorder=5))
        for hole in area.interiors:
            xy = np.asarray(hole.coords)
            ax.plot(xy[:, 0], xy[:, 1], "--", color=AREA_EDGE, lw=1.0, zorder=5)
    if t.obstacles:
        heights = np.array([o.height_m for o in t.obstacles], float)
        coll = PatchCollection([_patch(o.footprint) for o in t.obstacles], cmap="copper_r",
                               edgecolor="black", linewidths=0.5, zorder=3)
        coll.set_array(heights)
        ax.add_collection(coll)
        fig.colorbar(coll, ax=ax, fraction=0.035, pad=0.01, label="obstacle height (m)")
    for zone in t.no_fly:
        ax.add_patch(_patch(zone, facecolor="none", edgecolor=NO_FLY_COLOUR, hatch="xx",
                            lw=1.0, zorder=4))
    if len(v):
        idx = np.arange(len(v))
        if len(v) > MAX_FOOTPRINTS:
            idx = idx[:: int(np.ceil(len(v) / MAX_FOOTPRINTS))]
        diam = 2.0 * v.footprint_radius_m[idx]
        cmap = "viridis"
        lo, hi = float(np.min(v.alt_m)), float(np.max(v.alt_m))
        if hi - lo < 1e-9:
            lo, hi = lo - 1.0, hi + 1.0
        fp = EllipseCollection(diam, diam, np.zeros_like(diam), units="xy",
                               offsets=v.xy_m[idx], offset_transform=ax.transData,
                               facecolors="none", cmap=cmap, lw=0.5, alpha=0.5, zorder=2)
        fp.set_array(v.alt_m[idx])
        fp.set_clim(lo, hi)
        fp.set_facecolor("none")
        ax.add_collection(fp)
        sc = ax.scatter(v.xy_m[:, 0], v.xy_m[:, 1], c=v.alt_m, cmap=cmap, vmin=lo, vmax=hi,
                        s=24, edgecolors="black", linewidths=0.3, zorder=7)
        fig.colorbar(sc, ax=ax, fraction=0.035, pad=0.01, label="vantage altitude (m AGL)")
    n = len(plan.fleet.tours)
    shared = plan.fleet.mode == "shared-loop"
    for k, tour in enumerate(plan.fleet.tours):
        _draw_tour(ax, tour, k, widen=(n - 1 - k) if shared else 0)
    ax.plot(*t.home_xy_m, marker="*", ms=16, color="black", mec="white", zorder=10,
            ls="none", label="home")
    _draw_uncovered(ax, plan)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
    title = f"{len(v)} vantage points ({v.method})"
    if len(v):
        title += f", {np.min(v.alt_m):.0f}–{np.max(v.alt_m):.0f} m AGL"
    if elev:
        title += f"; DEM {elev[0]:.0f}–{elev[1]:.0f} m AMSL"
    ax.set_title(title, fontsize=10)


def _draw_uncovered(ax, plan):
    for poly in _polygons(getattr(plan.certificate, "uncovered", None)):
        ax.add_patch(_patch(poly, facecolor=UNCOVERED_COLOUR, edgecolor=UNCOVERED_COLOUR,
                            alpha=0.8, zorder=9))


def _draw_coverage_panel(fig, ax, plan, cmap_max: int = 8):
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from ..mission.coverage.cell_map import coverage_map, view_resolution_m

    cov = coverage_map(plan.terrain, plan.vantage, plan.camera,
                       resolution_m=view_resolution_m(plan.terrain, plan.certificate))
    top = max(1, min(cmap_max, int(cov.count.max())))
    # 0 seen: red; 1..top: a sequential ramp; the last colour means "top or more"
    import matplotlib

    ramp = matplotlib.colormaps["YlGnBu"](np.linspace(0.2, 1.0, top))
    cmap = ListedColormap(np.vstack([matplotlib.colors.to_rgba(UNCOVERED_COLOUR), ramp]))
    norm = BoundaryNorm(np.arange(-0.5, top + 1.5), cmap.N)
    shown = np.ma.masked_where(~cov.inside, np.minimum(cov.count, top))
    im = ax.imshow(shown, cmap=cmap, norm=norm, extent=cov.extent_m, origin="lower",
                   interpolation="nearest", zorder=1)
    cb = fig.colorbar(im, ax=ax, fraction=0.035, pad=0.01, ticks=np.arange(0, top + 1),
                      label="vantage points seeing the cell")
    if top == cmap_max and cov.count.max() > top:
        cb.ax.set_yticklabels([str(i) for i in range(top)] + [f"≥{top}"])
    for area in plan.terrain.areas:
        ax.add_patch(_patch(area, facecolor="none", edgecolor=AREA_EDGE, lw=1.2, zorder=5))
    for o in plan.terrain.obstacles:
        ax.add_patch(_patch(o.footprint, facecolor="none", edgecolor="black", lw=0.6, zorder=5))
    _draw_uncovered(ax, plan)
    note = "" if cov.method == "line-of-sight" or (plan.terrain.is_flat and
                                                   not plan.terrain.obstacles) \
        else "; occlusion not modelled here"
    ax.set_title(f"coverage map ({cov.resolution_m:.1f} m cells, {cov.method}{note}): "
                 f"{100 * (1 - cov.unseen_fraction):.2f} % of cells seen", fontsize=10)
    return cov


def _offset_axis(axis, origin_m: float) -> None:
    """Tick labels in metres from ``origin_m`` (the local frame's UTM numbers are unreadable),
    at round offsets."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    class _Offset(MaxNLocator):
        def tick_values(self, vmin, vmax):
            return super().tick_values(vmin - origin_m, vmax - origin_m) + origin_m

    axis.set_major_locator(_Offset(nbins=8, steps=[1, 2, 2.5, 5, 10]))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v - origin_m:.0f}"))


def write_plot(plan: "SurveyPlan", path: str | Path, *, dpi: int = 110) -> Path:
    """Render the plan (see the module docstring) into a PNG at ``path``; returns the path."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(17, 8), dpi=dpi, layout="constrained")
    ax_plan, ax_cov = fig.subplots(1, 2, sharex=True, sharey=True)
    _draw_plan_panel(fig, ax_plan, plan)
    _draw_coverage_panel(fig, ax_cov, plan)
    minx, miny, maxx, maxy = plan.terrain.region.bounds
    hx, hy = plan.terrain.home_xy_m
    minx, maxx = min(minx, hx), max(maxx, hx)
    miny, maxy = min(miny, hy), max(maxy, hy)
    pad = 0.05 * max(maxx - minx, maxy - miny, 1.0)
    for ax in (ax_plan, ax_cov):
        ax.set_aspect("equal")
        ax.set_xlim(minx - pad, maxx + pad)
        ax.set_ylim(miny - pad, maxy + pad)
        _offset_axis(ax.xaxis, hx)
        _offset_axis(ax.yaxis, hy)
        ax.set_xlabel("east of home (m)")
        ax.grid(True, lw=0.3, alpha=0.5)
    ax_plan.set_ylabel("north of home (m)")
    c = plan.certificate
    fig.suptitle(f"{Path(str(plan.terrain.source)).name}: {plan.terrain.area_m2 / 1e6:.4f} km², "
                 f"certified coverage {100 * c.fraction_seen:.4f} % ({c.method}), "
                 f"{len(plan.fleet.tours)} UAV(s), {plan.fleet.mode}", fontsize=12)
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path
