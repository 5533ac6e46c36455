"""The whole planning pipeline as one pure function returning a :class:`~.plan.SurveyPlan`.

load (io) ─▶ Terrain ─vantage─▶ VantageSet ─certify/repair─▶ CoverageCertificate
─tours─▶ Tour(s) ─fleet─▶ FleetPlan ─items─▶ Missions ─write─▶ files
"""
from __future__ import annotations

import math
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
from .mission.types import (CoverageCertificate, FleetPlan, PlannerStatus, VantageSet,
                            home_pose_m)
from .plan import SurveyPlan  # the pipeline's result (a plain record; written by io)
from .mission.coverage import CoverageCertifier
from .terrain.model import Terrain

Progress = Optional[Callable[[str], None]]

FLEET_MODES = ("shared-loop", "partition")
VANTAGE_METHODS = ("auto", "lattice", "colouring")


def needs_line_of_sight(terrain: Terrain) -> bool:
    return bool(terrain.obstacles) or not terrain.is_flat


def choose_certifier(terrain: Terrain) -> "CoverageCertifier":
    """Exact disk-union geometry on flat open ground; raster line of sight otherwise."""
    if needs_line_of_sight(terrain):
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
        method = "colouring" if needs_line_of_sight(terrain) else "lattice"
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
    if needs_line_of_sight(terrain) and limits.robust_los:
        # δ-robust: a cell counts for a point only if seen from its whole δ-ball
        from functools import partial
        certify = partial(certify, delta_m=limits.delta_m)
    certificate = certify(vantage, terrain, camera)
    unsafe = False
    if needs_line_of_sight(terrain):
        # e.g. a fixed-altitude lattice point inside a building taller than --altitude
        from .terrain.checks import vantage_violations
        from .terrain.visibility import build_occluders
        unsafe = bool(vantage_violations(vantage.xy_m, vantage.alt_m, terrain,
                                         build_occluders(terrain), limits))
    if not certificate.certified or unsafe:
        if needs_line_of_sight(terrain):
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
    if needs_line_of_sight(terrain) or method == "colouring":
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


def plan_tile(terrain: Terrain, camera: Camera, limits: Limits, method: str, seed: int
              ) -> tuple[VantageSet, CoverageCertificate]:
    """One tile's certified vantage set (:func:`certified_vantage_set` on the tile's
    sub-terrain): a Dask task, a pure function of its inputs."""
    return certified_vantage_set(terrain, camera, limits, method=method, seed=seed)


def tiled_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                      method: str = "auto", seed: int = 0, tile_m="auto",
                      scheduler: Optional[str] = None, workers: Optional[int] = None,
                      processes: bool = True, progress: Progress = None
                      ) -> tuple[VantageSet, CoverageCertificate]:
    """:func:`certified_vantage_set` over square tiles planned in parallel on Dask
    (:mod:`.mission.tiling`, docs/tiling.md): tiles of ``tile_m`` metres ("auto": about
    300 points each), each planned with seed ``tile_seed(seed, index)`` on ``scheduler`` (an
    address) or a ``LocalCluster`` of ``workers`` workers; the seams repaired and the WHOLE
    area certified by :func:`choose_certifier`'s certifier. The same inputs and seed give the
    same set whatever the number of workers."""
    import math

    from .mission import tiling
    from .mission.dask_map import dask_client, map_in_order

    if method not in VANTAGE_METHODS:
        raise InputError("method", f"unknown method '{method}'; choose from "
                                     f"{', '.join(VANTAGE_METHODS)}")
    if tile_m == "auto" or tile_m is None:
        tile_m = tiling.default_tile_m(camera, limits)
    if isinstance(tile_m, str) or not (math.isfinite(tile_m) and tile_m > 0):
        raise InputError("tile_m", f"must be a tile side in metres > 0 or 'auto', "
                                   f"got {tile_m!r}")
    say = progress or (lambda message: None)
    margin = tiling.tile_margin_m(camera, limits)
    los = needs_line_of_sight(terrain)
    shared = not los and method in ("auto", "lattice")
    shift = 0.0 if los or method == "colouring" else delta_robust_altitude_shift_m(camera,
                                                                                 limits)
    extra = {}
    if shared:   # flat open ground: every tile on one lattice, so the seams cost nothing
        from .mission.coverage.flat import planning_radius_m
        alt = float(limits.altitude_m if limits.altitude_m is not None else limits.max_alt_m)
        cert_r = camera.footprint_radius_m(alt - shift)
        lattice = tiling.choose_shared_lattice(terrain, planning_radius_m(cert_r), cert_r,
                                               alt, seed=seed)
        extra["shared_lattice"] = {"lambda_rad": lattice.lam_rad, "radius_m": cert_r,
                                   "altitude_m": alt, **lattice.search}
        tiles = tiling.make_tiles(terrain, float(tile_m), margin + 2.0 * cert_r)
        task, args = tiling.lattice_tile, [(t.terrain, tiling.grown(t.bounds_m, margin),
                                            lattice, _shift_limits(limits, shift))
                                           for t in tiles]
    else:   # each tile its own square with the pipeline's generator (docs/tiling.md)
        tiles = tiling.make_tiles(terrain, float(tile_m), 0.0, reach_m=margin)
        task, args = plan_tile, [(t.terrain, camera, limits, method,
                                  tiling.tile_seed(seed, t.index)) for t in tiles]
    say(f"vantage points: {len(tiles)} tile(s) of {tile_m / 1000:g} km")
    with dask_client(scheduler, workers, processes) as client:
        results = map_in_order(task, args, client=client, progress=progress,
                               description="vantage tiles")
    if shared:
        results = [(v, None) for v in results]
    vantage, records = tiling.join_tiles(tiles, results, terrain, own=shared)
    seam_pruned = 0
    if not shared:   # the neighbours' boundary points overlap along the seams
        say("seams")
        vantage, seam_pruned = tiling.prune_seams(vantage, terrain, camera, tiles, los=los)
    say("coverage certificate (whole area)")
    vantage, certificate, seams = tiling.repair_seams(
        vantage, terrain, camera, limits, certify=choose_certifier(terrain), los=los,
        low_limits=_shift_limits(limits, shift) if shift else limits, seed=seed,
        progress=progress)
    notes = {"tiling": {"tile_m": float(tile_m), "margin_m": margin, "tiles": records,
                        "seams": {**seams, "seam_pruned": seam_pruned}, **extra}}
    if shift:
        notes["delta_robust_shift_m"] = shift
    # the whole area's certificate decides (a tile short of its own was fixed at the seams);
    # APPROXIMATE: some points closer than c1 across a seam
    status = (PlannerStatus.INFEASIBLE if not certificate.certified else
              PlannerStatus.APPROXIMATE if seams["close_pairs"] else PlannerStatus.EXACT)
    return replace(vantage, notes=notes, status=status), certificate


def tiled_etsp_fleet(vantage: VantageSet, terrain: Terrain, vehicle: Vehicle,
                     limits: Limits, *, uavs: int = 1, fleet: str = "shared-loop",
                     seed: int = 0, scheduler: Optional[str] = None,
                     workers: Optional[int] = None, processes: bool = True,
                     repair_paths: bool = True, progress: Progress = None) -> FleetPlan:
    """Straight-leg (ETSP) tours of a tiled plan: a closed tour per tile as Dask tasks,
    joined tile by tile in serpentine order (:mod:`.mission.tiling`) into one loop. One UAV
    flies it; ``partition``: UAV k flies the k-th of ``uavs`` consecutive runs of it (equal
    point counts: a region of neighbouring tiles each); ``shared-loop``: the loop is made
    safe and shared as :func:`plan_fleet` shares one."""
    from .mission import tiling
    from .mission.dask_map import dask_client, map_in_order

    tile_m = vantage.notes["tiling"]["tile_m"]
    groups = tiling.tile_groups(vantage.xy_m, terrain, tile_m)
    with dask_client(scheduler, workers, processes) as client:
        orders = map_in_order(tiling.tile_tsp_order,
                              [(vantage.xy_m[g], tiling.tile_seed(seed, k))
                               for k, g in enumerate(groups)],
                              client=client, progress=progress, description="tour tiles")
    order = tiling.join_tile_orders(vantage.xy_m, terrain.home_xy_m, groups, orders)
    home = home_pose_m(terrain, vantage)
    if uavs > 1 and fleet == "partition":
        runs = np.array_split(np.asarray(order, int), uavs)
        tours = [tiling.tour_from_order(vantage.points_m, home, run, vehicle, limits)
                 for run in runs]
        return FleetPlan(tours=tours, mode="partition", start_offsets_s=[0.0] * uavs,
                         revisit_period_s=max(t.time_s for t in tours))
    tour = tiling.tour_from_order(vantage.points_m, home, order, vehicle, limits)
    if uavs == 1:
        return fleet_stage.single(tour)
    if repair_paths:
        from .mission.safety.repair import KeepOut, repair_tour
        tour, _ = repair_tour(tour, terrain.home_xy_m, KeepOut.build(terrain, vehicle, limits),
                              vehicle, vantage.points_m,
                              detour_sample_m=fleet_stage.loop_sample_step_m(tour))
    return fleet_stage.shared_loop(tour, uavs, vehicle, limits, transit="straight")


FOOTPRINTS = ("cone", "rectangle")
#: rectangle footprints on a fixed wing: the footprint yaw error the certificate allows
#: unless told (degrees): the heading error of a path follower on a straight pass in calm
#: air; wind's crab angle is not modelled (docs/camera.md, "Fixed wings")
FIXED_WING_YAW_TOLERANCE_DEG = 3.0
#: ... and the straight flown before and after each vantage point, in turn radii, so that
#: the heading at the capture is the pass heading and not a turn's
FIXED_WING_PASS_LEAD_RHO = 1.0
#: rectangle footprints with line of sight: repair seeds tried per yaw
RECT_LOS_SEEDS = 2


def certified_rect_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                               vehicle: Vehicle, yaw_deg: Optional[float] = None,
                               seed: int = 0, progress: Progress = None
                               ) -> tuple[VantageSet, CoverageCertificate]:
    """Rectangle footprints (a rectangular camera; a multirotor is commanded the yaw at each
    point, a fixed wing passes each on the footprints' heading, :func:`plan_fleet`, within
    the camera's ``yaw_tolerance_deg``).

    Flat open ground: the rectangular lattice (:mod:`.mission.vantage.rect_lattice`)
    certified by the exact union of its rectangles (:mod:`.mission.coverage.rect`),
    δ-robust as the disk plan is: planned and certified at altitudes lowered by
    s = δ·(1 + 1/a) (a = the smaller half-size per metre of height) and raised by s, so that
    a camera anywhere within δ of a vantage point (and at its yaw) sees the certified
    rectangle.

    Obstacles or a DEM: the same lattice (yaw searched on the area, or ``yaw_deg``) seeds
    the line-of-sight repair and prune (:func:`.mission.coverage.los.repair_los` with the
    yaw), whose seen-sets and raster certificate count a cell for a point only inside the
    camera's pyramid at that yaw and in line of sight — at the points, or δ-robustly with
    ``limits.robust_los``, as the cone's line-of-sight plans are."""
    from .mission.coverage.rect import certify_rectangles
    from .mission.vantage.rect_lattice import rect_lattice_vantage_set

    if not camera.is_rectangular:
        raise InputError("footprint", "rectangle needs a rectangular camera (--camera NAME, "
                                        "or --sensor-mm/--focal-mm/--image-px)")
    say = progress or (lambda message: None)
    # a fixed wing flies each strip as one pass on the footprints' heading
    lanes = isinstance(vehicle, FixedWing)
    if needs_line_of_sight(terrain):
        from .mission.coverage.los import repair_los
        flat = rect_lattice_vantage_set(terrain, camera, limits, yaw_deg=yaw_deg, seed=seed,
                                        lanes_along_yaw=lanes)
        best_flat = float(flat.notes.get("yaw_deg", 0.0))
        # the greedy line-of-sight cover varies a lot with the yaw and the candidates'
        # offsets (urban-block: 10 to 23 photos): without a given yaw, the flat lattice's
        # yaw and the one across it, two candidate seeds each; the fewest certified wins
        yaws = [best_flat] if yaw_deg is not None else [best_flat, (best_flat + 90.0) % 180.0]
        best = None
        tried = []
        for yaw in yaws:
            seed_set = flat if yaw == best_flat else rect_lattice_vantage_set(
                terrain, camera, limits, yaw_deg=yaw, seed=seed, lanes_along_yaw=lanes)
            for k in range(RECT_LOS_SEEDS):
                say("coverage certificate")
                got = repair_los(seed_set, terrain, camera, limits, seed=seed + k, yaw_deg=yaw)
                tried.append({"yaw_deg": yaw, "seed": seed + k, "count": len(got[0]),
                              "certified": bool(got[1].certified)})
                if best is None or (got[1].certified, -len(got[0])) > (
                        best[1].certified, -len(best[0])):
                    best = got
        vantage, certificate = best
        notes = {**vantage.notes, "generator": "rectangular lattice seeds + line-of-sight "
                 "repair and prune (pyramid seen-sets)", "yaw_deg": float(vantage.yaw_deg[0])
                 if len(vantage) else best_flat, "los_tries": tried}
        return replace(vantage, notes=notes), certificate
    shift = rect_delta_shift_m(camera, limits)
    low = _shift_limits(limits, shift)
    vantage = rect_lattice_vantage_set(terrain, camera, low, yaw_deg=yaw_deg, seed=seed,
                                       lanes_along_yaw=lanes)
    say("coverage certificate")
    certificate = certify_rectangles(vantage, terrain, camera)
    notes = {**vantage.notes, "delta_robust_shift_m": shift}
    alt = vantage.alt_m + shift if limits.altitude_m is None else \
        np.full_like(vantage.alt_m, limits.altitude_m)
    return replace(vantage, alt_m=alt, notes=notes), replace(certificate,
                                                            delta_robust_m=limits.delta_m)


def rect_delta_shift_m(camera: Camera, limits: Limits) -> float:
    """s = δ·(1 + 1/a), metres: how far below the flown altitudes a flat rectangle plan is
    planned and certified so that it holds for every camera position within δ (a = the
    smaller half-size per metre of height of the overlap-shrunk rectangle)."""
    a = min(camera.stitch_footprint_size_m(1.0)) / 2.0
    return limits.delta_m * (1.0 + 1.0 / a)


def certify_flown_rectangles(vantage: VantageSet, terrain: Terrain, camera: Camera,
                             limits: Limits) -> CoverageCertificate:
    """The δ-robust rectangle certificate of a *written* flat rectangle plan (its flown
    altitudes): the rectangles at the altitudes lowered by :func:`rect_delta_shift_m`, as
    :func:`certified_rect_vantage_set` certified them."""
    from .mission.coverage.rect import certify_rectangles
    shift = rect_delta_shift_m(camera, limits)
    low = replace(vantage, alt_m=np.asarray(vantage.alt_m, float) - shift)
    return replace(certify_rectangles(low, terrain, camera), delta_robust_m=limits.delta_m)


def plan_fleet(vantage: VantageSet, terrain: Terrain, vehicle: Vehicle, limits: Limits, *,
               planner: str = "auto", uavs: int = 1, fleet: str = "shared-loop",
               seed: int = 0, repair_paths: bool = True) -> FleetPlan:
    """Tours for ``uavs`` UAVs: one loop (shared, evenly spaced) or a partition. A shared
    multirotor loop is made safe (``repair_paths``) before it is shared."""
    if fleet not in FLEET_MODES:
        raise InputError("fleet", f"unknown fleet mode '{fleet}'; choose from "
                                    f"{', '.join(FLEET_MODES)}")
    name, plan_one = resolve_planner(vehicle, planner)
    if repair_paths and terrain.no_fly and name == "som":
        plan_one = _crossing_aware(plan_one, terrain, limits)
    if repair_paths and terrain.no_fly and isinstance(vehicle, FixedWing):
        plan_one = _no_fly_aware_fixed_wing(plan_one, terrain, vehicle, limits)
    if passes_on_footprint_heading(vehicle, vantage):
        plan_one = _on_footprint_heading(plan_one, vantage, vehicle)
    return fleet_stage.plan(vantage, terrain, vehicle, limits, plan_one=plan_one, uavs=uavs,
                            fleet=fleet, seed=seed, repair_paths=repair_paths)


def _crossing_aware(plan_one, terrain: Terrain, limits: Limits):
    """The SOM planner with the time its legs would add round the no-fly zones in its order
    (:func:`.mission.safety.repair.crossing_penalty_s`), so the tour crosses them less."""
    from .mission.safety.repair import crossing_penalty_s

    def plan(points_m, home_m, vehicle, limits_=limits, **kw):
        pen = crossing_penalty_s(points_m, home_m, terrain, vehicle, limits_)
        return plan_one(points_m, home_m, vehicle, limits_, leg_penalty_s=pen, **kw)
    return plan


def _no_fly_aware_fixed_wing(plan_one, terrain: Terrain, vehicle: FixedWing, limits: Limits):
    """A fixed-wing planner given the no-fly zones as the path repair keeps out of them
    (:func:`.mission.safety.repair.fixed_wing_leg_keep_out`): its DTSPN search chooses the
    order and pass headings with as few Dubins legs near a zone as it finds, so the repair
    has little or nothing to re-route (a fixed wing's re-routed leg costs many turn radii)."""
    from .mission.safety.repair import fixed_wing_leg_keep_out

    keep_out = fixed_wing_leg_keep_out(terrain, vehicle, limits)

    def plan(points_m, home_m, vehicle_, limits_, **kw):
        return plan_one(points_m, home_m, vehicle_, limits_, keep_out=keep_out, **kw)
    return plan


def passes_on_footprint_heading(vehicle: Vehicle, vantage: VantageSet) -> bool:
    """Whether the tours must pass every vantage point on the footprints' heading: a fixed
    wing (its camera faces the heading) flying rectangle footprints (a yaw per point)."""
    return isinstance(vehicle, FixedWing) and getattr(vantage, "yaw_deg", None) is not None


def pass_lead_m(vehicle: FixedWing) -> float:
    """The straight flown before and after each pass (m): ``FIXED_WING_PASS_LEAD_RHO`` ρ."""
    return FIXED_WING_PASS_LEAD_RHO * vehicle.min_turn_radius_m


def _check_pass_headings(fleet_plan: FleetPlan, vantage: VantageSet, vehicle: FixedWing,
                         limits: Limits, camera: Camera) -> FleetPlan:
    """The written passes of a fixed wing's rectangle plan, checked after the path repair:
    every vantage waypoint flown straight through on the footprints' heading (or its
    reverse) within the camera's yaw tolerance, with legs of at least the lead less δ either
    side (:func:`.mission.tours.fixedwing.planners.pass_heading_errors_deg`); each tour
    gets ``notes['pass_heading_error_deg_max']``. PassHeadingNotHeld otherwise."""
    from .errors import PassHeadingNotHeld
    from .mission.tours.fixedwing.planners import pass_heading_errors_deg

    heading = pass_heading_rad(vantage)
    lead = pass_lead_m(vehicle) - limits.delta_m
    tours = []
    for k, tour in enumerate(fleet_plan.tours):
        errors = pass_heading_errors_deg(tour, heading, lead)
        worst = max(errors.values(), default=0.0)
        if worst > camera.yaw_tolerance_deg:
            v = max(errors, key=errors.get)
            what = ("not a straight pass" if not math.isfinite(worst)
                    else f"{worst:.1f}° off the footprint heading")
            raise PassHeadingNotHeld(
                f"tour {k + 1} passes vantage point {v} {what} (yaw tolerance "
                f"±{camera.yaw_tolerance_deg:g}°)")
        tours.append(replace(tour, notes={**tour.notes,
                                          "pass_heading_error_deg_max": round(worst, 4)}))
    return replace(fleet_plan, tours=tours)


def _footprint_planner(vehicle: Vehicle, planner: str, vantage: VantageSet):
    """The tours registry's planner, on the footprints' heading for a fixed wing's
    rectangle plan (:func:`_on_footprint_heading`)."""
    _, plan_one = resolve_planner(vehicle, planner)
    if passes_on_footprint_heading(vehicle, vantage):
        plan_one = _on_footprint_heading(plan_one, vantage, vehicle)
    return plan_one


def pass_heading_rad(vantage: VantageSet) -> float:
    """The heading (radians, counter-clockwise from east, as the Dubins poses) on which a
    fixed wing passes the vantage points of a rectangle plan, from their one footprint yaw
    (compass degrees: the image's top faces it); the reverse heading sees the same
    rectangle. InputError if the points have different yaws."""
    yaw = np.asarray(vantage.yaw_deg, float).reshape(-1)
    if len(yaw) and np.ptp(np.mod(yaw, 180.0)) > 1e-9:
        raise InputError("footprint", "a fixed wing flies rectangle footprints of one yaw "
                                        "(its heading at every pass); these have several")
    return math.pi / 2.0 - math.radians(float(yaw[0]) if len(yaw) else 0.0)


def _on_footprint_heading(plan_one, vantage: VantageSet, vehicle: FixedWing):
    """A fixed-wing planner that passes every vantage point on the footprints' heading or
    its reverse, straight for ``FIXED_WING_PASS_LEAD_RHO`` turn radii either side."""
    heading = pass_heading_rad(vantage)
    lead_m = pass_lead_m(vehicle)

    def plan(points_m, home_m, vehicle_, limits_, **kw):
        return plan_one(points_m, home_m, vehicle_, limits_, pass_heading_rad=heading,
                        lead_m=lead_m, **kw)
    return plan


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
    not split: its tours get ``continuous_loop`` (aircraft that keep it flown)."""
    from .mission import sorties as sorties_stage

    if fleet_plan.mode == "shared-loop":
        return _shared_loop_endurance(fleet_plan, terrain, vehicle, limits, swap_s,
                                      alt_frame)
    points = vantage.points_m
    home = home_pose_m(terrain, vantage)
    plan_one = _footprint_planner(vehicle, planner, vantage)

    # open flat ground has nothing to repair (the path certificate still checks every leg)
    needs_repair = repair_paths and (needs_line_of_sight(terrain) or bool(terrain.no_fly))

    def repair(fp: FleetPlan) -> FleetPlan:
        if not needs_repair:
            return fp
        # each tour from its own launch point (sorties from other ``role: home`` points)
        tours = list(fp.tours)
        for xy in {t.launch_xy_m for t in tours}:
            ks = [k for k, t in enumerate(tours) if t.launch_xy_m == xy]
            at = terrain if xy is None else replace(terrain, home_xy_m=xy)
            done = repair_fleet(replace(fp, tours=[tours[k] for k in ks]), at, vehicle,
                                limits, points).tours
            for k, t in zip(ks, done):
                tours[k] = replace(t, launch_xy_m=xy)
        return replace(fp, tours=tours)

    if fleet_plan.mode == "partition" and not sorties_stage.fleet_fits(
            fleet_plan, terrain, vehicle, limits, alt_frame=alt_frame):
        # sorties are shared out by the schedule: split the one-UAV tour rather than each
        # part (each split part ends in a short sortie of its own)
        one = plan_one(points, home, vehicle, limits, seed=seed)
        fleet_plan = repair(fleet_stage.single(one))

    def replan(idx, home_m=home):
        return sorties_stage.remap_tour(plan_one(points[idx], home_m, vehicle, limits,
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

    plan_one = _footprint_planner(vehicle, planner, vantage)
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
    tours = [replace(t, continuous_loop=info) for t in fleet_plan.tours]
    return replace(fleet_plan, tours=tours)


def _with_yaw_tolerance(camera: Camera, vehicle: Vehicle, footprint: str,
                        yaw_tolerance_deg: Optional[float]) -> Camera:
    """The camera with the footprint yaw tolerance the plan uses (:func:`plan_survey`)."""
    if yaw_tolerance_deg is None:
        if footprint != "rectangle" or camera.yaw_tolerance_deg or \
                not isinstance(vehicle, FixedWing):
            return camera
        yaw_tolerance_deg = FIXED_WING_YAW_TOLERANCE_DEG
    if footprint != "rectangle" and yaw_tolerance_deg:
        raise InputError("yaw_tolerance_deg", "a yaw tolerance is for rectangle footprints")
    try:
        return Camera(**(camera.model_dump() | {"yaw_tolerance_deg": float(yaw_tolerance_deg)}))
    except ValueError as exc:
        raise InputError("yaw_tolerance_deg", str(exc).splitlines()[-1]) from None


def plan_survey(terrain: Terrain, *, camera: Camera = Camera(), vehicle: Vehicle = Multirotor(),
                limits: Limits = Limits(), uavs: int = 1, fleet: str = "shared-loop",
                method: str = "auto", planner: str = "auto", alt_frame: str = "relative",
                seed: int = 0, progress: Progress = None, repair_paths: bool = True,
                require_safe_path: bool = True, capture: str = "photo",
                flavour: str = "px4", footprint: str = "cone",
                yaw_deg: Optional[float] = None, swap_s: float = 0.0,
                vantage_set: Optional[tuple] = None, tile_m=None,
                scheduler: Optional[str] = None, workers: Optional[int] = None,
                processes: bool = True, yaw_tolerance_deg: Optional[float] = None
                ) -> SurveyPlan:
    """Plan a certified survey of ``terrain``; raise CoverageNotCertified if the coverage
    cannot be certified, PathNotCertified if the flown path of a mission cannot,
    PassHeadingNotHeld if a fixed wing's written pass leaves a rectangle's heading.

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
    ``tile_m`` (metres, or "auto") plans the vantage points over tiles on Dask
    (:func:`tiled_vantage_set`: ``scheduler``, ``workers``, ``processes``); None: untiled.
    ``yaw_tolerance_deg`` (rectangle footprints): the footprint yaw error the plan and its
    certificate allow (the camera's ``yaw_tolerance_deg``; None: the camera's, or
    ``FIXED_WING_YAW_TOLERANCE_DEG`` on a fixed wing whose camera gives none); the plan's
    ``camera`` carries it.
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
    camera = _with_yaw_tolerance(camera, vehicle, footprint, yaw_tolerance_deg)
    from .terrain.checks import check_problem_size
    if tile_m is not None and footprint == "rectangle":
        raise InputError("footprint", "rectangle footprints are not tiled yet; plan the "
                                        "cone, or without tiles")
    check_problem_size(terrain, camera, limits, uavs, tiled=tile_m is not None,
                       vehicle_kind=vehicle.kind, planner=planner)
    say = progress or (lambda message: None)
    t0 = time.perf_counter()
    say("vantage points")
    if vantage_set is not None:   # given (resume: the points left, the union's certificate)
        vantage, certificate = vantage_set
    elif tile_m is not None:
        vantage, certificate = tiled_vantage_set(
            terrain, camera, limits, method=method, seed=seed, tile_m=tile_m,
            scheduler=scheduler, workers=workers, processes=processes, progress=progress)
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
    if fleet_plan is None and "tiling" in vantage.notes and planner == "etsp" \
            and isinstance(vehicle, Multirotor) and fleet in FLEET_MODES:
        # the tours too over tiles, on Dask
        fleet_plan = tiled_etsp_fleet(vantage, terrain, vehicle, limits, uavs=uavs,
                                      fleet=fleet, seed=seed, scheduler=scheduler,
                                      workers=workers, processes=processes,
                                      repair_paths=repair_paths, progress=progress)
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
    if passes_on_footprint_heading(vehicle, vantage):
        fleet_plan = _check_pass_headings(fleet_plan, vantage, vehicle, limits, camera)
    # a fixed wing's yaw is its heading at the pass (the tours fly it): no yaw is commanded
    missions = build_missions(fleet_plan.tours, terrain, vehicle, limits, alt_frame=alt_frame,
                              capture=capture, flavour=flavour,
                              yaw_deg=None if isinstance(vehicle, FixedWing) else vantage.yaw_deg,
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
