"""The ``plan-survey upload PLAN_DIR|FILE --to URL[,URL…]`` subcommand: its flags, and the order
of checks and uploads described in :mod:`.upload` (reading the plan, the home check)."""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Sequence

from ..errors import InputError, LinkError, PlanSurveyError
from .common_cli import OneLineParser, vehicle_urls
from .common_cli import link_timeout_s as parse_link_timeout_s
from .upload import (DEFAULT_HOME_ALT_TOLERANCE_M, FLAVOURS, certified_home_tolerance_m,
                     check_capacity, home_problem, read_plan)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="plan-survey upload", description=(
        "Upload missions already written by plan-survey (a plan directory) or one "
        ".plan/.waypoints file, without re-planning: the vehicles' homes are checked "
        "against the plan's first, every upload is verified by download."))
    p.add_argument("plan", metavar="PLAN_DIR|FILE",
                   help="a plan directory (with report.json) or a .plan/.waypoints file")
    p.add_argument("--to", required=True, metavar="URL[,URL…]",
                   help="pymavlink URL(s), comma-separated: uav-k's mission goes to the k-th")
    p.add_argument("--signing-key", metavar="FILE",
                   help="file with a 32-byte MAVLink 2 signing key")
    p.add_argument("--link-timeout", metavar="S",
                   help="overall deadline of each vehicle's upload and verifying download, "
                        "seconds (default 20 s + 1 s per mission item)")
    p.add_argument("--flavour", choices=FLAVOURS,
                   help="the autopilot expected: a vehicle of another flavour is refused, "
                        "and each mission must fit this flavour's mission capacity")
    p.add_argument("--mission-capacity", type=int, metavar="N",
                   help="items the autopilot stores (default with --flavour: px4 500, "
                        "ardupilot 718 copter / 724 plane)")
    p.add_argument("--home-tolerance-m", type=float, default=None,
                   metavar="M", help="largest horizontal distance between the vehicle's "
                                     "home and the plan's (default: the plan's certified "
                                     "corridor half-width, 2 m for a multirotor at δ 2 m)")
    p.add_argument("--home-alt-tolerance-m", type=float, default=DEFAULT_HOME_ALT_TOLERANCE_M,
                   metavar="M", help="largest altitude difference between the homes, where "
                                     "the plan knows its ground altitude (20 m)")
    p.add_argument("--force", action="store_true",
                   help="upload even if a vehicle's home does not match the plan's or is "
                        "unknown")
    p.add_argument("--heartbeat-timeout", type=float, default=5.0, metavar="S",
                   help="wait this long for each vehicle's heartbeat (5 s)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


# ------------------------------------------------------------------------ reading

def _finite_flag(value: float, flag: str, *, positive: bool = False) -> float:
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise InputError(flag, f"must be a finite number {'>' if positive else '≥'} 0, "
                               f"got {value}")
    return value


def upload_plan(args, progress=None) -> list[dict]:
    """Steps 1–4 of the module docstring for parsed arguments; one result dict per UAV.
    InputError (exit 2) before any link; LinkError (exit 4) for the vehicles."""
    from ..mavlink.link import connect, parse_url, upload_on_links
    from ..progress import announce, track

    urls = vehicle_urls(args.to, "--to")
    for u in urls:
        try:
            parse_url(u, "--to")
        except LinkError as exc:
            raise InputError("--to", str(exc).removeprefix("--to: ")) from None
    link_timeout_s = parse_link_timeout_s(args.link_timeout)
    tol = (certified_home_tolerance_m(args.plan) if args.home_tolerance_m is None
           else _finite_flag(args.home_tolerance_m, "--home-tolerance-m"))
    alt_tol = _finite_flag(args.home_alt_tolerance_m, "--home-alt-tolerance-m")
    hb_timeout = _finite_flag(args.heartbeat_timeout, "--heartbeat-timeout", positive=True)
    if args.mission_capacity is not None and args.mission_capacity < 1:
        raise InputError("--mission-capacity", f"must be at least 1, got "
                                               f"{args.mission_capacity}")
    key = None
    if args.signing_key is not None:
        from .signing_key import read_signing_key, shared_key_warning
        key, shared = read_signing_key(args.signing_key)
        if shared:
            sys.stderr.write(shared_key_warning(args.signing_key) + "\n")
    planned = read_plan(args.plan)
    if len(urls) != len(planned):
        raise InputError("--to", f"{len(urls)} URL(s) for {len(planned)} mission(s) in "
                                 f"{args.plan}: give one URL per UAV")
    check_capacity(planned, args.flavour, args.mission_capacity)
    # every input checked (a bad one is one line, exit 2): progress only from here
    announce(progress, f"plan read: {len(planned)} mission(s), "
                       f"{sum(len(p.mission.items) for p in planned)} items")

    links = []
    try:
        with track(progress, f"connecting to {len(urls)} vehicle(s)", total=len(urls)) as st:
            for pm, url in zip(planned, urls):
                name = f"uav-{pm.uav_id} ({url})"
                link = connect(url, signing_key=key, timeout_s=hb_timeout, name=name,
                               link_timeout_s=link_timeout_s)
                links.append(link)
                if args.flavour is not None and link.flavour != args.flavour:
                    what = (link.flavour if link.flavour in FLAVOURS
                            else "neither px4 nor ardupilot")
                    raise LinkError(name, f"the vehicle is {what} (heartbeat autopilot "
                                          f"{link.autopilot}), --flavour says "
                                          f"{args.flavour}; nothing uploaded")
                st.advance()
        homes, problems = [], []
        with track(progress, "checking home positions", total=len(links)) as st:
            for pm, link in zip(planned, links):
                vh = link.home_position()
                why, d = home_problem(pm.home, pm.home_alt_known, vh, tol, alt_tol)
                homes.append((vh, d))
                if why is not None:
                    problems.append((link.name, why))
                st.advance()
        if problems and not args.force:
            first, why = problems[0]
            also = "".join(f"; also {n}: {w}" for n, w in problems[1:])
            raise LinkError(first, f"{why}{also}; nothing uploaded to any vehicle (--force "
                                   f"to upload anyway)")
        for n, why in problems:   # --force: said, not hidden
            sys.stderr.write(f"plan-survey upload: warning: {n}: {why}; uploading anyway "
                             f"(--force)\n")
        missions = []
        for pm, link, (vh, _) in zip(planned, links, homes):
            m = pm.mission
            if vh is not None and link.flavour == "ardupilot":
                # ArduPilot's seq 0 is home: send the one it flies from, never move it
                from dataclasses import replace
                m = replace(m, home_lat_deg=vh[0], home_lon_deg=vh[1], home_amsl_m=vh[2])
            missions.append(m)
        results = upload_on_links(links, missions, progress=progress)
    finally:
        for link in links:
            link.close()
    out = []
    for pm, res, (vh, d) in zip(planned, results, homes):
        out.append({"uav": pm.uav_id, "file": pm.path, "url": res.url, "flavour": res.flavour,
                    "sysid": res.sysid, "items_on_vehicle": res.items_sent,
                    "acknowledged": res.ack, "verified_by_download": res.verified,
                    "vehicle_home": None if vh is None else
                    {"lat_deg": vh[0], "lon_deg": vh[1], "alt_amsl_m": vh[2]},
                    "home_distance_m": None if d is None else round(d, 2),
                    "elapsed_s": round(res.elapsed_s, 3)})
    return out


def run_upload(argv: Sequence[str]) -> int:
    """The ``upload`` subcommand; returns the exit code (2 bad input, 4 link/vehicle)."""
    argv = list(argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    from ..progress import cli_progress, close_cli_progress
    try:
        results = upload_plan(args, progress=cli_progress(args))
    except PlanSurveyError as exc:
        from ..progress import close_all
        close_all()
        if args.debug:
            raise
        sys.stderr.write(f"plan-survey upload: {exc}\n")
        return exc.exit_code
    close_cli_progress(args)
    if args.json:
        print(json.dumps(results, indent=2))
    elif not args.quiet:
        for r in results:
            home = ("" if r["home_distance_m"] is None else
                    f"; vehicle home {r['home_distance_m']:.1f} m from the plan's")
            print(f"uav-{r['uav']} → {r['url']}: {r['items_on_vehicle']} items acknowledged "
                  f"({r['acknowledged']}) and verified by download ({r['flavour']}, sysid "
                  f"{r['sysid']}){home}")
    return 0
