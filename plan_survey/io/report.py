"""report.json and the writing of a plan's output files (all or nothing)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Optional

import numpy as np

from ..mission.items import capture_points, capture_summary, launch_heading_deg
from ..mission.flight_time import mission_flight_time_s
from ..version import __version__
from .geojson_out import write_plan_geojson
from .html_map import write_html_map
from .output_dir import write_all
from .qgc_plan import write_plan as write_qgc_plan
from .wpl import write_wpl

if TYPE_CHECKING:
    from ..plan import SurveyPlan


def uav_file_names(uav_id: int, sortie: Optional[int] = None) -> list[str]:
    """uav-<k>.plan/.waypoints, or uav-<k>-sortie-<s>.* for one of a UAV's several flights."""
    stem = f"uav-{uav_id}" if sortie is None else f"uav-{uav_id}-sortie-{sortie}"
    return [f"{stem}.plan", f"{stem}.waypoints"]


def _mission_files(files: dict, mission) -> list[str]:
    key = (mission.uav_id, mission.sortie)
    if key in files:
        return files[key]
    if mission.sortie is None and mission.uav_id in files:
        return files[mission.uav_id]
    return uav_file_names(mission.uav_id, mission.sortie)


def sorties_report(plan: "SurveyPlan", files: dict) -> list[dict]:
    """report.json's ``sorties``: the schedule of flights (empty without an endurance)."""
    out = []
    for s in plan.fleet.sorties:
        m = plan.missions[s.tour]
        out.append({"uav": s.uav, "index": s.index, "start_s": round(float(s.start_s), 3),
                    "duration_s": round(float(s.duration_s), 3),
                    "energy_fraction": round(float(s.energy_fraction), 4),
                    "vantage_indices": [int(v) for v in s.vantage_indices],
                    # the launch point it flies from and back to (fleet.launch_points)
                    "home": int(s.home),
                    "files": _mission_files(files, m)})
    return out


def launch_points_report(plan: "SurveyPlan") -> dict:
    """With several ``role: home`` launch points: where they are and which aircraft flies
    from which (``uav_launch_points``: a UAV's launch point, or a list when it flies from
    several)."""
    t = plan.terrain
    pts = []
    for k, (x, y) in enumerate(t.launches_xy_m):
        lon, lat = t.frame.to_wgs84(x, y)
        pts.append({"home": k + 1, "lat_deg": round(float(lat), 7),
                    "lon_deg": round(float(lon), 7)})
    by_uav: dict[int, set] = {}
    for s in plan.fleet.sorties:
        by_uav.setdefault(int(s.uav), set()).add(int(s.home))
    return {"launch_points": pts,
            "uav_launch_points": [{"uav": u, "home": (min(hs) if len(hs) == 1
                                                      else sorted(hs))}
                                  for u, hs in sorted(by_uav.items())]}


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
                None if tour.time_lower_bound_s is None
                else round(float(tour.time_lower_bound_s), 3)),
            "item_count": len(mission.items),
            "photo_count": len(capture_points(mission)),
            "vantage_points_visited": len(tour.order),
            "path_repair": tour.path_repair,
            "launch_heading_deg": launch_heading_deg(mission),
            "files": _mission_files(files, mission),
        })
        if mission.sortie is not None:
            uavs[-1]["sortie"] = mission.sortie
    report = {
        "plan_survey_version": __version__,
        "terrain": plan.terrain.source,
        "area_m2": round(float(plan.terrain.area_m2), 3),
        "coverage_fraction": float(c.fraction_seen),
        "uncovered_area_m2": float(c.uncovered_area_m2),
        "certificate_method": c.method,
        "certificate_resolution_m": c.resolution_m,
        # δ when the certificate holds for every camera position within δ of each point
        "certificate_delta_robust_m": c.delta_robust_m,
        "vantage_point_count": len(v),
        "vantage_method": v.method,
        "altitude_m": {"min": float(np.min(v.alt_m)) if len(v) else None,
                       "max": float(np.max(v.alt_m)) if len(v) else None,
                       "reference": "AGL"},
        "mission_altitude_frame": plan.missions[0].alt_frame if plan.missions else None,
        "autopilot_flavour": plan.missions[0].flavour if plan.missions else None,
        "planning_time_s": round(float(plan.planning_time_s), 4),
        "seed": plan.seed,
        "vehicle": plan.vehicle.model_dump(),
        "camera": camera_report(plan),
        "capture": capture_summary(plan.missions),
        "limits": plan.limits.model_dump(),
        "fleet": {"mode": plan.fleet.mode,
                  "start_offsets_s": [round(float(t), 3) for t in plan.fleet.start_offsets_s],
                  "revisit_period_s": (None if plan.fleet.revisit_period_s is None
                                       else round(float(plan.fleet.revisit_period_s), 3))},
        "uavs": uavs,
    }
    tiling = (v.notes or {}).get("tiling")
    if tiling:   # a tiled plan (docs/tiling.md): its tiles and seam repair; one certificate
        report["tiling"] = {"tile_m": tiling["tile_m"], "margin_m": tiling["margin_m"],
                            "tile_count": len(tiling["tiles"]), "tiles": tiling["tiles"],
                            "seams": tiling["seams"],
                            "shared_lattice": tiling.get("shared_lattice")}
    if getattr(plan.vehicle, "endurance_s", None) is not None:
        report["sorties"] = sorties_report(plan, files)
        if len(plan.terrain.launches_xy_m) > 1:
            report["fleet"].update(launch_points_report(plan))
        report["schedule_makespan_s"] = (
            None if not plan.fleet.sorties else round(float(max(
                s.start_s + s.duration_s for s in plan.fleet.sorties)), 3))
        loop = plan.fleet.tours[0].continuous_loop if plan.fleet.tours else None
        if loop is not None:
            report["fleet"]["continuous_loop"] = {
                k: (round(v, 3) if isinstance(v, float) and v == v and abs(v) != float("inf")
                    else (None if isinstance(v, float) else v)) for k, v in loop.items()}
    if plan.notes.get("resume") is not None:
        report["resume"] = plan.notes["resume"]
    if plan.path_safety is not None:
        report["path_safety"] = plan.path_safety.as_report()
    if plan.flown is not None:
        report["flown"] = plan.flown
    return report


def _firmware(mission) -> int:
    from ..mavlink import enums as mav
    return (mav.MAV_AUTOPILOT_ARDUPILOTMEGA if mission.flavour == "ardupilot"
            else mav.MAV_AUTOPILOT_PX4)


def camera_report(plan: "SurveyPlan") -> dict:
    """The camera's parameters plus what the plan made of them: the footprint model it was
    planned with, its fields of view and the nadir GSD at the vantage altitudes."""
    cam, alt = plan.camera, np.asarray(plan.vantage.alt_m, float)
    rect = getattr(plan.vantage, "yaw_deg", None) is not None
    out = {**cam.model_dump(),
           "footprint_model": "rectangle" if rect else cam.footprint_model}
    if rect and len(plan.vantage):
        out["footprint_yaw_deg"] = round(float(plan.vantage.yaw_deg[0]), 6)
    if cam.is_rectangular:
        out.update({"hfov_deg": round(cam.hfov_deg, 4), "vfov_deg": round(cam.vfov_deg, 4),
                    "planned_fov_deg": round(cam.fov_deg, 4)})
        if len(alt):
            out["gsd_cm"] = {"min": round(cam.gsd_cm(float(alt.min())), 4),
                             "max": round(cam.gsd_cm(float(alt.max())), 4),
                             "reference": "nadir, at the vantage altitudes AGL"}
    return out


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
    files: dict = {}
    for m in plan.missions:
        plan_name, wpl_name = uav_file_names(m.uav_id, m.sortie)
        writers[plan_name] = lambda p, m=m: write_qgc_plan(m, p, fence_polygons=fence,
                                                           firmware_type=_firmware(m))
        writers[wpl_name] = lambda p, m=m: write_wpl(m, p)
        files[(m.uav_id, m.sortie)] = [plan_name, wpl_name]
    writers["plan.geojson"] = lambda p: write_plan_geojson(p, t, plan.vantage, plan.fleet.tours,
                                                           missions=plan.missions)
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
