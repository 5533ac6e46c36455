"""``plan-survey sim``: run simulated vehicles until interrupted.

    plan-survey sim --uavs 3 --flavour ardupilot --speedup 10 --base-port 14541

prints one line per vehicle with the pymavlink connection string a ground station uses
(the simulator listens; the ground station sends first), e.g.::

    uav-1 sysid=1 ardupilot multirotor udpout:127.0.0.1:14541

MAVSDK writes the same address ``udpout://127.0.0.1:14541``; QGroundControl / MAVProxy
connect with ``--master=udpout:127.0.0.1:14541``. Vehicle k listens on base-port + k - 1
with system id k. Exit code 4 (LinkError) if a port is already in use.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from typing import Optional, Sequence

from ..errors import InputError, LinkError, PlanSurveyError
from ..mavlink.defs import FLAVOURS


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--uavs", type=int, default=1, help="number of vehicles (default 1)")
    p.add_argument("--flavour", choices=FLAVOURS, default="px4",
                   help="autopilot flavour: heartbeat type, custom modes, mission protocol "
                        "quirks (default px4)")
    p.add_argument("--speedup", type=float, default=1.0,
                   help="simulated seconds per wall second (default 1)")
    p.add_argument("--base-port", type=int, default=14541,
                   help="UDP port of vehicle 1; vehicle k listens on base-port + k - 1 "
                        "(default 14541; 0 picks free ports)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--vehicle", choices=("multirotor", "fixed-wing"), default="multirotor")
    p.add_argument("--home", default="-33.7100,150.3100",
                   help="home LAT,LON in degrees (default -33.71,150.31)")
    p.add_argument("--home-amsl", type=float, default=0.0, help="home altitude AMSL (m)")
    p.add_argument("--spacing", type=float, default=5.0,
                   help="east offset (m) between the homes of successive vehicles")
    p.add_argument("--signing-key", metavar="FILE",
                   help="32-byte MAVLink 2 signing key: sign everything, drop unsigned packets")
    p.add_argument("--max-items", type=int, default=2000, metavar="N",
                   help="mission capacity: items each vehicle stores (ArduPilot: home at "
                        "seq 0 included); a longer upload gets MAV_MISSION_NO_SPACE (2000)")
    p.add_argument("--duration", type=float, default=None,
                   help="stop after this many wall seconds (default: until interrupted)")


def add_sim_subcommand(subparsers) -> argparse.ArgumentParser:
    """Register ``sim`` on an argparse subparsers object; the handler is :func:`run_sim`."""
    p = subparsers.add_parser("sim", help="run simulated MAVLink vehicles until interrupted",
                              description=__doc__.split("\n\n")[0])
    _add_arguments(p)
    p.set_defaults(func=lambda args: _run(args))
    return p


def _parse_home(text: str) -> tuple[float, float]:
    try:
        lat_s, lon_s = text.split(",")
        lat, lon = float(lat_s), float(lon_s)
    except ValueError:
        raise InputError("--home", f"expected LAT,LON in degrees, got {text!r}")
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise InputError("--home", f"{text!r} is not a valid LAT,LON")
    return lat, lon


def build_world(args):
    """The SimWorld for parsed arguments (vehicles bound, not started)."""
    from ..mavlink.link import load_signing_key
    from ..models import FixedWing, Multirotor
    from .frames import TangentPlaneFrame
    from .vehicle import SimVehicle
    from .world import PortInUse, SimWorld

    if args.uavs < 1 or args.uavs > 250:
        raise InputError("--uavs", f"must be 1..250, got {args.uavs}")
    if not args.speedup > 0:
        raise InputError("--speedup", f"must be > 0, got {args.speedup}")
    if not 0 <= args.base_port <= 65535 - args.uavs:
        raise InputError("--base-port", f"invalid port {args.base_port}")
    max_items = getattr(args, "max_items", 2000)
    if not 1 <= max_items <= 65535:
        raise InputError("--max-items", f"must be 1..65535, got {max_items}")
    lat, lon = _parse_home(args.home)
    key = load_signing_key(args.signing_key) if args.signing_key else None
    model = FixedWing() if args.vehicle == "fixed-wing" else Multirotor()
    world = SimWorld(speedup=args.speedup, host=args.host)
    base_frame = TangentPlaneFrame(lon, lat)
    for k in range(args.uavs):
        hlon, hlat = base_frame.to_wgs84(k * args.spacing, 0.0)
        v = SimVehicle(k + 1, model, flavour=args.flavour, home_lat_deg=hlat,
                       home_lon_deg=hlon, home_amsl_m=args.home_amsl, signing_key=key,
                       record_track=False, max_items=max_items)
        port = 0 if args.base_port == 0 else args.base_port + k
        try:
            world.add_vehicle(v, port)
        except PortInUse as exc:
            world.stop()
            raise LinkError(f"uav-{k + 1}", f"cannot listen: {exc.strerror}")
    return world, model


def _run(args) -> int:
    world, model = build_world(args)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    old = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, on_signal)
    world.start()
    try:
        for k, v in enumerate(world.vehicles):
            print(f"uav-{k + 1} sysid={v.sysid} {args.flavour} {model.kind} {world.url(k)}",
                  flush=True)
        print(f"# simulating at {args.speedup:g}x real time; Ctrl-C to stop", file=sys.stderr,
              flush=True)
        deadline = math.inf if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set() and time.monotonic() < deadline:
            stop.wait(min(0.2, max(0.0, deadline - time.monotonic())))
    finally:
        world.stop()
        for sig, h in old.items():
            signal.signal(sig, h)
    return 0


def run_sim(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point for ``plan-survey sim ARGS``; returns the exit code (4 on LinkError)."""
    p = argparse.ArgumentParser(prog="plan-survey sim", description=__doc__.split("\n\n")[0])
    _add_arguments(p)
    args = p.parse_args(list(argv) if argv is not None else None)
    try:
        return _run(args)
    except PlanSurveyError as exc:
        print(f"plan-survey sim: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":  # python -m plan_survey.sim.cli
    sys.exit(run_sim())
