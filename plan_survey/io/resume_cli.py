"""``plan-survey resume PLAN_DIR (--done-until INDEX | --from-log FILE)``: plan the rest of a
survey after an aborted flight.

What was seen is taken from the flight: ``--done-until INDEX`` — the last mission item the
UAV reached (the Mission's numbering, without ArduPilot's home, as ``inspect`` shows it) of
``uav-K`` (``--uav``, 1) or of its sortie ``--sortie S``: every vantage point served by a
NAV_WAYPOINT up to it is done; ``--from-log FILE`` — a MAVLink telemetry log (tlog) of the
flight: every vantage point the logged GLOBAL_POSITION_INT track passed within δ of (in 3-D)
is done. The rest are the aborted flight's other vantage points (with ``--from-log``, and
for a plan of one UAV and one flight, every vantage point not seen); they are planned with
the plan's own vehicle, camera, limits and seed (read from its report.json, vantage points
from its plan.geojson) into ``--out`` (default PLAN_DIR-resume). The coverage certificate is
computed for the union of what was done, the flights not yet flown and the rest: report.json
``resume`` lists the done and the planned vantage indices (of the original plan).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..errors import InputError


class _OneLineParser(argparse.ArgumentParser):
    """A usage error as one line on stderr and exit code 2 (as the main command)."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: {message} (see --help)\n")
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog="plan-survey resume",
                       description="Plan the rest of a survey after an aborted flight.")
    p.add_argument("plan_dir", help="the directory of the plan that was being flown")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--done-until", type=int, metavar="INDEX",
                   help="last mission item reached (Mission numbering, as 'inspect' shows)")
    g.add_argument("--from-log", metavar="FILE", help="MAVLink telemetry log of the flight")
    p.add_argument("--uav", type=int, default=1, help="the UAV whose flight was cut (1)")
    p.add_argument("--sortie", type=int, help="its sortie, if it flew several")
    p.add_argument("--dem", help="the plan's elevation model, if it had one")
    p.add_argument("--out", help="output directory (PLAN_DIR-resume)")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--json", action="store_true")
    return p


def _read_json(path: Path, flag: str) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(flag, f"{path} not found (not a plan directory?)") from None
    except (OSError, ValueError) as exc:
        raise InputError(flag, f"{path}: {exc}") from None


def _vantage_from_geojson(doc: dict, terrain):
    from ..mission.types import VantageSet
    feats = [f for f in doc.get("features", [])
             if (f.get("properties") or {}).get("role") == "vantage"]
    feats.sort(key=lambda f: f["properties"]["index"])
    lon = np.array([f["geometry"]["coordinates"][0] for f in feats], float)
    lat = np.array([f["geometry"]["coordinates"][1] for f in feats], float)
    x, y = terrain.frame.to_local(lon, lat)
    xy = np.column_stack([np.asarray(x, float), np.asarray(y, float)]).reshape(-1, 2)
    alt = np.array([f["properties"]["alt_m"] for f in feats], float)
    rad = np.array([f["properties"]["footprint_radius_m"] for f in feats], float)
    # a rectangle plan's footprints face their yaw: kept, so that they are certified and
    # commanded as planned (a cone plan's features have none)
    yaws = [f["properties"].get("yaw_deg") for f in feats]
    yaw = (np.array(yaws, float) if feats and all(y is not None for y in yaws) else None)
    return VantageSet(xy_m=xy, alt_m=alt, footprint_radius_m=rad, method="resume",
                      yaw_deg=yaw)


def _vehicle(doc: dict):
    from ..models import FixedWing, Multirotor
    kind = doc.get("kind")
    return FixedWing(**doc) if kind == "fixed-wing" else Multirotor(**doc)


def _amsl_points(terrain, vantage) -> np.ndarray:
    g = np.asarray(terrain.ground_amsl(vantage.xy_m[:, 0], vantage.xy_m[:, 1]), float)
    return np.column_stack([vantage.xy_m, g + vantage.alt_m])


def _mission_entry(report: dict, uav: int, sortie: Optional[int]) -> dict:
    for u in report.get("uavs", []):
        if u.get("id") == uav and u.get("sortie") == sortie:
            return u
    what = f"uav-{uav}" + (f" sortie {sortie}" if sortie is not None else "")
    raise InputError("--uav" if sortie is None else "--sortie",
                     f"the plan has no flight {what}")


def _flight_vantage(report: dict, entry: dict, n: int) -> list[int]:
    """The vantage indices of the flight in ``entry`` (from the schedule, or every point
    of a plan with one flight)."""
    for s in report.get("sorties", []):
        if s["files"] == entry["files"]:
            return list(s["vantage_indices"])
    if len(report.get("uavs", [])) == 1:
        return list(range(n))
    return []


def done_until(plan_dir: Path, report: dict, terrain, vantage, delta_m: float, uav: int,
               sortie: Optional[int], index: int) -> tuple[list[int], list[int]]:
    """(done, rest) vantage indices of the flight cut after mission item ``index``."""
    from ..mavlink import enums as mav
    from .wpl import parse_wpl

    entry = _mission_entry(report, uav, sortie)
    wpl = plan_dir / entry["files"][1]
    try:
        _, items = parse_wpl(wpl.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(str(wpl), str(exc)) from None
    if not 0 <= index < len(items):
        raise InputError("--done-until", f"item {index} is not in {wpl.name} "
                                         f"(items 0–{len(items) - 1})")
    mine = _flight_vantage(report, entry, len(vantage))
    xy = vantage.xy_m
    done = set()
    for it in items[:index + 1]:
        if it.command != mav.MAV_CMD_NAV_WAYPOINT:
            continue
        x, y = terrain.frame.to_local(it.lon_deg, it.lat_deg)
        d = np.hypot(xy[:, 0] - float(x), xy[:, 1] - float(y))
        for k in np.flatnonzero(d <= delta_m + 1e-6):
            done.add(int(k))
    if not mine:   # several UAVs without a schedule: the points this mission serves
        for it in items:
            if it.command == mav.MAV_CMD_NAV_WAYPOINT:
                x, y = terrain.frame.to_local(it.lon_deg, it.lat_deg)
                d = np.hypot(xy[:, 0] - float(x), xy[:, 1] - float(y))
                mine += [int(k) for k in np.flatnonzero(d <= delta_m + 1e-6)]
    mine = sorted(set(mine))
    return sorted(done & set(mine)), [k for k in mine if k not in done]


def log_track_amsl(path: str, terrain) -> np.ndarray:
    """(k, 3) local x, y, z AMSL of the GLOBAL_POSITION_INT messages in a tlog."""
    from pymavlink import mavutil
    try:
        log = mavutil.mavlink_connection(str(path))
    except OSError as exc:
        raise InputError("--from-log", f"{path}: {exc}") from None
    pts = []
    while True:
        m = log.recv_match(type="GLOBAL_POSITION_INT")
        if m is None:
            break
        x, y = terrain.frame.to_local(m.lon / 1e7, m.lat / 1e7)
        pts.append((float(x), float(y), m.alt / 1000.0))
    if not pts:
        raise InputError("--from-log", f"{path}: no GLOBAL_POSITION_INT in the log")
    return np.array(pts, float)


def seen_in_track(track_amsl: np.ndarray, vantage_amsl: np.ndarray, delta_m: float
                  ) -> list[int]:
    """Vantage indices whose point the track (segments between samples) passes within δ."""
    a, b = track_amsl[:-1], track_amsl[1:]
    if len(track_amsl) == 1:
        a = b = track_amsl
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    out = []
    for k, p in enumerate(vantage_amsl):
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(den > 0, den, 1.0), 0, 1)
        if np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)) <= delta_m + 1e-6:
            out.append(k)
    return out


def run_resume(argv: Sequence[str]) -> int:
    from ..models import Camera, Limits
    from ..pipeline import (certify_flown_rectangles, choose_certifier, needs_line_of_sight,
                            plan_survey)
    from .geojson_in import load_terrain
    from .report import write_plan
    from .summary import plan_summary

    try:
        args = _parser().parse_args(list(argv))
    except SystemExit as exc:
        return int(exc.code or 0)
    plan_dir = Path(args.plan_dir)
    report = _read_json(plan_dir / "report.json", "PLAN_DIR")
    geo = _read_json(plan_dir / "plan.geojson", "PLAN_DIR")
    terrain = load_terrain(report["terrain"], dem_path=args.dem)
    vehicle = _vehicle(report["vehicle"])
    # report.json's camera also says how it was planned (footprint_model): the model's fields
    camera = Camera(**{k: v for k, v in report["camera"].items() if k in Camera.model_fields})
    limits = Limits(**report["limits"])
    vantage = _vantage_from_geojson(geo, terrain)
    if len(vantage) != report.get("vantage_point_count"):
        raise InputError("PLAN_DIR", "plan.geojson and report.json disagree on the vantage "
                                     "points")
    if args.done_until is not None:
        done, rest = done_until(plan_dir, report, terrain, vantage, limits.delta_m, args.uav,
                                args.sortie, args.done_until)
        source = {"done_until": args.done_until, "uav": args.uav, "sortie": args.sortie}
    else:
        track = log_track_amsl(args.from_log, terrain)
        done = seen_in_track(track, _amsl_points(terrain, vantage), limits.delta_m)
        rest = [k for k in range(len(vantage)) if k not in set(done)]
        source = {"from_log": str(args.from_log)}
    # the union: what was done, the flights not yet flown (their points) and the rest — the
    # original vantage set, certified again here
    rect = (report["camera"].get("footprint_model") == "rectangle"
            and vantage.yaw_deg is not None)
    if rect and not needs_line_of_sight(terrain):
        certificate = certify_flown_rectangles(vantage, terrain, camera, limits)
    else:   # line of sight (a rectangle plan's pyramids at their yaws) or the cones
        certify = choose_certifier(terrain)
        if needs_line_of_sight(terrain):    # δ-robust, as planned
            from functools import partial
            certify = partial(certify, delta_m=limits.delta_m)
        certificate = certify(vantage, terrain, camera)
    out = Path(args.out) if args.out else plan_dir.with_name(plan_dir.name + "-resume")
    if not rest:
        if not args.quiet:
            print(f"plan-survey resume: nothing left to fly ({len(done)} vantage points "
                  f"done)")
        return 0
    from dataclasses import replace
    idx = np.asarray(rest, int)
    sub = replace(vantage, xy_m=vantage.xy_m[idx], alt_m=vantage.alt_m[idx],
                  footprint_radius_m=vantage.footprint_radius_m[idx],
                  yaw_deg=None if vantage.yaw_deg is None else vantage.yaw_deg[idx])
    # the rest is flown as the plan was: same autopilot flavour and camera commands
    capture = (report.get("capture") or {}).get("mode", "photo")
    plan = plan_survey(terrain, camera=camera, vehicle=vehicle, limits=limits,
                       seed=int(report.get("seed", 0)), vantage_set=(sub, certificate),
                       alt_frame=report.get("mission_altitude_frame") or "relative",
                       swap_s=0.0, capture=capture,
                       flavour=report.get("autopilot_flavour") or "px4",
                       footprint="rectangle" if rect else "cone")
    plan.notes["resume"] = {**source, "plan_dir": str(plan_dir),
                            "done_vantage_indices": [int(k) for k in done],
                            "planned_vantage_indices": [int(k) for k in rest],
                            "union_coverage_fraction": float(certificate.fraction_seen),
                            "union_certified": bool(certificate.certified)}
    written = write_plan(plan, out)
    if args.json:
        print((out / "report.json").read_text(encoding="utf-8"), end="")
    elif not args.quiet:
        print(plan_summary(plan, written))
        print(f"  resume        {len(done)} vantage point(s) done, {len(rest)} planned")
    return 0


if __name__ == "__main__":   # pragma: no cover
    sys.exit(run_resume(sys.argv[1:]))
