"""The whole planning pipeline as one pure function returning a :class:`~.plan.SurveyPlan`.

load (io) ─▶ Terrain ─vantage─▶ VantageSet ─certify/repair─▶ CoverageCertificate
─tours─▶ Tour(s) ─fleet─▶ FleetPlan ─items─▶ Missions ─write─▶ files
"""
from __future__ import annotations

import time
from dataclasses import replace
from typing import Callable, Optional

import numpy as np

from .errors import CoverageNotCertified, InputError, PathNotCertified
from .models import Camera, FixedWing, Limits, Multirotor, Vehicle
from .mission import fleet as fleet_stage
from .mission.items import ALT_FRAMES, CAPTURE_MODES, FLAVOURS, build_missions
from .mission.safety.certificate import certify_paths
from .mission.safety.repair import repair_fleet
from .mission.tours.registry import resolve_planner
from .mission.types import CoverageCertificate, FleetPlan, VantageSet, home_pose_m
from .plan import SurveyPlan  # the pipeline's result (a plain record; written by io)
from .mission.coverage import CoverageCertifier
from .terrain.model import Terrain

Progress = Optional[Callable[[str], None]]

FLEET_MODES = ("shared-loop", "partition")
VANTAGE_METHODS = ("auto", "lattice", "colouring")


def _needs_line_of_sight(terrain: Terrain) -> bool:
    return bool(terrain.obstacles) or not terrain.is_flat


def choose_certifier(terrain: Terrain) -> "CoverageCertifier":
    """Exact disk-union geometry on flat open ground; raster line of sight otherwise."""
    if _needs_line_of_sight(terrain):
        from .mission.coverage.los import certify_los
        return certify_los
    from .mission.coverage.flat import certify_flat
    return certify_flat


def generate_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                         method: str = "auto", seed: int = 0) -> VantageSet:
    """Vantage generator by name: ``lattice`` (§5.2.2.1), ``colouring`` (Algorithm 3), or
    ``auto`` (colouring when obstacles or a DEM are present, lattice otherwise)."""
    if method not in VANTAGE_METHODS:
        raise InputError("method", f"unknown method '{method}'; choose from "
                                     f"{', '.join(VANTAGE_METHODS)}")
    if method == "auto":
        method = "colouring" if _needs_line_of_sight(terrain) else "lattice"
    if method == "colouring":
        from .mission.vantage.colouring import colouring_vantage_set
        return colouring_vantage_set(terrain, camera, limits, seed=seed)
    from .mission.vantage.lattice import lattice_vantage_set
    from .terrain.simplify import generator_terrain  # a simplified superset of the areas
    return lattice_vantage_set(generator_terrain(terrain, camera, limits), camera, limits,
                               seed=seed)


def certify_and_repair(vantage: VantageSet, terrain: Terrain, camera: Camera,
                       limits: Limits) -> tuple[VantageSet, CoverageCertificate]:
    """Certify independently; if short of 1.0, repair and prune, then certify again."""
    from .mission.coverage.flat import repair_and_prune

    certify = choose_certifier(terrain)
    if _needs_line_of_sight(terrain):
        # δ-robust: a cell counts for a point only if seen from its whole δ-ball
        from functools import partial
        certify = partial(certify, delta_m=limits.delta_m)
    certificate = certify(vantage, terrain, camera)
    unsafe = False
    if _needs_line_of_sight(terrain):
        # e.g. a fixed-altitude lattice point inside a building taller than --altitude
        from .terrain.checks import vantage_violations
        from .terrain.visibility import build_occluders
        unsafe = bool(vantage_violations(vantage.xy_m, vantage.alt_m, terrain,
                                         build_occluders(terrain), limits))
    if not certificate.certified or unsafe:
        if _needs_line_of_sight(terrain):
            # cell-set greedy cover over positions *and* altitudes, with the c2/Z_max envelope
            from .mission.coverage.los import repair_los
            vantage, _ = repair_los(vantage, terrain, camera, limits)
        else:
            vantage = repair_and_prune(vantage, terrain, camera, limits, certify=certify)
        certificate = certify(vantage, terrain, camera)
    return vantage, certificate


def delta_robust_altitude_shift_m(camera: Camera, limits: Limits) -> float:
    """Altitude (m) by which a flat-ground vantage point is raised so that its footprint is
    seen from *anywhere* within δ of it, as a UAV that only passes within δ needs.

    A camera at most δ lower and δ to the side of a vantage point at height h still sees the
    disk of radius (h − δ)·tan(α/2) − δ = tan(α/2)·(h − s) around it, with
    s = δ·(1 + 1/tan(α/2)). So the flat pipeline plans and certifies with altitudes lowered by
    s (the footprint radius of every point is then the guaranteed one) and raises every
    point by s at the end.
    """
    return limits.delta_m * (1.0 + 1.0 / camera.half_angle_tan)


def _shift_limits(limits: Limits, shift_m: float) -> Limits:
    if limits.min_alt_m - shift_m <= 0.0:
        raise InputError("min_alt_m", f"{limits.min_alt_m} m is too low for delta "
                                      f"{limits.delta_m} m: a camera passing within δ of the "
                                      f"vantage point needs at least {shift_m:.2f} m")
    return limits.model_copy(update={
        "min_alt_m": limits.min_alt_m - shift_m, "max_alt_m": limits.max_alt_m - shift_m,
        "altitude_m": None if limits.altitude_m is None else limits.altitude_m - shift_m})


def certified_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                          method: str = "auto", seed: int = 0, progress: Progress = None
                          ) -> tuple[VantageSet, CoverageCertificate]:
    """Generate, certify and repair a vantage set (see :func:`generate_vantage_set`).

    On flat open ground the certificate holds for every camera position within δ of each
    vantage point (:func:`delta_robust_altitude_shift_m`); ``footprint_radius_m`` is that
    guaranteed radius. With obstacles or a DEM the line-of-sight certificate is δ-robust by
    its seen-sets (:mod:`.mission.coverage.los`). ``certificate.delta_robust_m`` is δ
    in both cases.
    """
    say = progress or (lambda message: None)
    if _needs_line_of_sight(terrain) or method == "colouring":
        vantage = generate_vantage_set(terrain, camera, limits, method=method, seed=seed)
        say("coverage certificate")
        return certify_and_repair(vantage, terrain, camera, limits)
    shift = delta_robust_altitude_shift_m(camera, limits)
    low = _shift_limits(limits, shift)
    vantage = generate_vantage_set(terrain, camera, low, method=method, seed=seed)
    say("coverage certificate")
    vantage, certificate = certify_and_repair(vantage, terrain, camera, low)
    notes = {**vantage.notes, "delta_robust_shift_m": shift}
    # whole metres up where the ceiling allows (higher only widens the footprint)
    raised = vantage.alt_m + shift
    whole = np.ceil(raised - 1e-9)
    alt = np.where(whole <= limits.max_alt_m, whole, raised)
    if limits.altitude_m is not None:
        alt = np.full_like(raised, limits.altitude_m)
    return replace(vantage, alt_m=alt, notes=notes), replace(certificate,
                                                            delta_robust_m=limits.delta_m)


FOOTPRINTS = ("cone", "rectangle")


def certified_rect_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                               vehicle: Vehicle, yaw_deg: Optional[float] = None,
                               seed: int = 0, progress: Progress = None
                               ) -> tuple[VantageSet, CoverageCertificate]:
    """Rectangle footprints (a rectangular camera, multirotor, flat open ground): the
    rectangular lattice (:mod:`.mission.vantage.rect_lattice`) certified by the exact union
    of its rectangles (:mod:`.mission.coverage.rect`), δ-robust as the disk plan is: planned
    and certified at altitudes lowered by s = δ·(1 + 1/a) (a = the smaller half-size per
    metre of height) and raised by s, so that a camera anywhere within δ of a vantage point
    (and at its yaw) sees the certified rectangle."""
    from .mission.coverage.rect import certify_rectangles
    from .mission.vantage.rect_lattice import rect_lattice_vantage_set

    if not camera.is_rectangular:
        raise InputError("footprint", "rectangle needs a rectangular camera (--camera NAME, "
                                        "or --sensor-mm/--focal-mm/--image-px)")
    if _needs_line_of_sight(terrain):
        raise InputError("footprint", "rectangle footprints are certified on flat open "
                                        "ground only (no obstacles, no DEM) so far")
    if not isinstance(vehicle, Multirotor):
        raise InputError("footprint", "rectangle footprints need a multirotor (the yaw is "
                                        "commanded at each waypoint)")
    say = progress or (lambda message: None)
    # a = the smaller half-size per metre of the (overlap-shrunk) rectangle
    a = min(camera.stitch_footprint_size_m(1.0)) / 2.0
    shift = limits.delta_m * (1.0 + 1.0 / a)
    low = _shift_limits(limits, shift)
    vantage = rect_lattice_vantage_set(terrain, camera, low, yaw_deg=yaw_deg, seed=seed)
    say("coverage certificate")
    certificate = certify_rectangles(vantage, terrain, camera)
    notes = {**vantage.notes, "delta_robust_shift_m": shift}
    alt = vantage.alt_m + shift if limits.altitude_m is None else \
        np.full_like(vantage.alt_m, limits.altitude_m)
    return replace(vantage, alt_m=alt, notes=notes), replace(certificate,
                                                            delta_robust_m=limits.delta_m)


def plan_fleet(vantage: VantageSet, terrain: Terrain, vehicle: Vehicle, limits: Limits, *,
               planner: str = "auto", uavs: int = 1, fleet: str = "shared-loop",
               seed: int = 0, repair_paths: bool = True) -> FleetPlan:
    """Tours for ``uavs`` UAVs: one loop (shared, evenly spaced) or a partition. A shared
    multirotor loop is made safe (``repair_paths``) before it is shared."""
    if fleet not in FLEET_MODES:
        raise InputError("fleet", f"unknown fleet mode '{fleet}'; choose from "
                                    f"{', '.join(FLEET_MODES)}")
    name, plan_one = resolve_planner(vehicle, planner)
    points = vantage.points_m
    home = home_pose_m(terrain, vantage)
    if isinstance(vehicle, FixedWing):
        from .mission.tours.fixedwing import planners as tours_fixedwing
        fw_fleet = getattr(fleet_stage, "plan_fixed_wing_fleet",
                           tours_fixedwing.plan_fixed_wing_fleet)
        return fw_fleet(vantage, terrain, vehicle, limits, plan_one=plan_one, uavs=uavs,
                        fleet=fleet, seed=seed)
    if uavs == 1:
        return fleet_stage.single(plan_one(points, home, vehicle, limits, seed=seed))
    if fleet == "partition":
        return fleet_stage.partition(points, home, uavs, plan_one, vehicle, limits, seed=seed)
    tour = plan_one(points, home, vehicle, limits, seed=seed)
    # the loop itself is made safe before it is shared, so that its timing (and so the
    # spacing of the UAVs along it) includes its detours; transits are repaired afterwards
    if repair_paths:
        from .mission.safety.repair import KeepOut, repair_tour
        tour, _ = repair_tour(tour, terrain.home_xy_m, KeepOut.build(terrain, vehicle, limits),
                              vehicle, points)
    # straight transits to and from the loop: quicker (3 UAVs on a 260 m x 180 m box: 421 s
    # against 639 s along the loop). Transits along the loop once came within 0.3 m in the
    # simulator, while it still circled back for overshot waypoints and so drifted off the
    # planned timing; since it tracks legs and turns on arcs they keep 44 m there too
    return fleet_stage.shared_loop(tour, uavs, vehicle, limits, transit="straight")


def with_time_bounds(fleet_plan: FleetPlan, vantage: VantageSet, terrain: Terrain,
                     vehicle: Vehicle, limits: Limits) -> FleetPlan:
    """Multirotor tours that start and end at home (one UAV, or a partition) get
    ``time_lower_bound_s``: no tour through the same δ-balls can be faster
    (:mod:`.mission.time_bound`), so mission_time_s / bound says how far from optimal the
    planner can at most be. Shared-loop tours (rotated, with transits) get none."""
    if not isinstance(vehicle, Multirotor) or fleet_plan.mode not in ("single", "partition"):
        return fleet_plan
    from .mission.tours.multirotor.time_bound import tour_time_lower_bound
    home = home_pose_m(terrain, vantage)
    pts = vantage.points_m
    tours = []
    for tour in fleet_plan.tours:
        idx = np.asarray(list(tour.order), int)
        bound = tour_time_lower_bound(pts[idx], home, vehicle, limits.delta_m)
        tours.append(replace(tour, time_lower_bound_s=bound.time_s,
                             notes={**tour.notes, "lower_bound_exact_cycle": bound.exact_cycle}))
    return replace(fleet_plan, tours=tours)


def with_sorties(fleet_plan: FleetPlan, vantage: VantageSet, terrain: Terrain,
                 vehicle: Vehicle, limits: Limits, *, uavs: int, swap_s: float,
                 planner: str, seed: int, alt_frame: str, repair_paths: bool) -> FleetPlan:
    """Sorties within the vehicle's usable endurance (mission/sorties.py). A shared loop is
    not split: its tours get ``notes['continuous_loop']`` (aircraft that keep it flown)."""
    from .mission import sorties as sorties_stage

    if fleet_plan.mode == "shared-loop":
        return _shared_loop_endurance(fleet_plan, terrain, vehicle, limits, swap_s,
                                      alt_frame)
    points = vantage.points_m
    home = home_pose_m(terrain, vantage)
    _, plan_one = resolve_planner(vehicle, planner)

    # open flat ground has nothing to repair (the path certificate still checks every leg)
    needs_repair = repair_paths and (_needs_line_of_sight(terrain) or bool(terrain.no_fly))

    def repair(fp: FleetPlan) -> FleetPlan:
        return repair_fleet(fp, terrain, vehicle, limits, points) if needs_repair else fp

    if fleet_plan.mode == "partition" and not sorties_stage.fleet_fits(
            fleet_plan, terrain, vehicle, limits, alt_frame=alt_frame):
        # sorties are shared out by the schedule: split the one-UAV tour rather than each
        # part (each split part ends in a short sortie of its own)
        one = plan_one(points, home, vehicle, limits, seed=seed)
        fleet_plan = repair(fleet_stage.single(one))

    def replan(idx):
        return sorties_stage.remap_tour(plan_one(points[idx], home, vehicle, limits,
                                                 seed=seed), idx)
    return sorties_stage.plan_sorties(fleet_plan, terrain, vehicle, limits, vantage,
                                      uavs=uavs, swap_s=swap_s, alt_frame=alt_frame,
                                      repair=repair, replan=replan)


def _one_tour_if_no_part_can_fit(vantage, terrain, vehicle, limits, uavs, *, planner, seed,
                                 alt_frame) -> Optional[FleetPlan]:
    """With an endurance and a partition fleet: the one-UAV tour (as a single-tour fleet)
    when its whole flight exceeds ``uavs`` batteries — then the parts of a partition cannot
    all fit either and the sorties split the one tour anyway; None otherwise."""
    from .mission.flight_time import energy_s, mission_flight_time
    from .mission.items import build_mission

    _, plan_one = resolve_planner(vehicle, planner)
    if isinstance(vehicle, FixedWing):
        return None   # the fixed-wing fleet stage plans per area
    one = plan_one(vantage.points_m, home_pose_m(terrain, vantage), vehicle, limits,
                   seed=seed)
    ft = mission_flight_time(build_mission(one, terrain, vehicle, limits,
                                           alt_frame=alt_frame), terrain, vehicle)
    if energy_s(ft, vehicle) > uavs * vehicle.usable_endurance_s:
        return fleet_stage.single(one)
    return None


def _shared_loop_endurance(fleet_plan, terrain, vehicle, limits, swap_s, alt_frame):
    from .mission.flight_time import energy_s, mission_flight_time
    from .mission.items import build_mission
    from .mission.sorties import continuous_loop_aircraft

    usable = vehicle.usable_endurance_s
    loop_s = float(fleet_plan.tours[0].notes.get("loop_period_s", fleet_plan.tours[0].time_s))
    worst_transit = 0.0
    for t in fleet_plan.tours:   # each UAV's flight minus its lap: take-off, transits, landing
        ft = mission_flight_time(build_mission(t, terrain, vehicle, limits,
                                               alt_frame=alt_frame), terrain, vehicle)
        worst_transit = max(worst_transit, energy_s(ft, vehicle) - loop_s)
    need = continuous_loop_aircraft(loop_s, worst_transit, usable, swap_s,
                                    len(fleet_plan.tours))
    info = {"aircraft": need, "slots": len(fleet_plan.tours), "loop_period_s": loop_s,
            "transit_s": worst_transit, "usable_endurance_s": usable, "swap_s": swap_s}
    tours = [replace(t, notes={**t.notes, "continuous_loop": info}) for t in fleet_plan.tours]
    return replace(fleet_plan, tours=tours)


def plan_survey(terrain: Terrain, *, camera: Camera = Camera(), vehicle: Vehicle = Multirotor(),
                limits: Limits = Limits(), uavs: int = 1, fleet: str = "shared-loop",
                method: str = "auto", planner: str = "auto", alt_frame: str = "relative",
                seed: int = 0, progress: Progress = None, repair_paths: bool = True,
                require_safe_path: bool = True, capture: str = "photo",
                flavour: str = "px4", footprint: str = "cone",
                yaw_deg: Optional[float] = None, swap_s: float = 0.0,
                vantage_set: Optional[tuple] = None) -> SurveyPlan:
    """Plan a certified survey of ``terrain``; raise CoverageNotCertified if the coverage
    cannot be certified, PathNotCertified if the flown path of a mission cannot.

    Pure function of its inputs (no files touched). ``uavs`` ≥ 1; ``fleet`` is
    ``shared-loop`` (all UAVs on one loop, evenly spaced) or ``partition`` (one tour each).
    Legs that would cut an obstacle, a no-fly zone or the terrain are replaced by climbs or
    detours (:mod:`.mission.safety.repair`); then the written missions' paths are certified
    (:mod:`.mission.safety.certificate`). ``repair_paths=False`` and
    ``require_safe_path=False`` exist for benchmarks that measure the repair itself: such a
    plan carries its (failed) certificate and must not be flown. ``capture`` (photo, video,
    none) and ``flavour`` (px4, ardupilot) choose the camera and gimbal items
    (:mod:`.mission.items`). ``footprint="rectangle"`` plans a rectangular camera's real
    footprints (:func:`certified_rect_vantage_set`; ``yaw_deg`` fixes their yaw, else it is
    searched); ``"cone"`` plans the cone (inscribed in a rectangular camera's footprint).
    A vehicle with ``endurance_s`` gets its tours split into sorties within the usable
    endurance, shared between the ``uavs`` aircraft with ``swap_s`` per battery swap
    (:func:`with_sorties`); the shared loop is reported, not split. ``vantage_set`` =
    (VantageSet, CoverageCertificate) skips the vantage stage (``plan-survey resume``).
    """
    if uavs < 1:
        raise InputError("uavs", f"need at least one UAV, got {uavs}")
    if capture not in CAPTURE_MODES:
        raise InputError("capture", f"unknown capture mode '{capture}'; choose from "
                                    f"{', '.join(CAPTURE_MODES)}")
    if flavour not in FLAVOURS:
        raise InputError("flavour", f"unknown flavour '{flavour}'; choose from "
                                      f"{', '.join(FLAVOURS)}")
    if footprint not in FOOTPRINTS:
        raise InputError("footprint", f"unknown footprint model '{footprint}'; choose from "
                                        f"{', '.join(FOOTPRINTS)}")
    if camera.has_overlap and footprint != "rectangle" and vantage_set is None:
        raise InputError("footprint", "overlaps are planned with rectangle footprints only")
    if alt_frame not in ALT_FRAMES:
        raise InputError("alt_frame", f"unknown altitude frame '{alt_frame}'; choose from "
                                        f"{', '.join(ALT_FRAMES)}")
    from .terrain.checks import check_problem_size
    check_problem_size(terrain, camera, limits, uavs)
    say = progress or (lambda message: None)
    t0 = time.perf_counter()
    say("vantage points")
    if vantage_set is not None:   # given (resume: the points left, the union's certificate)
        vantage, certificate = vantage_set
    elif footprint == "rectangle":
        vantage, certificate = certified_rect_vantage_set(
            terrain, camera, limits, vehicle=vehicle, yaw_deg=yaw_deg, seed=seed,
            progress=progress)
    else:
        vantage, certificate = certified_vantage_set(terrain, camera, limits, method=method,
                                                     seed=seed, progress=progress)
    if not certificate.certified:
        raise CoverageNotCertified(certificate.uncovered_area_m2, certificate.fraction_seen)
    say("tours")
    fleet_plan = None
    if getattr(vehicle, "endurance_s", None) is not None and fleet == "partition" and uavs > 1:
        fleet_plan = _one_tour_if_no_part_can_fit(vantage, terrain, vehicle, limits, uavs,
                                                  planner=planner, seed=seed,
                                                  alt_frame=alt_frame)
    if fleet_plan is None:
        fleet_plan = plan_fleet(vantage, terrain, vehicle, limits, planner=planner, uavs=uavs,
                                fleet=fleet, seed=seed, repair_paths=repair_paths)
    fleet_plan = with_time_bounds(fleet_plan, vantage, terrain, vehicle, limits)
    if repair_paths:
        say("safe paths")
        fleet_plan = repair_fleet(fleet_plan, terrain, vehicle, limits, vantage.points_m)
    if getattr(vehicle, "endurance_s", None) is not None:
        fleet_plan = with_sorties(fleet_plan, vantage, terrain, vehicle, limits, uavs=uavs,
                                  swap_s=swap_s, planner=planner, seed=seed,
                                  alt_frame=alt_frame, repair_paths=repair_paths)
    missions = build_missions(fleet_plan.tours, terrain, vehicle, limits, alt_frame=alt_frame,
                              capture=capture, flavour=flavour, yaw_deg=vantage.yaw_deg,
                              sorties=fleet_plan.sorties)
    say("path certificate")
    path_safety = certify_paths(missions, terrain, vehicle, limits)
    if not path_safety.certified and require_safe_path:
        worst = path_safety.worst_leg or {}
        raise PathNotCertified(worst.get("description", "an unsafe leg"),
                               len(path_safety.violations))
    elapsed = time.perf_counter() - t0
    return SurveyPlan(terrain=terrain, camera=camera, vehicle=vehicle, limits=limits,
                      vantage=vantage, certificate=certificate, fleet=fleet_plan,
                      missions=missions, planning_time_s=elapsed, seed=seed,
                      path_safety=path_safety)
