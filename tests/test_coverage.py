"""Flat-ground coverage certificate and repair/prune.

Oracles: closed-form areas (a regular polygon inscribed in a circle), the sampling oracle of
coverage_oracle.py (cKDTree distances, no GEOS overlay), and the generator's own exact
Voronoi test (a third code path) where it is the point.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from coverage_oracle import terrain_of, uncovered_samples
from geometries import AREAS
from shapely.geometry import box

from plan_survey.mission.coverage.flat import (
    CERT_QUAD_SEGS,
    certify_flat,
    planning_radius_m,
    repair_and_prune,
)
from plan_survey.mission.types import PlannerStatus, VantageSet
from plan_survey.mission.vantage.lattice import lattice_vantage_set
from plan_survey.models import Camera, Limits

CAM90 = Camera(fov_deg=90.0)  # R = altitude


def vset(xy, alt_m, camera=CAM90):
    xy = np.asarray(xy, float).reshape(-1, 2)
    n = len(xy)
    return VantageSet(xy_m=xy, alt_m=np.full(n, float(alt_m)),
                      footprint_radius_m=np.full(n, camera.footprint_radius_m(alt_m)),
                      method="test")


def test_uncovered_area_matches_inscribed_polygon_closed_form():
    # one footprint well inside a square: uncovered = square − area of the inscribed 4q-gon
    terrain = terrain_of(box(-500, -500, 500, 500))
    cert = certify_flat(vset([[0.0, 0.0]], 100.0), terrain, CAM90)
    n = 4 * CERT_QUAD_SEGS
    polygon_area = 0.5 * n * 100.0**2 * math.sin(2 * math.pi / n)
    assert cert.uncovered_area_m2 == pytest.approx(1e6 - polygon_area, rel=1e-9)
    assert cert.fraction_seen == pytest.approx(1.0 - cert.uncovered_area_m2 / 1e6, rel=1e-12)
    assert not cert.certified
    assert cert.uncovered.area == pytest.approx(cert.uncovered_area_m2)


def test_certificate_is_conservative_between_polygon_vertices():
    # a small square just inside the true circle, in the middle of a polygon edge (the
    # chord's sagitta there is R(1 − cos(π/4q)) ≈ 3 cm at R = 100 m): the true disk covers
    # it, the certificate must not claim it
    r = 100.0
    half_step = math.pi / (4 * CERT_QUAD_SEGS)  # angle from a vertex to the edge midpoint
    # GEOS puts a vertex at angle 0; the edge midpoint is at half the step
    c = (r - 0.01) * np.array([math.cos(half_step), math.sin(half_step)])
    tiny = box(c[0] - 0.002, c[1] - 0.002, c[0] + 0.002, c[1] + 0.002)
    cert = certify_flat(vset([[0.0, 0.0]], r), terrain_of(tiny), CAM90)
    assert len(uncovered_samples(tiny, np.zeros((1, 2)), r, 0.001)) == 0  # truly covered
    assert not cert.certified and cert.uncovered_area_m2 > 0
    # and a disk of the planning radius is inside the certified polygon
    inner = box(-planning_radius_m(r) / math.sqrt(2), -planning_radius_m(r) / math.sqrt(2),
                planning_radius_m(r) / math.sqrt(2), planning_radius_m(r) / math.sqrt(2))
    assert certify_flat(vset([[0.0, 0.0]], r), terrain_of(inner), CAM90).certified


def test_empty_vantage_set_sees_nothing():
    cert = certify_flat(vset(np.empty((0, 2)), 50.0), terrain_of(box(0, 0, 10, 10)), CAM90)
    assert cert.fraction_seen == 0.0 and cert.uncovered_area_m2 == pytest.approx(100.0)


@pytest.mark.parametrize("name", ["concave_l", "holed", "comb", "two_disjoint"])
def test_certificate_agrees_with_sampling_when_a_point_is_missing(name):
    terrain = terrain_of(AREAS[name])
    full = lattice_vantage_set(terrain, CAM90, Limits(altitude_m=60.0))
    assert certify_flat(full, terrain, CAM90).certified
    # dropping each of a few points: the certificate's uncovered geometry is where the
    # sampling oracle finds unseen samples, and vice versa (up to sampling resolution)
    for k in range(min(4, len(full))):
        keep = np.arange(len(full)) != k
        part = replace(full, xy_m=full.xy_m[keep], alt_m=full.alt_m[keep],
                       footprint_radius_m=full.footprint_radius_m[keep])
        cert = certify_flat(part, terrain, CAM90)
        miss = uncovered_samples(terrain.region, part.xy_m, 60.0, 1.0)
        if cert.uncovered_area_m2 > 20.0:
            assert len(miss) > 0
        if len(miss):
            assert cert.uncovered_area_m2 > 0
            # every unseen sample lies in (or on the edge of) the reported uncovered part
            assert cert.uncovered.buffer(1e-6).contains(
                __import__("shapely").points(miss)).all()


def _constraints_hold(v: VantageSet, terrain, sep_m):
    import shapely
    pts = shapely.points(v.xy_m)
    assert shapely.covers(terrain.region, pts).all(), "a waypoint is not over the area"
    if terrain.no_fly:
        assert not shapely.intersects(terrain.no_fly_union, pts).any()
    if len(v) > 1:
        from scipy.spatial.distance import pdist
        assert pdist(v.xy_m).min() >= sep_m


@pytest.mark.parametrize("name", ["square", "holed", "comb", "two_disjoint"])
def test_repair_restores_a_deficient_set_and_respects_constraints(name):
    terrain = terrain_of(AREAS[name])
    limits = Limits(altitude_m=50.0)
    full = lattice_vantage_set(terrain, CAM90, limits)
    # throw away every other point: a heavily deficient plan
    part = replace(full, xy_m=full.xy_m[::2], alt_m=full.alt_m[::2],
                   footprint_radius_m=full.footprint_radius_m[::2])
    assert not certify_flat(part, terrain, CAM90).certified
    fixed = repair_and_prune(part, terrain, CAM90, limits)
    assert fixed.status != PlannerStatus.INFEASIBLE
    assert certify_flat(fixed, terrain, CAM90).certified
    assert len(uncovered_samples(terrain.region, fixed.xy_m, 50.0, 2.0)) == 0
    _constraints_hold(fixed, terrain, limits.separation_m)
    assert fixed.notes["repair_added"] > 0


def test_prune_removes_redundant_points():
    terrain = terrain_of(box(0, 0, 300, 200))
    limits = Limits(altitude_m=60.0)
    full = lattice_vantage_set(terrain, CAM90, limits)
    # a deficient set plus many redundant copies: after repair and prune, no point can be
    # removed without losing the certificate
    xy = np.vstack([full.xy_m[1:], full.xy_m[1:] + [7.0, 0.0]])
    noisy = vset(xy, 60.0)
    out = repair_and_prune(noisy, terrain, CAM90, limits)
    assert certify_flat(out, terrain, CAM90).certified
    assert len(out) < len(noisy)
    for k in range(len(out)):
        keep = np.arange(len(out)) != k
        less = vset(out.xy_m[keep], 60.0)
        assert not certify_flat(less, terrain, CAM90).certified


def test_repair_keeps_waypoints_out_of_no_fly_zones():
    area = box(0, 0, 400, 300)
    no_fly = [box(160, 120, 220, 180)]
    terrain = terrain_of(area, no_fly)
    limits = Limits(altitude_m=40.0)
    out = repair_and_prune(vset(np.empty((0, 2)), 40.0), terrain, CAM90, limits)
    assert out.status != PlannerStatus.INFEASIBLE
    assert certify_flat(out, terrain, CAM90).certified
    _constraints_hold(out, terrain, limits.separation_m)


def test_repair_reports_infeasible_when_no_allowed_point_sees_the_middle():
    # the middle of a large no-fly zone is 80 m from any allowed position, R = 10 m
    terrain = terrain_of(box(0, 0, 200, 200), [box(20, 20, 180, 180)])
    out = repair_and_prune(vset(np.empty((0, 2)), 10.0), terrain, CAM90,
                           Limits(altitude_m=10.0), max_rounds=60)
    assert out.status == PlannerStatus.INFEASIBLE


def test_certifier_is_pluggable():
    # a stricter certifier (footprints at 80 % of R) drives the repair to more points
    calls = []

    def strict(v, terrain, camera):
        calls.append(len(v))
        return certify_flat(replace(v, footprint_radius_m=0.8 * v.footprint_radius_m),
                            terrain, camera)

    terrain = terrain_of(AREAS["concave_l"])
    limits = Limits(altitude_m=50.0)
    v = lattice_vantage_set(terrain, CAM90, limits)
    assert not strict(v, terrain, CAM90).certified
    out = repair_and_prune(v, terrain, CAM90, limits, certify=strict)
    assert strict(out, terrain, CAM90).certified
    assert len(out) > len(v) and len(calls) > 2
    assert len(uncovered_samples(terrain.region, out.xy_m, 40.0, 2.0)) == 0
