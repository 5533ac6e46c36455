"""plan-survey: certified-coverage UAV survey planning, MAVLink missions, built-in simulator.

Python API (every stage is also callable alone, see ``plan_survey.pipeline``)::

    from plan_survey import load_terrain, plan_survey, Camera, Multirotor, Limits
    terrain = load_terrain("examples/katoomba-700x900.geojson")
    plan = plan_survey(terrain, camera=Camera(fov_deg=90), vehicle=Multirotor(), uavs=2)
    plan.certificate.fraction_seen   # 1.0
    plan.write("plan-out")
"""
__version__ = "0.1.0"

from .errors import CoverageNotCertified, InputError, LinkError, PlanSurveyError  # noqa: E402
from .models import Camera, FixedWing, Limits, Multirotor  # noqa: E402


def load_terrain(path, *, force: bool = False, dem_path=None):
    """Read a terrain GeoJSON (and optional DEM) into a Terrain in a local metric frame."""
    from .io.geojson_in import load_terrain as _load
    return _load(path, force=force, dem_path=dem_path)


def plan_survey(terrain, **kwargs):
    """Plan a certified survey; see :func:`plan_survey.pipeline.plan_survey`."""
    from .pipeline import plan_survey as _plan
    return _plan(terrain, **kwargs)


__all__ = ["load_terrain", "plan_survey", "Camera", "Multirotor", "FixedWing", "Limits",
           "PlanSurveyError", "InputError", "CoverageNotCertified", "LinkError"]
