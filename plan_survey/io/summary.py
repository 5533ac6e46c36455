"""Human-readable summaries for stdout: of a plan after planning, and (``inspect``) of a file.

Plain text, aligned columns, units in every heading; no colours (it may go to a log).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from ..mission.items import launch_heading_deg

if TYPE_CHECKING:
    from ..plan import SurveyPlan


def table(header: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ",
          right: Sequence[int] = ()) -> list[str]:
    """Rows as aligned text lines; columns whose index is in ``right`` align right."""
    cols = [list(map(str, header))] + [list(map(str, r)) for r in rows]
    widths = [max(len(r[k]) for r in cols) for k in range(len(header))]

    def fmt(r):
        cells = [c.rjust(w) if k in right else c.ljust(w)
                 for k, (c, w) in enumerate(zip(r, widths))]
        return (indent + "  ".join(cells)).rstrip()
    return [fmt(r) for r in cols]


def _files_line(written: Sequence[Path]) -> list[str]:
    if not written:
        return []
    paths = [Path(p) for p in written]
    parents = {p.parent for p in paths}
    if len(parents) == 1:
        where = next(iter(parents))
        return [f"  files         {len(paths)} in {where}{os.sep}: "
                + ", ".join(p.name for p in paths)]
    return ["  files         " + ", ".join(str(p) for p in paths)]


def low_waypoint_warnings(plan: "SurveyPlan") -> list[str]:
    """A line per UAV whose waypoints go below the lowest survey altitude (--min-alt, AGL):
    crews should see that before they fly (e.g. a transit over rising ground)."""
    floor = float(plan.limits.min_alt_m)
    out = []
    for tour, m in zip(plan.fleet.tours, plan.missions):
        low = [w.alt_m for w in tour.waypoints if w.alt_m < floor - 1e-6]
        if low:
            out.append(f"  WARNING       uav-{m.uav_id}: {len(low)} waypoint(s) below --min-alt "
                       f"{floor:g} m AGL (lowest {min(low):.1f} m AGL)")
    return out


def camera_line(plan: "SurveyPlan") -> str:
    """The camera and the footprint model it is planned with (never more than that)."""
    cam, alt = plan.camera, np.asarray(plan.vantage.alt_m, float)
    if not cam.is_rectangular:
        return f"  camera        cone {cam.fov_deg:g}° (footprint model: cone)"
    gsd = ""
    if len(alt):
        lo, hi = cam.gsd_cm(float(alt.min())), cam.gsd_cm(float(alt.max()))
        gsd = (f", GSD {lo:.2f} cm/px" if abs(hi - lo) < 0.005
               else f", GSD {lo:.2f}–{hi:.2f} cm/px") + " at nadir"
    model = (f"footprint model: rectangle, yaw {float(plan.vantage.yaw_deg[0]):.1f}°"
             if getattr(plan.vantage, "yaw_deg", None) is not None and len(plan.vantage)
             else f"footprint model: inscribed cone, {cam.fov_deg:.1f}°")
    return (f"  camera        {cam.name or 'rectangular'} {cam.hfov_deg:.1f}°×{cam.vfov_deg:.1f}°"
            f"{gsd} ({model})")


def capture_line(plan: "SurveyPlan") -> str:
    from ..mission.items import capture_summary
    cap = capture_summary(plan.missions)
    if cap["mode"] == "photo":
        return (f"  photos        {cap['photo_count']} (one IMAGE_START_CAPTURE at each vantage "
                "waypoint, gimbal pointed down first)")
    if cap["mode"] == "video":
        return "  video         recorded from the first vantage point to the last"
    return "  camera items  none (--capture none): the missions take no pictures"


def sortie_lines(plan: "SurveyPlan") -> list[str]:
    """The schedule of sorties (one line per UAV) and, for a shared loop with an endurance,
    how many aircraft keep it flown."""
    out = []
    by_uav: dict[int, list] = {}
    for s in plan.fleet.sorties:
        by_uav.setdefault(s.uav, []).append(s)
    if by_uav:
        usable = plan.vehicle.usable_endurance_s
        out.append(f"  sorties       {len(plan.fleet.sorties)} flight(s) within "
                   f"{usable / 60.0:.1f} min usable endurance, makespan "
                   f"{max(s.start_s + s.duration_s for s in plan.fleet.sorties) / 60.0:.1f} min")
        several = len(plan.terrain.launches_xy_m) > 1
        for uav, ss in sorted(by_uav.items()):
            parts = ", ".join(f"{s.index}: {s.start_s / 60.0:.1f}+{s.duration_s / 60.0:.1f} min "
                              f"{100.0 * s.energy_fraction:.0f} %"
                              + (f" from home {s.home}" if several else "") for s in ss)
            out.append(f"    uav-{uav}     {parts}")
    loop = plan.fleet.tours[0].continuous_loop if plan.fleet.tours else None
    if loop is not None:
        need = loop["aircraft"]
        out.append("  endurance     " + (
            f"{need} aircraft keep the {loop['slots']} loop position(s) flown continuously "
            f"(swap {loop['swap_s'] / 60.0:.1f} min)" if need is not None else
            "one battery cannot reach the loop and return: no continuous loop"))
    return out


def plan_summary(plan: "SurveyPlan", written: Sequence[Path] = (),
                 uploaded_to: Optional[Sequence[str]] = None) -> str:
    """What was planned: area, vantage points, altitude range, coverage, per UAV length, time,
    items and altitude range, then the files written."""
    from ..mission.flight_time import mission_flight_time_s

    t, v, c = plan.terrain, plan.vantage, plan.certificate
    alt = (f"{np.min(v.alt_m):.1f}–{np.max(v.alt_m):.1f} m AGL" if len(v) else "–")
    parts = len(t.areas)
    extras = []
    if t.obstacles:
        extras.append(f"{len(t.obstacles)} obstacle(s)")
    if t.no_fly:
        extras.append(f"{len(t.no_fly)} no-fly zone(s)")
    if not t.is_flat:
        extras.append("DEM")
    lines = [
        f"plan-survey: {Path(str(t.source)).name}",
        f"  area          {t.area_m2 / 1e6:.4f} km² in {parts} part{'s' if parts != 1 else ''}"
        + (f" ({', '.join(extras)})" if extras else ""),
        f"  vantage       {len(v)} points ({v.method}), altitude {alt}",
        camera_line(plan),
        capture_line(plan),
        f"  coverage      {100.0 * c.fraction_seen:.4f} % "
        + ("certified" if c.certified else "NOT certified") + f" ({c.method}"
        + (f", {c.resolution_m:g} m cells" if c.resolution_m else "")
        + (f", δ-robust: from anywhere within {c.delta_robust_m:g} m of each point"
           if c.delta_robust_m else ", at the vantage points only") + ")",
    ]
    tiling = (v.notes or {}).get("tiling")
    if tiling:   # docs/tiling.md: the certificate above is the whole area's
        seams = tiling.get("seams", {})
        lines.append(f"  tiles         {len(tiling['tiles'])} of {tiling['tile_m'] / 1000:g} km "
                     f"on Dask, one certificate for the whole area; seams: "
                     f"{seams.get('added', 0)} point(s) added, "
                     f"{seams.get('pruned', 0) + seams.get('seam_pruned', 0)} pruned")
    ps = plan.path_safety
    if ps is not None:
        worst = ps.worst_leg or {}
        where = (f", closest on uav-{worst['uav']} leg {worst['index']} ({worst['kind']})"
                 if worst else "")
        lines.append(
            "  flight path   " + ("certified safe" if ps.certified else "NOT certified safe")
            + f": {ps.legs_checked} legs checked, min clearance {ps.min_clearance_m:.1f} m"
            + f" (c2 {ps.clearance_m:g} m, corridor ±{ps.corridor_half_width_m:.1f} m){where}")
        repaired = [t.path_repair for t in plan.fleet.tours if t.path_repair is not None]
        if repaired:
            climbs = sum(r["climbs"] for r in repaired)
            detours = sum(r["detours"] for r in repaired)
            added = sum(r["added_time_s"] for r in repaired)
            lines.append(f"  safe paths    {climbs} climb(s), {detours} detour(s) around obstacles "
                         f"or no-fly zones, +{added:.0f} s")
    rows = []
    for tour, m in zip(plan.fleet.tours, plan.missions):
        alts = [w.alt_m for w in tour.waypoints]
        label = f"uav-{m.uav_id}" + (f" sortie {m.sortie}" if m.sortie is not None else "")
        rows.append([label, f"{tour.planner} ({tour.status})",
                     f"{tour.length_m:,.0f}", f"{tour.time_s / 60.0:.1f}",
                     f"{mission_flight_time_s(m, plan.terrain, plan.vehicle) / 60.0:.1f}",
                     str(len(m.items)),
                     f"{min(alts):.1f}–{max(alts):.1f}" if alts else "–"])
    # tour time (between the points above home) and the whole flight from the items
    lines += table(["UAV", "planner", "length m", "tour min", "flight min", "items",
                    "alt m AGL"], rows, right=(2, 3, 4, 5))
    lines += low_waypoint_warnings(plan)
    launches = [(m.uav_id, launch_heading_deg(m)) for m in plan.missions]
    if any(h is not None for _, h in launches):
        lines.append("  launch        " + ", ".join(
            f"uav-{k} on {h:.0f}° true" for k, h in launches if h is not None)
            + " (straight climb-out; the landing glide retraces it)")
    lines += sortie_lines(plan)
    if plan.fleet.mode == "shared-loop" and plan.fleet.revisit_period_s:
        lines.append(f"  shared loop   revisit period {plan.fleet.revisit_period_s:.0f} s")
    if plan.flown:
        f = plan.flown
        sep = f.get("min_separation_m")  # None for a single UAV
        sep_text = "–" if sep is None else f"{sep:.1f} m"
        basis = (f" from {f.get('nadir_photos', 0)} photos" if f.get("coverage_basis") == "photos"
                 else " from the video" if f.get("coverage_basis") == "video" else "")
        if f.get("photo_yaw_error_deg_max") is not None:
            basis += f" at their headings (yaw within {f['photo_yaw_error_deg_max']:.2f}°)"
        track = ("" if f.get("track_coverage_fraction") is None else
                 f" (track {100.0 * f['track_coverage_fraction']:.4f} %)")
        lines.append(f"  flown         coverage {100.0 * f.get('coverage_fraction', 0):.4f} %"
                     f"{basis}{track}, "
                     f"min separation {sep_text}, "
                     f"{(f.get('mission_time_s') or 0) / 60.0:.1f} min")
        fps = f.get("path_safety")
        if fps:
            lines.append("  flown path    " + ("safe" if fps.get("certified") else "NOT safe")
                         + f": min clearance {fps.get('min_clearance_m')} m"
                         + (f", {fps.get('unsafe_samples')} unsafe samples"
                            if fps.get("unsafe_samples") else ""))
    if uploaded_to:
        lines.append("  uploaded      and verified: " + ", ".join(uploaded_to))
    lines.append(f"  planned in    {plan.planning_time_s:.2f} s")
    lines += _files_line(written)
    return "\n".join(lines)
