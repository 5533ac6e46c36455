"""Exact flat-ground certificate for rectangular footprints (a rectangular camera, nadir).

A vantage point at (x, y), altitude h AGL, yaw ψ (compass degrees, clockwise from north: the
direction the top of the image faces) sees on flat ground the rectangle centred under it
with half-sizes h·W/(2F) across the heading and h·H/(2F) along it (sensor W × H, focal F).
The certificate is the area minus the shapely union of those rectangles, in coordinates
shifted to the area's lower-left corner (as the disk certificate does).

**Overlap** (``camera.overlap_front_pct``/``overlap_side_pct``, ``--overlap FRONT SIDE``):
the rectangles are the footprints shrunk by the overlaps (width × (1 − side), height ×
(1 − front), :meth:`Camera.stitch_footprint_size_m`), and the certificate is the coverage by
the *shrunk* rectangles (method ``exact-rectangle-union-overlap``). Two photos at one altitude
and yaw whose shrunk rectangles meet have centres at most (1 − side)·W apart across and
(1 − front)·H along, so their full footprints overlap by at least side·W × front·H; and as
the shrunk rectangles cover the (connected) area, every photo meets a neighbour that way.
"""
from __future__ import annotations

import numpy as np
import shapely
from shapely.ops import unary_union

from ...models import Camera
from ...terrain.model import Terrain
from ..types import CoverageCertificate, VantageSet

METHOD = "exact-rectangle-union"


def rectangle_corners_m(xy_m: np.ndarray, alt_m: np.ndarray, yaw_deg: np.ndarray,
                        camera: Camera, shrink: float = 0.0) -> np.ndarray:
    """(n, 4, 2) corners of the footprints (counter-clockwise), shrunk by the camera's
    overlaps if it has any; ``shrink`` (relative) makes them smaller still, for generators
    that must be certified by the full-size ones. ``full_footprint_corners_m`` ignores the
    overlaps."""
    xy = np.asarray(xy_m, float).reshape(-1, 2)
    alt = np.asarray(alt_m, float).reshape(-1)
    psi = np.radians(np.asarray(yaw_deg, float).reshape(-1))
    w1, h1 = camera.stitch_footprint_size_m(1.0)       # the full footprint without overlap
    half_w = alt * w1 / 2.0 * (1.0 - shrink)
    half_h = alt * h1 / 2.0 * (1.0 - shrink)
    fwd = np.column_stack([np.sin(psi), np.cos(psi)])        # image up: the heading
    right = np.column_stack([np.cos(psi), -np.sin(psi)])
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)   # (right, fwd)
    return (xy[:, None, :] + signs[None, :, 0:1] * (half_w[:, None, None] * right[:, None, :])
            + signs[None, :, 1:2] * (half_h[:, None, None] * fwd[:, None, :]))


def whole_footprint_camera(camera: Camera) -> Camera:
    """The camera without overlaps or yaw tolerance: its photos' whole footprints."""
    return camera.model_copy(update={"overlap_front_pct": 0.0, "overlap_side_pct": 0.0,
                                     "yaw_tolerance_deg": 0.0})


def full_footprint_corners_m(xy_m, alt_m, yaw_deg, camera: Camera) -> np.ndarray:
    """The photos' whole footprints (overlaps and yaw tolerance ignored), corners as
    :func:`rectangle_corners_m`."""
    return rectangle_corners_m(xy_m, alt_m, yaw_deg, whole_footprint_camera(camera))


def yaw_tolerance_suffix(camera: Camera) -> str:
    """``-yaw±E°`` in a rectangle certificate's name when it allows a yaw error of E°."""
    return f"-yaw±{camera.yaw_tolerance_deg:g}°" if camera.yaw_tolerance_deg else ""


def method_of(camera: Camera) -> str:
    """The certificate's name: ``-overlap`` with overlaps, ``-yaw±E°`` with a yaw tolerance."""
    return (METHOD + "-overlap" if camera.has_overlap else METHOD) + yaw_tolerance_suffix(camera)


def rectangles(xy_m, alt_m, yaw_deg, camera: Camera, shrink: float = 0.0) -> np.ndarray:
    """The footprints as shapely polygons."""
    return shapely.polygons(rectangle_corners_m(xy_m, alt_m, yaw_deg, camera, shrink))


def certify_rectangles(vantage: VantageSet, terrain: Terrain, camera: Camera
                       ) -> CoverageCertificate:
    """Region minus the union of the vantage set's rectangle footprints (exact geometry).

    Needs ``vantage.yaw_deg`` and a rectangular ``camera``.
    """
    if not camera.is_rectangular:
        raise ValueError("rectangle footprints need a rectangular camera")
    region = terrain.region
    area = float(region.area)
    if len(vantage) == 0:
        return CoverageCertificate(fraction_seen=0.0 if area > 0 else 1.0,
                                   uncovered_area_m2=area, area_m2=area,
                                   method=method_of(camera), uncovered=region)
    if vantage.yaw_deg is None:
        raise ValueError("rectangle footprints need a yaw per vantage point")
    origin = np.array(region.bounds[:2])
    local = shapely.transform(region, lambda c: c - origin)
    rects = rectangles(vantage.xy_m - origin, vantage.alt_m, vantage.yaw_deg, camera)
    rest = local.difference(unary_union(rects))
    unc = float(rest.area)
    uncovered = shapely.transform(rest, lambda c: c + origin) if not rest.is_empty else rest
    return CoverageCertificate(fraction_seen=1.0 if unc <= 0.0 else max(0.0, 1.0 - unc / area),
                               uncovered_area_m2=unc, area_m2=area,
                               method=method_of(camera), uncovered=uncovered)
