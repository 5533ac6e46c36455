"""Mission client (ground-station side) over pymavlink: connect, upload, verify, start.

Protocol (MAVLink devguide, services/mission.md):

* upload: MISSION_COUNT → vehicle MISSION_REQUEST_INT(seq) (or the deprecated
  MISSION_REQUEST, answered with MISSION_ITEM_INT too) → MISSION_ITEM_INT → … → MISSION_ACK.
* download: MISSION_REQUEST_LIST → MISSION_COUNT → MISSION_REQUEST_INT/MISSION_ITEM_INT … →
  MISSION_ACK from us.
* timeouts 1.5 s (250 ms while items flow), at most 5 retries of a message; a timeout is not
  an error until the retries are spent. MISSION_ACK(MAV_MISSION_INVALID_SEQUENCE) is
  tolerated (ArduPilot sends it for a duplicate or out-of-order item and continues); any
  other non-ACCEPTED ack raises LinkError naming the MAV_MISSION_RESULT code.

Success means: the vehicle's MISSION_ACK(MAV_MISSION_ACCEPTED) after our last item AND a
download that equals what was sent (up to float32 rounding; ArduPilot's seq 0 is its own
home and only checked to be a waypoint). Nothing less is reported as uploaded.

Flavour (from HEARTBEAT.autopilot): ArduPilot gets a home item at seq 0 and the mission from
seq 1; PX4 gets the items as they are, with DO_ commands in MAV_FRAME_MISSION.

MAVLink 2 always (the v20 dialect is used on this connection only; nothing global changes).
Signing: a 32-byte key file; we sign everything and accept only correctly signed packets.

Connection strings are pymavlink's: ``udpout:HOST:PORT`` (we send first: the simulator and
SITL listen), ``udpin:HOST:PORT`` / ``udp:HOST:PORT`` (we listen), ``tcp:HOST:PORT``,
``tcpin:HOST:PORT``, a serial device ``/dev/ttyUSB0[,BAUD]``. MAVSDK's ``udpout://h:p`` form
is accepted too.
"""
from __future__ import annotations

import contextlib
import errno
import re
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

from ..errors import InputError, LinkError
from .defs import (ARDUPILOT, GENERIC, M, MAVLink, WireItem, command_name,
                           compare_downloads, flavour_of_autopilot, iter_msgs, mav_result_name,
                           mission_result_name, wire_items_from_mission,
                           PX4_MAIN_AUTO, PX4_SUB_MISSION, COPTER_MODES, PLANE_MODES)

DEFAULT_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 5
#: while a mission transfer waits for the vehicle's next reply, poll the socket this long
#: before sleeping in select: a reply on a fast link (loopback SITL, USB) comes back within
#: ~0.1 ms, and a sleeping thread (or a halted virtual CPU) takes about as long again to
#: wake; on a radio link the poll is at most this much CPU per item
TRANSFER_POLL_S = 0.001
#: replies that do not advance a transfer (a repeated or out-of-range request, a stale or
#: INVALID_SEQUENCE ack, an item other than the one requested) tolerated per item; lossy
#: links with duplicates produce a few, a vehicle stuck in a loop produces them forever
MAX_USELESS_REPLIES = 16
#: overall deadline of one vehicle's mission transfer: LINK_DEADLINE_BASE_S +
#: LINK_DEADLINE_PER_ITEM_S × items (upload, both attempts and the verifying download)
LINK_DEADLINE_BASE_S = 20.0
LINK_DEADLINE_PER_ITEM_S = 1.0
GCS_SYSID = 255
GCS_COMPID = M.MAV_COMP_ID_MISSIONPLANNER  # 190

_HOSTPORT = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]*):(?P<port>\d{1,5})$")


def load_signing_key(path) -> bytes:
    """Read a MAVLink 2 signing key: a file of exactly 32 raw bytes (or 64 hex digits)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(str(path), f"cannot read signing key: {exc.strerror or exc}")
    if len(data) == 32:
        return data
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (ValueError, UnicodeDecodeError):
            pass
    raise InputError(str(path), f"signing key must be 32 bytes (or 64 hex digits), "
                                f"got {len(data)} bytes")


def parse_url(url: str, vehicle: str = "link") -> tuple[str, str]:
    """Validate a connection string; returns (pymavlink device string, kind).

    kind is ``udpout``, ``udpin``, ``tcp``, ``tcpin`` or ``serial``. Raises LinkError for a
    malformed string.
    """
    u = (url or "").strip()
    help_ = ("expected udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
             "or a serial device")
    if u.startswith("/dev/") or u.upper().startswith("COM"):
        return u, "serial"
    m = re.match(r"^(?P<scheme>[a-z]+):(?://)?(?P<rest>.*)$", u)
    if not m:
        raise LinkError(vehicle, f"malformed connection URL {url!r}: {help_}")
    scheme, rest = m.group("scheme"), m.group("rest")
    if scheme == "serial":
        if not rest:
            raise LinkError(vehicle, f"malformed connection URL {url!r}: no serial device")
        dev, _, baud = rest.partition(":")
        return (dev if not baud else f"{dev},{baud}"), "serial"
    kind = {"udpout": "udpout", "udpin": "udpin", "udp": "udpin", "tcp": "tcp",
            "tcpin": "tcpin"}.get(scheme)
    hp = _HOSTPORT.match(rest)
    if kind is None or hp is None:
        raise LinkError(vehicle, f"malformed connection URL {url!r}: {help_}")
    host, port = hp.group("host"), int(hp.group("port"))
    if not 0 < port < 65536:
        raise LinkError(vehicle, f"malformed connection URL {url!r}: port {port} out of range")
    if kind in ("udpout", "tcp") and not host:
        raise LinkError(vehicle, f"malformed connection URL {url!r}: {kind} needs a host")
    if not host:
        host = "0.0.0.0"
    return f"{kind}:{host}:{port}", kind


def _check_port_free(host: str, port: int, kind: str, vehicle: str) -> None:
    """pymavlink binds with SO_REUSEADDR, which on Linux hides a clash; probe without it."""
    probe = socket.socket(socket.AF_INET,
                          socket.SOCK_DGRAM if kind == "udpin" else socket.SOCK_STREAM)
    try:
        probe.bind((host, port))
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise LinkError(vehicle, f"{kind} port {host}:{port} is already in use")
        raise LinkError(vehicle, f"cannot listen on {host}:{port}: {exc.strerror or exc}")
    finally:
        probe.close()


class TransferTimeout(LinkError):
    """The retries of one message ran out (a lossy link); a fresh transfer may succeed."""


class VehicleMisbehaves(TransferTimeout):
    """The vehicle kept replying without advancing the transfer (MAX_USELESS_REPLIES)."""


def link_deadline_s(n_items: int, override_s: Optional[float] = None) -> float:
    """Overall deadline (s) of a mission transfer of ``n_items`` items on the wire:
    ``override_s`` (``--link-timeout``) if given, else 20 s + 1 s per item."""
    if override_s is not None:
        return float(override_s)
    return LINK_DEADLINE_BASE_S + LINK_DEADLINE_PER_ITEM_S * max(0, int(n_items))


class _Useless:
    """Replies that did not advance a transfer since it last advanced, by kind."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.total = 0
        self._kinds: dict[str, list] = {}

    def add(self, key: str, what: str, tail: str = "") -> None:
        self.total += 1
        k = self._kinds.setdefault(key, [0, what, tail])
        k[0] += 1
        k[1], k[2] = what, tail

    @property
    def exhausted(self) -> bool:
        return self.total > MAX_USELESS_REPLIES

    def describe(self) -> str:
        if not self._kinds:
            return "sent nothing useful"
        count, what, tail = max(self._kinds.values(), key=lambda k: k[0])
        return f"{what} {count} times" + (f" {tail}" if tail else "")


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


@dataclass
class Telemetry:
    """What we last heard from the vehicle (updated by every receive)."""

    heartbeat: object = None
    mission_current: object = None
    extended_sys_state: object = None
    position: object = None
    home: object = None
    statustext: list = field(default_factory=list)
    reached: list = field(default_factory=list)
    #: CAMERA_IMAGE_CAPTURED messages from the vehicle's camera component(s)
    images: list = field(default_factory=list)
    battery: object = None      # BATTERY_STATUS
    sys_status: object = None   # SYS_STATUS (battery_remaining, %)

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return bool(hb is not None and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def landed_state(self) -> Optional[int]:
        e = self.extended_sys_state
        return None if e is None else e.landed_state


class MavlinkLink:
    """One ground-station connection to one vehicle (see module docstring).

    Use :func:`connect`. Not thread-safe: use one link per thread.
    """

    def __init__(self, url: str, *, name: Optional[str] = None,
                 signing_key: Optional[bytes] = None, source_system: int = GCS_SYSID,
                 source_component: int = GCS_COMPID, link_timeout_s: Optional[float] = None):
        from pymavlink import mavutil

        self.url = url
        self.name = name or url
        device, self.kind = parse_url(url, self.name)
        if self.kind in ("udpin", "tcpin"):
            host, port = device.split(":")[1], int(device.split(":")[2])
            _check_port_free(host, port, self.kind, self.name)
        try:
            conn = mavutil.mavlink_connection(device, source_system=source_system,
                                              source_component=source_component,
                                              autoreconnect=False)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise LinkError(self.name, f"port in {url!r} is already in use")
            raise LinkError(self.name, f"cannot open {url!r}: {exc.strerror or exc}")
        except Exception as exc:  # pymavlink raises ValueError & co for bad strings
            raise LinkError(self.name, f"cannot open {url!r}: {exc}")
        self.conn = conn
        # MAVLink 2 on this connection only (see defs)
        conn.mav = MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
        conn.mav.robust_parsing = True
        conn.WIRE_PROTOCOL_VERSION = "2.0"
        conn.first_byte = False
        self.mav = conn.mav
        self.sysid = source_system
        self.compid = source_component
        if signing_key is not None:
            if len(signing_key) != 32:
                raise LinkError(self.name, "signing key must be 32 bytes")
            conn.setup_signing(bytes(signing_key), sign_outgoing=True,
                               allow_unsigned_callback=None)
        self.target_system: Optional[int] = None
        self.target_component: int = 1
        self.flavour: Optional[str] = None
        self.autopilot: Optional[int] = None
        self.mav_type: Optional[int] = None
        self.telemetry = Telemetry()
        self._queue: list = []
        self._last_hb_tx = 0.0
        self._poll_s = 0.0          # TRANSFER_POLL_S while a mission transfer runs
        #: overall deadline of each mission transfer (None: link_deadline_s of its size)
        self.link_timeout_s = link_timeout_s
        self._deadline_total_s: Optional[float] = None
        self.closed = False

    # ------------------------------------------------------------------ low level
    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self.conn.close()
            except Exception:
                pass

    def __enter__(self) -> "MavlinkLink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _send_heartbeat(self) -> None:
        self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                M.MAV_STATE_ACTIVE)
        self._last_hb_tx = time.monotonic()

    @contextlib.contextmanager
    def _transfer(self):
        """Mission transfer in progress: poll briefly for replies (TRANSFER_POLL_S)."""
        self._poll_s = TRANSFER_POLL_S
        try:
            yield
        finally:
            self._poll_s = 0.0

    def _send_packed(self, buf: bytes) -> None:
        """Write a packet packed with ``self.mav`` at its current link sequence number, with
        the bookkeeping of pymavlink's ``MAVLink.send``."""
        self.conn.write(buf)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.mav.total_packets_sent += 1
        self.mav.total_bytes_sent += len(buf)

    def _read_some(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for data and queue every message that arrived."""
        if time.monotonic() - self._last_hb_tx >= 1.0:
            self._send_heartbeat()  # GCS heartbeat at 1 Hz keeps udpout peers talking to us
        if self._poll_s > 0.0:
            poll_end = time.monotonic() + min(self._poll_s, timeout)
            while True:
                if self._drain():
                    return
                if time.monotonic() >= poll_end:
                    break
        elif self.kind not in ("udpout", "udpin") and self._drain():
            return   # serial/TCP: pymavlink's select only sleeps where it has no descriptor
        # UDP: select first; it returns at once when data is waiting
        try:
            self.conn.select(max(0.0, timeout))
        except Exception:
            time.sleep(min(timeout, 0.01))
        self._drain()

    def _drain(self) -> bool:
        """Queue every message already received; True if there was any data."""
        got = False
        for _ in range(512):
            try:
                data = self.conn.recv()
            except OSError:
                return got
            if not data:
                return got
            got = True
            if self.kind in ("udpout", "udpin"):
                msgs = list(iter_msgs(self.mav, data))
            else:
                try:
                    msgs = self.mav.parse_buffer(data) or []
                except Exception:
                    msgs = []
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    continue
                self._observe(m)
                self._queue.append(m)
        return got

    def _observe(self, m) -> None:
        if self.target_system is None or m.get_srcSystem() != self.target_system:
            return
        t = m.get_type()
        tel = self.telemetry
        if t == "HEARTBEAT" and m.get_srcComponent() == self.target_component:
            tel.heartbeat = m
        elif t == "MISSION_CURRENT":
            tel.mission_current = m
        elif t == "EXTENDED_SYS_STATE":
            tel.extended_sys_state = m
        elif t == "BATTERY_STATUS":
            tel.battery = m
        elif t == "SYS_STATUS":
            tel.sys_status = m
        elif t == "GLOBAL_POSITION_INT":
            tel.position = m
        elif t == "HOME_POSITION":
            tel.home = m
        elif t == "MISSION_ITEM_REACHED":
            tel.reached.append(m.seq)
        elif t == "CAMERA_IMAGE_CAPTURED":
            tel.images.append(m)
        elif t == "STATUSTEXT":
            tel.statustext.append(m.text)
            del tel.statustext[:-20]

    def wait(self, pred: Callable, timeout: float):
        """The first message from the target (addressed to us or broadcast) with pred(msg)."""
        deadline = time.monotonic() + timeout
        while True:
            while self._queue:
                m = self._queue.pop(0)
                if self.target_system is not None and m.get_srcSystem() != self.target_system:
                    continue
                ts = getattr(m, "target_system", None)
                if ts not in (None, 0, self.sysid):
                    continue
                tc = getattr(m, "target_component", None)
                if tc not in (None, 0, self.compid):
                    continue
                if pred(m):
                    return m
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self._read_some(min(left, 0.05))

    def pump(self, seconds: float) -> None:
        """Receive and observe telemetry for ``seconds`` (discarding the messages)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self._read_some(min(0.05, deadline - time.monotonic()))
            self._queue.clear()

    # ------------------------------------------------------------------ connect
    def wait_heartbeat(self, timeout_s: float = 5.0, target_system: Optional[int] = None):
        """Wait for a vehicle HEARTBEAT; sets target and flavour. LinkError on timeout."""
        deadline = time.monotonic() + timeout_s
        self._send_heartbeat()
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise LinkError(self.name, f"no heartbeat from a vehicle within {timeout_s:g} s "
                                           f"on {self.url}")
            self._read_some(min(left, 0.25))
            while self._queue:
                m = self._queue.pop(0)
                if m.get_type() != "HEARTBEAT":
                    continue
                if m.type == M.MAV_TYPE_GCS or m.autopilot == M.MAV_AUTOPILOT_INVALID:
                    continue
                if target_system is not None and m.get_srcSystem() != target_system:
                    continue
                self.target_system = m.get_srcSystem()
                self.target_component = m.get_srcComponent()
                self.autopilot = m.autopilot
                self.mav_type = m.type
                self.flavour = flavour_of_autopilot(m.autopilot)
                self.telemetry.heartbeat = m
                self._queue.clear()
                return m

    @property
    def is_plane(self) -> bool:
        return self.mav_type == M.MAV_TYPE_FIXED_WING

    # ------------------------------------------------------------------ mission transfer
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

    def _past_deadline(self, deadline: float, what: str, useless: "_Useless") -> LinkError:
        total = self._deadline_total_s
        why = f"; the vehicle {useless.describe()}" if useless.total else ""
        budget = f" of {total:g} s" if total else ""
        return LinkError(self.name, f"{what} did not finish within the link deadline"
                                    f"{budget}{why}")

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
        useless = _Useless()  # per item: replies that did not advance it
        timeout = DEFAULT_TIMEOUT_S
        wait_until = time.monotonic() + timeout   # not extended by useless replies
        pred = self._mission_msg(mission_type)

        def wanted() -> str:
            return "the MISSION_ACK" if sent_last else f"item {highest + 1}"

        while True:
            now = time.monotonic()
            if now >= deadline:
                raise self._past_deadline(deadline, f"mission upload ({n} items, at "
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
        useless = _Useless()

        def mission_msg(m) -> bool:
            return (m.get_type() in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
                                     "MISSION_ACK")
                    and int(getattr(m, "mission_type", 0) or 0) == mission_type)

        def exchange(send, accept, what: str):
            """Send, wait for the reply ``accept`` takes; retries and useless replies
            bounded."""
            useless.reset()
            for attempt in range(MAX_RETRIES + 1):
                send()
                wait_until = time.monotonic() + (DEFAULT_TIMEOUT_S if "COUNT" in what
                                                 else ITEM_TIMEOUT_S)
                while True:
                    now = time.monotonic()
                    if now >= end:
                        raise self._past_deadline(end, f"mission download (at {what})", useless)
                    m = self.wait(mission_msg, min(wait_until, end) - now)
                    if m is None:
                        if time.monotonic() >= end:
                            continue
                        break
                    t = m.get_type()
                    if t == "MISSION_ACK" and self._is_nack(m, mission_type):
                        return m
                    if accept(m):
                        return m
                    if t == "MISSION_ACK":
                        useless.add(f"ack{int(m.type)}", f"kept acknowledging "
                                    f"{mission_result_name(int(m.type))}",
                                    f"instead of sending {what}")
                    elif t == "MISSION_COUNT":
                        useless.add("count", f"sent MISSION_COUNT {int(m.count)}",
                                    f"instead of {what}")
                    else:
                        useless.add(f"item{int(m.seq)}", f"sent item {int(m.seq)}",
                                    f"instead of {what}")
                    if useless.exhausted:
                        raise VehicleMisbehaves(self.name, f"mission download abandoned: the "
                                                           f"vehicle {useless.describe()}")
            did = f"; the vehicle {useless.describe()}" if useless.total else ""
            raise TransferTimeout(self.name, f"mission download timed out: no {what} after "
                                             f"{MAX_RETRIES} retries{did}")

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
        for attempt in range(MAX_RETRIES + 1):
            left = end - time.monotonic()
            if left <= 0:
                raise self._past_deadline(end, "mission clear", _Useless())
            self.mav.mission_clear_all_send(ts, tc, mission_type)
            m = self.wait(lambda m: m.get_type() == "MISSION_ACK"
                          and int(getattr(m, "mission_type", 0) or 0) == mission_type,
                          min(DEFAULT_TIMEOUT_S, left))
            if m is None:
                continue
            if int(m.type) != M.MAV_MISSION_ACCEPTED:
                raise LinkError(self.name, f"vehicle refused to clear the mission: "
                                           f"{mission_result_name(int(m.type))}")
            return
        raise TransferTimeout(self.name, f"clear timed out: no MISSION_ACK after "
                                         f"{MAX_RETRIES} retries")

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

    # ------------------------------------------------------------------ commands
    def command(self, cmd: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, p5=0.0, p6=0.0, p7=0.0,
                *, timeout_s: float = DEFAULT_TIMEOUT_S, retries: int = MAX_RETRIES) -> int:
        """COMMAND_LONG with retries (confirmation counts up); returns the MAV_RESULT."""
        ts, tc = self.target_system, self.target_component
        for attempt in range(retries + 1):
            self.mav.command_long_send(ts, tc, cmd, min(attempt, 255), p1, p2, p3, p4, p5, p6, p7)
            deadline = time.monotonic() + timeout_s
            while True:
                left = deadline - time.monotonic()
                m = self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd,
                              max(left, 0.0))
                if m is None:
                    break
                if m.result == M.MAV_RESULT_IN_PROGRESS:
                    deadline = time.monotonic() + timeout_s
                    continue
                return int(m.result)
        raise LinkError(self.name, f"no COMMAND_ACK for {command_name(cmd)} after "
                                   f"{retries} retries")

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


def connect(url: str, *, signing_key: Optional[bytes] = None, timeout_s: float = 5.0,
            name: Optional[str] = None, target_system: Optional[int] = None,
            link_timeout_s: Optional[float] = None) -> MavlinkLink:
    """Open ``url`` and wait for a vehicle heartbeat (LinkError: malformed URL, port in use,
    no heartbeat within ``timeout_s``). ``link_timeout_s`` overrides the deadline of each
    mission transfer (:func:`link_deadline_s`)."""
    link = MavlinkLink(url, name=name, signing_key=signing_key, link_timeout_s=link_timeout_s)
    try:
        link.wait_heartbeat(timeout_s, target_system=target_system)
    except BaseException:
        link.close()
        raise
    return link


def upload_missions(urls: Sequence[str], missions: Sequence, signing_key_path=None,
                    progress=None, *,
                    heartbeat_timeout_s: float = 5.0, raise_on_error: bool = True,
                    signing_key: Optional[bytes] = None,
                    link_timeout_s: Optional[float] = None) -> list[UploadResult]:
    """Send mission k to URL k, all vehicles concurrently (one thread each).

    ``progress`` is the project's progress callable (plan_survey.progress): one step
    "uploading N missions" advanced per item acknowledged. Returns one UploadResult per
    vehicle; a result
    is ok only after MISSION_ACK ACCEPTED and a matching download. With ``raise_on_error``
    (the default) a LinkError naming every failed vehicle is raised after all threads end;
    it carries ``.results``. Each vehicle ends within ``heartbeat_timeout_s`` plus its
    transfer deadline (``link_timeout_s``, default :func:`link_deadline_s` of its items).
    """
    if len(urls) != len(missions):
        raise InputError("urls", f"{len(urls)} URL(s) for {len(missions)} mission(s); "
                                     "give one URL per UAV")
    key = signing_key
    if key is None and signing_key_path is not None:
        key = load_signing_key(signing_key_path)
    def upload_one(k: int, cb) -> UploadResult:
        name = f"uav-{missions[k].uav_id} ({urls[k]})"
        with connect(urls[k], signing_key=key, timeout_s=heartbeat_timeout_s,
                     name=name, link_timeout_s=link_timeout_s) as link:
            res = link.upload_mission(missions[k], progress=cb)
            res.url = urls[k]
            return res

    names = [f"uav-{m.uav_id} ({u})" for m, u in zip(missions, urls)]
    return _upload_concurrently(missions, list(urls), names, upload_one, progress,
                                raise_on_error)


def _upload_concurrently(missions: Sequence, urls: Sequence[str], names: Sequence[str],
                         upload_one, progress, raise_on_error: bool) -> list[UploadResult]:
    """``upload_one(k, progress_cb) -> UploadResult`` for every mission k, one thread each,
    items acknowledged counted in one progress step; a vehicle's LinkError (or any error:
    a thread never dies silently) becomes its failed result."""
    results: list[Optional[UploadResult]] = [None] * len(missions)
    total = sum(len(m.items) for m in missions)
    lock = threading.Lock()

    def work(k: int, step) -> None:
        mission = missions[k]
        t0 = time.monotonic()
        done = [0]

        def cb(d: int, n: int) -> None:
            with lock:
                step.advance(max(0, min(d, len(mission.items)) - done[0]))
                done[0] = max(done[0], min(d, len(mission.items)))

        try:
            results[k] = upload_one(k, cb)
        except LinkError as exc:
            results[k] = UploadResult(uav_id=mission.uav_id, url=urls[k], ok=False,
                                      error=str(exc), elapsed_s=time.monotonic() - t0)
        except Exception as exc:  # never let a thread die silently
            results[k] = UploadResult(uav_id=mission.uav_id, url=urls[k], ok=False,
                                      error=f"{names[k]}: {exc!r}",
                                      elapsed_s=time.monotonic() - t0)

    from ..progress import track
    with track(progress, f"uploading {len(missions)} mission(s) (items)",
               total=total) as step:
        threads = [threading.Thread(target=work, args=(k, step), name=f"upload-{k}",
                                    daemon=True) for k in range(len(missions))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    return _results_or_raise(results, raise_on_error)


def _results_or_raise(results: Sequence[Optional[UploadResult]],
                      raise_on_error: bool) -> list[UploadResult]:
    """The results; with ``raise_on_error`` a LinkError naming every failed vehicle (it
    carries ``.results``)."""
    out = [r for r in results if r is not None]
    failed = [r for r in out if not r.ok]
    if failed and raise_on_error:
        first = failed[0]
        vehicle, _, reason = first.error.partition(": ")
        if len(failed) > 1:
            reason += "; also " + "; ".join(r.error for r in failed[1:])
        err = LinkError(vehicle, reason)
        err.results = out
        raise err
    return out


def upload_on_links(links: Sequence[MavlinkLink], missions: Sequence, progress=None, *,
                    raise_on_error: bool = True) -> list[UploadResult]:
    """Mission k over the already connected ``links[k]``, all concurrently (one thread
    each), each verified by download (:meth:`MavlinkLink.upload_mission`). Results and
    errors as :func:`upload_missions`; the links stay open (the caller closes them)."""
    if len(links) != len(missions):
        raise ValueError(f"{len(links)} links for {len(missions)} missions")
    return _upload_concurrently(
        missions, [lk.url for lk in links], [lk.name for lk in links],
        lambda k, cb: links[k].upload_mission(missions[k], progress=cb), progress,
        raise_on_error)
