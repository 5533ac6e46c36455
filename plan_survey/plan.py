"""SurveyPlan: the plain record of everything planned for a terrain.

It sits above the stages it collects (terrain, mission) and below the pipeline that fills
it; writing and reporting a plan live in io (:func:`plan_survey.io.report.write_plan`,
:func:`plan_survey.io.report.build_report`), so the record imports no io.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from .models import Camera, Limits, Vehicle
from .mission.safety.certificate import PathSafetyCertificate
from .mission.types import CoverageCertificate, FleetPlan, Mission, VantageSet
from .terrain.model import Terrain


@dataclass
class SurveyPlan:
    """Everything planned for a terrain: vantage set with its certificate, tours, missions."""

    terrain: Terrain
    camera: Camera
    vehicle: Vehicle
    limits: Limits
    vantage: VantageSet
    certificate: CoverageCertificate
    fleet: FleetPlan
    missions: list[Mission]
    planning_time_s: float
    seed: int = 0
    flown: Optional[dict] = None
    notes: dict = field(default_factory=dict)
    path_safety: Optional[PathSafetyCertificate] = None

    @property
    def tours(self):
        return list(self.fleet.tours)
