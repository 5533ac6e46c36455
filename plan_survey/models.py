"""Parameter models (pydantic, keyword-only): camera, vehicles, safety limits.

Units are in the names. Altitudes in ``Limits`` are above ground level (AGL).
"""
from __future__ import annotations

import math
from typing import Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

GRAVITY_M_S2 = 9.80665

# Parameter limits (docs/terrain-input.md, "Limits"): beyond them the numbers are either not
# physical for a survey UAV or make the planners allocate without bound (a 1e-9 m turn
# radius asks for ~10^11 path samples).
MAX_ALT_M = 10_000.0          #: altitudes AGL
MAX_MARGIN_M = 1_000.0        #: δ, c1, c2
MIN_SPEED_M_S = 0.1           #: every speed limit
MAX_SPEED_M_S = 150.0
MIN_ACCEL_M_S2 = 0.01         #: every acceleration limit
MAX_ACCEL_M_S2 = 100.0
MIN_TURN_RADIUS_M = 1.0       #: fixed-wing ρ, given or from speed and bank
MAX_UAVS = 64                 #: UAVs in one plan
MAX_SEED = 2**32 - 1          #: seeds are unsigned 32-bit
MAX_SENSOR_MM = 100.0         #: camera sensor sides (medium format is 54 mm)
MAX_FOCAL_MM = 2_000.0        #: camera focal length
MAX_IMAGE_PX = 100_000        #: image sides in pixels
MAX_OVERLAP_PCT = 95.0        #: photogrammetric overlap (a stitched map needs < 100 %)
MAX_YAW_TOLERANCE_DEG = 20.0  #: footprint heading error certified (beyond it little is left)
MAX_ENDURANCE_S = 48 * 3600.0  #: a battery (or tank) lasting two days is not a survey UAV


class _Endurance:
    """Endurance mixin (docs/endurance.md): ``endurance_s`` is the flight time of a full
    battery (None: unlimited, one flight per tour as before); ``reserve_fraction`` of it is
    kept for landing in wind, a go-around or a missed approach; ``climb_power_ratio`` is
    the power drawn while climbing over that in level flight or hover (1: every second of
    flight costs the same)."""

    @property
    def usable_endurance_s(self) -> float:
        """Flight time a sortie may plan (s): endurance × (1 − reserve); inf if unlimited."""
        e = getattr(self, "endurance_s", None)
        return math.inf if e is None else float(e) * (1.0 - float(self.reserve_fraction))


class _Model(BaseModel):
    # inf and nan are refused by every float field ("Input should be a finite number")
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Camera(_Model):
    """Downward-looking camera.

    The thesis camera is a cone of full angle ``fov_deg`` (α). A rectangular survey camera is
    given by its sensor (``sensor_width_mm`` × ``sensor_height_mm``), lens
    (``focal_length_mm``) and image (``image_width_px`` × ``image_height_px``); it has
    horizontal/vertical fields of view and a ground sample distance (:meth:`gsd_cm`). Until
    rectangle footprints are planned, a rectangular camera is planned with the cone
    inscribed in its footprint: ``fov_deg`` is then the smaller of its two fields of view
    (``footprint_model`` says which model a camera is planned with).
    """

    fov_deg: float = Field(60.0, gt=0.0, lt=180.0)
    name: Optional[str] = Field(None, max_length=80)
    sensor_width_mm: Optional[float] = Field(None, gt=0.0, le=MAX_SENSOR_MM)
    sensor_height_mm: Optional[float] = Field(None, gt=0.0, le=MAX_SENSOR_MM)
    focal_length_mm: Optional[float] = Field(None, gt=0.0, le=MAX_FOCAL_MM)
    image_width_px: Optional[int] = Field(None, ge=1, le=MAX_IMAGE_PX)
    image_height_px: Optional[int] = Field(None, ge=1, le=MAX_IMAGE_PX)
    #: photogrammetric overlaps (percent) for stitched maps, rectangle footprints only:
    #: front along the image's height (the yaw direction), side across it
    overlap_front_pct: float = Field(0.0, ge=0.0, le=MAX_OVERLAP_PCT)
    overlap_side_pct: float = Field(0.0, ge=0.0, le=MAX_OVERLAP_PCT)
    #: rectangle footprints only: the error (degrees, either way) of the footprint's yaw that
    #: the plan and its certificate allow — a fixed wing's heading at the pass is not
    #: commanded, only flown (docs/camera.md, "Fixed wings")
    yaw_tolerance_deg: float = Field(0.0, ge=0.0, le=MAX_YAW_TOLERANCE_DEG)

    @model_validator(mode="after")
    def _rectangle(self) -> "Camera":
        given = [getattr(self, f) is not None for f in _SENSOR_FIELDS]
        if not any(given):
            if self.overlap_front_pct or self.overlap_side_pct:
                raise ValueError("overlaps need a rectangular camera (sensor, focal length "
                                 "and image size)")
            if self.yaw_tolerance_deg:
                raise ValueError("a yaw tolerance needs a rectangular camera (sensor, focal "
                                 "length and image size)")
            return self
        if not all(given):
            missing = [f for f, g in zip(_SENSOR_FIELDS, given) if not g]
            raise ValueError(f"a rectangular camera needs {', '.join(missing)} too")
        fov = min(self.hfov_deg, self.vfov_deg)
        if "fov_deg" in self.model_fields_set and abs(self.fov_deg - fov) > 1e-6:
            raise ValueError(f"fov_deg {self.fov_deg} does not match the sensor and lens "
                             f"(their smaller field of view is {fov:.6g} deg): give one or "
                             "the other")
        if not fov < 179.0:
            raise ValueError(f"focal_length_mm {self.focal_length_mm} mm is too short for "
                             f"the sensor (field of view {fov:.4g} deg)")
        object.__setattr__(self, "fov_deg", fov)   # the inscribed cone
        return self

    @property
    def is_rectangular(self) -> bool:
        return self.focal_length_mm is not None

    @property
    def footprint_model(self) -> str:
        """How the planner models what the camera sees: "cone" (the thesis camera) or
        "inscribed cone" (a rectangular camera planned with the cone inside its footprint)."""
        return "inscribed cone" if self.is_rectangular else "cone"

    @property
    def hfov_deg(self) -> float:
        """Field of view across the image width (the sensor's width), degrees."""
        if not self.is_rectangular:
            return self.fov_deg
        return math.degrees(2.0 * math.atan(self.sensor_width_mm / (2.0 * self.focal_length_mm)))

    @property
    def vfov_deg(self) -> float:
        """Field of view across the image height, degrees."""
        if not self.is_rectangular:
            return self.fov_deg
        return math.degrees(2.0 * math.atan(self.sensor_height_mm / (2.0 * self.focal_length_mm)))

    @property
    def dfov_deg(self) -> float:
        """Diagonal field of view (what most spec sheets quote), degrees."""
        if not self.is_rectangular:
            return self.fov_deg
        d = math.hypot(self.sensor_width_mm, self.sensor_height_mm)
        return math.degrees(2.0 * math.atan(d / (2.0 * self.focal_length_mm)))

    def gsd_cm(self, height_m: float) -> Optional[float]:
        """Ground sample distance at nadir from ``height_m`` above flat ground (cm/px): the
        larger of the two pixel pitches projected, pitch·h/f. None for a cone camera."""
        if not self.is_rectangular:
            return None
        pitch_mm = max(self.sensor_width_mm / self.image_width_px,
                       self.sensor_height_mm / self.image_height_px)
        return 100.0 * height_m * pitch_mm / self.focal_length_mm

    def height_for_gsd_m(self, gsd_cm: float) -> float:
        """The highest height (m above the ground below) at which :meth:`gsd_cm` ≤ ``gsd_cm``."""
        return gsd_cm / self.gsd_cm(1.0)

    def footprint_size_m(self, height_m: float) -> tuple[float, float]:
        """Ground footprint (width, height) in metres at ``height_m`` over flat ground (for a
        cone camera: the square inscribed in its disk's bounding box, i.e. the diameter)."""
        if not self.is_rectangular:
            d = 2.0 * self.footprint_radius_m(height_m)
            return d, d
        return (height_m * self.sensor_width_mm / self.focal_length_mm,
                height_m * self.sensor_height_mm / self.focal_length_mm)

    def stitch_footprint_size_m(self, height_m: float) -> tuple[float, float]:
        """The rectangle the plan and its certificate use (width, height), metres: the
        footprint shrunk by the overlaps, (width·(1 − side), height·(1 − front)), so that
        photos whose shrunk rectangles meet overlap by at least the percentages
        (docs/camera.md, "Overlap"); then, with ``yaw_tolerance_deg``, shrunk to a rectangle
        inside every rotation of that one by up to the tolerance about its centre
        (:func:`yaw_tolerant_size`)."""
        w, h = self.footprint_size_m(height_m)
        w, h = (w * (1.0 - self.overlap_side_pct / 100.0),
                h * (1.0 - self.overlap_front_pct / 100.0))
        if self.yaw_tolerance_deg:
            w, h = yaw_tolerant_size(w, h, self.yaw_tolerance_deg)
        return w, h

    @property
    def has_overlap(self) -> bool:
        return bool(self.overlap_front_pct or self.overlap_side_pct)

    @property
    def half_angle_tan(self) -> float:
        """tan(α/2): footprint radius per metre of height (eq. 5.3)."""
        return math.tan(math.radians(self.fov_deg) / 2.0)

    def footprint_radius_m(self, height_m: float) -> float:
        """Radius of the ground disk seen from ``height_m`` above flat ground: R = h·tan(α/2)."""
        return height_m * self.half_angle_tan

    def height_for_radius_m(self, radius_m: float) -> float:
        """Inverse of :meth:`footprint_radius_m`."""
        return radius_m / self.half_angle_tan


def yaw_tolerant_size(width_m: float, height_m: float, tolerance_deg: float
                      ) -> tuple[float, float]:
    """(w, h) of a centred rectangle inside the ``width_m`` × ``height_m`` rectangle turned
    by any angle ψ with |ψ| ≤ ``tolerance_deg``: so a footprint certified at yaw θ is seen
    whatever the yaw in θ ± tolerance.

    A corner (a, b) of the inner rectangle (half-sizes) turned by ψ lies at most
    a·cos ψ + b·|sin ψ| across and a·|sin ψ| + b·cos ψ along; both grow with |ψ| while
    tan|ψ| < min(a/b, b/a). The inner rectangle touching both sides at ψ = ε solves
    a·cos ε + b·sin ε = A, a·sin ε + b·cos ε = B; where that leaves a side ≤ 0 or ε past the
    monotone range, the rectangle is instead scaled uniformly by the worst case over
    [0, ε] (a square of the smaller side at worst)."""
    A, B = width_m / 2.0, height_m / 2.0
    e = math.radians(tolerance_deg)
    if e <= 0.0:
        return width_m, height_m
    c, s = math.cos(e), math.sin(e)
    det = c * c - s * s
    a = (A * c - B * s) / det if det > 0 else -1.0
    b = (B * c - A * s) / det if det > 0 else -1.0
    if a > 0 and b > 0 and math.tan(e) < min(a / b, b / a):
        return 2.0 * a, 2.0 * b

    def worst(p: float, q: float) -> float:
        # max over ψ in [0, ε] of p·cos ψ + q·sin ψ (peak sqrt(p² + q²) at atan2(q, p))
        return math.hypot(p, q) if math.atan2(q, p) <= e else p * c + q * s
    k = min(A / worst(A, B), B / worst(B, A))
    return 2.0 * k * A, 2.0 * k * B


_SENSOR_FIELDS = ("sensor_width_mm", "sensor_height_mm", "focal_length_mm", "image_width_px",
                  "image_height_px")


def camera_catalogue() -> dict[str, dict]:
    """The shipped camera catalogue (plan_survey/data/cameras.json): name -> entry with the
    published figures and their source."""
    import json
    from importlib import resources

    text = resources.files("plan_survey").joinpath("data/cameras.json").read_text("utf-8")
    return {c["name"]: c for c in json.loads(text)["cameras"]}


def catalogue_camera(name: str) -> Camera:
    """A rectangular :class:`Camera` from the catalogue; KeyError for an unknown name."""
    entry = camera_catalogue()[name]
    return Camera(name=name, **{f: entry[f] for f in _SENSOR_FIELDS})


class Multirotor(_Endurance, _Model):
    """A multirotor that can stop and turn on the spot; limits of the point-mass model."""

    kind: Literal["multirotor"] = "multirotor"
    v_hor_m_s: float = Field(10.0, ge=MIN_SPEED_M_S, le=MAX_SPEED_M_S)
    a_hor_m_s2: float = Field(2.0, ge=MIN_ACCEL_M_S2, le=MAX_ACCEL_M_S2)
    v_ver_m_s: float = Field(3.0, ge=MIN_SPEED_M_S, le=MAX_SPEED_M_S)
    a_ver_m_s2: float = Field(1.0, ge=MIN_ACCEL_M_S2, le=MAX_ACCEL_M_S2)
    endurance_s: Optional[float] = Field(None, gt=0.0, le=MAX_ENDURANCE_S)
    reserve_fraction: float = Field(0.2, ge=0.0, lt=1.0)
    climb_power_ratio: float = Field(1.0, ge=1.0, le=10.0)

    @property
    def cruise_speed_m_s(self) -> float:
        return self.v_hor_m_s


class FixedWing(_Endurance, _Model):
    """A fixed-wing UAV at constant ``speed_m_s`` with minimum turn radius ρ.

    Give either ``turn_radius_m`` or ``bank_deg``; then ρ = v²/(g·tan φ).
    """

    kind: Literal["fixed-wing"] = "fixed-wing"
    speed_m_s: float = Field(18.0, ge=1.0, le=MAX_SPEED_M_S)
    turn_radius_m: Optional[float] = Field(None, ge=MIN_TURN_RADIUS_M)
    bank_deg: Optional[float] = Field(None, gt=0.0, lt=90.0)
    v_ver_m_s: float = Field(3.0, ge=MIN_SPEED_M_S, le=MAX_SPEED_M_S)
    endurance_s: Optional[float] = Field(None, gt=0.0, le=MAX_ENDURANCE_S)
    reserve_fraction: float = Field(0.2, ge=0.0, lt=1.0)
    climb_power_ratio: float = Field(1.0, ge=1.0, le=10.0)

    @model_validator(mode="after")
    def _one_radius_source(self) -> "FixedWing":
        if self.turn_radius_m is not None and self.bank_deg is not None:
            raise ValueError("give either turn_radius_m or bank_deg, not both")
        if self.turn_radius_m is None and self.min_turn_radius_m < MIN_TURN_RADIUS_M:
            raise ValueError(
                f"speed_m_s {self.speed_m_s} m/s gives a turn radius of "
                f"{self.min_turn_radius_m:.3g} m, below the {MIN_TURN_RADIUS_M:g} m minimum: "
                "give a higher speed, a smaller bank_deg or turn_radius_m"
            )
        return self

    @property
    def min_turn_radius_m(self) -> float:
        """ρ in metres: given, or from the bank angle, or from a default 30° bank."""
        if self.turn_radius_m is not None:
            return self.turn_radius_m
        bank = self.bank_deg if self.bank_deg is not None else 30.0
        return self.speed_m_s**2 / (GRAVITY_M_S2 * math.tan(math.radians(bank)))

    @property
    def cruise_speed_m_s(self) -> float:
        return self.speed_m_s


Vehicle = Union[Multirotor, FixedWing]


class Limits(_Model):
    """Altitude band, neighbourhood radius and safety margins (eq. 5.2, 5.4).

    ``min_alt_m``/``max_alt_m`` are AGL; ``altitude_m`` fixes the survey altitude (AGL).
    ``delta_m`` is δ (a vantage point may be passed within δ), ``separation_m`` is c1
    (waypoints and UAVs at least c1 apart), ``clearance_m`` is c2 (to terrain/obstacles).
    """

    min_alt_m: float = Field(20.0, gt=0.0, le=MAX_ALT_M)
    max_alt_m: float = Field(120.0, gt=0.0, le=MAX_ALT_M)
    altitude_m: Optional[float] = Field(None, gt=0.0, le=MAX_ALT_M)
    delta_m: float = Field(2.0, gt=0.0, le=MAX_MARGIN_M)
    separation_m: float = Field(5.0, gt=0.0, le=MAX_MARGIN_M)
    clearance_m: float = Field(3.0, gt=0.0, le=MAX_MARGIN_M)
    #: line of sight (obstacles, DEM) certified for every camera position within δ of each
    #: vantage point (δ-robust seen-sets), not at the points alone: what a flown photo is
    #: sure to see, at several times the planning cost (docs/terrain.md); opt-in
    robust_los: bool = False

    @model_validator(mode="after")
    def _consistent(self) -> "Limits":
        if self.min_alt_m > self.max_alt_m:
            raise ValueError(
                f"min_alt_m {self.min_alt_m} m is above max_alt_m {self.max_alt_m} m"
            )
        if self.delta_m >= self.separation_m / 2.0:
            raise ValueError(
                f"delta_m {self.delta_m} m must be below half of separation_m "
                f"({self.separation_m} m / 2), as c1 > 2δ requires"
            )
        if self.clearance_m <= self.delta_m:
            raise ValueError(
                f"clearance_m {self.clearance_m} m must exceed delta_m {self.delta_m} m (c2 > δ)"
            )
        return self
