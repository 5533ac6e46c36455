"""Tours stage: planner registry and dispatcher (strategy per vehicle kind).

A planner is ``plan(points_m (n, 3) x/y/alt AGL, home_m (3,), vehicle, limits, *, seed) -> Tour``;
``home_m`` is the point above the launch point at the take-off altitude. The fleet stage
(mission/fleet.py) turns one tour, or one per part, into a FleetPlan.
"""
from __future__ import annotations

import numpy as np

from ...errors import InputError
from ...models import FixedWing, Limits, Multirotor, Vehicle
from .etsp import solve_etsp, tour_length_m
from ..types import PlannerStatus, Tour, TourWaypoint
from . import TourPlanner

Planner = TourPlanner   # the name the registry's callers use


def __getattr__(name):
    """velocity's ``rest_to_rest_time_s`` and ``straight_leg_time_s``, re-exported here,
    imported on first use: velocity loads numba (~0.3 s of every start-up otherwise)."""
    if name in ("rest_to_rest_time_s", "straight_leg_time_s"):
        from .multirotor import velocity
        return getattr(velocity, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def stop_and_go_time_s(path_m: np.ndarray, vehicle: Multirotor) -> float:
    """Mission time for a multirotor that stops at every vertex of ``path_m`` (k, 3): each
    straight leg from rest to rest under the separate horizontal and vertical limits."""
    from .multirotor.velocity import straight_leg_time_s  # numba: imported when a run needs it
    p = np.asarray(path_m, float)
    return float(sum(straight_leg_time_s(a, b, vehicle) for a, b in zip(p[:-1], p[1:])))


def plan_etsp_waypoints(points_m: np.ndarray, home_m: np.ndarray, vehicle: Vehicle,
                        limits: Limits, *, seed: int = 0) -> Tour:
    """Straight legs from home through every vantage point in a short Euclidean TSP order.

    Each vantage point is a NAV_WAYPOINT with acceptance radius δ. Time: stop-and-go for a
    multirotor, length/speed otherwise. ``seed`` is unused (the order is deterministic).
    """
    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float).reshape(3)
    nodes = np.vstack([home, pts])
    order = solve_etsp(nodes[:, :2], start=0)
    visit = [i - 1 for i in order[1:]]
    path = np.vstack([home, pts[visit], home]) if visit else np.vstack([home, home])
    length = tour_length_m(path, range(len(path)), closed=False)
    if isinstance(vehicle, Multirotor):
        time_s = stop_and_go_time_s(path, vehicle)
    else:
        time_s = length / vehicle.cruise_speed_m_s
    waypoints = [TourWaypoint(x_m=float(pts[i, 0]), y_m=float(pts[i, 1]), alt_m=float(pts[i, 2]),
                              vantage_index=int(i), acceptance_radius_m=limits.delta_m)
                 for i in visit]
    return Tour(path_m=path, waypoints=waypoints, order=visit, length_m=length, time_s=time_s,
                planner="etsp", status=PlannerStatus.EXACT)


MULTIROTOR_PLANNERS: dict[str, Planner] = {"etsp": plan_etsp_waypoints}


def _fixed_wing_planners() -> dict[str, Planner]:
    from .fixedwing import planners as fixed_wing  # lazy: numba kernels compile on first use
    return {**fixed_wing.FIXED_WING_PLANNERS, "auto": fixed_wing.plan_auto}


def _multirotor_planners() -> dict[str, Planner]:
    from .multirotor import som
    return {**MULTIROTOR_PLANNERS, "som": som.plan_som, "tos": som.plan_tos}


def available_planners(vehicle: Vehicle) -> dict[str, Planner]:
    """The planners this build offers for the vehicle kind (name -> function)."""
    return _fixed_wing_planners() if isinstance(vehicle, FixedWing) else _multirotor_planners()


def default_planner_name(vehicle: Vehicle) -> str:
    planners = available_planners(vehicle)
    if isinstance(vehicle, FixedWing):
        return "auto" if "auto" in planners else "csa"
    return "som" if "som" in planners else "etsp"


def resolve_planner(vehicle: Vehicle, name: str) -> tuple[str, Planner]:
    """Map a CLI/API planner name to a function, or raise InputError naming the choices."""
    planners = available_planners(vehicle)
    chosen = default_planner_name(vehicle) if name == "auto" and "auto" not in planners else name
    if chosen not in planners:
        raise InputError("planner", f"planner '{name}' is not available for a {vehicle.kind}; "
                                      f"choose from {', '.join(sorted(planners)) or 'none'}")
    return chosen, planners[chosen]
