"""Mission transfer and simulator speed benchmark (issue 3).

    python bench/link.py [--quick]

1. Upload of 100 and 1,000 items to the built-in simulator over loopback UDP: our client
   (pymavlink) against MAVSDK 4.x MissionRaw, same simulator, same run. Times are medians of
   ``--repeat`` runs; "upload" is MISSION_COUNT → ACK, "+verify" adds the download back
   (MAVSDK: download_mission). Target: ours ≤ 1.0× MAVSDK.
2. The same at 20 % loss with 10 % duplicates and 10 % reordering (LossyProxy), 100 items.
3. Simulated seconds per wall second for 1, 4 and 8 multirotors flying a mission together
   (clock unthrottled: speedup 1e6 means "as fast as the CPU allows"). Target ≥ 100× with 4.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

from plan_survey.mavlink.link import connect  # noqa: E402
from plan_survey.mavlink.defs import wire_items_from_mission  # noqa: E402
from plan_survey.sim.fleet_runner import simulate_plan  # noqa: E402
from plan_survey.sim.proxy import LossyProxy  # noqa: E402
from simhelpers import make_mission, make_terrain  # noqa: E402

TERRAIN = make_terrain(2000)


def _mission(n_items: int):
    k = n_items - 2  # takeoff + waypoints + RTL
    pts = [(200 * math.cos(2 * math.pi * j / k), 200 * math.sin(2 * math.pi * j / k))
           for j in range(k)]
    return make_mission(TERRAIN, pts)


def ours(url, mission, verify: bool):
    with connect(url, timeout_s=5) as link:
        wire = wire_items_from_mission(mission, link.flavour)
        t0 = time.perf_counter()
        link.upload_items(wire)
        if verify:
            link.download_items()
        return time.perf_counter() - t0


def mavsdk_time(url, mission, verify: bool):
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionItem as Raw
    from mavsdk.plugins.mission_raw import MissionRaw

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.add_any_connection(url.replace("udpout:", "udpout://"))
    system = m.first_autopilot(5.0)
    mr = MissionRaw(system)
    items = [Raw(seq=w.seq, frame=w.frame, command=w.command, current=w.current,
                 autocontinue=w.autocontinue, param1=w.param1, param2=w.param2,
                 param3=w.param3, param4=w.param4, x=w.x, y=w.y, z=w.z, mission_type=0)
             for w in wire_items_from_mission(mission, "px4")]
    try:
        t0 = time.perf_counter()
        mr.upload_mission(items)
        if verify:
            mr.download_mission()
        return time.perf_counter() - t0
    except Exception as exc:
        return exc
    finally:
        mr.destroy()
        m.destroy()


@contextlib.contextmanager
def sim_process(flavour: str = "px4"):
    """The simulator in its own process (``plan-survey sim``), so that neither client shares
    a Python interpreter (and its GIL) with the vehicle; yields the vehicle's URL."""
    proc = subprocess.Popen([sys.executable, "-m", "plan_survey.sim.cli", "--uavs", "1",
                             "--base-port", "0", "--flavour", flavour],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = proc.stdout.readline()
        yield line.split()[-1]
    finally:
        proc.terminate()
        proc.wait(5)


def _stored_count(url) -> int:
    with connect(url, timeout_s=5) as link:
        return len(link.download_items())


def transfer_bench(repeat: int, sizes) -> list[str]:
    rows = []
    with sim_process() as url:
        for n in sizes:
            mission = _mission(n)
            for verify in (False, True):
                a, b = [], []
                for _ in range(repeat):   # interleaved: the shared machine's load drifts
                    a.append(ours(url, mission, verify))
                    b.append(mavsdk_time(url, mission, verify))
                b_ok = [x for x in b if not isinstance(x, Exception)]
                ma = statistics.median(a)
                mb = statistics.median(b_ok) if b_ok else math.nan
                rows.append(f"| {n} | {'upload+verify' if verify else 'upload'} | "
                            f"{ma * 1000:.1f} | {mb * 1000:.1f} | {ma / mb:.2f} |")
                print(rows[-1], flush=True)
    return rows


def lossy_bench(seeds: int, n: int = 100) -> list[str]:
    mission = _mission(n)
    rows = []
    for who in ("ours", "MAVSDK"):
        times, fails = [], 0
        errors = set()
        for seed in range(seeds):
            with sim_process() as url:
                port = int(url.rsplit(":", 1)[1])
                with LossyProxy(port, drop=0.2, duplicate=0.1, reorder=0.1, seed=seed) as px:
                    try:
                        t = (ours(px.url, mission, False) if who == "ours"
                             else mavsdk_time(px.url, mission, False))
                    except Exception as exc:  # our LinkError after the retries
                        t = exc
                ok = not isinstance(t, Exception) and _stored_count(url) == n
                if ok:
                    times.append(t)
                else:
                    fails += 1
                    errors.add(str(t)[:80])
        if errors:
            print(f"  {who} failures: {sorted(errors)}", flush=True)
        med = statistics.median(times) if times else math.nan
        rows.append(f"| {who} | {n} | {seeds} | {seeds - fails} | {med:.2f} |")
        print(rows[-1], flush=True)
    return rows


def sim_speed(counts) -> list[str]:
    from plan_survey.models import Multirotor

    rows = []
    veh = Multirotor()
    for m in counts:
        missions = [make_mission(TERRAIN, [(600 * math.cos(a), 600 * math.sin(a))
                                           for a in (0.0, 2.1, 4.2)] * 2, uav_id=k + 1)
                    for k in range(m)]
        r = simulate_plan(missions, TERRAIN, veh, speedup=1e6)
        rows.append(f"| {m} | {r.mission_time_s:.0f} | {r.wall_time_s:.2f} | "
                    f"{r.achieved_speedup:.0f} |")
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats and seeds")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    if args.quick:
        args.repeat, args.seeds = 2, 3
    try:
        from mavsdk import log_subscribe
        log_subscribe(lambda level, msg, file, line: True)   # keep the tables readable
    except ImportError:
        sys.exit("bench/link.py needs mavsdk (pip install 'mavsdk>=4.1')")
    print("## transfer over loopback (PX4-flavour simulator), median ms")
    print("| items | operation | ours ms | MAVSDK ms | ours/MAVSDK |\n|---|---|---|---|---|")
    transfer_bench(args.repeat, (100, 1000))
    print("\n## 20 % loss, 10 % duplicates, 10 % reordering (upload only)")
    print("| client | items | seeds | succeeded | median s |\n|---|---|---|---|---|")
    lossy_bench(args.seeds)
    print("\n## simulator speed (multirotors, unthrottled clock)")
    print("| UAVs | simulated s | wall s | simulated s per wall s |\n|---|---|---|---|")
    sim_speed((1, 4, 8))


if __name__ == "__main__":
    main()
