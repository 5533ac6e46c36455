"""Stage outputs of the pipeline, each the next stage's input.

VantageSet ──certify──▶ CoverageCertificate; VantageSet + vehicle ──tours──▶ Tour(s) ──fleet──▶
FleetPlan ──items──▶ Mission. Coordinates are in the terrain's local frame (x east, y north,
metres); altitudes ``alt_m`` are above the ground beneath the point (AGL) unless a name says
otherwise.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

if TYPE_CHECKING:
    from ..terrain.model import Terrain


class PlannerStatus(enum.Enum):
    """What a planner achieved (after OMPL): never a silent guess."""

    EXACT = "exact"              # meets every constraint it was asked to meet
    APPROXIMATE = "approximate"  # feasible, but a stated constraint was relaxed or unproven
    INFEASIBLE = "infeasible"    # no plan meeting the constraints was found

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class VantageSet:
    """Camera vantage points: ``xy_m`` (n, 2) local frame, ``alt_m`` (n,) AGL.

    ``footprint_radius_m`` (n,) is the flat-ground footprint radius R = alt·tan(α/2).
    ``method`` names the generator; ``notes`` says what it did (search size, repairs).
    """

    xy_m: np.ndarray
    alt_m: np.ndarray
    footprint_radius_m: np.ndarray
    method: str
    status: PlannerStatus = PlannerStatus.EXACT
    notes: dict = field(default_factory=dict)
    #: (n,) yaw of each footprint, compass degrees (rectangle footprints); None for disks
    yaw_deg: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        n = len(self.xy_m)
        assert self.xy_m.shape == (n, 2), self.xy_m.shape
        assert self.alt_m.shape == (n,) and self.footprint_radius_m.shape == (n,)
        assert self.yaw_deg is None or np.shape(self.yaw_deg) == (n,)

    def __len__(self) -> int:
        return len(self.xy_m)

    @property
    def points_m(self) -> np.ndarray:
        """(n, 3) array x, y, alt_m (AGL)."""
        return np.column_stack([self.xy_m, self.alt_m])


@dataclass(frozen=True)
class CoverageCertificate:
    """Independent proof of coverage: the fraction of the area seen, and what is not seen.

    ``uncovered`` is a shapely geometry (exact method) or None; ``method`` names how it
    was computed (``exact-disk-union`` on flat ground, ``raster-los`` with occlusions).
    """

    fraction_seen: float
    uncovered_area_m2: float
    area_m2: float
    method: str
    uncovered: object = None
    resolution_m: Optional[float] = None
    #: δ (m) when the certificate was checked for every camera position within δ of each
    #: vantage point (δ-robust); None when it holds at the vantage points only
    delta_robust_m: Optional[float] = None

    @property
    def certified(self) -> bool:
        return self.uncovered_area_m2 <= 0.0 and self.fraction_seen >= 1.0


@dataclass(frozen=True)
class TourWaypoint:
    """One point the autopilot is sent to: local x/y (m), AGL altitude (m).

    ``vantage_index`` is the vantage point this waypoint serves (None for a shaping point on
    a curve); ``speed_m_s`` is the commanded speed on the leg INTO this waypoint (None:
    unchanged), so the mission puts its DO_CHANGE_SPEED just before this NAV_WAYPOINT.
    ``pass_lead``: the start or end of a straight lead into or out of a vantage point (a
    fixed wing's rectangle plan: the camera faces the heading), which the path repair keeps.
    """

    x_m: float
    y_m: float
    alt_m: float
    vantage_index: Optional[int] = None
    speed_m_s: Optional[float] = None
    acceptance_radius_m: Optional[float] = None
    pass_lead: bool = False


@dataclass(frozen=True)
class LoopSlot:
    """Where one UAV of a shared loop joins it (set by mission/fleet.py; read by the fleet
    runner and shown to crews).

    ``deploy_rank``: take-off order (0 first). ``hold_at_waypoint_index``: the tour waypoint
    (the mission's j-th NAV_WAYPOINT) the UAV holds at until the synchronised start; None:
    the top of its take-off climb. ``lap_waypoint_range``: [first, end) tour waypoints of the
    lap (what precedes is the transit in, what follows the transit out).
    """

    deploy_rank: int
    hold_at_waypoint_index: Optional[int] = None
    lap_waypoint_range: Optional[tuple[int, int]] = None


@dataclass(frozen=True)
class Tour:
    """A closed tour from home back to home.

    "Home" for a planner is ``home_m`` = (x, y, alt AGL) above the launch point at the
    altitude the take-off climbs to; take-off and landing are mission items, not tour.

    ``path_m`` (k, 3) samples the flown path (x, y, alt AGL) densely enough to check it;
    ``waypoints`` is what becomes NAV_WAYPOINTs; ``order`` the vantage indices in visit
    order; ``length_m`` and ``time_s`` are the planner's estimates for the vehicle.

    Typed fields other stages read: ``loop_slot`` (shared loops), ``time_lower_bound_s``
    (no tour from home through the same δ-balls can be faster; the pipeline's bound stage),
    ``path_repair`` (what the path repair did, as report.json shows it), and for a fixed wing
    ``take_off_top_m``: the end (x, y, alt AGL there) of its straight climb-out from the launch
    point, where the tour starts and ends; its mission's NAV_TAKEOFF is placed there and the
    mission ends with a NAV_LAND at the launch point, glided to straight from the tour's last
    waypoint (this point again, reached heading home). ``notes`` holds a planner's own
    diagnostics, which no other stage reads.
    """

    path_m: np.ndarray
    waypoints: Sequence[TourWaypoint]
    order: Sequence[int]
    length_m: float
    time_s: float
    planner: str
    status: PlannerStatus = PlannerStatus.EXACT
    notes: dict = field(default_factory=dict)
    loop_slot: Optional[LoopSlot] = None
    time_lower_bound_s: Optional[float] = None
    path_repair: Optional[dict] = None
    take_off_top_m: Optional[np.ndarray] = None
    #: the launch point (x, y) this tour takes off from and returns to when not the
    #: terrain's home (a sortie from another ``role: home`` point; mission/sorties.py)
    launch_xy_m: Optional[tuple] = None
    #: the aircraft (0-based) the fleet or sortie stage gave this tour; None: the tour's
    #: position in the fleet
    uav_index: Optional[int] = None
    #: 1-based number of this sortie among its aircraft's sorties; None: it flies one
    sortie_number: Optional[int] = None
    #: a shared loop under an endurance: how many aircraft keep it flown continuously
    #: (``pipeline.with_sorties``; keys ``aircraft``, ``loop_s``, ``usable_s``, ...)
    continuous_loop: Optional[dict] = None


@dataclass(frozen=True)
class Sortie:
    """One flight of one aircraft in a schedule of sorties (mission/sorties.py).

    ``uav`` and ``index`` count from 1; ``tour`` indexes ``FleetPlan.tours`` (and the
    missions); ``start_s`` is when it takes off, from the start of the schedule (each
    aircraft flies its sorties back to back with a battery swap between two);
    ``duration_s`` its whole-flight time from its written items; ``energy_fraction`` the
    share of a full battery it uses; ``vantage_indices`` the vantage points it visits;
    ``home`` the launch point it flies from and back to (1: the terrain's home, k: its k-th
    ``role: home`` point, ``Terrain.launches_xy_m``)."""

    uav: int
    index: int
    tour: int
    start_s: float
    duration_s: float
    energy_fraction: float
    vantage_indices: tuple = ()
    home: int = 1


@dataclass(frozen=True)
class FleetPlan:
    """One tour per UAV. ``mode`` is ``single``, ``shared-loop``, ``partition`` or ``per-area``.

    For ``shared-loop`` every tour is the same loop rotated; ``start_offsets_s[k]`` is UAV k's
    time offset along the loop and ``revisit_period_s`` the longest gap between two views of
    any vantage point.
    """

    tours: Sequence[Tour]
    mode: str
    start_offsets_s: Sequence[float] = ()
    revisit_period_s: Optional[float] = None
    #: with an endurance: the flights, one per tour (empty: each tour is one UAV's flight)
    sorties: Sequence[Sortie] = ()


@dataclass(frozen=True)
class MissionItem:
    """A MAVLink mission item as in MISSION_ITEM_INT, with lat/lon in degrees.

    ``frame`` and ``command`` are MAVLink enum values; ``z_m`` is in the frame's reference
    (relative to home for GLOBAL_RELATIVE_ALT_INT, AMSL for GLOBAL_INT).
    """

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    z_m: float = 0.0
    current: int = 0
    autocontinue: int = 1


@dataclass(frozen=True)
class Mission:
    """A vehicle's mission: items (seq from 0, no home item), home, vehicle kind, speeds."""

    uav_id: int
    items: Sequence[MissionItem]
    home_lat_deg: float
    home_lon_deg: float
    home_amsl_m: float
    vehicle_kind: str
    cruise_speed_m_s: float
    hover_speed_m_s: float
    alt_frame: str = "relative"
    #: whether ``home_amsl_m`` is the real ground altitude (from a DEM or the Terrain's
    #: stated ground level) or the 0 m placeholder of terrain loaded without one
    home_amsl_known: bool = True
    #: autopilot the items are written for ("px4" or "ardupilot": the gimbal command differs)
    flavour: str = "px4"
    #: the flight's number among its UAV's sorties (from 1); None: the UAV's only flight
    sortie: Optional[int] = None


def home_pose_m(terrain: Terrain, vantage: VantageSet, launch_xy_m=None) -> np.ndarray:
    """The point above the launch point (default: home) that the take-off climbs to
    (x, y, alt AGL): the lowest vantage altitude, so the first leg never descends below
    the survey band."""
    alt = float(np.min(vantage.alt_m)) if len(vantage) else 0.0
    x, y = terrain.home_xy_m if launch_xy_m is None else launch_xy_m
    return np.array([float(x), float(y), alt])
