"""Line-of-sight coverage certificate with occlusions, and its certify-and-repair loop.

Frame: the terrain's local metric frame (x east, y north, metres); vantage altitudes are AGL
(above the terrain beneath, not roofs).

**Certificate** (:func:`certify_los`): the surveyed region A (areas minus obstacle
footprints, §5.3.2.1) is sampled by cell centres at the stated resolution (DEM post spacing
by default, see :func:`plan_survey.terrain.visibility.default_resolution_m`). A cell is seen
when some vantage point sees its centre (cone of eq. 5.6, not blocked by terrain or any
obstacle — :mod:`plan_survey.terrain.visibility`). ``fraction_seen`` is seen cells / cells;
``uncovered_area_m2`` = unseen cells × res²; ``uncovered`` the union of the unseen cells'
squares. It is a raster certificate: it proves every *cell centre* is seen, not every
point between them — say so when you quote it.

**δ-robust** (``delta_m`` > 0, what the planner uses with δ = ``limits.delta_m``): a cell
counts for a vantage point p only if it is seen from *every* camera position within δ of p
(the ball B(p, δ)), because a capture happens wherever the aircraft is when it passes
within δ. Proven (:mod:`plan_survey.terrain.visibility`, "δ-robust visibility"): the cone
condition for the whole ball (``r + δ ≤ (h − δ)·tan(α/2)``) and obstacle occlusion for every
segment from the ball (each slab against the segment bundle's horizontal spread μδ,
exact shapely distances); terrain occlusion for every such segment at the point test's
ray samples (the lowered ray against the ground raised by a bilinear slope bound × μδ).
The certificate then carries ``delta_robust_m = δ``; a photo taken anywhere within δ of its
vantage point sees every cell its point was credited with.

**Repair** (:func:`repair_los`): greedy set cover of the unseen cells over candidate
positions and altitudes — lattices at several altitudes between Z_min and Z_max, plus
points straight above unseen cells (a vertical ray is never blocked by a prism, a frustum or
the terrain, so such a candidate always sees its cell) — followed by pruning of points
whose cells are all seen by others. Every point kept obeys the safety envelope of
:mod:`plan_survey.terrain.checks` and the c1 separation. The repair is δ-robust by default
(``robust=True``: seen-sets from the whole δ-ball); a vertical ray then no longer guarantees
its cell (a camera δ to the side may look past a wall), so points a few δ to the side of
each unseen cell join the candidates.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import replace
from typing import Optional

import numpy as np
import shapely

from ...models import Camera, Limits
from ...progress import current, track
from ...terrain.checks import allowed_positions, min_safe_alt_agl_m
from ...terrain.model import Terrain
from ...terrain.visibility import (
    CellGrid, Occluders, Pyramid, build_occluders, cell_grid, cells_seen_from,
    surveyed_region, vantage_amsl_m)
from ..types import CoverageCertificate, PlannerStatus, VantageSet
from .rect import yaw_tolerance_suffix

#: the uncovered geometry lists at most this many cell squares (the count is always exact)
_MAX_UNCOVERED_SQUARES = 20_000
#: certificate method names: the cone, and a rectangular camera's pyramid at each point's yaw
METHOD = "raster-los"
METHOD_RECT = "raster-los-rectangle"


def camera_pyramid(camera: Camera, yaw_deg: float) -> Pyramid:
    """The pyramid a rectangular ``camera`` sees at yaw ``yaw_deg`` (compass degrees): its
    footprint per metre of height, shrunk by the overlaps as the flat rectangles are
    (:meth:`Camera.stitch_footprint_size_m`)."""
    if not camera.is_rectangular:
        raise ValueError("a pyramid needs a rectangular camera")
    w1, h1 = camera.stitch_footprint_size_m(1.0)
    return Pyramid(tan_across=w1 / 2.0, tan_along=h1 / 2.0, yaw_deg=float(yaw_deg))


def uses_pyramid(vantage: VantageSet, camera: Camera) -> bool:
    """Rectangle footprints: a rectangular camera and a yaw per vantage point (a cone plan's
    vantage set has none, and a rectangular camera is then its inscribed cone)."""
    return camera.is_rectangular and getattr(vantage, "yaw_deg", None) is not None


def certify_los(vantage: VantageSet, terrain: Terrain, camera: Camera, *,
                resolution_m: Optional[float] = None, occ: Optional[Occluders] = None,
                grid: Optional[CellGrid] = None, delta_m: float = 0.0) -> CoverageCertificate:
    """Raster line-of-sight certificate of ``vantage`` over the whole surveyed region.

    ``resolution_m`` defaults to the DEM's post spacing (refined on small areas) or, on flat
    ground, to √(A/40000); ``occ``/``grid`` may be passed to reuse them. ``delta_m`` > 0:
    δ-robust (a cell is seen by a point only if seen from its whole δ-ball); the
    certificate's ``delta_robust_m`` says so. 0: at the vantage points themselves (e.g.
    photos, whose positions are known). Rectangle footprints (:func:`uses_pyramid`): a cell
    counts for a point only inside the camera's pyramid at that point's ``yaw_deg`` (method
    ``raster-los-rectangle``); else the cone.
    """
    occ = occ or build_occluders(terrain, resolution_m=resolution_m)
    grid = grid or cell_grid(terrain, resolution_m, occ=occ)
    region_area = float(surveyed_region(terrain).area)
    n = len(grid)
    seen = np.zeros(n, bool)
    tan_half = camera.half_angle_tan
    rect = uses_pyramid(vantage, camera)
    if len(vantage) and n:
        pts = vantage_amsl_m(vantage.xy_m, vantage.alt_m, occ)
        yaws = (np.asarray(vantage.yaw_deg, float).reshape(-1) if rect
                else np.zeros(len(pts)))
        with track(current(), "line-of-sight certificate (vantage points)",
                   total=len(pts)) as step:
            for p, yaw in zip(pts, yaws):
                pyr = camera_pyramid(camera, yaw) if rect else None
                seen[cells_seen_from(p, grid, occ, tan_half, delta_m=delta_m,
                                     pyramid=pyr)] = True
                step.advance()
    unseen = np.nonzero(~seen)[0]
    cell_a = grid.res_m ** 2
    uncovered = None
    if len(unseen):
        h = grid.res_m / 2
        sel = unseen[:_MAX_UNCOVERED_SQUARES]
        # the squares tile without overlaps: a coverage union is exact and much faster
        uncovered = shapely.coverage_union_all(shapely.box(
            grid.x_m[sel] - h, grid.y_m[sel] - h, grid.x_m[sel] + h, grid.y_m[sel] + h))
    frac = float(seen.mean()) if n else (1.0 if region_area == 0 else 0.0)
    return CoverageCertificate(
        fraction_seen=frac, uncovered_area_m2=float(len(unseen) * cell_a) if n else (
            0.0 if region_area == 0 else region_area),
        area_m2=region_area, uncovered=uncovered,
        method=METHOD_RECT + yaw_tolerance_suffix(camera) if rect else METHOD,
        resolution_m=float(grid.res_m), delta_robust_m=float(delta_m) if delta_m > 0 else None)


class _Cover:
    """Book-keeping of the greedy set cover: candidates' cell sets, chosen points, counts."""

    def __init__(self, terrain, camera, limits, occ, grid, delta_m=0.0, yaw_deg=None):
        self.terrain, self.camera, self.limits = terrain, camera, limits
        self.delta_m = float(delta_m)
        # rectangle footprints: every point at the one yaw of the set
        self.pyramid = None if yaw_deg is None else camera_pyramid(camera, yaw_deg)
        self.occ, self.grid = occ, grid
        self.tan = camera.half_angle_tan
        self.allowed = allowed_positions(terrain, limits).buffer(1e-7)
        shapely.prepare(self.allowed)
        self.chosen: list[tuple[float, float, float]] = []   # x, y, alt AGL
        self.chosen_p: list[np.ndarray] = []                 # x, y, z AMSL
        self.chosen_cells: list[np.ndarray] = []
        self.count = np.zeros(len(grid), np.int32)

    def safe_alt(self, x, y, alt) -> Optional[float]:
        lo = min_safe_alt_agl_m(x, y, self.terrain, self.occ, self.limits)
        a = max(alt, lo)
        return a if a <= self.limits.max_alt_m + 1e-9 else None

    def position_ok(self, x, y) -> bool:
        return bool(shapely.contains_xy(self.allowed, x, y))

    def p_amsl(self, x, y, alt) -> np.ndarray:
        return vantage_amsl_m(np.array([[x, y]]), np.array([alt]), self.occ)[0]

    def separated(self, p) -> bool:
        if not self.chosen_p:
            return True
        d = np.linalg.norm(np.asarray(self.chosen_p) - p, axis=1)
        return bool(d.min() >= self.limits.separation_m)

    def cells(self, p) -> np.ndarray:
        return cells_seen_from(p, self.grid, self.occ, self.tan, delta_m=self.delta_m,
                               pyramid=self.pyramid)

    def add(self, x, y, alt, p, cells) -> None:
        self.chosen.append((float(x), float(y), float(alt)))
        self.chosen_p.append(p)
        self.chosen_cells.append(cells)
        self.count[cells] += 1


def _descend(cov: _Cover, keep: np.ndarray, *, steps: int = 7) -> int:
    """Lower each kept point (highest first) to the lowest safe altitude from which it still
    sees every cell that no other kept point sees; return how many were lowered.

    The greedy cover prefers high candidates (bigger footprints), and after pruning a point
    often keeps only a small duty, e.g. one occluded corner seen from Z_max over a 20 m
    area. §5.2 asks for the best resolution at the minimal count, so the count stays and the
    altitude goes down. Seen cells shrink with altitude only *almost* monotonically
    (occlusion), so the bisection keeps the lowest altitude it has verified, never a guess;
    c1 separation to the other kept points is checked at the new altitude.
    """
    lowered = 0
    order = sorted(np.nonzero(keep)[0], key=lambda i: -cov.chosen[i][2])
    for i in order:
        x, y, alt = cov.chosen[i]
        cells = cov.chosen_cells[i]
        duty = cells[cov.count[cells] == 1]
        lo = cov.safe_alt(x, y, cov.limits.min_alt_m)
        if lo is None or alt - lo < 0.5:
            continue
        others = [cov.chosen_p[j] for j in np.nonzero(keep)[0] if j != i]

        def works(a: float):
            p = cov.p_amsl(x, y, a)
            if others and np.linalg.norm(np.asarray(others) - p, axis=1).min() < \
                    cov.limits.separation_m:
                return None
            c = cov.cells(p)
            return (p, c) if np.all(np.isin(duty, c, assume_unique=True)) else None

        best = None
        hit = works(lo)
        if hit is not None:
            best = (lo, *hit)
        else:
            low, high = lo, alt            # invariant: `high` works (the current altitude)
            for _ in range(steps):
                mid = 0.5 * (low + high)
                hit = works(mid)
                if hit is None:
                    low = mid
                else:
                    high, best = mid, (mid, *hit)
        if best is None:
            continue
        a, p, c = best
        cov.count[cells] -= 1
        cov.count[c] += 1
        cov.chosen[i] = (x, y, float(a))
        cov.chosen_p[i] = p
        cov.chosen_cells[i] = c
        lowered += 1
    return lowered


def _side_offsets(rng: np.random.Generator, dist_m: float, k: int = 4) -> np.ndarray:
    """``k`` horizontal offsets of length ``dist_m`` in evenly spaced directions (random
    start)."""
    a = rng.uniform(0, 2 * math.pi) + np.arange(k) * (2 * math.pi / k)
    return dist_m * np.column_stack([np.cos(a), np.sin(a)])


def candidate_lattice(region, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Triangular lattice points (spacing between neighbours) inside ``region``'s bounds
    buffered by one spacing, with a random offset."""
    xmin, ymin, xmax, ymax = region.bounds
    dy = spacing * math.sqrt(3) / 2
    ox, oy = rng.uniform(0, spacing), rng.uniform(0, dy)
    ys = np.arange(ymin - dy + oy, ymax + dy, dy)
    pts = []
    for r, y in enumerate(ys):
        xs = np.arange(xmin - spacing + ox + (spacing / 2) * (r % 2), xmax + spacing, spacing)
        pts.append(np.column_stack([xs, np.full(len(xs), y)]))
    return np.vstack(pts) if pts else np.zeros((0, 2))


def _rect_candidates(region, camera: Camera, alt_m: float, yaw_deg: float,
                     rng: np.random.Generator, min_spacing_m: float) -> np.ndarray:
    """Rectangular lattice points at yaw ``yaw_deg`` with the footprint's spacings at
    ``alt_m`` (flat ground), random offset, over ``region``'s bounds."""
    from ..vantage.rect_lattice import lattice_points
    w, h = camera.stitch_footprint_size_m(alt_m)
    su, sv = max(w, min_spacing_m), max(h, min_spacing_m)
    pts = lattice_points(region, su, sv, yaw_deg, rng.uniform(0, su), rng.uniform(0, sv))
    xmin, ymin, xmax, ymax = region.bounds
    keep = ((pts[:, 0] >= xmin - su) & (pts[:, 0] <= xmax + su)
            & (pts[:, 1] >= ymin - sv) & (pts[:, 1] <= ymax + sv))
    return pts[keep]


def altitude_levels(limits: Limits, k: int = 4) -> np.ndarray:
    """Candidate altitudes (AGL): k levels from Z_min to Z_max, or the fixed altitude."""
    if limits.altitude_m is not None:
        return np.array([float(limits.altitude_m)])
    return np.unique(np.round(np.linspace(limits.min_alt_m, limits.max_alt_m, k), 6))


def repair_los(vantage: VantageSet, terrain: Terrain, camera: Camera, limits: Limits, *,
               resolution_m: Optional[float] = None, seed: int = 0,
               max_candidates_per_round: int = 400, max_rounds: int = 60,
               lattice_levels: int = 4, extra_candidates=(), descend: bool = True,
               robust: Optional[bool] = None, yaw_deg: Optional[float] = None
               ) -> tuple[VantageSet, CoverageCertificate]:
    """Repair ``vantage`` until :func:`certify_los` reaches 1.0, then prune; return the new
    set and its (recomputed) certificate.

    Seeds are made safe first (raised to their clearance altitude, dropped if that is above
    the ceiling, outside the allowed positions, or closer than c1 to an earlier seed).
    ``extra_candidates`` (x, y, alt AGL) triples join the candidate pool (e.g. an optimised
    flat-ground lattice at Z_max). With ``limits.altitude_m`` set, every candidate flies at
    that altitude except where the c2 clearance over a roof or slope needs more.
    With ``descend`` (and no fixed altitude), every kept point is then lowered as far as
    its coverage duty allows (:func:`_descend`): the same count at the best resolution.
    Status EXACT when certified, INFEASIBLE otherwise (with the unseen count in notes).
    ``robust`` (default ``limits.robust_los``): seen-sets and the certificate for every
    camera position within
    ``limits.delta_m`` of each point (δ-robust, see the module docstring).
    ``yaw_deg`` (a rectangular camera): rectangle footprints, every point at that yaw; the
    seen-sets and the certificate use the camera's pyramid (:func:`camera_pyramid`), the
    candidate lattices are rectangular (the footprint's spacings at each level) and the
    set carries ``yaw_deg``. A point straight above a cell still sees it (the pyramid
    contains the nadir ray).
    """
    rng = np.random.default_rng(seed)
    occ = build_occluders(terrain, resolution_m=resolution_m)
    grid = cell_grid(terrain, resolution_m, occ=occ)
    if robust is None:
        robust = bool(limits.robust_los)
    delta = float(limits.delta_m) if robust else 0.0
    if yaw_deg is not None and not camera.is_rectangular:
        raise ValueError("rectangle footprints need a rectangular camera")
    cov = _Cover(terrain, camera, limits, occ, grid, delta, yaw_deg)
    dropped = 0
    for (x, y), a in zip(np.asarray(vantage.xy_m, float).reshape(-1, 2), vantage.alt_m):
        a2 = cov.safe_alt(x, y, float(a)) if cov.position_ok(x, y) else None
        if a2 is None:
            dropped += 1
            continue
        p = cov.p_amsl(x, y, a2)
        if not cov.separated(p):
            dropped += 1
            continue
        cov.add(x, y, a2, p, cov.cells(p))
    n_seed = len(cov.chosen)

    # candidate pool: lattices at a few altitude levels (spacing √3·R, R the flat radius)
    region = surveyed_region(terrain)
    pool: list[tuple[float, float, float, np.ndarray, np.ndarray]] = []

    def consider(x, y, alt):
        if not cov.position_ok(x, y):
            return
        a = cov.safe_alt(x, y, alt)
        if a is None:
            return
        p = cov.p_amsl(x, y, a)
        pool.append((x, y, a, p, cov.cells(p)))

    uncovered = cov.count == 0
    if uncovered.any():
        for x, y, alt in extra_candidates:
            consider(float(x), float(y), float(alt))
        for alt in altitude_levels(limits, lattice_levels):
            if yaw_deg is None:
                spacing = max(math.sqrt(3) * camera.footprint_radius_m(alt), grid.res_m)
                pts = candidate_lattice(region, spacing, rng)
            else:
                pts = _rect_candidates(region, camera, float(alt), float(yaw_deg), rng,
                                       grid.res_m)
            if len(pts) > max_candidates_per_round:
                pts = pts[rng.choice(len(pts), max_candidates_per_round, replace=False)]
            for x, y in pts:
                consider(float(x), float(y), float(alt))

    # lazy greedy: gains only shrink as cells get covered and the c1 conflicts only grow as
    # points are added, so a popped candidate whose fresh gain still tops the heap is the
    # true best, and one too close to a chosen point can be dropped for good
    heap: list[tuple[int, int]] = []
    pushed = 0

    def push_new():
        nonlocal pushed
        for i in range(pushed, len(pool)):
            heapq.heappush(heap, (-len(pool[i][4]), i))
        pushed = len(pool)

    push_new()
    rounds = stalled = 0
    while uncovered.any() and rounds < max_rounds and stalled < 3:
        rounds += 1
        # fresh candidates straight above a spread sample of the unseen cells, at the lowest
        # safe altitude and at two higher ones (bigger footprint, same guaranteed cell)
        un = np.nonzero(uncovered)[0]
        k = min(len(un), max(8, max_candidates_per_round // 3))
        pick = un[rng.choice(len(un), k, replace=False)] if len(un) > k else un
        for c in pick:
            x, y = float(grid.x_m[c]), float(grid.y_m[c])
            lo = min_safe_alt_agl_m(x, y, terrain, occ, limits)
            if limits.altitude_m is not None:   # fixed altitude: only where safety needs more
                alts = {max(lo, float(limits.altitude_m))}
            else:
                alts = {lo, 0.5 * (lo + limits.max_alt_m), limits.max_alt_m}
            for alt in sorted(alts):
                consider(x, y, float(alt))
                if delta > 0:
                    # to the side: a camera δ off a vertical ray may look past a wall, one
                    # a few δ away on the open side looks away from it
                    for ox, oy in _side_offsets(rng, 3.0 * delta + grid.res_m):
                        sx, sy = x + ox, y + oy
                        if cov.position_ok(sx, sy):
                            consider(sx, sy, float(alt))
        push_new()
        progress = False
        while uncovered.any() and heap:
            neg, i = heapq.heappop(heap)
            x, y, a, p, cells = pool[i]
            gain = int(np.count_nonzero(uncovered[cells]))
            if gain == 0 or not cov.separated(p):
                continue
            if heap and gain < -heap[0][0]:
                heapq.heappush(heap, (-gain, i))
                continue
            cov.add(x, y, a, p, cells)
            uncovered[cells] = False
            progress = True
        stalled = 0 if progress else stalled + 1

    # prune: points whose every cell is seen by another point go, fewest cells first
    keep = np.ones(len(cov.chosen), bool)
    for i in np.argsort([len(c) for c in cov.chosen_cells], kind="stable"):
        cells = cov.chosen_cells[i]
        if len(cells) == 0 or np.all(cov.count[cells] >= 2):
            keep[i] = False
            cov.count[cells] -= 1
    lowered = 0
    if descend and limits.altitude_m is None:
        lowered = _descend(cov, keep)
    kept = [c for c, k_ in zip(cov.chosen, keep) if k_]
    xy = np.array([[c[0], c[1]] for c in kept], float).reshape(-1, 2)
    alt = np.array([c[2] for c in kept], float)
    out = replace(vantage, xy_m=xy, alt_m=alt,
                  footprint_radius_m=np.array([camera.footprint_radius_m(a) for a in alt]),
                  yaw_deg=None if yaw_deg is None else np.full(len(alt), float(yaw_deg)),
                  notes={**vantage.notes, "seed_points": len(vantage), "seeds_dropped": dropped,
                         "repair_added": len(cov.chosen) - n_seed,
                         "pruned": int((~keep).sum()), "repair_rounds": rounds,
                         "lowered": lowered,
                         "certificate_resolution_m": grid.res_m})
    cert = certify_los(out, terrain, camera, resolution_m=grid.res_m, occ=occ, grid=grid,
                       delta_m=delta)
    status = PlannerStatus.EXACT if cert.certified else PlannerStatus.INFEASIBLE
    if not cert.certified:
        out = replace(out, notes={**out.notes, "unseen_cells": int(round(
            cert.uncovered_area_m2 / grid.res_m ** 2))})
    return replace(out, status=status), cert
