"""Exact disk-cover primitives on clipped Voronoi cells (flat ground, local metric frame).

All coordinates are metres in one planar frame; radii are metres. These are the building
blocks of the fixed-altitude generator (:mod:`plan_survey.mission.vantage.lattice`); the
coverage *certificate* (:mod:`plan_survey.mission.coverage.flat`) deliberately uses a different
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
    # interior cells need no overlay: a prepared containment predicate is much cheaper
    shapely.prepare(piece)
    out = cells.copy()
    edge = ~shapely.contains_properly(piece, cells)
    try:
        out[edge] = shapely.intersection(cells[edge], piece)
    except shapely.errors.GEOSException:
        out[edge] = shapely.intersection(shapely.make_valid(cells[edge]), piece)
    return out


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
    """Move points that are not robustly inside ``allowed`` to the nearest point of ``inner``
    (a copy of ``allowed`` shrunk by ~1 mm). Points on or within that band of the boundary
    move too: a point exactly on the boundary can fall outside once the caller shifts the
    frame back (rounding), and a waypoint must be over the area."""
    pts = shapely.points(points_m)
    outside = ~shapely.covers(inner, pts)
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


# ------------------------------------------------------------ minimax by sequential LP ----
def _circumradius(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from ``a`` to the circumcentre of triangles (a, b, c) (rows)."""
    bx, by = (b - a).T
    cx, cy = (c - a).T
    den = 2.0 * (bx * cy - by * cx)
    den = np.where(np.abs(den) < 1e-300, 1e-300, den)
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    ux = (cy * b2 - by * c2) / den
    uy = (bx * c2 - cx * b2) / den
    return np.hypot(ux, uy)


def _bisector_edge_distance(pi, pj, ea, eu):
    """Distance from ``pi`` to where the bisector of (pi, pj) crosses the line ea + t·eu."""
    den = 2.0 * np.einsum("ij,ij->i", eu, pj - pi)
    den = np.where(np.abs(den) < 1e-300, 1e-300, den)
    t = (np.einsum("ij,ij->i", pj - ea, pj - ea) - np.einsum("ij,ij->i", pi - ea, pi - ea)) / den
    v = ea + t[:, None] * eu
    return np.hypot(*(v - pi).T)


def _vertex_model(sites, cells, edges_a, edges_u, scale_m):
    """Every clipped-cell vertex as a differentiable function of the sites.

    Returns (d, S, G): d[k] the vertex's distance to its owner site; S (V, 3) the indices of
    the sites it depends on (−1: none) and G (V, 3, 2) the gradients of d[k] with respect to
    them. A vertex is a region corner (one site), a bisector crossing a region edge (two
    equidistant sites) or a Voronoi vertex (three); gradients of the last two by forward
    differences of their closed forms (step 1e-6·R).
    """
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    coords, owner = shapely.get_coordinates(cells, return_index=True)
    V = len(coords)
    d_own = np.hypot(*(coords - sites[owner]).T)
    k = min(4, len(sites))
    dist, idx = cKDTree(sites).query(coords, k=k)
    dist = dist.reshape(V, k)
    idx = idx.reshape(V, k)
    ties = (dist <= d_own[:, None] + 1e-5 * scale_m).sum(axis=1)
    # the other sites, nearest first, excluding the owner
    not_owner = idx != owner[:, None]
    order = np.argsort(~not_owner, axis=1, kind="stable")
    others = np.take_along_axis(idx, order, axis=1)[:, : max(1, k - 1)]
    if others.shape[1] < 2:
        others = np.column_stack([others, others])
    h = 1e-6 * scale_m
    S = np.full((V, 3), -1, int)
    G = np.zeros((V, 3, 2))
    S[:, 0] = owner
    one = ties <= 1
    G[one, 0] = (sites[owner[one]] - coords[one]) / np.maximum(d_own[one], 1e-300)[:, None]
    three = np.flatnonzero(ties >= 3)
    if len(three):
        tri = [owner[three], others[three, 0], others[three, 1]]
        base = _circumradius(sites[tri[0]], sites[tri[1]], sites[tri[2]])
        S[three, 1], S[three, 2] = tri[1], tri[2]
        for slot in range(3):
            for axis in range(2):
                pts = [sites[t].copy() for t in tri]
                pts[slot][:, axis] += h
                G[three, slot, axis] = (_circumradius(*pts) - base) / h
    two = np.flatnonzero(ties == 2)
    if len(two) and len(edges_a):
        v = coords[two]
        ap = v[:, None, :] - edges_a[None, :, :]
        t = np.clip(np.einsum("mej,ej->me", ap, edges_u)
                    / np.maximum(np.einsum("ej,ej->e", edges_u, edges_u), 1e-300), 0.0, 1.0)
        foot = edges_a[None] + t[..., None] * edges_u[None]
        e = np.argmin(np.hypot(foot[..., 0] - v[:, None, 0], foot[..., 1] - v[:, None, 1]), axis=1)
        o, oth = owner[two], others[two, 0]
        ea, eu = edges_a[e], edges_u[e]
        base = _bisector_edge_distance(sites[o], sites[oth], ea, eu)
        S[two, 1] = oth
        for slot in range(2):
            for axis in range(2):
                pi, pj = sites[o].copy(), sites[oth].copy()
                (pi if slot == 0 else pj)[:, axis] += h
                G[two, slot, axis] = (_bisector_edge_distance(pi, pj, ea, eu) - base) / h
    return d_own, S, G


def _edges(piece) -> tuple[np.ndarray, np.ndarray]:
    """Start points and direction vectors of every boundary segment of ``piece``."""
    a, u = [], []
    for ring in shapely.get_parts(shapely.get_rings(shapely.get_parts(piece))):
        c = np.asarray(ring.coords)
        a.append(c[:-1])
        u.append(np.diff(c, axis=0))
    if not a:
        return np.empty((0, 2)), np.empty((0, 2))
    return np.vstack(a), np.vstack(u)


def slp_polish(
    sites_m: np.ndarray,
    region: BaseGeometry,
    allowed: BaseGeometry,
    inner: BaseGeometry,
    *,
    target_radius_m: float | None,
    scale_m: float,
    iterations: int,
    movable: np.ndarray | None = None,
) -> tuple[float, np.ndarray, int]:
    """Minimise the covering radius by sequential linear programming with a trust region.

    Each step linearises every clipped-cell vertex distance in the site positions (corners,
    bisector–edge crossings and Voronoi vertices each move with their sites), solves
    ``min t  s.t. d_v + ∇d_v·Δ ≤ t, |Δ|∞ ≤ ρ`` with HiGHS, and accepts the step if the true
    covering radius fell (ρ grows), else halves ρ. Unlike minimax-Lloyd it moves all sites
    jointly, so it does not stall where one cell's radius is held up by its neighbours.
    Returns (best covering radius m, its sites, iterations used).
    """
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n = len(sites_m)
    mov = np.ones(n, bool) if movable is None else movable
    ea, eu = _edges(region)
    p = sites_m.copy()
    cells = clipped_cells(p, region, scale_m)
    f = float(cell_radii_m(p, cells).max())
    rho = 0.05 * scale_m
    used = 0
    for used in range(1, iterations + 1):
        if target_radius_m is not None and f <= target_radius_m:
            break
        if rho < 1e-5 * scale_m:
            break
        d, S, G = _vertex_model(p, cells, ea, eu, scale_m)
        keep = np.flatnonzero(d >= f - 4.0 * rho)
        Sk, Gk = S[keep], G[keep]
        use = (Sk >= 0) & mov[np.maximum(Sk, 0)]
        r_idx = np.broadcast_to(np.arange(len(keep))[:, None, None], Gk.shape)
        c_idx = 2 * np.maximum(Sk, 0)[:, :, None] + np.arange(2)[None, None, :]
        m3 = np.broadcast_to(use[:, :, None], Gk.shape)
        rows = np.concatenate([r_idx[m3], np.arange(len(keep))])
        cols = np.concatenate([c_idx[m3], np.full(len(keep), 2 * n)])
        vals = np.concatenate([Gk[m3], -np.ones(len(keep))])
        A = coo_matrix((vals, (rows, cols)), shape=(len(keep), 2 * n + 1)).tocsr()
        bounds = [(-rho, rho) if mov[i // 2] else (0.0, 0.0) for i in range(2 * n)] + [(None, None)]
        c = np.zeros(2 * n + 1)
        c[-1] = 1.0
        res = linprog(c, A_ub=A, b_ub=-d[keep], bounds=bounds, method="highs")
        if res.status != 0:
            rho *= 0.5
            continue
        trial = project_inside(p + res.x[:2 * n].reshape(n, 2), allowed, inner)
        tcells = clipped_cells(trial, region, scale_m)
        ft = float(cell_radii_m(trial, tcells).max())
        if ft < f:
            p, cells, f = trial, tcells, ft
            rho = min(rho * 1.5, 0.3 * scale_m)
        else:
            rho *= 0.5
    return f, p, used
