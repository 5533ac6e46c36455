"""plan.geojson tours are decimated for maps (issue 16, item 4) and stay within the stated
tolerance of the planned path. Oracle: shapely's Hausdorff distance between the full path
and the written line (brought back to the local frame), and a brute-force 3-D point-to-
segment distance written here."""
from __future__ import annotations


import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

from plan_survey.io.geojson_in import load_terrain
from plan_survey.io.geojson_out import (TOUR_TOLERANCE_M, decimate_path,
                                        plan_feature_collection)
from plan_survey.models import Camera, Limits, Multirotor
from plan_survey.pipeline import plan_survey
from terrain_files import small_area_file


def _area(tmp):
    return small_area_file(tmp, "area.geojson", d=0.0006)


def _max_3d_distance(points: np.ndarray, line: np.ndarray) -> float:
    """Largest distance from ``points`` to the polyline ``line`` (both (k, 3)), brute force."""
    a, b = line[:-1], line[1:]
    ab = b - a
    den = np.maximum((ab * ab).sum(1), 1e-300)
    worst = 0.0
    for chunk in np.array_split(points, max(1, len(points) // 2000)):
        q = chunk[:, None, :] - a[None]
        t = np.clip((q * ab[None]).sum(2) / den[None], 0.0, 1.0)
        d = np.linalg.norm(q - t[..., None] * ab[None], axis=2).min(1)
        worst = max(worst, float(d.max()))
    return worst


def _hausdorff_2d(p: np.ndarray, q: np.ndarray, densify=None) -> float:
    """GEOS's discrete Hausdorff distance: each vertex of one line to the other line, both
    ways (``densify`` adds points along the segments, at a quadratic cost)."""
    return float(shapely.hausdorff_distance(LineString(p[:, :2]), LineString(q[:, :2]),
                                            densify=densify))


def test_written_tours_within_tolerance_of_the_planned_path(tmp_path):
    terrain = load_terrain(str(_area(tmp_path)))
    plan = plan_survey(terrain, camera=Camera(), vehicle=Multirotor(),
                       limits=Limits(altitude_m=30.0), uavs=2, seed=0)
    fc = plan_feature_collection(terrain, plan.vantage, plan.fleet.tours)
    tours = [f for f in fc["features"] if f["properties"]["role"] == "tour"]
    assert len(tours) == 2
    for f, tour in zip(tours, plan.fleet.tours):
        full = np.asarray(tour.path_m, float)
        c = np.asarray(f["geometry"]["coordinates"], float)
        x, y = terrain.frame.to_local(c[:, 0], c[:, 1])
        line = np.column_stack([x, y, c[:, 2]])
        props = f["properties"]["simplified"]
        assert props["tolerance_m"] == TOUR_TOLERANCE_M
        assert props["vertices"] == len(c) and props["path_vertices"] == len(full)
        assert f["properties"]["length_m"] == tour.length_m     # the full path's length
        assert len(c) < 0.5 * len(full), (len(c), len(full))
        assert _hausdorff_2d(full, line, densify=0.1) <= TOUR_TOLERANCE_M + 1e-3
        assert _max_3d_distance(full, line) <= TOUR_TOLERANCE_M + 1e-3
        assert np.allclose(line[[0, -1]], full[[0, -1]], atol=1e-3)   # same ends


def _long_tour(step_m: float = 0.25, legs: int = 12) -> np.ndarray:
    """A lawnmower of 400 m legs joined by 15 m-radius half circles, climbing and
    descending, sampled every ``step_m``: with the defaults ~5 km, ~20,000 vertices."""
    pts, y = [], 0.0
    for k in range(legs):
        xs = np.arange(0.0, 400.0, step_m)
        xs = xs if k % 2 == 0 else xs[::-1]
        pts.append(np.column_stack([xs, np.full(len(xs), y), 40 + 10 * np.sin(xs / 60)]))
        cx = 400.0 if k % 2 == 0 else 0.0
        th = np.arange(0.0, np.pi, step_m / 15.0)
        sign = 1.0 if k % 2 == 0 else -1.0
        arc = np.column_stack([cx + sign * 15 * np.sin(th), y + 15 - 15 * np.cos(th),
                               np.full(len(th), pts[-1][-1, 2])])
        pts.append(arc)
        y += 30.0
    return np.vstack(pts)


def test_long_tour_is_much_smaller_and_within_tolerance():
    full = _long_tour()
    assert len(full) > 19_000
    line, tol = decimate_path(full)
    assert tol == TOUR_TOLERANCE_M
    assert len(line) < 0.02 * len(full), len(line)
    assert _hausdorff_2d(full, line) <= tol + 1e-6
    assert _max_3d_distance(full, line) <= tol + 1e-6


def test_vertex_cap_raises_the_stated_tolerance():
    full = _long_tour(0.5, legs=4)
    line, tol = decimate_path(full, max_vertices=30)
    assert len(line) <= 30 and tol > TOUR_TOLERANCE_M
    assert _hausdorff_2d(full, line) <= tol + 1e-6


@pytest.mark.parametrize("path", [np.zeros((1, 3)), np.array([[0, 0, 0], [1, 0, 0.0]]),
                                  np.zeros((5, 3))])
def test_degenerate_paths(path):
    line, _ = decimate_path(path)
    assert len(line) == min(len(path), 2)
    assert np.array_equal(line[0], path[0]) and np.array_equal(line[-1], path[-1])
