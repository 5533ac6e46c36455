"""Vehicle side of the MAVLink mission protocol (upload, download, clear, per flavour).

Timers are in WALL time: the link is not sped up with the simulated clock. Defaults follow
the devguide (mission.md, "Timeouts and Retries"): 250 ms per item, 1500 ms otherwise, at
most 5 retries.

Flavour behaviour modelled (PX4 mavlink_mission.cpp, ArduPilot MissionItemProtocol):

* requests: PX4 sends MISSION_REQUEST_INT; ArduPilot (``use_old_request``) the deprecated
  MISSION_REQUEST — a client must answer both with MISSION_ITEM_INT.
* an item with an unexpected seq: PX4 drops it silently and re-requests on timeout;
  ArduPilot answers MISSION_ACK(MAV_MISSION_INVALID_SEQUENCE) and the transfer continues.
* a second partner (other sysid/compid) sending MISSION_COUNT during an upload: ArduPilot
  answers MAV_MISSION_DENIED; PX4 answers MAV_MISSION_ERROR with STATUSTEXT
  "WPM: REJ. CMD: Busy" (PX4 addresses that ack to its current partner; we address it to the
  refused one, so that the partner in progress is not disturbed).
* any error cancels the transfer and leaves the stored mission unchanged; the new list
  replaces the old one only after the last item is accepted.
* after 5 unanswered re-requests the vehicle gives up and returns to idle (no ACK); the
  stored mission is unchanged.
* ArduPilot keeps home at seq 0: an empty/cleared mission has one item, and a download of
  item 0 reports the vehicle's current home (as AP_Mission does), not the uploaded one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

from ..mavlink.defs import (ARDUPILOT, GLOBAL_FRAMES, LOCATION_ALT_MAX_M, M, PX4,
                               SIM_NAV_COMMANDS, TERRAIN_FRAMES, WireItem, is_nav_command)

_INVALID_PARAM = (M.MAV_MISSION_INVALID_PARAM1, M.MAV_MISSION_INVALID_PARAM2,
                  M.MAV_MISSION_INVALID_PARAM3, M.MAV_MISSION_INVALID_PARAM4)

ITEM_TIMEOUT_S = 0.25
DEFAULT_TIMEOUT_S = 1.5
MAX_RETRIES = 5


@dataclass
class _Transfer:
    kind: str                 # "upload" | "download"
    partner: tuple            # (sysid, compid)
    addr: tuple               # UDP address of the partner
    mission_type: int
    count: int = 0
    expected: int = 0
    items: list = field(default_factory=list)
    last_tx_wall: float = 0.0
    retries: int = 0


@dataclass
class Fault:
    """Fault injection for tests: answer ``result`` (a MAV_MISSION_RESULT) to an upload,
    at the MISSION_COUNT (``at_seq`` None) or when item ``at_seq`` arrives."""

    result: int
    at_seq: Optional[int] = None


class MissionServer:
    """Holds the stored plans (mission, fence, rally) and runs the transfer state machine.

    ``send(msg, addr)`` sends a pymavlink message to one address; ``home_item()`` returns the
    vehicle's home as a WireItem (ArduPilot seq 0); ``on_new_mission()`` is called after an
    accepted upload or a clear.
    """

    def __init__(self, mav, flavour: str, send: Callable, home_item: Callable[[], WireItem],
                 on_new_mission: Callable[[], None], statustext: Callable[[str, int], None],
                 *, max_items: int = 2000, fault: Optional[Fault] = None):
        self.mav = mav
        self.flavour = flavour
        self.send = send
        self.home_item = home_item
        self.on_new_mission = on_new_mission
        self.statustext = statustext
        self.max_items = max_items
        self.fault = fault
        self.use_old_request = flavour == ARDUPILOT
        self.plans: dict[int, list[WireItem]] = {0: [], 1: [], 2: []}
        if flavour == ARDUPILOT:
            self.plans[0] = [home_item()]
        self.transfer: Optional[_Transfer] = None
        # the last completed upload, to re-ACK a repeated final item whose ACK was lost
        self._last_done: Optional[tuple] = None
        self.uploads_accepted = 0

    # ----------------------------------------------------------------- helpers
    @property
    def mission(self) -> list[WireItem]:
        return self.plans[0]

    def _ack(self, addr, partner, result: int, mission_type: int) -> None:
        self.send(self.mav.mission_ack_encode(partner[0], partner[1], result, mission_type), addr)

    def _request(self, t: _Transfer, now: float) -> None:
        if self.use_old_request and t.mission_type == 0:
            msg = self.mav.mission_request_encode(t.partner[0], t.partner[1], t.expected,
                                                  t.mission_type)
        else:
            msg = self.mav.mission_request_int_encode(t.partner[0], t.partner[1], t.expected,
                                                      t.mission_type)
        self.send(msg, t.addr)
        t.last_tx_wall = now

    def _validate(self, it: WireItem) -> int:
        """MAV_MISSION_RESULT for one received item (ACCEPTED if the vehicle can fly it)."""
        if it.mission_type != 0:
            return M.MAV_MISSION_ACCEPTED
        if self.flavour == ARDUPILOT and it.seq == 0:
            return M.MAV_MISSION_ACCEPTED  # home slot
        for k, code in enumerate(_INVALID_PARAM):
            v = (it.param1, it.param2, it.param3, it.param4)[k]
            # ±inf is never a parameter; NaN only where it means "unchanged" (e.g. yaw),
            # not in DO_JUMP's target and repeat count
            if math.isinf(v) or (math.isnan(v) and it.command == M.MAV_CMD_DO_JUMP and k < 2):
                return code
        nav = is_nav_command(it.command)
        if nav and it.command not in SIM_NAV_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED
        if self.flavour == PX4:
            if it.command == M.MAV_CMD_NAV_LOITER_TURNS:
                return M.MAV_MISSION_UNSUPPORTED
            if it.frame in TERRAIN_FRAMES:
                return M.MAV_MISSION_UNSUPPORTED_FRAME
            if not nav and it.frame != M.MAV_FRAME_MISSION:
                return M.MAV_MISSION_UNSUPPORTED_FRAME
        if nav and it.command != M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if it.frame not in GLOBAL_FRAMES:
                return M.MAV_MISSION_UNSUPPORTED_FRAME
            if abs(it.x) > 900_000_000:
                return M.MAV_MISSION_INVALID_PARAM5_X
            if abs(it.y) > 1_800_000_000:
                return M.MAV_MISSION_INVALID_PARAM6_Y
            if not math.isfinite(it.z) or abs(it.z) >= LOCATION_ALT_MAX_M:
                return M.MAV_MISSION_INVALID_PARAM7   # AP_Mission's test
        return M.MAV_MISSION_ACCEPTED

    # ----------------------------------------------------------------- messages
    def handle(self, msg, addr, now: float) -> bool:
        """Handle a mission-protocol message; True if it was one."""
        t = msg.get_type()
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = int(getattr(msg, "mission_type", 0) or 0)
        if t == "MISSION_COUNT":
            self._on_count(msg, partner, addr, mtype, now)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(msg, partner, addr, now)
        elif t == "MISSION_REQUEST_LIST":
            self._on_request_list(partner, addr, mtype, now)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg, partner, addr, mtype, now)
        elif t == "MISSION_ACK":
            tr = self.transfer
            if tr and tr.kind == "download" and tr.partner == partner:
                self.transfer = None
        elif t == "MISSION_CLEAR_ALL":
            self._on_clear(partner, addr, mtype)
        else:
            return False
        return True

    def _busy_for(self, partner) -> bool:
        tr = self.transfer
        return tr is not None and tr.kind == "upload" and tr.partner != partner

    def _refuse_busy(self, partner, addr, mtype) -> None:
        if self.flavour == ARDUPILOT:
            self._ack(addr, partner, M.MAV_MISSION_DENIED, mtype)
        else:
            self.statustext("WPM: REJ. CMD: Busy", M.MAV_SEVERITY_CRITICAL)
            self._ack(addr, partner, M.MAV_MISSION_ERROR, mtype)

    def _on_count(self, msg, partner, addr, mtype, now) -> None:
        if self._busy_for(partner):
            self._refuse_busy(partner, addr, mtype)
            return
        count = int(msg.count)
        self._last_done = None
        if self.fault is not None and self.fault.at_seq is None:
            self.transfer = None
            self._ack(addr, partner, self.fault.result, mtype)
            return
        if count > self.max_items:
            self.transfer = None
            self._ack(addr, partner, M.MAV_MISSION_NO_SPACE, mtype)
            return
        if count == 0:  # an empty upload clears (devguide)
            self.transfer = None
            self._store(mtype, [])
            self._ack(addr, partner, M.MAV_MISSION_ACCEPTED, mtype)
            return
        # same partner sending COUNT again restarts its upload (ACK or REQUEST got lost)
        self.transfer = _Transfer("upload", partner, addr, mtype, count=count)
        self._request(self.transfer, now)

    def _on_item(self, msg, partner, addr, now) -> None:
        tr = self.transfer
        item = WireItem.from_msg(msg)
        if tr is None or tr.kind != "upload" or tr.partner != partner:
            done = self._last_done
            if done and done[0] == partner and item.seq == done[1] - 1:
                self._ack(addr, partner, M.MAV_MISSION_ACCEPTED, done[2])
            return
        if item.seq != tr.expected or item.mission_type != tr.mission_type:
            if self.flavour == ARDUPILOT:
                self._ack(addr, partner, M.MAV_MISSION_INVALID_SEQUENCE, tr.mission_type)
            return  # PX4: dropped silently; the timer re-requests
        if self.fault is not None and self.fault.at_seq == item.seq:
            self.transfer = None
            self._ack(addr, partner, self.fault.result, tr.mission_type)
            return
        result = self._validate(item)
        if result != M.MAV_MISSION_ACCEPTED:
            self.transfer = None
            self.statustext(f"Mission item {item.seq} rejected", M.MAV_SEVERITY_WARNING)
            self._ack(addr, partner, result, tr.mission_type)
            return
        tr.items.append(item)
        tr.expected += 1
        tr.retries = 0
        if tr.expected < tr.count:
            self._request(tr, now)
            return
        self.transfer = None
        self._store(tr.mission_type, tr.items)
        self._last_done = (partner, tr.count, tr.mission_type)
        self.uploads_accepted += 1
        self._ack(addr, partner, M.MAV_MISSION_ACCEPTED, tr.mission_type)

    def _store(self, mtype: int, items: list) -> None:
        if mtype == 0 and self.flavour == ARDUPILOT:
            items = [self.home_item()] + list(items[1:]) if items else [self.home_item()]
        self.plans[mtype] = list(items)
        if mtype == 0:
            self.on_new_mission()

    def _on_request_list(self, partner, addr, mtype, now) -> None:
        if self._busy_for(partner):
            self._refuse_busy(partner, addr, mtype)
            return
        items = self.plans.get(mtype, [])
        self.transfer = _Transfer("download", partner, addr, mtype, count=len(items),
                                  last_tx_wall=now)
        self.send(self.mav.mission_count_encode(partner[0], partner[1], len(items), mtype), addr)

    def _on_request(self, msg, partner, addr, mtype, now) -> None:
        items = self.plans.get(mtype, [])
        seq = int(msg.seq)
        if seq >= len(items):
            self._ack(addr, partner, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        it = items[seq]
        if self.flavour == ARDUPILOT and mtype == 0 and seq == 0:
            it = self.home_item()
        tr = self.transfer
        if tr and tr.kind == "download" and tr.partner == partner:
            tr.last_tx_wall = now
        # answered with MISSION_ITEM_INT even for the deprecated MISSION_REQUEST (devguide)
        self.send(it.to_msg(self.mav, partner[0], partner[1]), addr)

    def _on_clear(self, partner, addr, mtype) -> None:
        if self._busy_for(partner):
            self._refuse_busy(partner, addr, mtype)
            return
        self.transfer = None
        self._store(mtype, [])
        self._ack(addr, partner, M.MAV_MISSION_ACCEPTED, mtype)

    # ----------------------------------------------------------------- timers
    def poll(self, now: float) -> None:
        tr = self.transfer
        if tr is None:
            return
        if tr.kind == "upload":
            if now - tr.last_tx_wall > ITEM_TIMEOUT_S:
                tr.retries += 1
                if tr.retries > MAX_RETRIES:
                    self.transfer = None
                    self.statustext("Mission upload timeout", M.MAV_SEVERITY_WARNING)
                    return
                self._request(tr, now)
        elif now - tr.last_tx_wall > DEFAULT_TIMEOUT_S * (MAX_RETRIES + 1):
            self.transfer = None  # the GCS drives a download; give up on a silent one
