"""The simulated MAVLink camera carried by every simulated vehicle.

It is its own MAVLink component (``MAV_COMP_ID_CAMERA`` = 100) of the vehicle's system, as
real MAVLink cameras are: it sends its own HEARTBEAT (MAV_TYPE_CAMERA, MAV_AUTOPILOT_INVALID)
and answers, from component 100,

* MAV_CMD_REQUEST_MESSAGE for CAMERA_INFORMATION (sensor size, focal length, resolution and
  CAMERA_CAP_FLAGS_CAPTURE_IMAGE | CAPTURE_VIDEO) and CAMERA_CAPTURE_STATUS,
* MAV_CMD_IMAGE_START_CAPTURE (single shot or a count), MAV_CMD_VIDEO_START_CAPTURE and
  MAV_CMD_VIDEO_STOP_CAPTURE, as commands and as mission items (the vehicle hands it the
  items it executes).

A capture records the camera position at that instant: the vehicle's position (the point at
which the waypoint before the item was reached, interpolated within the physics step, when
the item follows a waypoint: that is the instant the autopilot executes it), its altitude,
heading and attitude, and the gimbal's pitch and yaw; then CAMERA_IMAGE_CAPTURED goes out
with lat/lon/alt/relative_alt, the camera's orientation quaternion q (w, x, y, z; the
gimbal is stabilised: it holds its commanded pitch whatever the vehicle's tilt, and its yaw
follows the vehicle), image_index (from 0) and capture_result 1.

The gimbal starts level (pitch 0°): a mission that never points it down (no
DO_GIMBAL_MANAGER_PITCHYAW / DO_MOUNT_CONTROL) takes oblique pictures, which the flown
coverage counts as covering nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from ..mavlink.defs import M

CAMERA_COMPONENT_ID = M.MAV_COMP_ID_CAMERA
#: the commands the camera component handles (others addressed to it: UNSUPPORTED)
CAMERA_COMMANDS = {M.MAV_CMD_IMAGE_START_CAPTURE, M.MAV_CMD_IMAGE_STOP_CAPTURE,
                   M.MAV_CMD_VIDEO_START_CAPTURE, M.MAV_CMD_VIDEO_STOP_CAPTURE}
GIMBAL_COMMANDS = {M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, M.MAV_CMD_DO_MOUNT_CONTROL}
CAMERA_MESSAGES = {M.MAVLINK_MSG_ID_CAMERA_INFORMATION, M.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS}


@dataclass(frozen=True)
class Capture:
    """One picture: simulated time, local x/y (m), z AMSL (m), heading (rad from north,
    clockwise), the gimbal's pitch (deg, -90 = straight down) and the image index."""

    t_s: float
    x_m: float
    y_m: float
    z_amsl_m: float
    heading_rad: float
    gimbal_pitch_deg: float
    image_index: int


def _quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """(w, x, y, z) of the Z-Y-X (yaw, pitch, roll) rotation, radians (MAVLink's convention)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


class SimCamera:
    """The camera component of a :class:`~.vehicle.SimVehicle` (see the module docstring).

    ``camera`` is a models.Camera (its sensor and lens go into CAMERA_INFORMATION when it is
    rectangular); the vehicle passes itself as ``vehicle`` for position, time and sending.
    """

    def __init__(self, vehicle, camera=None):
        self.vehicle = vehicle
        self.camera = camera
        self.captures: list[Capture] = []
        #: (start_t_s, stop_t_s or None) of each video recording
        self.videos: list[list] = []
        self.gimbal_pitch_deg = 0.0
        self.gimbal_yaw_deg = 0.0
        self.last_capture_seq: Optional[int] = None
        #: messages held back until the command's COMMAND_ACK has gone out
        self.pending: list = []
        self._defer = False

    # ------------------------------------------------------------------ commands
    def command(self, cmd: int, p: list, *, position=None, defer: bool = False,
                heading_rad: Optional[float] = None) -> tuple[int, Optional[int]]:
        """(MAV_RESULT, message id to send after the ack) for a command or mission item.
        ``position`` (t_s, x, y, z) is where the capture is taken (default: now); ``defer``
        holds CAMERA_IMAGE_CAPTURED in :attr:`pending` (a command's ack goes first);
        ``heading_rad`` is the vehicle's heading at the capture (default: its current one)."""
        self._defer = defer
        A, D, U = M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED, M.MAV_RESULT_UNSUPPORTED
        if cmd == M.MAV_CMD_REQUEST_MESSAGE:
            mid = int(p[0])
            return (A, mid) if mid in CAMERA_MESSAGES else (U, None)
        if cmd == M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            pitch, yaw = float(p[0]), float(p[1])
            if not (math.isnan(pitch) or -180.0 <= pitch <= 180.0):
                return D, None
            if not math.isnan(pitch):
                self.gimbal_pitch_deg = pitch
            if math.isfinite(yaw):
                self.gimbal_yaw_deg = yaw
            return A, None
        if cmd == M.MAV_CMD_DO_MOUNT_CONTROL:
            pitch, yaw = float(p[0]), float(p[2])
            if not (math.isfinite(pitch) and -180.0 <= pitch <= 180.0):
                return D, None
            self.gimbal_pitch_deg = pitch
            self.gimbal_yaw_deg = yaw if math.isfinite(yaw) else 0.0
            return A, None
        if cmd == M.MAV_CMD_IMAGE_START_CAPTURE:
            count = p[2]
            if not math.isfinite(count) or count < 0:
                return D, None
            seq = p[3]
            if int(count) == 1 and math.isfinite(seq) and seq > 0:
                if self.last_capture_seq == int(seq):
                    return A, None       # a retransmitted command: no double capture
                self.last_capture_seq = int(seq)
            for _ in range(max(1, int(count))):   # interval captures are not timed here
                self._capture(position, heading_rad)
                if int(count) == 0:
                    break
            return A, None
        if cmd == M.MAV_CMD_IMAGE_STOP_CAPTURE:
            return A, None
        if cmd == M.MAV_CMD_VIDEO_START_CAPTURE:
            if not self.videos or self.videos[-1][1] is not None:
                self.videos.append([self.vehicle.sim_t, None])
            return A, None
        if cmd == M.MAV_CMD_VIDEO_STOP_CAPTURE:
            if self.videos and self.videos[-1][1] is None:
                self.videos[-1][1] = self.vehicle.sim_t
            return A, None
        return U, None

    def _capture(self, position=None, heading_rad: Optional[float] = None) -> None:
        v = self.vehicle
        s = v.state
        t, x, y, z = position if position is not None else (v.sim_t, s.x, s.y, s.z)
        heading = s.heading if heading_rad is None else heading_rad
        cap = Capture(float(t), float(x), float(y), float(z), float(heading),
                      float(self.gimbal_pitch_deg), len(self.captures))
        self.captures.append(cap)
        if self._defer:
            self.pending.append(self.image_captured_msg(cap))
        else:
            v.send_as_camera(self.image_captured_msg(cap))

    # ------------------------------------------------------------------ messages
    def image_captured_msg(self, cap: Capture):
        v = self.vehicle
        lon, lat = v.frame.to_wgs84(cap.x_m, cap.y_m)
        yaw = cap.heading_rad + math.radians(self.gimbal_yaw_deg)
        q = _quaternion(0.0, math.radians(cap.gimbal_pitch_deg), yaw)
        return v.mav.camera_image_captured_encode(
            int(cap.t_s * 1000) & 0xFFFFFFFF, 0, 0, int(round(float(lat) * 1e7)),
            int(round(float(lon) * 1e7)), int(round(cap.z_amsl_m * 1000)),
            int(round((cap.z_amsl_m - v.home_amsl) * 1000)), q, cap.image_index, 1, b"")

    def message(self, mid: int):
        v = self.vehicle
        t_ms = int(v.sim_t * 1000) & 0xFFFFFFFF
        if mid == M.MAVLINK_MSG_ID_CAMERA_INFORMATION:
            cam = self.camera
            rect = cam is not None and getattr(cam, "is_rectangular", False)
            flags = M.CAMERA_CAP_FLAGS_CAPTURE_IMAGE | M.CAMERA_CAP_FLAGS_CAPTURE_VIDEO
            name = (getattr(cam, "name", None) or ("rectangular" if rect else "cone"))
            return v.mav.camera_information_encode(
                t_ms, list(b"plan-survey".ljust(32, b"\0")),
                list(name.encode()[:32].ljust(32, b"\0")), 0,
                float(cam.focal_length_mm) if rect else 0.0,
                float(cam.sensor_width_mm) if rect else 0.0,
                float(cam.sensor_height_mm) if rect else 0.0,
                int(cam.image_width_px) if rect else 0, int(cam.image_height_px) if rect else 0,
                0, flags, 0, b"")
        if mid == M.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS:
            recording = bool(self.videos) and self.videos[-1][1] is None
            rec_ms = int((v.sim_t - self.videos[-1][0]) * 1000) if recording else 0
            return v.mav.camera_capture_status_encode(t_ms, 0, 1 if recording else 0, 0.0,
                                                      rec_ms, float("nan"), len(self.captures))
        return None

    def heartbeat_msg(self):
        return self.vehicle.mav.heartbeat_encode(M.MAV_TYPE_CAMERA, M.MAV_AUTOPILOT_INVALID, 0,
                                                 0, M.MAV_STATE_ACTIVE, 3)
