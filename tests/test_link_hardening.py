"""Issue 12 hardening of the MAVLink side: every transfer ends, signing cannot be jammed,
the simulator refuses non-finite commands and items.

A fake misbehaving vehicle (``FakeVehicle``: a pymavlink endpoint on a loopback UDP socket in
a thread, written here and independent of the simulator) plays each hostile behaviour; the
oracles are the documented bound (``link_deadline_s``: 20 s + 1 s per item, or
``--link-timeout``), measured wall time, what the fake vehicle received, and the simulator's
own stored state.
"""
from __future__ import annotations

import json
import math
import random
import socket
import threading
import time

import pytest

from plan_survey.errors import LinkError
from plan_survey.mavlink.link import (MAX_RETRIES, MAX_USELESS_REPLIES, connect,
                                           link_deadline_s, upload_missions)
from plan_survey.mavlink.defs import M, wire_items_from_mission
from simhelpers import make_mission, make_terrain

TERRAIN = make_terrain()
PTS = [(40, 0), (40, 40), (0, 40), (-30, 10), (-10, -20)]
MISSION = make_mission(TERRAIN, PTS)
N_WIRE = len(wire_items_from_mission(MISSION, "px4"))
HEARTBEAT_S = 2.0
SLACK_S = 2.0      # thread start, the last 1.5 s wait in flight, a loaded 2-core machine


class FakeVehicle:
    """A PX4-looking vehicle (sysid 7) on 127.0.0.1 that heartbeats at 2 Hz and hands every
    received message to ``on_msg(fake, msg)``; ``tick(fake)`` runs every ``tick_s``."""

    def __init__(self, on_msg=None, tick=None, tick_s: float = 0.1, key: bytes | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.url = f"udpout:127.0.0.1:{self.sock.getsockname()[1]}"
        self.mav = M.MAVLink(None, srcSystem=7, srcComponent=1)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        self.on_msg, self.tick, self.tick_s = on_msg, tick, tick_s
        self.peer = None
        self.received: list = []
        self.sent_raw: list[bytes] = []
        self.state: dict = {}
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)

    def send(self, msg) -> None:
        if self.peer is None:
            return
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sent_raw.append(bytes(buf))
        self.sock.sendto(buf, self.peer)

    def send_raw(self, data: bytes) -> None:
        if self.peer is not None:
            self.sock.sendto(data, self.peer)

    def _run(self) -> None:
        next_hb = next_tick = 0.0
        while not self._stop.is_set():
            try:
                data, self.peer = self.sock.recvfrom(65535)
                msgs = self.mav.parse_buffer(data) or []
                self.mav.buf, self.mav.buf_index = bytearray(), 0
                for m in msgs:
                    if m.get_type() == "BAD_DATA":
                        continue
                    self.received.append(m)
                    if self.on_msg:
                        self.on_msg(self, m)
            except socket.timeout:
                pass
            now = time.monotonic()
            if self.peer is not None and now >= next_hb:
                next_hb = now + 0.5
                self.send(self.mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4,
                                                    0, 0, M.MAV_STATE_STANDBY))
            if self.tick and self.peer is not None and now >= next_tick:
                next_tick = now + self.tick_s
                self.tick(self)

    def __enter__(self) -> "FakeVehicle":
        self._th.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._th.join()
        self.sock.close()

    def count_of(self, mtype: str) -> int:
        return sum(1 for m in self.received if m.get_type() == mtype)


def _req(fake, seq):
    fake.send(fake.mav.mission_request_int_encode(255, 190, seq, 0))


def _ack(fake, code):
    fake.send(fake.mav.mission_ack_encode(255, 190, code, 0))


def _on_count_or_item(fn):
    def on_msg(fake, m):
        if m.get_type() == "MISSION_COUNT":
            fake.state["n"] = int(m.count)
            fn(fake, m)
        elif m.get_type() == "MISSION_ITEM_INT":
            fn(fake, m)
    return on_msg


def _seq0_forever(fake, m):
    _req(fake, 0)


def _backwards(fake, m):
    n = fake.state["n"]
    k = fake.state.get("k", 0)
    fake.state["k"] = k + 1
    _req(fake, n - 1 - k % n)


def _random_seq(fake, m):
    rng = fake.state.setdefault("rng", random.Random(5))
    _req(fake, rng.randrange(fake.state["n"]))


def _out_of_range(fake, m):
    """Honest for items 0 and 1, then asks for seq 9999 after every item."""
    seq = -1 if m.get_type() == "MISSION_COUNT" else int(m.seq)
    _req(fake, seq + 1 if seq < 1 else 9999)


def _first_then_seq0(fake, m):
    """Honest for item 0, then asks for it again and again."""
    if m.get_type() == "MISSION_COUNT":
        _req(fake, 0)
    elif int(m.seq) == 0 and not fake.state.get("got0"):
        fake.state["got0"] = True
        _req(fake, 1)
    else:
        _req(fake, 0)


SCENARIOS = {
    # name: (on_msg, tick, the words the error must contain)
    "seq0-again-and-again": (_on_count_or_item(_seq0_forever), None, "requested seq 0"),
    "seq0-after-advancing": (_on_count_or_item(_first_then_seq0), None, "requested seq 0"),
    "backwards": (_on_count_or_item(_backwards), None, "requested seq"),
    "random": (_on_count_or_item(_random_seq), None, "requested seq"),
    "out-of-range": (_on_count_or_item(_out_of_range), None, "outside 0..6"),
    "out-of-range-every-100ms": (None, lambda f: _req(f, 9999), "requested seq 9999 outside"),
    "stale-accepted-every-100ms": (None, lambda f: _ack(f, M.MAV_MISSION_ACCEPTED),
                                   "kept acknowledging stale MAV_MISSION_ACCEPTED"),
    "invalid-sequence-every-100ms": (None, lambda f: _ack(f, M.MAV_MISSION_INVALID_SEQUENCE),
                                     "kept acknowledging MAV_MISSION_INVALID_SEQUENCE"),
    "seq0-every-100ms": (None, lambda f: _req(f, 0), "requested seq 0"),
}


def _upload_fails(fake, link_timeout_s=None) -> tuple[str, float]:
    """Upload MISSION to the fake vehicle; returns (error text, elapsed s). Never success."""
    t0 = time.monotonic()
    with pytest.raises(LinkError) as ei:
        upload_missions([fake.url], [MISSION], heartbeat_timeout_s=HEARTBEAT_S,
                        link_timeout_s=link_timeout_s)
    elapsed = time.monotonic() - t0
    res = ei.value.results
    assert len(res) == 1 and not res[0].ok and not res[0].verified
    return str(ei.value), elapsed


def test_deadline_formula():
    assert link_deadline_s(0) == 20.0
    assert link_deadline_s(7) == 27.0
    assert link_deadline_s(1000) == 1020.0
    assert link_deadline_s(1000, 3.5) == 3.5


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_misbehaving_vehicle_ends_within_the_bound(name):
    on_msg, tick, words = SCENARIOS[name]
    with FakeVehicle(on_msg, tick) as fake:
        err, elapsed = _upload_fails(fake)
    assert elapsed <= HEARTBEAT_S + link_deadline_s(N_WIRE) + SLACK_S, (name, elapsed)
    assert err.startswith(f"uav-1 ({fake.url}): ") and "\n" not in err
    assert words in err, err
    # it ended on the per-item limit of useless replies, long before the deadline: at most
    # 2 attempts × (MAX_USELESS_REPLIES + 1) replies 100 ms apart, 1.5 s before each
    assert elapsed <= HEARTBEAT_S + 2 * (1.5 + (MAX_USELESS_REPLIES + 1) * 0.1 * 1.5) + SLACK_S


def test_repeated_seq0_names_the_count():
    with FakeVehicle(_on_count_or_item(_seq0_forever)) as fake:
        err, _ = _upload_fails(fake)
    # one honest first request, then MAX_USELESS_REPLIES + 1 repeats end the transfer
    assert f"requested seq 0 {MAX_USELESS_REPLIES + 1} times" in err, err
    # the client answered every in-range request: 2 attempts
    assert fake.count_of("MISSION_COUNT") == 2


def test_silent_vehicle_ends_at_the_link_timeout():
    """Heartbeats only; --link-timeout 3 caps it (the retries alone would take 2 × 9 s)."""
    with FakeVehicle() as fake:
        err, elapsed = _upload_fails(fake, link_timeout_s=3.0)
    assert elapsed <= HEARTBEAT_S + 3.0 + SLACK_S, elapsed
    assert "did not finish within the link deadline of 3 s" in err, err
    assert fake.count_of("MISSION_COUNT") >= 2        # it did retry before the deadline


def test_silent_vehicle_ends_within_the_default_bound():
    """No override: 1 + MAX_RETRIES COUNTs 1.5 s apart per attempt, 2 attempts, then the
    retries are spent; all inside 20 s + 1 s per item."""
    with FakeVehicle() as fake:
        err, elapsed = _upload_fails(fake)
    assert elapsed <= HEARTBEAT_S + link_deadline_s(N_WIRE) + SLACK_S, elapsed
    assert "retries" in err or "deadline" in err, err
    assert fake.count_of("MISSION_COUNT") == 2 * (1 + MAX_RETRIES)


def _replaying_vehicle(recorded: list[bytes]):
    """Replays a recording of a genuine vehicle's upload replies every 100 ms, whatever we
    send."""
    def tick(fake):
        k = fake.state.get("k", 0)
        fake.state["k"] = k + 1
        fake.send_raw(recorded[k % len(recorded)])
    return tick


def test_replaying_vehicle_is_never_a_success():
    """A vehicle that replays the packets of an earlier, genuine transfer (requests 0..n-1
    and an ACCEPTED ack) but stores nothing: the ACK may look right, the verifying download
    cannot, so the upload ends in LinkError within the bound."""
    rec = FakeVehicle()
    rec.peer = ("127.0.0.1", 9)          # packed only; recorded in sent_raw
    for seq in range(N_WIRE):
        _req(rec, seq)
    _ack(rec, M.MAV_MISSION_ACCEPTED)
    rec.sock.close()
    recorded = rec.sent_raw
    with FakeVehicle(tick=_replaying_vehicle(recorded), tick_s=0.05) as fake:
        err, elapsed = _upload_fails(fake, link_timeout_s=6.0)
    assert elapsed <= HEARTBEAT_S + 6.0 + SLACK_S, elapsed
    assert "MISSION_COUNT" in err or "deadline" in err or "does not match" in err, err


def _honest_upload_then(download_count: int):
    """Accepts the upload like a vehicle, then reports ``download_count`` items and serves
    any item requested."""
    def on_msg(fake, m):
        t = m.get_type()
        if t == "MISSION_COUNT":
            fake.state["n"] = int(m.count)
            fake.state["items"] = []
            _req(fake, 0)
        elif t == "MISSION_ITEM_INT":
            items = fake.state["items"]
            if int(m.seq) == len(items):
                items.append(m)
            if len(items) < fake.state["n"]:
                _req(fake, len(items))
            else:
                _ack(fake, M.MAV_MISSION_ACCEPTED)
        elif t == "MISSION_REQUEST_LIST":
            fake.send(fake.mav.mission_count_encode(255, 190, download_count, 0))
        elif t == "MISSION_REQUEST_INT":
            items = fake.state["items"]
            fake.send(_item_to_gcs(items[int(m.seq) % len(items)], int(m.seq)))
    return on_msg


def _item_to_gcs(it, seq: int):
    """A received MISSION_ITEM_INT sent back to the ground station as item ``seq``."""
    return M.MAVLink_mission_item_int_message(255, 190, seq, it.frame, it.command, it.current,
                                              it.autocontinue, it.param1, it.param2,
                                              it.param3, it.param4, it.x, it.y, it.z, 0)


@pytest.mark.parametrize("count", [65535, N_WIRE + 1, N_WIRE - 1])
def test_wrong_download_count_stops_at_once(count):
    """The download checks the count against what was uploaded before fetching anything."""
    with FakeVehicle(_honest_upload_then(count)) as fake:
        err, elapsed = _upload_fails(fake)
    assert f"reports {count} items, uploaded {N_WIRE}" in err, err
    assert fake.count_of("MISSION_REQUEST_INT") == 0
    assert elapsed <= HEARTBEAT_S + SLACK_S + 1.5


def test_honest_fake_vehicle_succeeds():
    """The same fake vehicle with the right count: the checks above are not just failing
    everything."""
    with FakeVehicle(_honest_upload_then(N_WIRE)) as fake:
        res = upload_missions([fake.url], [MISSION], heartbeat_timeout_s=HEARTBEAT_S)
    assert res[0].ok and res[0].verified and res[0].items_sent == N_WIRE
    assert fake.count_of("MISSION_REQUEST_INT") == N_WIRE


def test_download_with_useless_replies_is_bounded():
    """A vehicle that answers every item request of the download with the wrong item, three
    times over."""
    honest = _honest_upload_then(N_WIRE)

    def wrong_items(fake, m):
        if m.get_type() == "MISSION_REQUEST_INT":
            it = _item_to_gcs(fake.state["items"][0], (int(m.seq) + 1) % N_WIRE)
            for _ in range(3):
                fake.send(it)
        else:
            honest(fake, m)

    with FakeVehicle(wrong_items) as fake:
        err, elapsed = _upload_fails(fake)
    assert "sent item 1" in err and "instead of item 0" in err, err
    assert elapsed <= HEARTBEAT_S + link_deadline_s(N_WIRE) + SLACK_S


def test_clear_is_bounded():
    """A vehicle that never acknowledges MISSION_CLEAR_ALL: clear() ends by the deadline."""
    with FakeVehicle() as fake:
        with connect(fake.url, timeout_s=HEARTBEAT_S, link_timeout_s=2.0) as link:
            t0 = time.monotonic()
            with pytest.raises(LinkError, match="mission clear did not finish"):
                link.clear()
            assert time.monotonic() - t0 <= 2.0 + SLACK_S
    assert fake.count_of("MISSION_CLEAR_ALL") >= 2


def _small_area(tmp_path) -> str:
    """An 80 m × 80 m area near the simulator's home (plans in well under a second)."""
    d = 0.0004
    ring = [[150.31, -33.71], [150.31 + 2 * d, -33.71], [150.31 + 2 * d, -33.71 + 1.6 * d],
            [150.31, -33.71 + 1.6 * d], [150.31, -33.71]]
    p = tmp_path / "small.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "area"},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]}))
    return str(p)


@pytest.mark.parametrize("link_timeout", [None, "2.5"])
def test_cli_misbehaving_vehicle_exit_4(tmp_path, capsys, link_timeout):
    """The command: exit 4, one line naming uav-1 and what the vehicle did; with
    --link-timeout the upload ends by it (here before the per-item limit would)."""
    from plan_survey.cli import main
    area = _small_area(tmp_path)
    extra = [] if link_timeout is None else ["--link-timeout", link_timeout]
    # a stale ACCEPTED every 0.3 s: the per-item limit takes 2 × 17 × 0.3 s ≈ 10 s
    # (COUNT resent every 1.5 s meanwhile)
    with FakeVehicle(None, lambda f: _ack(f, M.MAV_MISSION_ACCEPTED), tick_s=0.3) as fake:
        code = main([area, "--out", str(tmp_path / "o"), "--upload", fake.url, "--quiet"]
                    + extra)
        n_counts = fake.count_of("MISSION_COUNT")
    err = capsys.readouterr().err
    assert code == 4, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"plan-survey: uav-1 ({fake.url}): "), err
    if link_timeout is None:
        assert "kept acknowledging stale MAV_MISSION_ACCEPTED" in err, err
        assert 2 <= n_counts <= 2 * (1 + MAX_RETRIES)
    else:
        assert "did not finish within the link deadline of 2.5 s" in err, err
        assert "kept acknowledging stale MAV_MISSION_ACCEPTED" in err, err
        assert n_counts <= 3      # COUNT at 0, 1.5 s (a third would be due at 3 s)


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "x"])
def test_cli_bad_link_timeout_exit_2(tmp_path, capsys, value):
    from plan_survey.cli import main
    out = tmp_path / "o"
    code = main([_small_area(tmp_path), "--out", str(out),
                 "--link-timeout", value, "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--link-timeout" in err and err.count("\n") == 1, err
    assert not out.exists()


# ======================================================================= item 2: signing
JAM_TS = 2 ** 48 - 2          # the largest timestamp 6 bytes hold, less one


def _signer(key: bytes, sysid: int, compid: int, link_id: int = 0, ts: int | None = None):
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = (int((time.time() - 1420070400) * 100_000) if ts is None else ts)
    return mav


def _pack(mav, msg) -> bytes:
    buf = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return buf


def _jam(sysid: int, compid: int) -> list[bytes]:
    """256 heartbeats signed with a WRONG key, one per link id, timestamp ≈ 2⁴⁸, claiming
    (sysid, compid)."""
    out = []
    wrong = bytes(range(32))
    for link_id in range(256):
        mav = _signer(wrong, sysid, compid, link_id, JAM_TS)
        out.append(_pack(mav, mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                   0, 0, 0)))
    return out


def _decodes(mav, data: bytes) -> bool:
    try:
        mav.decode(bytearray(data))
        return True
    except Exception:
        return False


@pytest.mark.parametrize("codec", ["pymavlink", "ours"])
def test_jam_attack_on_a_decoder(codec):
    """The attack is real on pymavlink's own check (so the socket tests below mean
    something) and harmless on ours; a wrong key and a replay stay refused on ours."""
    from plan_survey.mavlink.defs import MAVLink
    key = bytes(range(100, 132))
    victim = (M.MAVLink if codec == "pymavlink" else MAVLink)(None, srcSystem=1,
                                                              srcComponent=1)
    victim.signing.secret_key = key
    victim.signing.timestamp = int((time.time() - 1420070400) * 100_000)
    for p in _jam(255, 190):
        assert not _decodes(victim, p)
    peer = _signer(key, 255, 190, link_id=3)
    genuine = _pack(peer, peer.heartbeat_encode(6, 8, 0, 0, 4))
    if codec == "pymavlink":
        assert not _decodes(victim, genuine), "pymavlink fixed the bug: drop the override"
        return
    assert _decodes(victim, genuine)
    assert not _decodes(victim, genuine)                         # replay: old timestamp
    assert max(victim.signing.stream_timestamps.values()) < JAM_TS
    assert victim.signing.timestamp < JAM_TS
    other = _signer(bytes(32), 255, 190, link_id=3)                # wrong key, fresh time
    assert not _decodes(victim, _pack(other, other.heartbeat_encode(6, 8, 0, 0, 4)))
    # a new stream more than a minute behind our clock is refused, a fresh one accepted
    old = _signer(key, 255, 190, link_id=9, ts=victim.signing.timestamp - 7_000_000)
    assert not _decodes(victim, _pack(old, old.heartbeat_encode(6, 8, 0, 0, 4)))
    new = _signer(key, 255, 190, link_id=10)
    assert _decodes(victim, _pack(new, new.heartbeat_encode(6, 8, 0, 0, 4)))


def test_jam_burst_cannot_lock_the_client_out_of_the_simulator():
    """Client → simulator: the jam claims the client's sysid/compid on every link id; the
    genuine client still uploads, a wrong-key command and a replayed genuine one are
    refused."""
    from simhelpers import RawGCS, sim_world, stored_matches
    key = bytes(range(7, 39))
    with sim_world(signing_key=key) as w:
        veh = w.vehicles[0]
        attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for k, p in enumerate(_jam(255, 190)):
            attacker.sendto(p, ("127.0.0.1", w.ports[0]))
            if k % 32 == 31:
                time.sleep(0.02)      # bursts a socket buffer holds
        deadline = time.monotonic() + 3
        while veh.bad_packets < 256 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert veh.bad_packets >= 256
        with connect(w.url(0), signing_key=key, timeout_s=3) as link:
            assert link.upload_mission(MISSION).ok
        assert stored_matches(veh, MISSION)
        # a wrong key is still refused: its arm command does nothing and gets no ack
        wrong = RawGCS(w.ports[0], sysid=255, compid=190, key=bytes(32))
        wrong.send(wrong.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                 1, 0, 0, 0, 0, 0, 0))
        assert wrong.recv(lambda m: True, timeout=0.5) is None and not veh.armed
        wrong.close()
        # a genuine command is obeyed once; the same datagram replayed is refused
        gcs = RawGCS(w.ports[0], sysid=255, compid=190, key=key)
        gcs.mav.signing.link_id = 42
        arm = _pack(gcs.mav, gcs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM,
                                                         0, 1, 0, 0, 0, 0, 0, 0))
        gcs.send_raw(arm)
        assert gcs.recv(lambda m: m.get_type() == "COMMAND_ACK") is not None and veh.armed
        gcs.send(gcs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0,
                                             0, 0, 0, 0, 0))
        assert gcs.recv(lambda m: m.get_type() == "COMMAND_ACK") is not None
        assert not veh.armed
        bad = veh.bad_packets
        gcs.send_raw(arm)
        time.sleep(0.3)
        assert not veh.armed and veh.bad_packets == bad + 1
        gcs.close()
        attacker.close()


def test_jam_burst_cannot_lock_the_vehicle_out_of_the_client():
    """Simulator → client: the jam claims the vehicle's sysid/compid towards the client's
    own socket; the upload still succeeds; a wrong key and a replay are refused."""
    from simhelpers import sim_world, stored_matches
    key = bytes(range(50, 82))
    with sim_world(signing_key=key) as w:
        with connect(w.url(0), signing_key=key, timeout_s=3) as link:
            client_port = link.conn.port.getsockname()[1]
            attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            jam = _jam(1, 1)
            for k in range(0, 256, 32):    # in bursts a socket buffer holds, read between
                for p in jam[k:k + 32]:
                    attacker.sendto(p, ("127.0.0.1", client_port))
                link.pump(0.05)
            link.pump(0.2)
            assert link.mav.signing.badsig_count >= 256
            assert max(link.mav.signing.stream_timestamps.values()) < JAM_TS
            assert link.upload_mission(MISSION).ok
            assert stored_matches(w.vehicles[0], MISSION)
            # wrong key, fresh timestamp, from "the vehicle": not seen
            other = _signer(bytes(32), 1, 1, link_id=5)
            attacker.sendto(_pack(other, other.statustext_encode(6, b"forged")),
                            ("127.0.0.1", client_port))
            # genuine (right key) text seen once; the same datagram replayed is not
            peer = _signer(key, 1, 1, link_id=6)
            text = _pack(peer, peer.statustext_encode(6, b"genuine"))
            attacker.sendto(text, ("127.0.0.1", client_port))
            link.pump(0.3)
            attacker.sendto(text, ("127.0.0.1", client_port))
            link.pump(0.3)
            texts = [t for t in link.telemetry.statustext]
            assert texts.count("genuine") == 1, texts
            assert "forged" not in texts
            attacker.close()


# ======================================================================= item 9: simulator
NAN, INF = math.nan, math.inf
ARM, TAKEOFF = M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_NAV_TAKEOFF

#: (name, command, params 1..7, arm first): each must be answered MAV_RESULT_DENIED
DENIED = [
    ("arm p1 +inf", ARM, (INF, 0, 0, 0, 0, 0, 0), False),
    ("arm p1 -inf", ARM, (-INF, 0, 0, 0, 0, 0, 0), False),
    ("arm p1 nan", ARM, (NAN, 0, 0, 0, 0, 0, 0), False),
    ("arm p1 0.7", ARM, (0.7, 0, 0, 0, 0, 0, 0), False),
    ("arm p1 2", ARM, (2.0, 0, 0, 0, 0, 0, 0), False),
    ("arm p2 inf", ARM, (1.0, INF, 0, 0, 0, 0, 0), False),
    ("takeoff +inf", TAKEOFF, (0, 0, 0, NAN, NAN, NAN, INF), True),
    ("takeoff 3e38", TAKEOFF, (0, 0, 0, NAN, NAN, NAN, 3e38), True),
    ("takeoff yaw inf", TAKEOFF, (0, 0, 0, INF, NAN, NAN, 30.0), True),
    ("mission start inf", M.MAV_CMD_MISSION_START, (INF, 0, 0, 0, 0, 0, 0), False),
    ("set mode nan", M.MAV_CMD_DO_SET_MODE, (NAN, 4, 4, 0, 0, 0, 0), False),
    ("set mode inf", M.MAV_CMD_DO_SET_MODE, (1, INF, 4, 0, 0, 0, 0), False),
    ("set current nan", M.MAV_CMD_DO_SET_MISSION_CURRENT, (NAN, 0, 0, 0, 0, 0, 0), False),
    ("set current inf", M.MAV_CMD_DO_SET_MISSION_CURRENT, (INF, 0, 0, 0, 0, 0, 0), False),
    ("change speed nan", M.MAV_CMD_DO_CHANGE_SPEED, (1, NAN, -1, 0, 0, 0, 0), False),
    ("change speed inf", M.MAV_CMD_DO_CHANGE_SPEED, (1, INF, -1, 0, 0, 0, 0), False),
    ("request message nan", M.MAV_CMD_REQUEST_MESSAGE, (NAN, 0, 0, 0, 0, 0, 0), False),
    ("message interval inf", M.MAV_CMD_SET_MESSAGE_INTERVAL, (33, INF, 0, 0, 0, 0, 0), False),
    ("message interval nan id", M.MAV_CMD_SET_MESSAGE_INTERVAL, (NAN, 1e5, 0, 0, 0, 0, 0),
     False),
]


def _command(gcs, cmd, params):
    gcs.send(gcs.mav.command_long_encode(1, 1, cmd, 0, *params))
    return gcs.recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, timeout=2.0)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_non_finite_or_invalid_command_parameters_are_denied(flavour):
    from simhelpers import RawGCS, sim_world
    with sim_world(flavour=flavour) as w:
        veh = w.vehicles[0]
        gcs = RawGCS(w.ports[0])
        if flavour == "ardupilot":
            assert _command(gcs, M.MAV_CMD_DO_SET_MODE, (1, 4, 0, 0, 0, 0, 0)).result == 0
        for name, cmd, params, arm_first in DENIED:
            if arm_first:
                ack = _command(gcs, ARM, (1, 0, 0, 0, 0, 0, 0))
                assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and veh.armed
            alt0, mode0, speed0 = veh.state.z, veh.mode, veh.cruise_speed
            ack = _command(gcs, cmd, params)
            assert ack is not None, f"{name}: no COMMAND_ACK"
            assert ack.result == M.MAV_RESULT_DENIED, (name, ack.result)
            assert veh.landed and veh.state.z == alt0 and veh.mode == mode0, name
            assert veh.cruise_speed == speed0, name
            if not arm_first:
                assert not veh.armed, name
            else:
                assert _command(gcs, ARM, (0, 0, 0, 0, 0, 0, 0)).result == 0
        # controls: the valid forms still work, NaN in unread (reserved) params included
        ack = _command(gcs, ARM, (1, 0, NAN, NAN, NAN, NAN, NAN))
        assert ack.result == M.MAV_RESULT_ACCEPTED and veh.armed
        ack = _command(gcs, TAKEOFF, (0, 0, 0, NAN, NAN, NAN, 30.0))
        assert ack.result == M.MAV_RESULT_ACCEPTED and not veh.landed
        gcs.close()


def _raw_upload(gcs, items):
    """MISSION_COUNT then each item as requested; returns the final MISSION_ACK type."""
    gcs.send(gcs.mav.mission_count_encode(1, 1, len(items), 0))
    while True:
        m = gcs.recv(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST",
                                                "MISSION_ACK"))
        assert m is not None
        if m.get_type() == "MISSION_ACK":
            return int(m.type)
        gcs.send(items[m.seq].to_msg(gcs.mav, 1, 1))


def _wp(seq, *, command=M.MAV_CMD_NAV_WAYPOINT, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        p=(0.0, 2.0, 0.0, NAN), x=-337100000, y=1503100000, z=30.0):
    from plan_survey.mavlink.defs import WireItem
    return WireItem(seq, frame, command, 0, 1, *p, x, y, z)


BAD_ITEMS = [
    ("waypoint at 3e38 m", dict(z=3e38), M.MAV_MISSION_INVALID_PARAM7),
    ("waypoint at -3e38 m", dict(z=-3e38), M.MAV_MISSION_INVALID_PARAM7),
    ("waypoint at 83 km", dict(z=83_000.0), M.MAV_MISSION_INVALID_PARAM7),
    ("waypoint at +inf", dict(z=INF), M.MAV_MISSION_INVALID_PARAM7),
    ("take-off to +inf", dict(command=TAKEOFF, p=(0, 0, 0, NAN), z=INF),
     M.MAV_MISSION_INVALID_PARAM7),
    ("take-off to 3e38", dict(command=TAKEOFF, p=(0, 0, 0, NAN), z=3e38),
     M.MAV_MISSION_INVALID_PARAM7),
    ("latitude 91°", dict(x=910_000_000), M.MAV_MISSION_INVALID_PARAM5_X),
    ("latitude -90.0000001°", dict(x=-900_000_001), M.MAV_MISSION_INVALID_PARAM5_X),
    ("longitude 181°", dict(y=1_810_000_000), M.MAV_MISSION_INVALID_PARAM6_Y),
    ("longitude -180.0000001°", dict(y=-1_800_000_001), M.MAV_MISSION_INVALID_PARAM6_Y),
    ("hold +inf", dict(p=(INF, 2.0, 0.0, NAN)), M.MAV_MISSION_INVALID_PARAM1),
    ("acceptance +inf", dict(p=(0.0, INF, 0.0, NAN)), M.MAV_MISSION_INVALID_PARAM2),
    ("pass radius -inf", dict(p=(0.0, 2.0, -INF, NAN)), M.MAV_MISSION_INVALID_PARAM3),
    ("yaw +inf", dict(p=(0.0, 2.0, 0.0, INF)), M.MAV_MISSION_INVALID_PARAM4),
    ("DO_JUMP to NaN", dict(command=M.MAV_CMD_DO_JUMP, frame=M.MAV_FRAME_MISSION,
                            p=(NAN, 1, 0, 0), x=0, y=0, z=0.0), M.MAV_MISSION_INVALID_PARAM1),
    ("DO_JUMP NaN times", dict(command=M.MAV_CMD_DO_JUMP, frame=M.MAV_FRAME_MISSION,
                               p=(0, NAN, 0, 0), x=0, y=0, z=0.0),
     M.MAV_MISSION_INVALID_PARAM2),
]


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_out_of_range_mission_items_are_rejected(flavour):
    """Each bad item as item 1 of 2 (after a good one): the ack names the parameter as
    AP_Mission does, and the stored mission stays what it was."""
    from simhelpers import RawGCS, sim_world
    with sim_world(flavour=flavour) as w:
        veh = w.vehicles[0]
        gcs = RawGCS(w.ports[0])
        before = list(veh.server.mission)
        for name, kw, code in BAD_ITEMS:
            assert _raw_upload(gcs, [_wp(0), _wp(1, **kw)]) == code, name
            assert veh.server.mission == before, name
        # controls: the same items with sane values are stored
        good = [_wp(0), _wp(1, z=82_999.0), _wp(2, x=900_000_000, y=-1_800_000_000),
                _wp(3, p=(0.0, 2.0, 0.0, NAN))]
        assert _raw_upload(gcs, good) == M.MAV_MISSION_ACCEPTED
        assert len(veh.server.mission) == 4 and veh.server.mission[1].z == 82_999.0
        gcs.close()


def test_client_reports_the_rejected_altitude():
    from plan_survey.mission.types import MissionItem, Mission
    from simhelpers import LAT0, LON0, HOME_AMSL, sim_world
    items = list(MISSION.items)
    items[1] = MissionItem(1, items[1].frame, items[1].command, param2=2.0, param4=NAN,
                           lat_deg=items[1].lat_deg, lon_deg=items[1].lon_deg, z_m=3e38)
    bad = Mission(1, items, LAT0, LON0, HOME_AMSL, "multirotor", 8.0, 8.0)
    with sim_world() as w:
        with connect(w.url(0), timeout_s=3) as link:
            with pytest.raises(LinkError, match=rf"MAV_MISSION_INVALID_PARAM7 "
                                                rf"\({M.MAV_MISSION_INVALID_PARAM7}\)"):
                link.upload_mission(bad)
        assert w.vehicles[0].server.mission == []


def test_sys_status_bits_are_consistent():
    """Enabled ⊆ present, present sensors healthy, and the geofence either not present or
    healthy with its health bit set (a clear health bit reads as a breach in MAVProxy)."""
    from simhelpers import RawGCS, sim_world
    G = M.MAV_SYS_STATUS_GEOFENCE
    for flavour in ("px4", "ardupilot"):
        with sim_world(flavour=flavour) as w:
            gcs = RawGCS(w.ports[0])
            gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))
            st = gcs.recv(lambda m: m.get_type() == "SYS_STATUS", timeout=3.0)
            gcs.close()
        assert st is not None
        present, enabled = st.onboard_control_sensors_present, st.onboard_control_sensors_enabled
        health = st.onboard_control_sensors_health
        assert enabled & ~present == 0
        assert present & ~health == 0
        assert health & G
        assert not present & G or enabled & G
        assert present & M.MAV_SYS_STATUS_PREARM_CHECK and present & M.MAV_SYS_STATUS_AHRS
