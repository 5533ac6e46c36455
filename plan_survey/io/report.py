"""report.json and the writing of a plan's output files (all or nothing)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Optional

import numpy as np

from ..mission.flight_time import mission_flight_time_s
from ..version import __version__
from .geojson_out import write_plan_geojson
from .html_map import write_html_map
from .output_dir import write_all
from .qgc_plan import write_plan as write_qgc_plan
from .wpl import write_wpl

if TYPE_CHECKING:
    from ..plan import SurveyPlan


def uav_file_names(uav_id: int) -> list[str]:
    return [f"uav-{uav_id}.plan", f"uav-{uav_id}.waypoints"]


def build_report(plan: "SurveyPlan", files: Optional[dict[int, list[str]]] = None) -> dict:
    """The report.json document (keys per DESIGN.md, plus what a reviewer needs); ``files``
    names each UAV's written files (default: the standard names)."""
    files = files or {}
    v, c = plan.vantage, plan.certificate
    uavs = []
    for tour, mission in zip(plan.fleet.tours, plan.missions):
        uavs.append({
            "id": mission.uav_id,
            "planner": tour.planner,
            "status": str(tour.status),
            "path_length_m": round(float(tour.length_m), 3),
            "mission_time_s": round(float(tour.time_s), 3),
            # the whole flight from the written items: take-off, legs, return, landing
            "flight_time_s": round(mission_flight_time_s(mission, plan.terrain,
                                                         plan.vehicle), 3),
            # no tour through the same δ-balls is faster (multirotor, one UAV or partition)
            "mission_time_lower_bound_s": (
                None if tour.notes.get("mission_time_lower_bound_s") is None
                else round(float(tour.notes["mission_time_lower_bound_s"]), 3)),
            "item_count": len(mission.items),
            "vantage_points_visited": len(tour.order),
            "path_repair": tour.notes.get("path_repair"),
            "files": files.get(mission.uav_id, uav_file_names(mission.uav_id)),
        })
    report = {
        "plan_survey_version": __version__,
        "terrain": plan.terrain.source,
        "area_m2": round(float(plan.terrain.area_m2), 3),
        "coverage_fraction": float(c.fraction_seen),
        "uncovered_area_m2": float(c.uncovered_area_m2),
        "certificate_method": c.method,
        "certificate_resolution_m": c.resolution_m,
        "vantage_point_count": len(v),
        "vantage_method": v.method,
        "altitude_m": {"min": float(np.min(v.alt_m)) if len(v) else None,
                       "max": float(np.max(v.alt_m)) if len(v) else None,
                       "reference": "AGL"},
        "mission_altitude_frame": plan.missions[0].alt_frame if plan.missions else None,
        "planning_time_s": round(float(plan.planning_time_s), 4),
        "seed": plan.seed,
        "vehicle": plan.vehicle.model_dump(),
        "camera": plan.camera.model_dump(),
        "limits": plan.limits.model_dump(),
        "fleet": {"mode": plan.fleet.mode,
                  "start_offsets_s": [round(float(t), 3) for t in plan.fleet.start_offsets_s],
                  "revisit_period_s": (None if plan.fleet.revisit_period_s is None
                                       else round(float(plan.fleet.revisit_period_s), 3))},
        "uavs": uavs,
    }
    if plan.path_safety is not None:
        report["path_safety"] = plan.path_safety.as_report()
    if plan.flown is not None:
        report["flown"] = plan.flown
    return report


def write_plan_files(plan: "SurveyPlan", directory: Path,
                     extra: Optional[Mapping[str, Callable[[Path], None]]] = None) -> list[Path]:
    """uav-<k>.plan, uav-<k>.waypoints per UAV, plan.geojson, plan.html, the ``extra`` files
    (name -> writer, e.g. plan.png) and report.json, replacing ``directory`` as a whole
    (:func:`.output_dir.write_all`; InputError if it holds anything but an older plan)."""
    t = plan.terrain
    fence = []
    for zone in t.no_fly:
        xs, ys = zone.exterior.coords.xy
        lon, lat = t.frame.to_wgs84(np.asarray(xs), np.asarray(ys))
        fence.append(list(zip(np.asarray(lat).tolist(), np.asarray(lon).tolist())))
    writers = {}
    files: dict[int, list[str]] = {}
    for m in plan.missions:
        plan_name, wpl_name = uav_file_names(m.uav_id)
        writers[plan_name] = lambda p, m=m: write_qgc_plan(m, p, fence_polygons=fence)
        writers[wpl_name] = lambda p, m=m: write_wpl(m, p)
        files[m.uav_id] = [plan_name, wpl_name]
    writers["plan.geojson"] = lambda p: write_plan_geojson(p, t, plan.vantage, plan.fleet.tours)
    writers["plan.html"] = lambda p: write_html_map(plan, p)  # offline interactive map
    writers.update(extra or {})
    report = build_report(plan, files)
    # what this directory holds, so that the next write recognises all of it as a plan's
    report["output_files"] = sorted([*writers, "report.json"])
    writers["report.json"] = lambda p: Path(p).write_text(json.dumps(report, indent=2) + "\n")
    return write_all(directory, writers)


def write_plan(plan: "SurveyPlan", directory: str | Path,
               extra: Optional[Mapping[str, Callable[[Path], None]]] = None) -> list[Path]:
    """Write uav-<k>.plan, uav-<k>.waypoints, plan.geojson, plan.html and report.json into
    ``directory``, all or nothing (:func:`write_plan_files`); the public entry
    ``plan_survey.write_plan``."""
    return write_plan_files(plan, Path(directory), extra=extra)
