"""The MAVLink mission protocol (MAVLink devguide, services/mission.md), on a :class:`Transport`.

* upload: MISSION_COUNT → vehicle MISSION_REQUEST_INT(seq) (or the deprecated
  MISSION_REQUEST, answered with MISSION_ITEM_INT too) → MISSION_ITEM_INT → … → MISSION_ACK.
  The vehicle drives it, so it is a loop of its own, not a :meth:`Transport.request`.
* download: MISSION_REQUEST_LIST → MISSION_COUNT → MISSION_REQUEST_INT/MISSION_ITEM_INT … →
  MISSION_ACK from us; each exchange a :meth:`Transport.request`.
* timeouts 1.5 s (250 ms while items flow), at most 5 retries of a message; a timeout is not
  an error until the retries are spent. MISSION_ACK(MAV_MISSION_INVALID_SEQUENCE) is
  tolerated (ArduPilot sends it for a duplicate or out-of-order item and continues); any
  other non-ACCEPTED ack raises LinkError naming the MAV_MISSION_RESULT code. Every
  transfer ends within :func:`link_deadline_s`.

Success means: the vehicle's MISSION_ACK(MAV_MISSION_ACCEPTED) after our last item AND a
download that equals what was sent (up to float32 rounding; ArduPilot's seq 0 is its own
home and only checked to be a waypoint). Nothing less is reported as uploaded.

Flavour (from HEARTBEAT.autopilot): ArduPilot gets a home item at seq 0 and the mission from
seq 1; PX4 gets the items as they are, with DO_ commands in MAV_FRAME_MISSION.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

from ..errors import LinkError
from .defs import GENERIC, M, WireItem, compare_downloads, mission_result_name, \
    wire_items_from_mission
from .transport import (ANSWER, DEFAULT_TIMEOUT_S, ITEM_TIMEOUT_S, MAX_RETRIES, Transport,
                        TransferTimeout, UselessReplies, VehicleMisbehaves)

#: overall deadline of one vehicle's mission transfer: LINK_DEADLINE_BASE_S +
#: LINK_DEADLINE_PER_ITEM_S × items (upload, both attempts and the verifying download)
LINK_DEADLINE_BASE_S = 20.0
LINK_DEADLINE_PER_ITEM_S = 1.0


def link_deadline_s(n_items: int, override_s: Optional[float] = None) -> float:
    """Overall deadline (s) of a mission transfer of ``n_items`` items on the wire:
    ``override_s`` (``--link-timeout``) if given, else 20 s + 1 s per item."""
    if override_s is not None:
        return float(override_s)
    return LINK_DEADLINE_BASE_S + LINK_DEADLINE_PER_ITEM_S * max(0, int(n_items))


@dataclass
class UploadResult:
    """Outcome of one vehicle's upload. ``ok`` only with ACK ACCEPTED and a matching download."""

    uav_id: int
    url: str
    ok: bool
    flavour: Optional[str] = None
    items_sent: int = 0
    verified: bool = False
    ack: Optional[str] = None
    error: Optional[str] = None
    elapsed_s: float = 0.0
    sysid: Optional[int] = None



class MissionProtocol(Transport):
    """Mission upload, download, clear and the verified upload of a whole mission."""

    def _mission_msg(self, mission_type: int):
        def pred(m):
            return (m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
                    and int(getattr(m, "mission_type", 0) or 0) == mission_type)
        return pred

    def _deadline(self, n_items: int, deadline: Optional[float]) -> float:
        """Absolute monotonic deadline of a transfer: the caller's, or one from now."""
        if deadline is not None:
            return deadline
        self._deadline_total_s = link_deadline_s(n_items, self.link_timeout_s)
        return time.monotonic() + self._deadline_total_s

    def upload_items(self, items: Sequence[WireItem], mission_type: int = 0,
                     progress: Optional[Callable[[int, int], None]] = None, *,
                     deadline: Optional[float] = None) -> str:
        """Upload ``items`` (seq 0..n-1). Returns the ACK name; LinkError on failure.

        Ends by ``deadline`` (time.monotonic(); default: :func:`link_deadline_s` from now)."""
        with self._transfer():
            return self._upload_items(items, mission_type, progress,
                                      self._deadline(len(items), deadline))

    def _upload_items(self, items: Sequence[WireItem], mission_type: int,
                      progress: Optional[Callable[[int, int], None]], deadline: float) -> str:
        ts, tc = self.target_system, self.target_component
        n = len(items)
        for k, it in enumerate(items):
            if it.seq != k:
                raise ValueError(f"item {k} has seq {it.seq}")
        msgs = [it.to_msg(self.mav, ts, tc) for it in items]
        # the item the vehicle will most likely ask for next, packed while it is busy with
        # the last one: (seq, link sequence number it was packed with, bytes)
        ahead: Optional[tuple[int, int, bytes]] = None

        def send_item(seq: int) -> None:
            nonlocal ahead
            if ahead is not None and ahead[0] == seq and ahead[1] == self.mav.seq:
                self._send_packed(ahead[2])
            else:   # packed afresh: link sequence numbers and signing timestamps move on
                self.mav.send(msgs[seq])
            ahead = None
            if seq + 1 < n:
                ahead = (seq + 1, self.mav.seq, msgs[seq + 1].pack(self.mav))
        self._queue.clear()
        self.mav.mission_count_send(ts, tc, n, mission_type)
        last = None          # None: the COUNT; else the last item sent in order
        sent_last = False
        highest = -1         # the highest seq sent in order (0, 1, 2, ...)
        timeouts = 0         # per item: timeouts since the transfer last advanced
        useless = UselessReplies()  # per item: replies that did not advance it
        timeout = DEFAULT_TIMEOUT_S
        wait_until = time.monotonic() + timeout   # not extended by useless replies
        pred = self._mission_msg(mission_type)

        def wanted() -> str:
            return "the MISSION_ACK" if sent_last else f"item {highest + 1}"

        while True:
            now = time.monotonic()
            if now >= deadline:
                raise self.past_deadline(deadline, f"mission upload ({n} items, at "
                                          f"{wanted()})", useless)
            m = self.wait(pred, min(wait_until, deadline) - now)
            if m is None:
                if time.monotonic() >= deadline:
                    continue
                timeouts += 1
                if timeouts > MAX_RETRIES:
                    what = ("MISSION_REQUEST after MISSION_COUNT" if last is None else
                            f"reply after item {last}")
                    did = f"; the vehicle {useless.describe()}" if useless.total else ""
                    raise TransferTimeout(self.name, f"mission upload timed out: no {what} after "
                                               f"{MAX_RETRIES} retries{did}")
                if last is None:
                    self.mav.mission_count_send(ts, tc, n, mission_type)
                else:
                    send_item(last)
                wait_until = time.monotonic() + timeout
                continue
            if m.get_type() == "MISSION_ACK":
                code = int(m.type)
                if code == M.MAV_MISSION_ACCEPTED:
                    if n == 0 or sent_last:
                        return mission_result_name(code)
                    # a stale ACK of an earlier transfer: not ours
                    useless.add("stale", "kept acknowledging stale MAV_MISSION_ACCEPTED",
                                f"(before our last item was sent) instead of requesting "
                                f"{wanted()}")
                elif code == M.MAV_MISSION_INVALID_SEQUENCE:
                    # ArduPilot: duplicate/out-of-order item; the transfer continues
                    useless.add("invalid", "kept acknowledging MAV_MISSION_INVALID_SEQUENCE",
                                f"instead of requesting {wanted()}")
                elif code == M.MAV_MISSION_NO_SPACE:
                    raise LinkError(self.name, f"vehicle rejected the mission: "
                                               f"{mission_result_name(code)} ({code}): its "
                                               f"mission storage cannot hold {n} items; "
                                               f"plan fewer items per UAV (more --uavs), "
                                               f"nothing was truncated")
                else:
                    raise LinkError(self.name, f"vehicle rejected the mission: "
                                               f"{mission_result_name(code)} ({code})")
            else:
                seq = int(m.seq)
                if not 0 <= seq < n:
                    useless.add("range", f"requested seq {seq} outside 0..{n - 1}")
                else:
                    send_item(seq)    # a repeat too: our item may have been lost
                    wait_until = time.monotonic() + timeout
                    if seq == highest + 1:        # the transfer advances
                        highest = last = seq      # a timeout resends this one
                        timeouts = 0
                        useless.reset()
                        if seq == n - 1:
                            sent_last = True
                        if progress:
                            progress(seq + 1, n)
                        timeout = ITEM_TIMEOUT_S if not sent_last else DEFAULT_TIMEOUT_S / 3
                        wait_until = time.monotonic() + timeout
                    else:
                        useless.add(f"seq{seq}", f"requested seq {seq}",
                                    f"while {wanted()} was due")
            if useless.exhausted:
                raise VehicleMisbehaves(self.name, f"mission upload ({n} items) abandoned: "
                                                   f"the vehicle {useless.describe()}")

    def download_items(self, mission_type: int = 0, *, expected_count: Optional[int] = None,
                       deadline: Optional[float] = None) -> list[WireItem]:
        """Download the vehicle's stored list (ArduPilot: with home at seq 0).

        With ``expected_count`` (what was uploaded) a different MISSION_COUNT ends the
        download at once (LinkError) instead of fetching up to 65,535 items first."""
        with self._transfer():
            return self._download_items(mission_type, expected_count, deadline)

    def _download_items(self, mission_type: int, expected_count: Optional[int],
                        deadline: Optional[float]) -> list[WireItem]:
        ts, tc = self.target_system, self.target_component
        self._queue.clear()
        # until the count is known, the deadline of the expected (or an empty) list
        end = self._deadline(expected_count or 0, deadline)
        useless = UselessReplies()

        def mission_msg(m) -> bool:
            return (m.get_type() in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
                                     "MISSION_ACK")
                    and int(getattr(m, "mission_type", 0) or 0) == mission_type)

        def exchange(send, accept, what: str):
            """Send, wait for the reply ``accept`` takes (or a refusal); retries, useless
            replies and the deadline bounded by :meth:`request`."""
            def judge(m):
                t = m.get_type()
                if (t == "MISSION_ACK" and self._is_nack(m, mission_type)) or accept(m):
                    return ANSWER
                if t == "MISSION_ACK":
                    return (f"ack{int(m.type)}", f"kept acknowledging "
                            f"{mission_result_name(int(m.type))}", f"instead of sending {what}")
                if t == "MISSION_COUNT":
                    return ("count", f"sent MISSION_COUNT {int(m.count)}", f"instead of {what}")
                return (f"item{int(m.seq)}", f"sent item {int(m.seq)}", f"instead of {what}")
            return self.request(lambda attempt: send(), mission_msg, judge,
                                what=f"mission download (at {what})",
                                timeout_s=DEFAULT_TIMEOUT_S if "COUNT" in what else ITEM_TIMEOUT_S,
                                deadline=end, useless=useless,
                                timed_out=f"mission download timed out: no {what} after "
                                          f"{MAX_RETRIES} retries",
                                abandoned="mission download abandoned")

        m = exchange(lambda: self.mav.mission_request_list_send(ts, tc, mission_type),
                     lambda m: m.get_type() == "MISSION_COUNT", "the MISSION_COUNT")
        if m.get_type() == "MISSION_ACK":
            raise LinkError(self.name, f"vehicle refused the download: "
                                       f"{mission_result_name(int(m.type))} ({int(m.type)})")
        count = int(m.count)
        if expected_count is not None and count != expected_count:
            raise LinkError(self.name, f"downloaded mission does not match the upload: the "
                                       f"vehicle reports {count} items, uploaded "
                                       f"{expected_count}")
        if deadline is None and expected_count is None:
            end = self._deadline(count, None)
        items: list[WireItem] = []
        for seq in range(count):
            got = exchange(lambda: self.mav.mission_request_int_send(ts, tc, seq, mission_type),
                           lambda m: (m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM")
                                      and int(m.seq) == seq), f"item {seq}")
            if got.get_type() == "MISSION_ACK":
                raise LinkError(self.name, f"vehicle aborted the download at item {seq}: "
                                           f"{mission_result_name(int(got.type))}")
            items.append(WireItem.from_msg(got))
        self.mav.mission_ack_send(ts, tc, M.MAV_MISSION_ACCEPTED, mission_type)
        return items

    @staticmethod
    def _is_nack(m, mission_type) -> bool:
        return (m.get_type() == "MISSION_ACK"
                and int(getattr(m, "mission_type", 0) or 0) == mission_type
                and int(m.type) not in (M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_INVALID_SEQUENCE))

    def clear(self, mission_type: int = 0, *, deadline: Optional[float] = None) -> None:
        """MISSION_CLEAR_ALL → MISSION_ACK (retried; ends by the deadline)."""
        ts, tc = self.target_system, self.target_component
        end = self._deadline(0, deadline)
        self._queue.clear()
        m = self.request(lambda attempt: self.mav.mission_clear_all_send(ts, tc, mission_type),
                         lambda m: m.get_type() == "MISSION_ACK"
                         and int(getattr(m, "mission_type", 0) or 0) == mission_type,
                         lambda m: ANSWER, what="mission clear", timeout_s=DEFAULT_TIMEOUT_S,
                         deadline=end, timed_out=f"clear timed out: no MISSION_ACK after "
                                                 f"{MAX_RETRIES} retries")
        if int(m.type) != M.MAV_MISSION_ACCEPTED:
            raise LinkError(self.name, f"vehicle refused to clear the mission: "
                                       f"{mission_result_name(int(m.type))}")

    def upload_mission(self, mission, progress=None, *, attempts: int = 2) -> UploadResult:
        """Upload a types.Mission, then download and compare. LinkError unless both succeed.

        A transfer whose retries ran out (TransferTimeout) is started afresh, ``attempts``
        times in all; a rejection (NACK) or a mismatch is never retried. Everything (every
        attempt, the verifying download) ends within :func:`link_deadline_s` of the item
        count (or ``link_timeout_s``), else LinkError.
        """
        t0 = time.monotonic()
        if self.target_system is None:
            raise LinkError(self.name, "not connected (no heartbeat yet)")
        wire = wire_items_from_mission(mission, self.flavour or GENERIC)
        self._deadline_total_s = link_deadline_s(len(wire), self.link_timeout_s)
        deadline = t0 + self._deadline_total_s
        for attempt in range(attempts):
            try:
                ack = self.upload_items(wire, progress=progress, deadline=deadline)
                got = self.download_items(expected_count=len(wire), deadline=deadline)
                break
            except TransferTimeout:
                if attempt == attempts - 1 or time.monotonic() >= deadline:
                    raise
        why = compare_downloads(wire, got, self.flavour or GENERIC)
        if why is not None:
            raise LinkError(self.name, f"downloaded mission does not match the upload: {why}")
        return UploadResult(uav_id=mission.uav_id, url=self.url, ok=True, flavour=self.flavour,
                            items_sent=len(wire), verified=True, ack=ack,
                            elapsed_s=time.monotonic() - t0, sysid=self.target_system)
