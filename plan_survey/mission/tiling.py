"""Tiling of a large survey: square tiles planned independently, seams repaired, one
certificate for the whole area (issue 16 item 2; docs/tiling.md).

Frame: the terrain's local metric frame (x east, y north, metres). Pure geometry and pure
functions: the parallel runner (:mod:`.dask_map`) and the per-tile planner are passed in by
the pipeline (``pipeline.tiled_vantage_set``).

1. **Tiles** (:func:`make_tiles`): the region's bounding box is cut into squares of side
   ``tile_m`` from its lower-left corner, numbered row by row from the south-west (index
   0, 1, …; the index alone derives the tile's seed, :func:`tile_seed`). Tile k *owns* the
   half-open square [x0, x1) × [y0, y1) and *plans* the region within ``margin_m`` of it,
   with the obstacles and no-fly zones that meet that planned area grown by ``reach_m``
   and the DEM cropped to that window.
2. **Join** (:func:`join_tiles`): the union is gathered in tile order (so the result does
   not depend on which worker finished first). On flat open ground every tile takes its
   points from one shared lattice (:func:`lattice_tile`) and keeps those it owns, so the
   tiles meet at a seam as the lattice does. With line of sight each tile runs the
   pipeline's generator on its own square only (margin 0; the obstacles, no-fly zones and
   DEM within the reach around it) and keeps all its points: a tile's plan covers its
   square, so the union covers the area, at the cost of each tile's boundary waste along
   the seams. (Planning a margin and keeping only the owned points was tried: the two
   plans meet in a zipper whose slivers the line-of-sight repair filled with 68 points on a
   600 m square of 55 points.)
3. **Seams** (:func:`repair_seams`): the whole area's certificate (the pipeline's certifier
   on the union, never per tile); the uncovered pieces are grouped into windows (pieces
   within 4R of each other), and each window is repaired with the existing repair tools
   (:func:`.coverage.flat.repair_and_prune` on flat ground, :func:`.coverage.los.repair_los`
   with line of sight) on a sub-terrain holding the window and every point whose footprint
   meets it. Only the points a window repair *adds* are kept (an existing point is needed
   outside the window too). On flat ground the points around an added one are then pruned
   when their footprint's share of the region is covered by their neighbours' footprints
   (the certificate's own polygons, an exact local test). The whole area is certified
   again; the loop runs until it certifies (or a round adds nothing).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Optional, Sequence

import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Polygon, box

from ..models import Camera, Limits
from ..terrain.model import Terrain
from .types import CoverageCertificate, PlannerStatus, VantageSet

#: vantage points a default tile should hold (a few hundred: each tile's lattice search and
#: reduction stays quick, and the seams, which cost points, stay a small share)
POINTS_PER_TILE = 300
#: the margin a tile plans beyond its square, in footprint radii at the highest altitude
MARGIN_RADII = 2.0


@dataclass(frozen=True)
class Tile:
    """One tile: ``index`` (row-major from the south-west), ``col``/``row``, the square it
    owns (``bounds_m`` = x0, y0, x1, y1, half-open) and the sub-terrain it plans."""

    index: int
    col: int
    row: int
    bounds_m: tuple
    terrain: Terrain

    @property
    def square(self) -> Polygon:
        return box(*self.bounds_m)


def max_footprint_radius_m(camera: Camera, limits: Limits) -> float:
    alt = limits.altitude_m if limits.altitude_m is not None else limits.max_alt_m
    return camera.footprint_radius_m(alt)


def default_tile_m(camera: Camera, limits: Limits, points: int = POINTS_PER_TILE) -> float:
    """Tile side (m) holding about ``points`` vantage points of a triangular lattice at the
    highest altitude (each covers a hexagon of (3√3/2)·R²), rounded up to 10 m."""
    r = max_footprint_radius_m(camera, limits)
    side = math.sqrt(points * 1.5 * math.sqrt(3.0)) * r
    return float(math.ceil(side / 10.0) * 10.0)


def tile_margin_m(camera: Camera, limits: Limits) -> float:
    """How far beyond its square a tile plans: ``MARGIN_RADII`` footprint radii at the
    highest altitude (every ground point a seam point can see is within R of it)."""
    return MARGIN_RADII * max_footprint_radius_m(camera, limits)


def tile_seed(seed: int, index: int) -> int:
    """The seed of tile ``index`` (a pure function of the plan's seed and the index)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


def _window_dem(elevation, window: tuple, pad_m: float):
    """A DEM cropped to ``window`` grown by ``pad_m`` (plus two posts), or the elevation
    function itself when it is not a gridded DEM."""
    from ..terrain.dem import Dem

    if not isinstance(elevation, Dem):
        return elevation
    d = elevation
    ny, nx = d.shape
    x0, y0, x1, y1 = window
    i0 = int(np.clip(math.floor((x0 - pad_m - d.x0_m) / d.res_m) - 2, 0, nx - 2))
    i1 = int(np.clip(math.ceil((x1 + pad_m - d.x0_m) / d.res_m) + 2, i0 + 1, nx - 1))
    j0 = int(np.clip(math.floor((y0 - pad_m - d.y0_m) / d.res_m) - 2, 0, ny - 2))
    j1 = int(np.clip(math.ceil((y1 + pad_m - d.y0_m) / d.res_m) + 2, j0 + 1, ny - 1))
    cut = (slice(j0, j1 + 1), slice(i0, i1 + 1))

    def crop(mask):
        return None if mask is None else mask[cut]
    return replace(d, z_m=d.z_m[cut], x0_m=d.x0_m + i0 * d.res_m, y0_m=d.y0_m + j0 * d.res_m,
                   data_mask=crop(d.data_mask), covered_mask=crop(d.covered_mask))


def sub_terrain(terrain: Terrain, area, margin_m: float, *, source: str) -> Optional[Terrain]:
    """``terrain`` restricted to ``area`` (a geometry inside the region): its polygons as
    the areas, the obstacles and no-fly zones meeting ``area`` grown by ``margin_m`` (whole,
    unclipped), the DEM cropped to that window. None when ``area`` is empty."""
    parts = [g for g in shapely.get_parts(area) if g.geom_type == "Polygon" and g.area > 0]
    if not parts:
        return None
    reach = shapely.buffer(shapely.envelope(area), margin_m, join_style="mitre")
    shapely.prepare(reach)
    obstacles = tuple(o for o in terrain.obstacles if reach.intersects(o.footprint))
    no_fly = tuple(z for z in terrain.no_fly if reach.intersects(z))
    elevation = _window_dem(terrain.elevation, area.bounds, margin_m)
    return replace(terrain, source=source, areas=tuple(parts), obstacles=obstacles,
                   no_fly=no_fly, elevation=elevation)


def grown(bounds: tuple, by_m: float) -> tuple:
    x0, y0, x1, y1 = bounds
    return (x0 - by_m, y0 - by_m, x1 + by_m, y1 + by_m)


def make_tiles(terrain: Terrain, tile_m: float, margin_m: float,
               reach_m: Optional[float] = None) -> list[Tile]:
    """The tiles of ``terrain`` (see the module doc), those whose square meets the region;
    each tile's terrain holds the region within ``margin_m`` of its square, and the
    obstacles, no-fly zones and DEM within ``reach_m`` (default ``margin_m``) of that."""
    region = terrain.region
    x0, y0, x1, y1 = region.bounds
    nx = max(1, int(math.ceil((x1 - x0) / tile_m - 1e-9)))
    ny = max(1, int(math.ceil((y1 - y0) / tile_m - 1e-9)))
    shapely.prepare(region)
    tiles = []
    for row in range(ny):
        for col in range(nx):
            b = (x0 + col * tile_m, y0 + row * tile_m,
                 x0 + (col + 1) * tile_m, y0 + (row + 1) * tile_m)
            core = region.intersection(box(*b))
            if core.is_empty or core.area <= 0:
                continue
            planned = region.intersection(box(*b).buffer(margin_m, join_style="mitre"))
            index = row * nx + col
            sub = sub_terrain(terrain, planned, margin_m if reach_m is None else reach_m,
                              source=f"{terrain.source} tile {index}")
            if sub is not None:
                tiles.append(Tile(index, col, row, b, sub))
    return tiles


def owned(xy_m: np.ndarray, tile: Tile, first: bool, last_col: bool, last_row: bool
          ) -> np.ndarray:
    """Mask of the points of ``xy_m`` in ``tile``'s half-open square (the grid's last
    column and row are closed, so a point on the region's east or north edge is owned)."""
    x0, y0, x1, y1 = tile.bounds_m
    x, y = xy_m[:, 0], xy_m[:, 1]
    inx = (x >= x0) & ((x < x1) | (last_col & (x <= x1)))
    iny = (y >= y0) & ((y < y1) | (last_row & (y <= y1)))
    return inx & iny


def join_tiles(tiles: Sequence[Tile], results: Sequence[tuple], terrain: Terrain, *,
               own: bool = True) -> tuple[VantageSet, list[dict]]:
    """The union of the points each tile owns (``own``; else every point of each tile), in
    tile order, and per-tile records (index, planned and kept counts, certificate of the
    tile's planned area)."""
    region = terrain.region
    x0, y0, x1, y1 = region.bounds
    max_col = max((t.col for t in tiles), default=0)
    max_row = max((t.row for t in tiles), default=0)
    xy, alt, rad, yaw, records = [], [], [], [], []
    status = PlannerStatus.EXACT
    method = None
    for tile, (vantage, cert) in zip(tiles, results):
        pts = np.asarray(vantage.xy_m, float).reshape(-1, 2)
        # a point off the grid (a roof edge a hair outside the bounds) goes to its nearest tile
        gx = np.clip(pts[:, 0], x0, x1)
        gy = np.clip(pts[:, 1], y0, y1)
        keep = owned(np.column_stack([gx, gy]), tile, False, tile.col == max_col,
                     tile.row == max_row) if own else np.ones(len(pts), bool)
        xy.append(pts[keep])
        alt.append(np.asarray(vantage.alt_m, float)[keep])
        rad.append(np.asarray(vantage.footprint_radius_m, float)[keep])
        if vantage.yaw_deg is not None:
            yaw.append(np.asarray(vantage.yaw_deg, float)[keep])
        method = method or vantage.method
        if vantage.status == PlannerStatus.INFEASIBLE or (cert is not None
                                                          and not cert.certified):
            status = PlannerStatus.APPROXIMATE   # the whole-area certificate decides
        records.append({"tile": tile.index, "col": tile.col, "row": tile.row,
                        "planned": len(vantage), "kept": int(keep.sum()),
                        **({} if cert is None else
                           {"tile_fraction_seen": float(cert.fraction_seen)})})
    xy_all = np.vstack(xy) if xy else np.empty((0, 2))
    vantage = VantageSet(xy_m=xy_all, alt_m=np.concatenate(alt) if alt else np.empty(0),
                         footprint_radius_m=np.concatenate(rad) if rad else np.empty(0),
                         method=method or "lattice", status=status,
                         yaw_deg=np.concatenate(yaw) if yaw and len(yaw) == len(xy) else None)
    return vantage, records


def _subset(vantage: VantageSet, keep: np.ndarray) -> VantageSet:
    return replace(vantage, xy_m=vantage.xy_m[keep], alt_m=vantage.alt_m[keep],
                   footprint_radius_m=vantage.footprint_radius_m[keep],
                   yaw_deg=None if vantage.yaw_deg is None else vantage.yaw_deg[keep])


def seam_windows(uncovered, radius_m: float) -> list:
    """The uncovered pieces grouped into windows: pieces closer than 4R to each other are
    one window; each window is the pieces' union (in a deterministic order: by the
    window's lower-left corner)."""
    pieces = [g for g in shapely.get_parts(uncovered) if g.area > 0]
    if not pieces:
        return []
    grown = shapely.buffer(np.array(pieces, dtype=object), 2.0 * radius_m, quad_segs=4)
    tree = shapely.STRtree(grown)
    left, right = tree.query(grown, predicate="intersects")
    parent = list(range(len(pieces)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    for a, b in zip(left, right):
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    groups: dict = {}
    for i in range(len(pieces)):
        groups.setdefault(find(i), []).append(pieces[i])
    windows = [shapely.union_all(g) for g in groups.values()]
    windows.sort(key=lambda w: (round(w.bounds[1], 6), round(w.bounds[0], 6)))
    return windows


def _to_low_frame(vantage: VantageSet, camera: Camera) -> VantageSet:
    """The set at the altitudes whose footprint radius is its guaranteed (δ-robust) radius,
    the frame the flat repair plans in (its new points get the lowest such altitude)."""
    return replace(vantage, alt_m=vantage.footprint_radius_m / camera.half_angle_tan)


def repair_window(window, vantage: VantageSet, terrain: Terrain, camera: Camera,
                  limits: Limits, *, los: bool, low_limits: Limits, seed: int
                  ) -> VantageSet:
    """The points the existing repair adds to cover ``window`` (an uncovered piece group),
    planned on a sub-terrain: the region within 2R of the window, with every point whose
    footprint meets it. Returns only the added points (at the set's own altitudes)."""
    r_max = float(vantage.footprint_radius_m.max()) if len(vantage) else \
        max_footprint_radius_m(camera, limits)
    area = terrain.region.intersection(window.buffer(2.0 * r_max, quad_segs=8))
    sub = sub_terrain(terrain, area, 2.0 * r_max, source=f"{terrain.source} seam")
    if sub is None:
        return _subset(vantage, np.zeros(len(vantage), bool))
    x0, y0, x1, y1 = area.bounds
    pad = r_max
    near = ((vantage.xy_m[:, 0] >= x0 - pad) & (vantage.xy_m[:, 0] <= x1 + pad)
            & (vantage.xy_m[:, 1] >= y0 - pad) & (vantage.xy_m[:, 1] <= y1 + pad))
    local = _subset(vantage, near)
    old = {tuple(np.round(p, 6)) for p in local.xy_m}
    if los:
        from .coverage.los import repair_los
        out, _ = repair_los(local, sub, camera, limits, seed=seed, descend=False)
        alts = out.alt_m
    else:
        from .coverage.flat import repair_and_prune
        low = _to_low_frame(local, camera)
        out = repair_and_prune(low, sub, camera, low_limits, seed=seed)
        # new points fly at the lowest point's real altitude: the same guaranteed radius
        lowest = int(np.argmin(local.footprint_radius_m)) if len(local) else None
        alts = np.full(len(out), local.alt_m[lowest] if lowest is not None else
                       float(out.alt_m.min(initial=0.0)))
    new = np.array([tuple(np.round(p, 6)) not in old for p in out.xy_m], bool)
    yaw = None if vantage.yaw_deg is None else np.zeros(int(new.sum()))
    return VantageSet(xy_m=out.xy_m[new].reshape(-1, 2), alt_m=np.asarray(alts)[new],
                      footprint_radius_m=out.footprint_radius_m[new], method=vantage.method,
                      status=out.status, yaw_deg=yaw)


def prune_around(vantage: VantageSet, terrain: Terrain, candidates: np.ndarray
                 ) -> tuple[VantageSet, int]:
    """Flat ground: drop each point among ``candidates`` (indices, tried smallest share of
    the region first) whose footprint's part of the region is covered by the footprints of
    the points still kept around it — the certificate's own inscribed polygons, so a
    dropped point never opens a hole the certificate would see."""
    from .coverage.flat import footprints

    if len(vantage) < 2 or len(candidates) == 0:
        return vantage, 0
    region = terrain.region
    x0, y0 = region.bounds[:2]
    local_region = shapely.transform(region, lambda c: c - (x0, y0))
    shapely.prepare(local_region)
    shifted = replace(vantage, xy_m=vantage.xy_m - (x0, y0))
    polys = footprints(shifted)
    r_max = float(vantage.footprint_radius_m.max())
    tree = cKDTree(shifted.xy_m)
    share = shapely.area(shapely.intersection(polys[candidates], local_region))
    keep = np.ones(len(vantage), bool)
    removed = 0
    for i in np.asarray(candidates)[np.argsort(share, kind="stable")]:
        own = shapely.intersection(polys[i], local_region)
        if own.is_empty:
            keep[i] = False
            removed += 1
            continue
        nb = [j for j in tree.query_ball_point(shifted.xy_m[i],
                                               vantage.footprint_radius_m[i] + r_max)
              if j != i and keep[j]]
        if nb and shapely.union_all(polys[nb]).covers(own):
            keep[i] = False
            removed += 1
    return _subset(vantage, keep), removed


def repair_seams(vantage: VantageSet, terrain: Terrain, camera: Camera, limits: Limits, *,
                 certify: Callable, los: bool, low_limits: Limits, seed: int = 0,
                 max_rounds: int = 4, progress=None
                 ) -> tuple[VantageSet, CoverageCertificate, dict]:
    """Certify ``vantage`` over the whole area; repair the uncovered seam windows; prune
    around the added points (flat ground); certify the whole area again. Returns the set,
    the whole area's certificate and a record of what was done."""
    from ..progress import track

    record = {"rounds": 0, "windows": 0, "added": 0, "pruned": 0}
    cert = certify(vantage, terrain, camera)
    r_max = float(vantage.footprint_radius_m.max()) if len(vantage) else \
        max_footprint_radius_m(camera, limits)
    while not cert.certified and record["rounds"] < max_rounds:
        record["rounds"] += 1
        unc = cert.uncovered if cert.uncovered is not None else terrain.region
        windows = seam_windows(unc, r_max)
        record["windows"] += len(windows)
        added = []
        with track(progress, f"seam repair (round {record['rounds']})",
                   total=len(windows)) as step:
            for k, w in enumerate(windows):
                add = repair_window(w, vantage, terrain, camera, limits, los=los,
                                    low_limits=low_limits, seed=tile_seed(seed, 1_000_000 + k))
                if len(add):
                    added.append(add)
                step.advance()
        n_add = sum(len(a) for a in added)
        if n_add == 0:
            break
        n0 = len(vantage)
        vantage = replace(
            vantage,
            xy_m=np.vstack([vantage.xy_m, *[a.xy_m for a in added]]),
            alt_m=np.concatenate([vantage.alt_m, *[a.alt_m for a in added]]),
            footprint_radius_m=np.concatenate([vantage.footprint_radius_m,
                                               *[a.footprint_radius_m for a in added]]),
            yaw_deg=None if vantage.yaw_deg is None else np.concatenate(
                [vantage.yaw_deg, *[a.yaw_deg for a in added]]))
        record["added"] += n_add
        if not los:
            new_xy = vantage.xy_m[n0:]
            d, _ = cKDTree(new_xy).query(vantage.xy_m)
            cand = np.nonzero(d <= 2.0 * r_max + 1e-9)[0]
            vantage, pruned = prune_around(vantage, terrain, cand)
            record["pruned"] += pruned
        cert = certify(vantage, terrain, camera)
    vantage, cert = _separate(vantage, terrain, camera, limits, certify, los, cert, record)
    return vantage, cert, record


def _separate(vantage, terrain, camera, limits, certify, los, cert, record):
    """Waypoint separation c1 across tiles (each tile keeps it inside itself): of a pair
    closer than ``limits.separation_m``, a member the exact local prune finds redundant is
    dropped (flat ground); pairs left make the status APPROXIMATE, as the generator's own
    rule, and are counted in ``record['close_pairs']``."""
    if len(vantage) < 2:
        record["close_pairs"] = 0
        return vantage, cert
    pairs = cKDTree(vantage.xy_m).query_pairs(limits.separation_m, output_type="ndarray")
    if len(pairs) and not los:
        vantage, dropped = prune_around(vantage, terrain, np.unique(pairs[:, 1]))
        record["pruned"] += dropped
        if dropped:
            cert = certify(vantage, terrain, camera)
            pairs = cKDTree(vantage.xy_m).query_pairs(limits.separation_m,
                                                      output_type="ndarray")
    record["close_pairs"] = int(len(pairs))
    if len(pairs) and vantage.status == PlannerStatus.EXACT:
        vantage = replace(vantage, status=PlannerStatus.APPROXIMATE)
    return vantage, cert


# ------------------------------------------------------- one lattice for all the tiles ----
@dataclass(frozen=True)
class SharedLattice:
    """The triangular lattice Δ(λ, x0, y0) of circumradius ``radius_m`` (the planning
    radius) that every tile of a flat open-ground plan takes its points from, so that two
    tiles' points meet at a seam exactly as inside one lattice (no seam to repair).
    ``cert_radius_m`` is the footprint radius the certificate uses, ``alt_m`` the altitude
    written for the points."""

    lam_rad: float
    x0_m: float
    y0_m: float
    radius_m: float
    cert_radius_m: float
    alt_m: float
    search: dict


def choose_shared_lattice(terrain: Terrain, radius_m: float, cert_radius_m: float,
                          alt_m: float, *, seed: int = 0, restarts: int = 16
                          ) -> SharedLattice:
    """The lattice with the fewest vertices by the thesis rule over the WHOLE region
    (:func:`.vantage.lattice.lattice_only_search`, with the edge-aligned orientations)."""
    from .vantage.lattice import lattice_only_search

    region = terrain.region
    shapely.prepare(region)   # long boundaries: each hexagon test is then logarithmic
    _, (lam, x0, y0), counts = lattice_only_search(region, radius_m,
                                                   restarts=restarts, seed=seed, aligned=True)
    return SharedLattice(float(lam), float(x0), float(y0), float(radius_m),
                         float(cert_radius_m), float(alt_m),
                         {"candidates": len(counts), "thesis_count": int(min(counts))})


def lattice_tile(terrain: Terrain, cover_bounds: tuple, lattice: SharedLattice,
                 limits: Limits, polish_iterations: int = 30) -> VantageSet:
    """One tile's points from the shared lattice (a Dask task: a pure function).

    ``terrain`` is the tile's sub-terrain (the region within ``cover_bounds`` grown by 2R:
    where its points may move); the points cover the region inside ``cover_bounds``. Steps,
    as the fixed-altitude generator's first ones: the lattice vertices whose hexagon meets
    that region (thesis rule); each one dropped whose footprint's share of the region is
    covered by its neighbours' (smallest share first; the certificate's own polygons); points
    off the allowed positions (off the area, in a no-fly berth) moved to the nearest allowed
    point, and the points within 3R of a moved one polished by minimax-Lloyd until the
    region is covered again. Interior points are never touched: they stay on the lattice."""
    from ..terrain.checks import allowed_positions
    from .coverage.flat import CERT_QUAD_SEGS
    from .vantage.disk_cover import covering_radius_m, minimax_polish, project_inside
    from .vantage.lattice import thesis_lattice

    r = lattice.radius_m
    cover = terrain.region.intersection(box(*cover_bounds))
    empty = VantageSet(np.empty((0, 2)), np.empty(0), np.empty(0), "lattice")
    if cover.is_empty:
        return empty
    # a frame shifted to the lattice origin for numerical headroom (UTM northings ~6e6 m)
    o = np.array([lattice.x0_m, lattice.y0_m])
    cover_l = shapely.transform(cover, lambda c: c - o)
    allowed_l = shapely.transform(allowed_positions(terrain, limits), lambda c: c - o)
    sites = thesis_lattice(cover_l, r, lattice.lam_rad, 0.0, 0.0)
    if len(sites) == 0:
        return empty
    shapely.prepare(cover_l)
    disks = shapely.buffer(shapely.points(sites), lattice.cert_radius_m,
                           quad_segs=CERT_QUAD_SEGS)
    share = shapely.area(shapely.intersection(disks, cover_l))
    alive = share > 0
    tree = cKDTree(sites)
    for i in np.argsort(share, kind="stable"):
        if not alive[i] or share[i] >= np.pi * lattice.cert_radius_m ** 2 * (1 - 1e-9):
            continue   # a disk wholly inside the region: an interior point, needed
        own = shapely.intersection(disks[i], cover_l)
        nb = [j for j in tree.query_ball_point(sites[i], 2.0 * r + 1e-6) if j != i and alive[j]]
        if nb and shapely.union_all(disks[nb]).covers(own):
            alive[i] = False
    sites = sites[alive]
    eps = min(1e-3, r * 1e-5)
    inner = allowed_l.buffer(-eps)
    inner = inner if not inner.is_empty else allowed_l
    moved_to = project_inside(sites, allowed_l, inner)
    moved = np.hypot(*(moved_to - sites).T) > 1e-9
    polished = 0
    if moved.any():
        sites = moved_to
        near = cKDTree(sites[moved]).query(sites)[0] <= 3.0 * r
        tol = r * (1.0 + 1e-7)
        if covering_radius_m(sites, cover_l, r) > tol:
            _, sites, polished = minimax_polish(
                sites, cover_l, allowed_l, inner, target_radius_m=tol, scale_m=r,
                iterations=polish_iterations, movable=near)
    sites = sites + o
    n = len(sites)
    return VantageSet(xy_m=sites, alt_m=np.full(n, lattice.alt_m),
                      footprint_radius_m=np.full(n, lattice.cert_radius_m), method="lattice",
                      notes={"moved": int(moved.sum()), "polish_iterations": int(polished)})


# ------------------------------------------------------------------- tours over tiles ----
def tile_groups(xy_m: np.ndarray, terrain: Terrain, tile_m: float) -> list[np.ndarray]:
    """The vantage indices of each tile (the squares of :func:`make_tiles`), in serpentine
    order: row by row from the south, west to east on even rows and back on odd ones, so
    that consecutive tiles are neighbours. Empty tiles are left out."""
    x0, y0, x1, y1 = terrain.region.bounds
    nx = max(1, int(math.ceil((x1 - x0) / tile_m - 1e-9)))
    ny = max(1, int(math.ceil((y1 - y0) / tile_m - 1e-9)))
    col = np.clip(((xy_m[:, 0] - x0) // tile_m).astype(int), 0, nx - 1)
    row = np.clip(((xy_m[:, 1] - y0) // tile_m).astype(int), 0, ny - 1)
    groups = []
    for r in range(ny):
        for c in (range(nx) if r % 2 == 0 else range(nx - 1, -1, -1)):
            idx = np.nonzero((col == c) & (row == r))[0]
            if len(idx):
                groups.append(idx)
    return groups


def tile_tsp_order(xy_m: np.ndarray, seed: int) -> list[int]:
    """A short closed tour through one tile's points (a Dask task; deterministic)."""
    from .tours.etsp import solve_etsp

    return solve_etsp(np.asarray(xy_m, float), start=0) if len(xy_m) > 1 else [0]


def join_tile_orders(xy_m: np.ndarray, home_xy_m, groups: Sequence[np.ndarray],
                     orders: Sequence[Sequence[int]]) -> list[int]:
    """One visiting order through every tile: each tile's closed tour, in the serpentine
    order of ``groups``, entered at its point nearest the previous exit (home first) and
    run in the direction whose exit is nearer the next tile (home after the last)."""
    out: list[int] = []
    last = np.asarray(home_xy_m, float)
    centres = [xy_m[g].mean(axis=0) for g in groups]
    for k, (g, order) in enumerate(zip(groups, orders)):
        cyc = np.asarray(g)[np.asarray(order, int)]
        start = int(np.argmin(np.hypot(*(xy_m[cyc] - last).T)))
        fwd = np.roll(cyc, -start)
        back = np.concatenate([fwd[:1], fwd[1:][::-1]])
        nxt = centres[k + 1] if k + 1 < len(groups) else np.asarray(home_xy_m, float)
        run = min((fwd, back), key=lambda c: float(np.hypot(*(xy_m[c[-1]] - nxt))))
        out.extend(int(i) for i in run)
        last = xy_m[run[-1]]
    return out


def tour_from_order(points_m: np.ndarray, home_m: np.ndarray, order: Sequence[int],
                    vehicle, limits: Limits, planner: str = "etsp-tiled"):
    """A straight-leg tour from home through ``points_m[order]`` and back, as the ETSP
    planner builds it (each vantage point a NAV_WAYPOINT with acceptance radius δ; time
    stop-and-go for a multirotor, length/speed otherwise)."""
    from ..models import Multirotor
    from .tours.etsp import tour_length_m
    from .tours.registry import stop_and_go_time_s
    from .types import Tour, TourWaypoint

    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float).reshape(3)
    visit = [int(i) for i in order]
    path = np.vstack([home, pts[visit], home]) if visit else np.vstack([home, home])
    length = tour_length_m(path, range(len(path)), closed=False)
    time_s = (stop_and_go_time_s(path, vehicle) if isinstance(vehicle, Multirotor)
              else length / vehicle.cruise_speed_m_s)
    waypoints = [TourWaypoint(x_m=float(pts[i, 0]), y_m=float(pts[i, 1]),
                              alt_m=float(pts[i, 2]), vantage_index=i,
                              acceptance_radius_m=limits.delta_m) for i in visit]
    return Tour(path_m=path, waypoints=waypoints, order=visit, length_m=length,
                time_s=time_s, planner=planner, status=PlannerStatus.EXACT)


# ------------------------------------------------------- seams of independent tiles ----
def seam_candidates(xy_m: np.ndarray, tiles: Sequence[Tile], within_m: float) -> np.ndarray:
    """Indices of the points within ``within_m`` of an edge two tiles share (a seam)."""
    if not len(xy_m) or len(tiles) < 2:
        return np.empty(0, int)
    xs = sorted({t.bounds_m[0] for t in tiles} | {t.bounds_m[2] for t in tiles})
    ys = sorted({t.bounds_m[1] for t in tiles} | {t.bounds_m[3] for t in tiles})
    inner_x = np.array(xs[1:-1]) if len(xs) > 2 else np.empty(0)
    inner_y = np.array(ys[1:-1]) if len(ys) > 2 else np.empty(0)
    near = np.zeros(len(xy_m), bool)
    if len(inner_x):
        near |= np.abs(xy_m[:, :1] - inner_x[None, :]).min(axis=1) <= within_m
    if len(inner_y):
        near |= np.abs(xy_m[:, 1:2] - inner_y[None, :]).min(axis=1) <= within_m
    return np.nonzero(near)[0]


def prune_seams(vantage: VantageSet, terrain: Terrain, camera: Camera,
                tiles: Sequence[Tile], *, los: bool) -> tuple[VantageSet, int]:
    """Drop the points near the seams that the others make redundant: each tile's plan
    covers its own square, so along a seam both neighbours' boundary points overlap.

    Flat ground: :func:`prune_around` (exact, the certificate's polygons). Line of sight:
    on the whole-area certificate's own raster (the same occluders and cells
    :func:`.coverage.los.certify_los` builds by default), a point goes when every cell it
    sees is seen by another point still kept — so the certificate cannot lose a cell."""
    if len(vantage) < 2:
        return vantage, 0
    r_max = float(vantage.footprint_radius_m.max())
    cand = seam_candidates(vantage.xy_m, tiles, r_max)
    if not len(cand):
        return vantage, 0
    if not los:
        return prune_around(vantage, terrain, cand)
    from ..terrain.visibility import (build_occluders, cell_grid, cells_seen_from,
                                      vantage_amsl_m)

    occ = build_occluders(terrain)
    grid = cell_grid(terrain, None, occ=occ)
    pts = vantage_amsl_m(vantage.xy_m, vantage.alt_m, occ)
    tan_half = camera.half_angle_tan
    # the points whose footprints can meet a candidate's: candidates and those within 2R
    reach = np.unique(np.concatenate(cKDTree(vantage.xy_m).query_ball_point(
        vantage.xy_m[cand], 2.0 * r_max + 1e-6)).astype(int))
    seen = {int(i): cells_seen_from(pts[i], grid, occ, tan_half) for i in reach}
    count = np.zeros(len(grid), np.int64)
    for cells in seen.values():
        count[cells] += 1
    keep = np.ones(len(vantage), bool)
    removed = 0
    for i in sorted((int(i) for i in cand), key=lambda i: (len(seen[i]), i)):
        cells = seen[i]
        if np.all(count[cells] >= 2):
            count[cells] -= 1
            keep[i] = False
            removed += 1
    return _subset(vantage, keep), removed
