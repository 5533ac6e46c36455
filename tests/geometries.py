"""Awkward geometries in the local metric frame (metres), shared by the tests.

Use with ``pytest.mark.parametrize("name, geom", AREAS.items())``.
"""
from __future__ import annotations

from shapely.geometry import MultiPolygon, Polygon, box

SQUARE = box(0, 0, 200, 200)
RECTANGLE_700x900 = box(0, 0, 700, 900)
CONCAVE_L = Polygon([(0, 0), (300, 0), (300, 80), (80, 80), (80, 300), (0, 300)])
HOLED = Polygon(
    [(0, 0), (400, 0), (400, 300), (0, 300)],
    holes=[[(100, 100), (180, 100), (180, 200), (100, 200)], [(250, 50), (330, 50), (300, 120)]],
)
SLIVER = Polygon([(0, 0), (500, 0), (500, 6), (0, 3)])
COMB = Polygon(
    [(0, 0), (400, 0), (400, 200), (330, 200), (330, 40), (270, 40), (270, 200),
     (200, 200), (200, 40), (130, 40), (130, 200), (60, 200), (60, 40), (0, 40)]
)
TWO_DISJOINT = MultiPolygon([box(0, 0, 150, 150), box(400, 350, 600, 600)])
TINY = box(0, 0, 3, 3)

AREAS = {
    "square": SQUARE,
    "concave_l": CONCAVE_L,
    "holed": HOLED,
    "sliver": SLIVER,
    "comb": COMB,
    "two_disjoint": TWO_DISJOINT,
    "tiny": TINY,
}
