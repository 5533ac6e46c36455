"""Vehicle commands over a :class:`Transport`: COMMAND_LONG with its ACK, arming, flight modes
per flavour, mission start, home position and message requests."""
from __future__ import annotations

import time
from typing import Optional

from ..errors import LinkError
from .defs import (ARDUPILOT, COPTER_MODES, M, PLANE_MODES, PX4_MAIN_AUTO, PX4_SUB_MISSION,
                   command_name, mav_result_name)
from .transport import ANSWER, DEFAULT_TIMEOUT_S, KEEP_WAITING, MAX_RETRIES, Transport


class Commands(Transport):
    """Commands and requests to the vehicle (each one :meth:`Transport.request`)."""

    def command(self, cmd: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, p5=0.0, p6=0.0, p7=0.0,
                *, timeout_s: float = DEFAULT_TIMEOUT_S, retries: int = MAX_RETRIES) -> int:
        """COMMAND_LONG with retries (confirmation counts up); returns the MAV_RESULT.
        MAV_RESULT_IN_PROGRESS restarts the attempt's timeout."""
        ts, tc = self.target_system, self.target_component
        m = self.request(
            lambda attempt: self.mav.command_long_send(ts, tc, cmd, min(attempt, 255),
                                                       p1, p2, p3, p4, p5, p6, p7),
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd,
            lambda m: KEEP_WAITING if m.result == M.MAV_RESULT_IN_PROGRESS else ANSWER,
            what=command_name(cmd), timeout_s=timeout_s, retries=retries,
            timed_out=f"no COMMAND_ACK for {command_name(cmd)} after {retries} retries")
        return int(m.result)

    def command_ok(self, cmd: int, *params, what: Optional[str] = None) -> None:
        r = self.command(cmd, *params)
        if r != M.MAV_RESULT_ACCEPTED:
            raise LinkError(self.name, f"{what or command_name(cmd)} refused: "
                                       f"{mav_result_name(r)}")

    def arm(self) -> None:
        self.command_ok(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")

    def disarm(self) -> None:
        self.command_ok(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, what="disarming")

    def set_mode(self, name: str) -> None:
        """Flight mode by name: PX4 ``MISSION``/``LOITER``/``RTL``/``LAND``/``POSCTL``;
        ArduPilot its mode names (``AUTO``, ``GUIDED``, ``LOITER``, ``RTL``...)."""
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.flavour == ARDUPILOT:
            table = PLANE_MODES if self.is_plane else COPTER_MODES
            if name not in table:
                raise LinkError(self.name, f"unknown ArduPilot mode {name!r}")
            self.command_ok(M.MAV_CMD_DO_SET_MODE, base, table[name], what=f"mode {name}")
            return
        px4 = {"POSCTL": (3, 0), "MISSION": (PX4_MAIN_AUTO, PX4_SUB_MISSION),
               "LOITER": (4, 3), "RTL": (4, 5), "LAND": (4, 6), "TAKEOFF": (4, 2)}
        if name not in px4:
            raise LinkError(self.name, f"unknown PX4 mode {name!r}")
        main, sub = px4[name]
        self.command_ok(M.MAV_CMD_DO_SET_MODE, base, main, sub, what=f"mode {name}")

    def set_current(self, seq: int) -> None:
        """MAV_CMD_DO_SET_MISSION_CURRENT (seq in the vehicle's numbering)."""
        self.command_ok(M.MAV_CMD_DO_SET_MISSION_CURRENT, seq, what=f"set current item {seq}")

    def start(self) -> None:
        """Start the uploaded mission as the flavour needs.

        PX4: arm, then MAV_CMD_MISSION_START (PX4 switches to AUTO.MISSION and takes off).
        ArduPilot: GUIDED (arming is refused in AUTO), arm, then MAV_CMD_MISSION_START (which
        switches to AUTO); if MISSION_START is unsupported, switch to AUTO instead.
        """
        if self.flavour == ARDUPILOT:
            self.set_mode("GUIDED")
            self.arm()
            r = self.command(M.MAV_CMD_MISSION_START, 0, 0)
            if r == M.MAV_RESULT_UNSUPPORTED:
                self.set_mode("AUTO")
            elif r != M.MAV_RESULT_ACCEPTED:
                raise LinkError(self.name, f"mission start refused: {mav_result_name(r)}")
            return
        self.arm()
        r = self.command(M.MAV_CMD_MISSION_START, 0, 0)
        if r == M.MAV_RESULT_UNSUPPORTED:
            self.command_ok(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            PX4_MAIN_AUTO, PX4_SUB_MISSION, what="mode MISSION")
        elif r != M.MAV_RESULT_ACCEPTED:
            raise LinkError(self.name, f"mission start refused: {mav_result_name(r)}")

    def rtl(self) -> None:
        self.command_ok(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, what="return to launch")

    def home_position(self, timeout_s: float = 3.0) -> Optional[tuple[float, float, float]]:
        """The vehicle's home as (lat deg, lon deg, alt m AMSL), or None if it sends none.

        A HOME_POSITION already heard is used; else it is asked for with
        MAV_CMD_REQUEST_MESSAGE (and, if that is refused, the older MAV_CMD_GET_HOME_POSITION),
        and awaited until ``timeout_s``. A vehicle without a home (no GPS fix) answers
        neither; None then."""
        deadline = time.monotonic() + timeout_s
        if self.telemetry.home is None:
            for cmd, params in ((M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_HOME_POSITION,)),
                                (M.MAV_CMD_GET_HOME_POSITION, ())):
                try:
                    r = self.command(cmd, *params, timeout_s=0.5, retries=2)
                except LinkError:
                    continue       # no COMMAND_ACK: try the other way, then wait
                if r == M.MAV_RESULT_ACCEPTED or self.telemetry.home is not None:
                    break
            while self.telemetry.home is None and time.monotonic() < deadline:
                self.pump(min(0.05, max(0.0, deadline - time.monotonic())))
        h = self.telemetry.home
        if h is None:
            return None
        return (h.latitude / 1e7, h.longitude / 1e7, h.altitude / 1000.0)

    def request_message(self, msg_id: int, timeout_s: float = DEFAULT_TIMEOUT_S):
        """MAV_CMD_REQUEST_MESSAGE, then wait for that message; returns it."""
        name = M.mavlink_map[msg_id].msgname if msg_id in M.mavlink_map else str(msg_id)
        self.command_ok(M.MAV_CMD_REQUEST_MESSAGE, msg_id, what=f"request {name}")
        m = self.wait(lambda m: m.get_msgId() == msg_id, timeout_s)
        if m is None:
            raise LinkError(self.name, f"{name} not received after request")
        return m
