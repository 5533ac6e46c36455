"""Tours stage: a closed tour from home through every vantage point.

Strategies by vehicle kind: :mod:`.multirotor` (SOM + Bézier, TOS; the velocity model and the
lower bound) and :mod:`.fixedwing` (Dubins tours: alternating, spiral, clustered
spiral-alternating, DTSPN); :mod:`.etsp` is the shared Euclidean TSP. Each planner is a
:class:`TourPlanner`, registered by name in :mod:`.registry` (``--planner NAME``).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    import numpy as np

    from ...models import Limits, Vehicle
    from ..types import Tour


class TourPlanner(Protocol):
    """``(points_m (n, 3) x, y, alt AGL, home_m (3,), vehicle, limits, *, seed) -> Tour``:
    ``home_m`` is the point above the launch point at the take-off altitude (a fixed wing's:
    the top of its climb-out). The fleet stage (mission/fleet.py) turns one tour, or one per
    part, into a FleetPlan."""

    def __call__(self, points_m: "np.ndarray", home_m: "np.ndarray", vehicle: "Vehicle",
                 limits: "Limits", *, seed: int = 0) -> "Tour": ...
