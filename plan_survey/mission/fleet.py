"""Fleet stage: one tour per UAV from a single loop (shared loop) or from a partition.

Owned by the multirotor/fleet work (issue 6); this first version rotates one loop.
"""
from __future__ import annotations

from .types import FleetPlan, Tour


def single(tour: Tour) -> FleetPlan:
    """One UAV, one tour."""
    return FleetPlan(tours=[tour], mode="single", start_offsets_s=[0.0],
                     revisit_period_s=tour.time_s)
