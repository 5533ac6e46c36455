"""A simplified, outer-buffered copy of a terrain's areas for the vantage *generator*.

The lattice polish costs grow with the number of boundary vertices (a 2,000-vertex circle
takes ~20x longer than a square of the same size). The generator may cover a slightly
larger region than the area: a vantage set that covers a superset covers the area. So,
above ``SIMPLIFY_ABOVE_VERTICES`` boundary vertices, each area is grown by ``tol`` and then
simplified (Douglas–Peucker, Hausdorff distance ≤ 0.9·tol), which keeps it a superset of
the exact area within 2·tol of it (both checked; the exact area is used when the checks
fail). ``tol`` is far below
the footprint radius R: min(0.5 m, R_min/100). The coverage certificate always uses the
exact areas, and no-fly zones are never simplified. Areas that keep more than
``MAX_GENERATOR_VERTICES`` vertices after this are refused (:func:`check_vertex_limit`).
"""
from __future__ import annotations

from dataclasses import replace

import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from ..models import Camera, Limits
from .model import Terrain

#: areas with more boundary vertices than this (in total) are simplified for the generator
SIMPLIFY_ABOVE_VERTICES = 400
#: boundary vertices (all areas, after that simplification) a plan may have: refused above
MAX_GENERATOR_VERTICES = 2_000


def boundary_vertex_count(terrain: Terrain) -> int:
    return int(sum(shapely.get_num_coordinates(a) for a in terrain.areas))


def simplify_tolerance_m(camera: Camera, limits: Limits) -> float:
    low = limits.altitude_m if limits.altitude_m is not None else limits.min_alt_m
    return min(0.5, camera.footprint_radius_m(low) / 100.0)


def generator_terrain(terrain: Terrain, camera: Camera, limits: Limits) -> Terrain:
    """``terrain`` with each area replaced by a simplified superset (see module doc), or
    ``terrain`` itself when its areas have few vertices."""
    if boundary_vertex_count(terrain) <= SIMPLIFY_ABOVE_VERTICES:
        return terrain
    tol = simplify_tolerance_m(camera, limits)
    areas = [orient(_simplified_superset(area, tol), sign=1.0) for area in terrain.areas]
    merged = shapely.union_all(areas)
    if not (merged.geom_type == "Polygon" and len(areas) == 1
            or merged.geom_type == "MultiPolygon" and len(merged.geoms) == len(areas)):
        return terrain  # grown areas touch each other: keep the exact ones
    return replace(terrain, areas=tuple(areas))


def _simplified_superset(area: Polygon, tol: float) -> Polygon:
    """``area`` grown by ``tol`` and simplified, checked to cover ``area``, to lie within
    2·tol of it and to have fewer vertices; ``area`` itself when no candidate passes.

    The 2·tol bound is checked rather than trusted: GEOS's topology-preserving simplifier
    was seen to leave a segment 0.40 m from the grown ring at a 0.31 m tolerance (hypothesis,
    CI); a halved tolerance is tried before giving up."""
    grown = area.buffer(tol, quad_segs=2)
    bound = area.buffer(2.0 * tol, quad_segs=4)
    n_exact = shapely.get_num_coordinates(area)
    for factor in (0.9, 0.45):
        cand = grown.simplify(factor * tol, preserve_topology=True)
        if (isinstance(cand, Polygon) and cand.is_valid and cand.covers(area)
                and shapely.get_num_coordinates(cand) < n_exact
                and cand.difference(bound).area <= 1e-12 * area.area):
            return cand
    return area


def check_vertex_limit(terrain: Terrain, camera: Camera, limits: Limits) -> None:
    """InputError when the areas keep more than MAX_GENERATOR_VERTICES boundary vertices
    after the generator's simplification."""
    from ..errors import InputError

    n = boundary_vertex_count(terrain)
    if n <= MAX_GENERATOR_VERTICES:
        return
    kept = boundary_vertex_count(generator_terrain(terrain, camera, limits))
    if kept > MAX_GENERATOR_VERTICES:
        raise InputError(terrain.source, f"the area boundaries have {n:,} vertices ({kept:,} "
                         f"after simplifying by {simplify_tolerance_m(camera, limits):.2g} m), "
                         f"above the limit of {MAX_GENERATOR_VERTICES:,}; simplify them "
                         "(e.g. ogr2ogr -simplify 1)")

