"""Occlusion-aware vantage set at varying altitudes: Algorithm 3 of thesis §5.3.2.1.

Frame: the terrain's local metric frame (x east, y north, metres); altitudes AGL.

**Step I** (2-D positions). The surveyed region A = area minus obstacle footprints G_i is a
polygon with n outer vertices and i holes of n_1..n_i vertices. It is triangulated with
GEOS' constrained Delaunay triangulation (shapely ≥ 2.1; no Steiner points). The thesis
joins the holes to the outer ring by i non-crossing diagonals to get a simple polygon of
n + Σn_i + 2i vertices; we pick those diagonals *among the triangulation's own diagonals*
(shortest first, Kruskal-style over the rings, so they cannot cross) and cut along them:
each cut duplicates its two end vertices, and the dual graph minus the cut edges is a tree
(cyclomatic number of the dual = number of holes). Fisk's colouring then walks that tree:
the first triangle's corners get colours 0, 1, 2, every next triangle inherits the two
shared corners and gives its third corner the remaining colour. Every triangle has one
corner of each colour, so any colour class guards every triangle; the smallest has at most
⌊(n + Σn_i + 2i)/3⌋ vertices. The top faces E_i enter through Step II (their vertices
define d_e and b): a guard at a footprint vertex hovers above the roof level.

**Step II** (altitudes, lines 9–13 of Algorithm 3, t = tan(α/2)):
* plain vertex: z = max(Z_min, c + d_l/t), d_l the longest triangulation edge at the vertex;
* vertex of an obstacle: z = max(Z_min, b + c2 + d̂_e/t), d̂_e = max(d_e, d_l), d_e the
  farthest vertex of that obstacle's E_i, b the obstacle's top above the ground beneath;
* line 12's third case (with an undefined ``a``) is unreachable — the two conditions are
  complementary — and is not implemented.
Here c is the thesis' "altitude of the even ground" expressed AGL: ``even_ground_m``
(default 0) plus, on a DEM, how much the highest ground within d_l rises above the ground
beneath the vertex (so the cone still reaches d_l there). Altitudes are then capped at
Z_max and raised to the c2 clearance. The ``while z_i ≤ Z_min`` loop of the pseudo-code has
no effect once z_i ≥ Z_min and is omitted.

On flat ground with prism/frustum obstacles every ground point of a triangle is seen from
its guard (the 2-D segment stays inside the convex triangle, hence outside every footprint,
and the footprint radius at z covers d_l). The cap at Z_max and DEM occlusion break that
guarantee, so :func:`colouring_vantage_set` always runs the line-of-sight certificate and
its repair: with a DEM the colouring only seeds the candidate set.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from ...models import Camera, Limits
from ...terrain.checks import check_obstacles, min_safe_alt_agl_m
from ...terrain.model import Terrain
from ...terrain.visibility import build_occluders, surveyed_region
from ..coverage.los import repair_los
from ..types import CoverageCertificate, PlannerStatus, VantageSet


@dataclass(frozen=True, eq=False)
class ColouredTriangulation:
    """Step I output for one polygon piece.

    ``vertices`` (V, 2) original polygon vertices, ``ring`` (V,) 0 for the outer ring and
    k ≥ 1 for hole k; ``triangles`` (T, 3) vertex indices; ``corner_copy`` (T, 3) the vertex
    *copy* (after the cuts) at each corner; ``copy_vertex`` (C,) the original vertex of each
    copy; ``colour`` (C,) in {0, 1, 2}; ``cuts`` the diagonals cut (pairs of vertex indices);
    ``chosen`` the copies of the smallest colour class.
    """

    vertices: np.ndarray
    ring: np.ndarray
    triangles: np.ndarray
    corner_copy: np.ndarray
    copy_vertex: np.ndarray
    colour: np.ndarray
    cuts: list
    chosen: np.ndarray

    @property
    def n_holes(self) -> int:
        return int(self.ring.max()) if len(self.ring) else 0

    @property
    def simple_polygon_vertex_count(self) -> int:
        """n + Σn_i + 2i of the thesis."""
        return len(self.vertices) + 2 * self.n_holes


def _ring_coords(ring) -> np.ndarray:
    c = np.asarray(ring.coords)[:-1, :2]
    # drop consecutive duplicates (GEOS would reject a zero-length edge anyway)
    keep = np.ones(len(c), bool)
    keep[1:] = np.any(np.diff(c, axis=0) != 0, axis=1)
    return c[keep]


class _UF:
    def __init__(self, n):
        self.p = list(range(n))

    def find(self, a):
        while self.p[a] != a:
            self.p[a] = self.p[self.p[a]]
            a = self.p[a]
        return a

    def union(self, a, b) -> bool:
        ra, rb = self.find(a), self.find(b)
        if ra == rb:
            return False
        self.p[ra] = rb
        return True


def triangulate_and_colour(polygon: Polygon) -> ColouredTriangulation:
    """Step I on one polygon with holes: CDT, hole-joining cuts, Fisk 3-colouring."""
    polygon = orient(polygon, 1.0)
    rings = [_ring_coords(polygon.exterior)] + [_ring_coords(r) for r in polygon.interiors]
    vertices = np.vstack(rings)
    ring_id = np.concatenate([np.full(len(r), k) for k, r in enumerate(rings)])
    index = {(float(x), float(y)): i for i, (x, y) in enumerate(vertices)}
    if len(index) != len(vertices):
        raise ValueError("polygon has repeated vertices (touching rings); cannot 3-colour")
    tris = []
    for t in shapely.constrained_delaunay_triangles(polygon).geoms:
        c = np.asarray(t.exterior.coords)[:3, :2]
        try:
            tris.append([index[(float(x), float(y))] for x, y in c])
        except KeyError:
            raise ValueError("triangulation introduced a Steiner point") from None
    triangles = np.asarray(tris, np.intp).reshape(-1, 3)
    # edge -> triangles
    edge_tris: dict[tuple[int, int], list[int]] = {}
    for ti, (a, b, c) in enumerate(triangles):
        for u, v in ((a, b), (b, c), (c, a)):
            edge_tris.setdefault((min(u, v), max(u, v)), []).append(ti)
    diagonals = [e for e, ts in edge_tris.items() if len(ts) == 2]
    # cuts: shortest diagonals joining rings not yet joined (Kruskal over the rings)
    uf = _UF(len(rings))
    cuts = []
    for e in sorted(diagonals, key=lambda e: float(np.hypot(*(vertices[e[0]] - vertices[e[1]])))):
        ru, rv = int(ring_id[e[0]]), int(ring_id[e[1]])
        if ru != rv and uf.union(ru, rv):
            cuts.append(e)
    cut_set = set(cuts)
    # dual tree over the non-cut diagonals; BFS Fisk colouring of the corners
    adj: list[list[tuple[int, tuple[int, int]]]] = [[] for _ in range(len(triangles))]
    for e in diagonals:
        if e in cut_set:
            continue
        t1, t2 = edge_tris[e]
        adj[t1].append((t2, e))
        adj[t2].append((t1, e))
    corner_colour = -np.ones(triangles.shape, np.int8)
    if len(triangles):
        corner_colour[0] = (0, 1, 2)
        seen = np.zeros(len(triangles), bool)
        seen[0] = True
        queue = deque([0])
        while queue:
            t = queue.popleft()
            col = {int(v): int(c) for v, c in zip(triangles[t], corner_colour[t])}
            for t2, (u, v) in adj[t]:
                if seen[t2]:
                    continue
                seen[t2] = True
                for k, w in enumerate(triangles[t2]):
                    corner_colour[t2, k] = col[int(w)] if w in (u, v) else 3 - col[u] - col[v]
                queue.append(t2)
        if not seen.all():
            raise ValueError("dual graph of the triangulation is not connected")
    # vertex copies: corners joined across non-cut diagonals share a copy
    cuf = _UF(triangles.size)
    pos = {}
    for ti, tri in enumerate(triangles):
        for k, w in enumerate(tri):
            pos[(ti, int(w))] = ti * 3 + k
    for e, ts in edge_tris.items():
        if len(ts) == 2 and e not in cut_set:
            for w in e:
                cuf.union(pos[(ts[0], w)], pos[(ts[1], w)])
    roots = np.array([cuf.find(i) for i in range(triangles.size)], np.intp)
    uniq, copy_of_corner = np.unique(roots, return_inverse=True)
    corner_copy = copy_of_corner.reshape(triangles.shape)
    copy_vertex = np.zeros(len(uniq), np.intp)
    colour = np.zeros(len(uniq), np.int8)
    copy_vertex[corner_copy.ravel()] = triangles.ravel()
    colour[corner_copy.ravel()] = corner_colour.ravel()
    sizes = [int(np.sum(colour == c)) for c in range(3)]
    smallest = int(np.argmin(sizes))
    chosen = np.nonzero(colour == smallest)[0]
    return ColouredTriangulation(vertices=vertices, ring=ring_id, triangles=triangles,
                                 corner_copy=corner_copy, copy_vertex=copy_vertex,
                                 colour=colour, cuts=cuts, chosen=chosen)


def _pieces(geom) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and g.area > 0]


def algorithm3_points(terrain: Terrain, camera: Camera, limits: Limits, *,
                      even_ground_m: float = 0.0) -> tuple[np.ndarray, np.ndarray, dict]:
    """Steps I and II: (xy (n, 2), alt AGL (n,), notes), before any certificate.

    Altitudes are capped at Z_max and raised to the c2 clearance (notes count both); a
    fixed ``limits.altitude_m`` replaces the Step II rule (clearance still raises it).
    """
    occ = build_occluders(terrain)
    t = camera.half_angle_tan
    c2 = limits.clearance_m
    region = surveyed_region(terrain)
    xy_out, alt_out = [], []
    notes = {"pieces": 0, "triangles": 0, "colour_class_sizes": [], "bound": [],
             "capped_at_max_alt": 0, "raised_for_clearance": 0}
    fps = [ob.footprint.boundary for ob in terrain.obstacles]
    notes["pieces_not_coloured"] = 0
    for piece in _pieces(region):
        try:
            ct = triangulate_and_colour(piece)
        except ValueError:
            # rings touching at a vertex (an obstacle touching the boundary at a point) have
            # no simple-polygon cut of the thesis' kind; this piece gets no seeds and the
            # certificate-driven repair covers it alone (counted, not hidden)
            notes["pieces_not_coloured"] += 1
            continue
        notes["pieces"] += 1
        notes["triangles"] += len(ct.triangles)
        notes["colour_class_sizes"].append(len(ct.chosen))
        notes["bound"].append(ct.simple_polygon_vertex_count // 3)
        # longest triangulation edge at each original vertex (d_l)
        d_l = np.zeros(len(ct.vertices))
        for tri in ct.triangles:
            for u, v in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
                d = float(np.hypot(*(ct.vertices[u] - ct.vertices[v])))
                d_l[u] = max(d_l[u], d)
                d_l[v] = max(d_l[v], d)
        for v in sorted(set(int(ct.copy_vertex[c]) for c in ct.chosen)):
            x, y = map(float, ct.vertices[v])
            g = float(occ.ground(np.array([x]), np.array([y]))[0])
            pt = shapely.Point(x, y)
            scale = 1e-9 * max(1.0, abs(x), abs(y))
            owners = [k for k, b in enumerate(fps) if b.distance(pt) <= scale]
            if owners:
                z = limits.min_alt_m
                for k in owners:
                    ob = terrain.obstacles[k]
                    e = np.asarray(ob.top.exterior.coords)[:-1, :2]
                    d_e = float(np.max(np.hypot(e[:, 0] - x, e[:, 1] - y)))
                    b = occ.obstacle_tops_amsl_m[k] - g          # roof above the ground here
                    z = max(z, b + c2 + max(d_e, d_l[v]) / t)
            else:
                c = even_ground_m
                if occ.dem is not None:
                    c += max(0.0, occ.dem.max_within_m(x, y, d_l[v]) - g)
                z = max(limits.min_alt_m, c + d_l[v] / t)
            if limits.altitude_m is not None:   # --altitude pins Step II's result
                z = float(limits.altitude_m)
            if z > limits.max_alt_m:
                z = limits.max_alt_m
                notes["capped_at_max_alt"] += 1
            lo = min_safe_alt_agl_m(x, y, terrain, occ, limits)
            if z < lo:
                z = lo
                notes["raised_for_clearance"] += 1
            xy_out.append((x, y))
            alt_out.append(z)
    return np.asarray(xy_out, float).reshape(-1, 2), np.asarray(alt_out, float), notes


def colouring_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                          seed: int = 0, resolution_m: Optional[float] = None,
                          even_ground_m: float = 0.0, repair: bool = True,
                          lattice_candidates: bool = True,
                          robust: Optional[bool] = None) -> VantageSet:
    """Algorithm 3 vantage set, certified by line of sight and repaired until 1.0.

    Raises InputError for obstacles no plan can handle (:func:`check_obstacles`). The
    certificate is in ``notes['certificate']`` (a CoverageCertificate); status EXACT when it
    is 1.0, INFEASIBLE otherwise; ``repair=False`` returns the raw Steps I–II output with
    status APPROXIMATE (unproven). ``robust`` (default ``limits.robust_los``): the repair
    and certificate are δ-robust
    (seen from every camera position within ``limits.delta_m``, :mod:`..coverage.los`);
    False certifies at the points only (for comparisons).
    """
    if robust is None:
        robust = bool(limits.robust_los)
    check_obstacles(terrain, limits)
    xy, alt, notes = algorithm3_points(terrain, camera, limits, even_ground_m=even_ground_m)
    raw = VantageSet(xy_m=xy, alt_m=alt,
                     footprint_radius_m=np.array([camera.footprint_radius_m(a) for a in alt]),
                     method="colouring", status=PlannerStatus.APPROXIMATE,
                     notes={**notes, "algorithm3_points": len(xy)})
    if not repair:
        return raw
    if not lattice_candidates:
        out, cert = repair_los(raw, terrain, camera, limits, resolution_m=resolution_m,
                               seed=seed, robust=robust)
        return replace(out, notes={**out.notes, "certificate": cert, "variant": "colouring"})
    # The optimised flat-ground lattice at Z_max (§5.2.2.1) helps on open stretches. It is
    # tried two ways — as extra candidates of the greedy cover, and as seeds next to the
    # colouring's — and the certified set with fewer points is kept (ties: the first).
    from .lattice import lattice_vantage_set

    lat = lattice_vantage_set(terrain, camera,
                              limits.model_copy(update={"altitude_m": limits.max_alt_m}),
                              seed=seed)
    extra = [(x, y, a) for (x, y), a in zip(lat.xy_m, lat.alt_m)]
    best = None
    for variant in ("lattice-candidates", "lattice-seeds"):
        if variant == "lattice-candidates":
            out, cert = repair_los(raw, terrain, camera, limits, resolution_m=resolution_m,
                                   seed=seed, extra_candidates=extra, robust=robust)
        else:
            seeds = replace(raw, xy_m=np.vstack([raw.xy_m, lat.xy_m]),
                            alt_m=np.concatenate([raw.alt_m, lat.alt_m]),
                            footprint_radius_m=np.concatenate([raw.footprint_radius_m,
                                                               lat.footprint_radius_m]))
            out, cert = repair_los(seeds, terrain, camera, limits, resolution_m=resolution_m,
                                   seed=seed, robust=robust)
        key = (not cert.certified, len(out))
        if best is None or key < best[0]:
            best = (key, out, cert, variant)
    _, out, cert, variant = best
    return replace(out, notes={**out.notes, "certificate": cert, "variant": variant})


def certificate_of(vantage: VantageSet) -> Optional[CoverageCertificate]:
    """The certificate stored by :func:`colouring_vantage_set`, if any."""
    c = vantage.notes.get("certificate")
    return c if isinstance(c, CoverageCertificate) else None
