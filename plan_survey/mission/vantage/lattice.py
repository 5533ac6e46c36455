"""Fixed-altitude vantage set (thesis §5.2.2.1), improved beyond the lattice.

Frame: the terrain's local metric frame (x east, y north, metres); altitudes AGL; on flat
ground the footprint radius is R = alt·tan(α/2) (eq. 5.3).

The thesis builds a triangular lattice Δ(λ, x0, y0) of side √3·R — each vertex's Voronoi cell
is a hexagon of circumradius R, so the vertices whose cell meets the area see all of it — and
searches (λ, x0, y0) at random for the fewest such vertices, then lowers the altitude as far
as that count allows (Fig. 5.5). :func:`lattice_only_search` is exactly that rule.

:func:`lattice_vantage_set` starts from it and goes further, every step keeping an exact
coverage proof (clipped Voronoi cells inside the footprint disks, :mod:`.disk_cover`):

1. **Lattice search**: random (λ, x0, y0) restarts plus orientations aligned with the
   longest edges of the area (rows parallel to an edge waste least along it); the best few by
   the thesis count go on.
2. **Prune**: drop every vertex whose disk is not needed (its share of the area is covered by
   its neighbours' disks) — the lattice's boundary vertices are mostly such.
3. **Constraint 5.2**: vertices off the area (or in a no-fly zone) are moved to the nearest
   allowed point; minimax-Lloyd polishing (move each site to the centre of the smallest
   circle around its clipped cell) restores coverage; a greedy farthest-point insertion is the
   last resort.
4. **Reduce**: repeatedly remove a point (smallest share first) and re-polish the points
   around the hole on a local sub-problem (exact: only those points move, so only their
   cells change); accept if the hole closes. A fixed attempt budget keeps it fast and
   deterministic. Sets of at most 16 points (cheap, and one point is ≥ 6 % of them) are
   reduced from the 3 best lattices and the smallest result kept.
5. **Separation**: pairs closer than c1 lose a redundant member or are pushed apart.

Altitude: with ``limits.altitude_m`` set, that altitude. Otherwise the fixed-altitude plan
at ``max_alt_m`` gives the minimal count n; its points are polished to the smallest covering
radius ρ, the altitude becomes the lowest whole metre z with planning radius ≥ ρ (not below
``min_alt_m``), and the same fixed-altitude algorithm is run at z − 1 m: if it still finds
≤ n points the descent continues from there, else z is the answer. So, by construction, one
metre lower the same algorithm needs more points (or z = min_alt_m).

The generator plans with :func:`.coverage.planning_radius_m` (a hair below the certificate
polygon's inradius), so :func:`.coverage.certify_flat` certifies its output at exactly 1.0.
"""
from __future__ import annotations

import math
import time

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ...models import Camera, Limits
from ...terrain.checks import allowed_positions
from ...terrain.model import Terrain
from ..coverage.flat import planning_radius_m
from .disk_cover import (cell_radii_m, clipped_cells, covering_radius_m, minimax_polish,
                         project_inside, slp_polish)
from ..types import PlannerStatus, VantageSet

SQRT3 = math.sqrt(3.0)
_TOL_REL = 1e-7  # covering radius tolerance, below the planning margin (1e-6)


# ---------------------------------------------------------------------------- lattice ----
def lattice_vertices(radius_m: float, lam_rad: float, x0_m: float, y0_m: float,
                     bounds: tuple, pad_m: float) -> np.ndarray:
    """Vertices (n, 2) of Δ(λ, x0, y0) — equilateral triangles of side √3·R, one side at
    angle λ to the x axis, a vertex at (x0, y0) — inside ``bounds`` grown by ``pad_m``."""
    side = SQRT3 * radius_m
    a = side * np.array([math.cos(lam_rad), math.sin(lam_rad)])
    b = side * np.array([math.cos(lam_rad + math.pi / 3), math.sin(lam_rad + math.pi / 3)])
    xmin, ymin, xmax, ymax = bounds
    xmin, ymin, xmax, ymax = xmin - pad_m, ymin - pad_m, xmax + pad_m, ymax + pad_m
    inv = np.linalg.inv(np.column_stack([a, b]))
    corners = np.array([[xmin, ymin], [xmax, ymin], [xmin, ymax], [xmax, ymax]]) - (x0_m, y0_m)
    ij = corners @ inv.T
    i0, j0 = np.floor(ij.min(axis=0)).astype(int) - 1
    i1, j1 = np.ceil(ij.max(axis=0)).astype(int) + 1
    ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1))
    pts = (x0_m, y0_m) + np.outer(ii.ravel(), a) + np.outer(jj.ravel(), b)
    keep = (pts[:, 0] >= xmin) & (pts[:, 0] <= xmax) & (pts[:, 1] >= ymin) & (pts[:, 1] <= ymax)
    return pts[keep]


def hexagon_cells(vertices_m: np.ndarray, radius_m: float, lam_rad: float) -> np.ndarray:
    """The hexagonal Voronoi cells (circumradius R) of lattice vertices, as shapely polygons.

    The cell's corners are the centroids of the six incident triangles, at distance R in the
    directions λ + π/6 + k·π/3.
    """
    ang = lam_rad + math.pi / 6 + np.arange(6) * math.pi / 3
    ring = radius_m * np.column_stack([np.cos(ang), np.sin(ang)])
    return shapely.polygons(vertices_m[:, None, :] + ring[None, :, :])


def thesis_lattice(region: BaseGeometry, radius_m: float, lam_rad: float, x0_m: float,
                   y0_m: float) -> np.ndarray:
    """§5.2.2.1 as written: the vertices of Δ(λ, x0, y0) whose hexagonal cell meets the area."""
    v = lattice_vertices(radius_m, lam_rad, x0_m, y0_m, region.bounds, radius_m)
    if len(v) == 0:
        return v
    return v[shapely.intersects(hexagon_cells(v, radius_m, lam_rad), region)]


def _lattice_params(region: BaseGeometry, radius_m: float, rng: np.random.Generator,
                    restarts: int, aligned_edges: int, aligned_offsets: int) -> list:
    """(λ, x0, y0) to try: ``restarts`` uniform random ones, and for each of the longest
    ``aligned_edges`` area edges its direction (mod π/3) with random offsets."""
    side = SQRT3 * radius_m
    params = []

    def offset(lam):
        u, v = rng.uniform(0.0, 1.0, 2)
        a = side * np.array([math.cos(lam), math.sin(lam)])
        b = side * np.array([math.cos(lam + math.pi / 3), math.sin(lam + math.pi / 3)])
        return tuple(u * a + v * b)

    for _ in range(restarts):
        lam = float(rng.uniform(0.0, math.pi / 3))
        params.append((lam, *offset(lam)))
    edges = []
    if aligned_edges <= 0:
        return params
    for poly in shapely.get_parts(region):
        c = np.asarray(poly.exterior.coords)
        d = np.diff(c, axis=0)
        edges.extend(zip(np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0])))
    edges.sort(key=lambda e: -e[0])
    seen = []
    for _, ang in edges:
        lam = float(ang % (math.pi / 3))
        if any(abs(lam - s) < 1e-3 or abs(abs(lam - s) - math.pi / 3) < 1e-3 for s in seen):
            continue
        seen.append(lam)
        for _ in range(aligned_offsets):
            params.append((lam, *offset(lam)))
        if len(seen) >= aligned_edges:
            break
    return params


def lattice_only_search(region: BaseGeometry, radius_m: float, *, restarts: int = 64,
                        seed: int = 0, aligned: bool = False) -> tuple[np.ndarray, tuple, list]:
    """Best of ``restarts`` random Δ(λ, x0, y0) by the thesis rule (cells meeting the area).

    Returns (vertices, (λ, x0, y0), all counts). With ``aligned`` the edge-aligned
    orientations are tried too (the generator's search; the thesis baseline is random only).
    """
    rng = np.random.default_rng(seed)
    params = _lattice_params(region, radius_m, rng, restarts, 4 if aligned else 0, 8)
    best, best_p, counts = None, None, []
    for p in params:
        v = thesis_lattice(region, radius_m, *p)
        counts.append(len(v))
        if best is None or len(v) < len(best):
            best, best_p = v, p
    return best, best_p, counts


# ----------------------------------------------------------------------- improvements ----
class _Problem:
    """The fixed-radius covering problem in a shifted local frame (origin at the region's
    lower-left corner, for numerical headroom)."""

    def __init__(self, region: BaseGeometry, allowed: BaseGeometry, radius_m: float):
        self.region = region
        self.allowed = allowed
        self.r = radius_m
        self.tol = radius_m * (1.0 + _TOL_REL)
        eps = min(1e-3, radius_m * 1e-5)
        inner = allowed.buffer(-eps)
        self.inner = inner if not inner.is_empty else allowed
        shapely.prepare(self.region)
        shapely.prepare(self.allowed)
        shapely.prepare(self.inner)

    def covers(self, sites: np.ndarray, piece: BaseGeometry | None = None) -> bool:
        piece = self.region if piece is None else piece
        return covering_radius_m(sites, piece, self.r) <= self.tol

    def polish(self, sites, iterations, target=True, piece=None, movable=None, give_up=()):
        return minimax_polish(
            sites, self.region if piece is None else piece, self.allowed, self.inner,
            target_radius_m=self.tol if target else None, scale_m=self.r,
            iterations=iterations, movable=movable, give_up=give_up,
        )


def _prune(pb: _Problem, sites: np.ndarray) -> np.ndarray:
    """Greedy removal of sites whose disk is not needed, smallest share of the area first.

    Local exact test for site i: the points that only i may be serving lie in its Voronoi
    cell ∩ its disk ∩ the area; i is redundant if its neighbours within 3R cover that piece.
    """
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    if len(sites) <= 1:
        return sites
    r = pb.r
    cells = clipped_cells(sites, pb.region, r)
    share = shapely.area(cells)
    alive = np.ones(len(sites), bool)
    alive[shapely.is_empty(cells)] = False  # cells off the area: not needed at all
    if not alive.any():
        alive[int(np.argmax(share))] = True
    tree = cKDTree(sites)
    full_hex = 1.5 * SQRT3 * r * r
    for i in np.argsort(share):
        if not alive[i] or share[i] >= full_hex * (1.0 - 1e-6):
            # interior lattice cells are never redundant (their centre is only theirs); the
            # sites' 1e-8·R jitter moves a full hexagon's area by ~1e-8 either way, so the
            # test allows 1e-6 (at 1e-9 a third of the interior was tested in vain)
            continue
        nb = [j for j in tree.query_ball_point(sites[i], 3.0 * r) if j != i and alive[j]]
        if not nb:
            continue
        loc = np.vstack([sites[i], sites[nb]])
        window = shapely.intersection(pb.region, shapely.box(*(sites[i] - 1.01 * r),
                                                             *(sites[i] + 1.01 * r)))
        piece = clipped_cells(loc, window, r)[0]
        if pb.covers(sites[nb], piece):
            alive[i] = False
    return sites[alive]


def _fill(pb: _Problem, sites: np.ndarray, max_add: int | None = None) -> np.ndarray:
    """Farthest-point insertion until covered: put a site at the vertex of the clipped cell
    farthest from its site (moved to the nearest allowed point), polish a little, repeat.

    Stops without covering when the farthest vertex is more than R from every allowed
    position (e.g. deep inside a no-fly zone): no waypoint can see it.
    """
    if len(sites) == 0:
        rp = pb.allowed.representative_point()
        sites = np.array([[rp.x, rp.y]])
    if max_add is None:
        max_add = 4 * len(sites) + 100
    for _ in range(max_add):
        cells = clipped_cells(sites, pb.region, pb.r)
        coords, idx = shapely.get_coordinates(cells, return_index=True)
        d = np.hypot(*(coords - sites[idx]).T)
        k = int(np.argmax(d))
        if d[k] <= pb.tol:
            return sites
        new = project_inside(coords[k:k + 1], pb.allowed, pb.inner)
        if np.hypot(*(new[0] - coords[k])) > pb.tol:
            return sites  # unreachable from any allowed position
        sites = np.vstack([sites, new])
        _, polished, _ = pb.polish(sites, 5)
        if len(polished) == len(sites):
            sites = polished
    return sites


def _reduce(pb: _Problem, sites: np.ndarray, *, tries: int, iterations: int,
            max_attempts: int, global_below: int, local_radius: float,
            slp_within: float = 1.03, slp_iterations: int = 40
            ) -> tuple[np.ndarray, int, int]:
    """Remove-and-repolish. Sets of fewer than ``global_below`` points re-polish all points;
    larger ones a local sub-problem of the points within ``local_radius``·R of the removed
    one. Returns (sites, removed, attempts)."""
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    r = pb.r
    removed = attempts = 0
    failed: set = set()
    while attempts < max_attempts and len(sites) > 1:
        cells = clipped_cells(sites, pb.region, r)
        share = shapely.area(cells)
        tree = cKDTree(sites)
        order = [int(i) for i in np.argsort(share, kind="stable")
                 if tuple(np.round(sites[i], 6)) not in failed][:tries]
        if not order:
            break
        success = False
        for i in order:
            attempts += 1
            # sub-problem: the cells of the removed site and of its movable neighbours; the
            # ring beyond stays fixed, so nothing outside the sub-region changes owner
            if len(sites) < global_below:
                near, ring = np.arange(len(sites)), np.arange(len(sites))
            else:
                near = np.array(tree.query_ball_point(sites[i], local_radius * r), int)
                ring = np.array(tree.query_ball_point(sites[i], (local_radius + 3.3) * r), int)
            movable_idx = near[near != i]
            fixed_idx = np.setdiff1d(ring, near)
            piece = pb.region if len(near) == len(sites) else shapely.union_all(cells[near])
            if piece.is_empty:
                sites = np.delete(sites, i, axis=0)
                removed += 1
                success = True
                break
            loc = np.vstack([sites[movable_idx], sites[fixed_idx]])
            movable = np.zeros(len(loc), bool)
            movable[: len(movable_idx)] = True
            if len(loc) == 0:
                failed.add(tuple(np.round(sites[i], 6)))
                continue
            rad, new, _ = pb.polish(loc, iterations, piece=piece, movable=movable,
                                    give_up=_GIVE_UP)
            if pb.tol < rad <= pb.tol * slp_within:
                # minimax-Lloyd stalls near local optima; the joint LP step often closes
                # the last per cent
                rad, new, _ = slp_polish(new, piece, pb.allowed, pb.inner,
                                         target_radius_m=pb.tol, scale_m=pb.r,
                                         iterations=slp_iterations, movable=movable)
            if rad <= pb.tol:
                rest = np.setdiff1d(np.arange(len(sites)), near)
                rest = np.setdiff1d(rest, fixed_idx)
                sites = np.vstack([new, sites[rest]])
                removed += 1
                success = True
                break
            failed.add(tuple(np.round(sites[i], 6)))
            if attempts >= max_attempts:
                break
        if not success:
            break
    return sites, removed, attempts


def _separate(pb: _Problem, sites: np.ndarray, sep_m: float) -> tuple[np.ndarray, bool]:
    """Make all pairs at least ``sep_m`` apart: drop a redundant member, else push apart.
    Returns (sites, ok)."""
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    for _ in range(4 * len(sites) + 4):
        pairs = cKDTree(sites).query_pairs(sep_m, output_type="ndarray")
        if len(pairs) == 0:
            return sites, True
        i, j = pairs[0]
        done = False
        for drop in (j, i):
            trial = np.delete(sites, drop, axis=0)
            if len(trial) and pb.covers(trial):
                sites, done = trial, True
                break
        if done:
            continue
        d = sites[j] - sites[i]
        n = np.hypot(*d)
        u = d / n if n > 0 else np.array([1.0, 0.0])
        trial = sites.copy()
        trial[j] = project_inside((sites[i] + u * sep_m * 1.01)[None], pb.allowed, pb.inner)[0]
        if np.hypot(*(trial[j] - trial[i])) >= sep_m and pb.covers(trial):
            sites = trial
            continue
        trial = _fill(pb, np.delete(sites, j, axis=0))
        if cKDTree(trial).query_pairs(sep_m, output_type="ndarray").shape[0] < len(pairs):
            sites = trial
            continue
        return sites, False
    return sites, not len(cKDTree(sites).query_pairs(sep_m, output_type="ndarray"))


#: abandon a removal attempt whose covering radius is still this far above R after so many
#: polishing iterations (measured: successful attempts are within 2 % by iteration 10)
_GIVE_UP = ((10, 1.06), (20, 1.025), (35, 1.012), (50, 1.006))

#: effort presets: lattice restarts, removal tries per round, polish iterations per try,
#: total removal attempts
_EFFORT = dict(restarts=48, aligned_edges=4, aligned_offsets=8, keep_best=3,
               tries=8, iterations=60, max_attempts=24, global_below=80, local_radius=3.2,
               slp_within=1.06, slp_iterations=40, reduce_starts=3, multi_start_below=16)


#: above this many points the descent polishes in spatial blocks (:func:`blocked_polish`)
#: instead of one minimax + LP problem over the whole set (whose LP grows superlinearly)
BLOCKED_POLISH_ABOVE = 400
#: side of a polishing block, in footprint radii
BLOCK_SIDE_R = 8.0


def e_max_attempts(effort: dict) -> int:
    return int({**_EFFORT, **effort}["max_attempts"])


def descent_trial_worth(n: int, alt_m: float, max_attempts: int) -> bool:
    """Whether the descent should run the whole fixed-altitude algorithm one metre lower.

    A covering's count grows like 1/R² ∝ 1/z²: one metre lower needs about
    n·((z/(z−1))² − 1) more points than the n found at z, while the reduction removes at most
    ``max_attempts`` points per run. When that estimate exceeds the reduction's budget twice
    over, the trial (a whole rerun of the set) is skipped and the descent stops at z; the
    step is recorded as (z − 1, None) in ``notes['altitude_steps']``. Below ~1,000 points
    the estimate is within the budget and the trial is always run, as before."""
    if alt_m <= 1.0:
        return False
    extra = n * ((alt_m / (alt_m - 1.0)) ** 2 - 1.0)
    return extra <= 2.0 * max_attempts


def blocked_polish(pb: "_Problem", sites: np.ndarray, target_radius_m: float, *,
                   block_side_r: float = BLOCK_SIDE_R, lloyd_iterations: int = 20,
                   slp_iterations: int = 30) -> tuple[float, np.ndarray]:
    """Bring the covering radius of a large set down to ``target_radius_m`` block by block,
    or give up early (cost linear in the set's size, and small when it cannot succeed).

    The sites are cut into square blocks of ``block_side_r``·R. Blocks whose cells already
    lie within the target are left alone; the others, worst first, move their sites
    (minimax-Lloyd, then the LP polish, both stopping at the target) on the sub-problem
    made of their clipped cells — computed among the sites within 3.3·R, each contains the
    site's true cell — with those neighbours fixed. Only a block's sites move, so every
    point outside its cells keeps its (unmoved) owner. The first block that cannot reach
    the target ends the attempt (a regular lattice's interior cannot shrink without more
    points, so one failed block decides it). Returns (covering radius, sites): the whole
    set's radius recomputed from scratch, for the polished sites if it is within the
    target, else for the sites given (unchanged)."""
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    r = pb.r
    base = covering_radius_m(sites, pb.region, r)
    if base <= target_radius_m:
        return base, sites
    p = sites.copy()
    side = block_side_r * r
    x0, y0 = p.min(axis=0)
    key = np.floor((p - (x0, y0)) / side).astype(np.int64)
    blocks: dict = {}
    for i, k in enumerate(map(tuple, key)):
        blocks.setdefault(k, []).append(i)
    radii = cell_radii_m(p, clipped_cells(p, pb.region, r))
    worst = {k: float(radii[idx].max()) for k, idx in blocks.items()}
    for k in sorted(blocks, key=lambda k: (-worst[k], k)):
        if worst[k] <= target_radius_m:
            break
        idx = np.array(blocks[k], int)
        tree = cKDTree(p)
        near = set()
        for i in idx:
            near.update(tree.query_ball_point(p[i], 3.3 * r))
        fixed = np.array(sorted(near.difference(idx.tolist())), int)
        loc = np.vstack([p[idx], p[fixed]]) if len(fixed) else p[idx].copy()
        piece = shapely.union_all(clipped_cells(loc, pb.region, r)[: len(idx)])
        if piece.is_empty:
            continue
        movable = np.zeros(len(loc), bool)
        movable[: len(idx)] = True
        rad, new, _ = minimax_polish(loc, piece, pb.allowed, pb.inner,
                                     target_radius_m=target_radius_m, scale_m=r,
                                     iterations=lloyd_iterations, movable=movable)
        if rad > target_radius_m:
            rad, new, _ = slp_polish(new, piece, pb.allowed, pb.inner,
                                     target_radius_m=target_radius_m, scale_m=r,
                                     iterations=slp_iterations, movable=movable)
        if rad > target_radius_m:
            return base, sites
        p[idx] = new[: len(idx)]
    rho = covering_radius_m(p, pb.region, r)
    return (rho, p) if rho <= target_radius_m else (base, sites)


def plan_fixed_altitude(region: BaseGeometry, allowed: BaseGeometry, radius_m: float,
                        separation_m: float, *, seed: int = 0, **effort) -> dict:
    """The fixed-radius pipeline (steps 1–5 of the module doc) in whatever frame the
    geometries are given. ``radius_m`` is the planning radius. Returns a dict with ``sites``
    (n, 2), ``covered`` (bool), ``separated`` (bool) and the search record."""
    e = {**_EFFORT, **effort}
    pb = _Problem(region, allowed, radius_m)
    rng = np.random.default_rng(seed)
    params = _lattice_params(region, radius_m, rng, e["restarts"], e["aligned_edges"],
                             e["aligned_offsets"])
    lattices = [thesis_lattice(region, radius_m, *p) for p in params]
    counts = np.array([len(v) for v in lattices])
    order = np.argsort(counts, kind="stable")[: e["keep_best"]]
    pruned_counts, starts = [], []
    for k in order:
        s = _prune(pb, lattices[k])
        s = project_inside(s, pb.allowed, pb.inner)
        if not pb.covers(s):
            _, s2, _ = pb.polish(s, 30)
            s = s2 if pb.covers(s2) else _fill(pb, s2)
        pruned_counts.append(len(s))
        starts.append(s)
    # small sets are cheap to reduce, and the reduction's local optimum depends on the
    # lattice it starts from: reduce several starts and keep the smallest result
    starts.sort(key=len)
    n_starts = e["reduce_starts"] if len(starts[0]) <= e["multi_start_below"] else 1
    sites, removed, attempts = None, 0, 0
    for s in starts[:n_starts]:
        cand, rem, att = _reduce(pb, s, tries=e["tries"], iterations=e["iterations"],
                                 max_attempts=e["max_attempts"],
                                 global_below=e["global_below"],
                                 local_radius=e["local_radius"],
                                 slp_within=e["slp_within"],
                                 slp_iterations=e["slp_iterations"])
        attempts += att
        if sites is None or len(cand) < len(sites):
            sites, removed = cand, rem
    if not pb.covers(sites):  # the reduction only accepts covering sub-solutions; belt and braces
        sites = _fill(pb, sites)
    sites, separated = _separate(pb, sites, separation_m)
    return dict(sites=sites, covered=pb.covers(sites), separated=separated,
                restarts=len(params), lattice_only_count=int(counts.min()),
                pruned_count=int(min(pruned_counts)), reduce_removed=removed,
                reduce_attempts=attempts, problem=pb)




def lattice_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                        seed: int = 0, **effort) -> VantageSet:
    """Fixed-altitude vantage set over ``terrain`` (flat ground), see the module doc.

    Returns a VantageSet (local frame, alt AGL, footprint radius R) with status EXACT when the
    points cover the area by exact geometry and meet the waypoint constraints, APPROXIMATE if
    the separation c1 could not be met everywhere, INFEASIBLE if no covering was found (e.g.
    the allowed positions cannot see the area). ``notes`` records the search.
    """
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    t0 = time.perf_counter()
    region_w = terrain.region
    allowed_w = allowed_positions(terrain, limits)
    if region_w.is_empty or allowed_w.is_empty:
        return VantageSet(np.empty((0, 2)), np.empty(0), np.empty(0), "lattice",
                          PlannerStatus.INFEASIBLE, {"reason": "no allowed waypoint position"})
    origin = np.array(region_w.bounds[:2])
    region = shapely.transform(region_w, lambda c: c - origin)
    allowed = shapely.transform(allowed_w, lambda c: c - origin)
    tan = camera.half_angle_tan

    def run(alt):
        return plan_fixed_altitude(region, allowed, planning_radius_m(alt * tan),
                                   limits.separation_m, seed=seed, **effort)

    steps = []
    if limits.altitude_m is not None:
        alt = float(limits.altitude_m)
        res = run(alt)
        steps.append((alt, len(res["sites"])))
    else:
        alt = float(limits.max_alt_m)
        res = run(alt)
        steps.append((alt, len(res["sites"])))
        for _ in range(8):
            pb = res["problem"]
            if len(res["sites"]) > BLOCKED_POLISH_ABOVE:
                # aim for the next whole metre down (the loop tries the one after)
                z_next = math.ceil(alt - 1e-9) - 1.0
                target = z_next * planning_radius_m(1.0) * tan
                if z_next < limits.min_alt_m:
                    rho, polished = covering_radius_m(res["sites"], pb.region, pb.r), res["sites"]
                else:
                    rho, polished = blocked_polish(pb, res["sites"], target)
            else:
                rho, polished, _ = pb.polish(res["sites"], 20, target=False)
                rho, polished, _ = slp_polish(polished, pb.region, pb.allowed, pb.inner,
                                              target_radius_m=None, scale_m=pb.r,
                                              iterations=30)
            # ρ is the covering radius reached; its altitude is the lowest whole metre whose
            # planning radius still covers ρ (the polished points must keep c1 apart)
            if len(cKDTree(polished).query_pairs(limits.separation_m, output_type="ndarray")):
                rho, polished = covering_radius_m(res["sites"], pb.region, pb.r), res["sites"]
            z = math.ceil(rho / (planning_radius_m(1.0) * tan) - 1e-9)
            z = min(max(float(z), float(limits.min_alt_m)), alt)
            if z < alt:
                alt = z
                res = {**res, "sites": polished, "problem": _Problem(region, allowed,
                                                                     planning_radius_m(alt * tan))}
                res["covered"] = res["problem"].covers(polished)
                if not res["covered"]:  # cannot happen unless rounding bites; redo at alt
                    res = run(alt)
                steps.append((alt, len(res["sites"])))
            if alt - 1.0 < limits.min_alt_m:
                break
            if not descent_trial_worth(len(res["sites"]), alt, e_max_attempts(effort)):
                steps.append((alt - 1.0, None))   # not tried: see descent_trial_worth
                break
            lower = run(alt - 1.0)
            steps.append((alt - 1.0, len(lower["sites"])))
            if len(lower["sites"]) > len(res["sites"]) or not lower["covered"]:
                break
            alt, res = alt - 1.0, lower
    sites = res["sites"] + origin
    n = len(sites)
    R = camera.footprint_radius_m(alt)
    if not res["covered"]:
        status = PlannerStatus.INFEASIBLE
    elif not res["separated"]:
        status = PlannerStatus.APPROXIMATE
    else:
        status = PlannerStatus.EXACT
    notes = dict(
        generator="triangular lattice + prune + minimax reduction",
        lattice_restarts=res["restarts"], lattice_only_count=res["lattice_only_count"],
        pruned_count=res["pruned_count"], reduce_removed=res["reduce_removed"],
        reduce_attempts=res["reduce_attempts"], count=n,
        altitude_steps=[(float(a), None if c is None else int(c)) for a, c in steps],
        altitude_m=float(alt),
        planning_radius_m=planning_radius_m(R), separation_ok=bool(res["separated"]),
        seed=seed, time_s=time.perf_counter() - t0,
    )
    return VantageSet(xy_m=sites, alt_m=np.full(n, alt), footprint_radius_m=np.full(n, R),
                      method="lattice", status=status, notes=notes)
