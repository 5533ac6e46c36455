"""Exact disk-cover primitives on clipped Voronoi cells (flat ground, local metric frame).

All coordinates are metres in one planar frame; radii are metres. These are the building
blocks of the fixed-altitude generator (:mod:`plan_survey.mission.vantage_lattice`); the
coverage *certificate* (:mod:`plan_survey.mission.coverage`) deliberately uses a different
code path (a union of footprint polygons), so the two check each other.

Why Voronoi cells: the disks of radius r around sites P cover a region G exactly when every
point of G is within r of its *nearest* site, i.e. when each Voronoi cell clipped to G lies
inside its site's disk. A clipped cell is a polygon, and the farthest point of a polygon from
a fixed point is one of its vertices, so the test reduces to distances from each site to the
vertices of its clipped cell — a finite, exact check (up to floating point, which the callers
absorb with a relative margin on r). The test stays *sufficient* even if the cells are only
approximately Voronoi (we jitter sites by ~1e-8·r so GEOS never meets co-circular sites):
any partition of G into pieces, each assigned to a site, proves coverage if each piece lies
within r of its site.
"""
from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

#: relative jitter of the sites fed to GEOS (lattice sites are co-circular by design, and
#: GEOS' Voronoi builder then returns degenerate cells); the distances use the true sites.
_JITTER_REL = 1e-8


def clipped_cells(sites_m: np.ndarray, piece: BaseGeometry, scale_m: float) -> np.ndarray:
    """Voronoi cells of ``sites_m`` (n, 2), in site order, each intersected with ``piece``.

    ``scale_m`` sets the size of the jitter (use the footprint radius). Returns an array of
    n shapely geometries (possibly empty).
    """
    n = len(sites_m)
    if n == 0:
        return np.empty(0, dtype=object)
    if n == 1:
        return np.array([piece], dtype=object)
    # deterministic jitter: the same sites always give the same cells
    jitter = np.random.default_rng(12345).uniform(-1.0, 1.0, sites_m.shape) * (_JITTER_REL * scale_m)
    xmin, ymin, xmax, ymax = piece.bounds
    span = max(xmax - xmin, ymax - ymin, scale_m) * 4.0
    envelope = shapely.box(xmin - span, ymin - span, xmax + span, ymax + span)
    sx0, sy0 = sites_m.min(axis=0)
    sx1, sy1 = sites_m.max(axis=0)
    envelope = shapely.union(envelope, shapely.box(sx0 - span, sy0 - span, sx1 + span, sy1 + span))
    diagram = shapely.voronoi_polygons(
        shapely.multipoints(sites_m + jitter), extend_to=envelope, ordered=True
    )
    cells = shapely.get_parts(diagram)
    if len(cells) != n:  # duplicated sites collapse in GEOS: fall back to assignment by point
        raise ValueError("duplicate sites: Voronoi diagram has fewer cells than sites")
    try:
        return shapely.intersection(cells, piece)
    except shapely.errors.GEOSException:
        return shapely.intersection(shapely.make_valid(cells), piece)


def cell_radii_m(sites_m: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Farthest distance (m) from each site to a vertex of its clipped cell (0 if empty)."""
    out = np.zeros(len(sites_m))
    if len(sites_m) == 0:
        return out
    coords, idx = shapely.get_coordinates(cells, return_index=True)
    if len(coords):
        d = np.hypot(coords[:, 0] - sites_m[idx, 0], coords[:, 1] - sites_m[idx, 1])
        np.maximum.at(out, idx, d)
    return out


def covering_radius_m(sites_m: np.ndarray, piece: BaseGeometry, scale_m: float) -> float:
    """Smallest r such that disks of radius r around ``sites_m`` cover ``piece`` (m).

    ``inf`` if there are no sites and the piece is not empty.
    """
    if piece.is_empty:
        return 0.0
    if len(sites_m) == 0:
        return float("inf")
    return float(cell_radii_m(sites_m, clipped_cells(sites_m, piece, scale_m)).max())


def project_inside(points_m: np.ndarray, allowed: BaseGeometry, inner: BaseGeometry) -> np.ndarray:
    """Move points outside ``allowed`` to the nearest point of ``inner`` (a slightly shrunk
    copy of ``allowed``, so the result is robustly inside, not on the boundary)."""
    pts = shapely.points(points_m)
    outside = ~shapely.covers(allowed, pts)
    if not outside.any():
        return points_m
    out = points_m.copy()
    lines = shapely.shortest_line(inner, pts[outside])
    out[outside] = shapely.get_coordinates(lines)[0::2]
    return out


def minimax_polish(
    sites_m: np.ndarray,
    region: BaseGeometry,
    allowed: BaseGeometry,
    inner: BaseGeometry,
    *,
    target_radius_m: float | None,
    scale_m: float,
    iterations: int,
    movable: np.ndarray | None = None,
    give_up: tuple = (),
) -> tuple[float, np.ndarray, int]:
    """Lower the covering radius of ``sites_m`` over ``region`` by minimax-Lloyd iterations.

    Each iteration moves every (movable) site to the centre of the minimum enclosing circle
    of its clipped Voronoi cell (the p-centre heuristic of Suzuki & Drezner), projected into
    ``allowed`` (waypoints must lie over the area, outside no-fly zones). Stops as soon as the
    covering radius is at most ``target_radius_m`` (None: run all iterations and keep the
    best). ``give_up`` is a schedule of (iteration, ratio): stop early once the best radius
    after that many iterations is still above ratio·target (the iteration converges slowly
    and a hopeless attempt is better abandoned). Returns (best covering radius m, its sites,
    iterations used).
    """
    schedule = dict(give_up)
    best_r, best_p = float("inf"), sites_m.copy()
    p = sites_m.copy()
    used = 0
    for used in range(1, iterations + 1):
        cells = clipped_cells(p, region, scale_m)
        rad = cell_radii_m(p, cells)
        r_now = float(rad.max())
        if r_now < best_r:
            best_r, best_p = r_now, p.copy()
        if target_radius_m is not None and r_now <= target_radius_m:
            break
        if target_radius_m is not None and used in schedule and best_r > schedule[used] * target_radius_m:
            break
        nonempty = ~shapely.is_empty(cells)
        centres = p.copy()
        if nonempty.any():
            circles = shapely.minimum_bounding_circle(cells[nonempty])
            centres[nonempty] = shapely.get_coordinates(shapely.centroid(circles))
        if movable is not None:
            centres[~movable] = p[~movable]
        p = project_inside(centres, allowed, inner)
    return best_r, best_p, used
