"""plan-survey: certified-coverage UAV survey planning, MAVLink missions, built-in simulator.

Python API: the whole pipeline in one call, or each stage alone (the stages' output types are
the next stages' inputs, see docs/architecture.md)::

    from plan_survey import load_terrain, plan_survey, write_plan, Camera, Multirotor, Limits
    terrain = load_terrain("examples/katoomba-700x900.geojson")
    plan = plan_survey(terrain, camera=Camera(fov_deg=90), vehicle=Multirotor(), uavs=2)
    plan.certificate.fraction_seen   # 1.0
    write_plan(plan, "plan-out")   # uav-<k>.plan/.waypoints, plan.geojson, plan.html, report.json

    # the same, stage by stage
    from plan_survey import (generate_vantage_set, certify_and_repair, plan_fleet,
                             repair_fleet, build_missions, certify_paths)
    vantage = generate_vantage_set(terrain, camera, limits)
    vantage, certificate = certify_and_repair(vantage, terrain, camera, limits)
    fleet = repair_fleet(plan_fleet(vantage, terrain, vehicle, limits, uavs=2), terrain,
                         vehicle, limits, vantage.points_m)
    missions = build_missions(fleet.tours, terrain, vehicle, limits)
    certify_paths(missions, terrain, vehicle, limits).certified

Every name below is the stage's own function or type (real signature and docstring), imported
on first use so that ``import plan_survey`` stays light.
"""
from importlib import import_module

from .version import __version__  # noqa: E402,F401

from .errors import CoverageNotCertified, InputError, LinkError, PlanSurveyError  # noqa: E402

#: public name -> the module (under plan_survey) that defines it
_LAZY = {
    # the models (pydantic: imported on first use, not by `plan-survey --help`)
    "Camera": "models", "Multirotor": "models", "FixedWing": "models", "Limits": "models",
    # loaders and writers (io)
    "load_terrain": "io.terrain_in", "write_plan": "io.report", "build_report": "io.report",
    # the pipeline and its stages
    "plan_survey": "pipeline", "generate_vantage_set": "pipeline",
    "certify_and_repair": "pipeline", "choose_certifier": "pipeline", "plan_fleet": "pipeline",
    "with_time_bounds": "pipeline", "repair_fleet": "mission.safety.repair",
    "build_missions": "mission.items", "certify_paths": "mission.safety.certificate",
    # records
    "SurveyPlan": "plan", "VantageSet": "mission.types", "CoverageCertificate": "mission.types",
    "Tour": "mission.types", "FleetPlan": "mission.types", "Mission": "mission.types",
    "MissionItem": "mission.types", "PathSafetyCertificate": "mission.safety.certificate",
    # stage interfaces
    "VantageGenerator": "mission.vantage", "CoverageCertifier": "mission.coverage",
    "TourPlanner": "mission.tours",
    # MAVLink and the simulator
    "upload_missions": "mavlink.link", "simulate_plan": "sim.fleet_runner",
}


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value   # once imported, a plain attribute
    return value


def __dir__():
    return sorted([*globals(), *_LAZY])


__all__ = [*_LAZY, "PlanSurveyError", "InputError", "CoverageNotCertified", "LinkError"]
