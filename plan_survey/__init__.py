"""plan-survey: certified-coverage UAV survey planning, MAVLink missions, built-in simulator.

Python API (every stage is also callable alone, see ``plan_survey.pipeline``)::

    from plan_survey import load_terrain, plan_survey, write_plan, Camera, Multirotor, Limits
    terrain = load_terrain("examples/katoomba-700x900.geojson")
    plan = plan_survey(terrain, camera=Camera(fov_deg=90), vehicle=Multirotor(), uavs=2)
    plan.certificate.fraction_seen   # 1.0
    write_plan(plan, "plan-out")   # uav-<k>.plan/.waypoints, plan.geojson, plan.html, report.json
"""
from .version import __version__  # noqa: E402,F401

from .errors import CoverageNotCertified, InputError, LinkError, PlanSurveyError  # noqa: E402
from .models import Camera, FixedWing, Limits, Multirotor  # noqa: E402


def __getattr__(name):
    # SurveyPlan on demand: importing the package stays light (no numpy/shapely until used)
    if name == "SurveyPlan":
        from .plan import SurveyPlan
        return SurveyPlan
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def load_terrain(path, *, force: bool = False, dem_path=None, role_field: str = "role",
                 height_field: str = "height_m", obstacles=(), no_fly=()):
    """Read a terrain file (GeoJSON, KML/KMZ, shapefile, GeoPackage; any CRS), extra
    ``obstacles`` / ``no_fly`` files and an optional DEM into a Terrain in a local metric
    frame; see :func:`plan_survey.io.terrain_in.load_terrain`."""
    from .io.terrain_in import load_terrain as _load
    return _load(path, force=force, dem_path=dem_path, role_field=role_field,
                 height_field=height_field, obstacles=obstacles, no_fly=no_fly)


def plan_survey(terrain, **kwargs):
    """Plan a certified survey; see :func:`plan_survey.pipeline.plan_survey`."""
    from .pipeline import plan_survey as _plan
    return _plan(terrain, **kwargs)


def write_plan(plan, directory, **kwargs):
    """Write a plan's files into ``directory``, all or nothing; see
    :func:`plan_survey.io.report.write_plan`."""
    from .io.report import write_plan as _write
    return _write(plan, directory, **kwargs)


def build_report(plan, files=None):
    """The report.json document of a plan; see :func:`plan_survey.io.report.build_report`."""
    from .io.report import build_report as _build
    return _build(plan, files)


__all__ = ["load_terrain", "plan_survey", "write_plan", "build_report", "SurveyPlan", "Camera",
           "Multirotor", "FixedWing", "Limits", "PlanSurveyError", "InputError",
           "CoverageNotCertified", "LinkError"]
