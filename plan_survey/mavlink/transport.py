"""The ground-station transport over pymavlink: connection, framing, signing, telemetry and
the one retrying request helper (the link is :mod:`.link`; the mission protocol
:mod:`.mission_protocol`; commands :mod:`.commands`).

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
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, TypeVar

from ..errors import InputError, LinkError
from .defs import M, MAVLink, flavour_of_autopilot, iter_msgs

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
GCS_SYSID = 255
GCS_COMPID = M.MAV_COMP_ID_MISSIONPLANNER  # 190

_HOSTPORT = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]*):(?P<port>\d{1,5})$")


#: verdicts of a :meth:`Transport.request` judge
ANSWER = "answer"
KEEP_WAITING = "keep waiting"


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


class UselessReplies:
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


_Self = TypeVar("_Self", bound="Transport")


class Transport:
    """One ground-station connection to one vehicle: the socket, MAVLink 2 framing and
    signing, the GCS heartbeat, telemetry, and the one retrying request helper
    (:meth:`request`) the mission protocol and the commands are written with.

    Not thread-safe: use one link per thread.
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

    def __enter__(self: _Self) -> _Self:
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

    def past_deadline(self, deadline: float, what: str, useless: UselessReplies) -> LinkError:
        total = self._deadline_total_s
        why = f"; the vehicle {useless.describe()}" if useless.total else ""
        budget = f" of {total:g} s" if total else ""
        return LinkError(self.name, f"{what} did not finish within the link deadline"
                                    f"{budget}{why}")

    def request(self, send: Callable[[int], None], pred: Callable, judge: Callable, *,
                what: str, timeout_s: float, retries: int = MAX_RETRIES,
                deadline: Optional[float] = None,
                useless: Optional[UselessReplies] = None,
                timed_out: Optional[str] = None, abandoned: Optional[str] = None):
        """Send, then wait for the reply; resend up to ``retries`` times when none comes.

        ``send(attempt)`` sends the request (attempt 0, 1, ...). Messages ``pred`` takes
        are given to ``judge``, which returns :data:`ANSWER` (the reply: returned),
        :data:`KEEP_WAITING` (an in-progress reply: the attempt's ``timeout_s`` starts
        again) or a ``(key, what, tail)`` triple for a reply that does not answer (counted
        in ``useless``; past :data:`MAX_USELESS_REPLIES` the vehicle is abandoned:
        :class:`VehicleMisbehaves`). Ends by ``deadline`` (time.monotonic(); LinkError);
        :class:`TransferTimeout` when the retries are spent."""
        useless = useless if useless is not None else UselessReplies()
        useless.reset()
        for attempt in range(retries + 1):
            send(attempt)
            wait_until = time.monotonic() + timeout_s
            while True:
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    raise self.past_deadline(deadline, what, useless)
                end = wait_until if deadline is None else min(wait_until, deadline)
                m = self.wait(pred, max(end - now, 0.0))
                if m is None:
                    if deadline is not None and time.monotonic() >= deadline:
                        continue
                    break
                verdict = judge(m)
                if verdict is ANSWER:
                    return m
                if verdict is KEEP_WAITING:
                    wait_until = time.monotonic() + timeout_s
                    continue
                useless.add(*verdict)
                if useless.exhausted:
                    raise VehicleMisbehaves(self.name, f"{abandoned or what + ' abandoned'}: "
                                                       f"the vehicle {useless.describe()}")
        did = f"; the vehicle {useless.describe()}" if useless.total else ""
        raise TransferTimeout(self.name, f"{timed_out or what + ' timed out'}{did}")
