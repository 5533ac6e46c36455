"""``plan-survey upload``: written missions sent to the built-in simulator over real loopback
UDP sockets, without re-planning (issue 16, item 4).

Oracles: the .plan JSON and the .waypoints text are parsed here, by hand, not with the
package's readers; what the vehicle holds is read back by a separate client download and
from the simulator's own store; distances between homes come from a local tangent-plane
offset chosen here (the simulator is placed at a known offset).
"""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from plan_survey.cli import main
from plan_survey.mavlink.defs import M
from plan_survey.mavlink.link import connect
from plan_survey.models import Multirotor
from plan_survey.sim.frames import TangentPlaneFrame
from plan_survey.sim.vehicle import SimVehicle
from plan_survey.sim.world import SimWorld
from terrain_files import small_area_file

HOME_AMSL_M = 420.0


def _area(tmp: Path) -> Path:
    return small_area_file(tmp)


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    """A two-UAV plan written by the CLI (the only planning in this file)."""
    tmp = tmp_path_factory.mktemp("upload")
    out = tmp / "plan"
    code = main([str(_area(tmp)), "--uavs", "2", "--altitude", "30", "--out", str(out),
                 "--quiet"])
    assert code == 0
    return out


def _plan_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def _home_of(path: Path) -> tuple[float, float]:
    h = _plan_json(path)["mission"]["plannedHomePosition"]
    return h[0], h[1]


class _World:
    """Simulated vehicles, vehicle k at ``homes[k]`` shifted east/north by ``offsets[k]`` m."""

    def __init__(self, homes, *, flavour="px4", offsets=None, home_amsl_m=HOME_AMSL_M,
                 speedup=20.0, vehicle_cls=SimVehicle, **vkw):
        self.world = SimWorld(speedup=speedup)
        for k, (lat, lon) in enumerate(homes):
            dx, dy = (offsets or [(0.0, 0.0)] * len(homes))[k]
            lon_k, lat_k = TangentPlaneFrame(lon, lat).to_wgs84(dx, dy)
            self.world.add_vehicle(vehicle_cls(k + 1, Multirotor(), flavour=flavour,
                                               home_lat_deg=float(lat_k),
                                               home_lon_deg=float(lon_k),
                                               home_amsl_m=home_amsl_m, **vkw))

    def __enter__(self):
        self.world.start()
        return self

    def __exit__(self, *exc):
        self.world.stop()

    @property
    def urls(self) -> str:
        return ",".join(self.world.url(k) for k in range(len(self.world.vehicles)))

    @property
    def vehicles(self):
        return self.world.vehicles


def _stored_count(vehicle) -> int:
    """Mission items the vehicle holds beyond ArduPilot's home slot."""
    n = len(vehicle.server.mission)
    return n - 1 if vehicle.flavour == "ardupilot" else n


def _one_line(err: str, code: int, want: int) -> None:
    assert code == want, err
    assert err.count("\n") == 1 and "Traceback" not in err, err


# ------------------------------------------------------------------- uploads verified

@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_written_plan_uploads_and_downloads_item_by_item(plan_dir, capsys, flavour):
    files = sorted(plan_dir.glob("uav-*.plan"))
    assert len(files) == 2
    homes = [_home_of(f) for f in files]
    with _World(homes, flavour=flavour) as w:
        code = main(["upload", str(plan_dir), "--to", w.urls])
        out, err = capsys.readouterr()
        assert code == 0, err
        assert out.count("verified by download") == 2
        # not a terminal: plain progress lines on stderr, the upload's ending at 100 %
        lines = err.splitlines()
        assert lines and all(ln.startswith("plan-survey: [") for ln in lines), err
        assert any("checking home positions: 100 %" in ln for ln in lines)
        assert any("uploading 2 mission(s) (items): 100 %" in ln for ln in lines)
        for k, f in enumerate(files):
            want = [it for it in _plan_json(f)["mission"]["items"]]
            with connect(w.world.url(k), timeout_s=3) as link:
                got = link.download_items()
            if flavour == "ardupilot":
                got = got[1:]          # seq 0 is the vehicle's home
            assert len(got) == len(want) == _stored_count(w.vehicles[k])
            for g, it in zip(got, want):
                assert g.command == it["command"]
                p = [math.nan if v is None else float(v) for v in it["params"]]
                if it["command"] < 100:            # NAV: position in degE7, altitude
                    assert g.frame == it["frame"]
                    assert g.x == round(p[4] * 1e7) and g.y == round(p[5] * 1e7)
                    assert g.z == pytest.approx(p[6], abs=1e-4)
                for a, b in zip((g.param1, g.param2, g.param3, g.param4), p[:4]):
                    assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, abs=1e-5)


def test_single_waypoints_file_uploads(plan_dir, tmp_path, capsys):
    wpl = plan_dir / "uav-1.waypoints"
    rows = [ln.split("\t") for ln in wpl.read_text().splitlines()[1:]]
    home = (float(rows[0][8]), float(rows[0][9]))
    with _World([home]) as w:
        code = main(["upload", str(wpl), "--to", w.urls, "--json"])
        out, err = capsys.readouterr()
        assert code == 0, err
        res = json.loads(out)
        assert res[0]["verified_by_download"] is True
        assert res[0]["items_on_vehicle"] == len(rows) - 1 == _stored_count(w.vehicles[0])
        assert res[0]["home_distance_m"] < 0.05


# ------------------------------------------------------------------- home check

@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_home_mismatch_is_refused_then_forced(plan_dir, capsys, flavour):
    files = sorted(plan_dir.glob("uav-*.plan"))
    homes = [_home_of(f) for f in files]
    offsets = [(0.0, 0.0), (120.0, 160.0)]            # uav-2 200 m away
    with _World(homes, flavour=flavour, offsets=offsets) as w:
        code = main(["upload", str(plan_dir), "--to", w.urls, "--quiet"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert "uav-2 (" in err and "uav-1 (" not in err, err
        d = float(err.split(" m from the plan's home")[0].rsplit(" ", 1)[1])
        assert d == pytest.approx(200.0, abs=1.0)
        lat2, lon2 = homes[1]
        assert f"{lat2:.7f}, {lon2:.7f}" in err          # the plan's home
        assert "nothing uploaded" in err
        # nothing reached either vehicle, not even the one whose home matched
        assert [_stored_count(v) for v in w.vehicles] == [0, 0]
        code = main(["upload", str(plan_dir), "--to", w.urls, "--force"])
        out, err = capsys.readouterr()
        assert code == 0, err
        assert "uav-2" in err and "--force" in err      # the mismatch is still said
        n = [len(_plan_json(f)["mission"]["items"]) for f in files]
        assert [_stored_count(v) for v in w.vehicles] == n


def test_tolerance_flag_moves_the_bound(plan_dir, capsys):
    """By default a home is accepted only within the certified corridor (report.json's
    corridor half-width: the take-off and return legs were judged from the planned home);
    --home-tolerance-m widens it at the crew's word."""
    f = plan_dir / "uav-1.plan"
    corridor = json.loads((plan_dir / "report.json").read_text())["path_safety"][
        "corridor_half_width_m"]
    n = len(json.loads((plan_dir / "report.json").read_text())["uavs"])
    with _World([_home_of(f)] * n, offsets=[(30.0, 0.0)] * n) as w:
        code = main(["upload", str(plan_dir), "--to", w.urls, "--quiet"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert "30.0 m from the plan's home" in err
    with _World([_home_of(f)], offsets=[(30.0, 0.0)]) as w:
        assert main(["upload", str(f), "--to", w.urls, "--quiet", "--home-tolerance-m",
                     "40"]) == 0
        code = main(["upload", str(f), "--to", w.urls, "--quiet", "--home-tolerance-m", "20"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert "30.0 m from the plan's home" in err
    with _World([_home_of(f)] * n, offsets=[(0.5 * corridor, 0.0)] * n) as w:   # inside it
        assert main(["upload", str(plan_dir), "--to", w.urls, "--quiet"]) == 0


def _amsl_waypoints(plan_dir: Path, tmp_path: Path, alt_amsl_m: float) -> Path:
    """uav-1.waypoints with line 0 rewritten as home in MAV_FRAME_GLOBAL at alt_amsl_m."""
    lines = (plan_dir / "uav-1.waypoints").read_text().splitlines()
    f = lines[1].split("\t")
    f[2], f[10] = "0", repr(alt_amsl_m)
    lines[1] = "\t".join(f)
    p = tmp_path / "amsl.waypoints"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_home_altitude_mismatch_is_refused(plan_dir, tmp_path, capsys):
    good = _amsl_waypoints(plan_dir, tmp_path, HOME_AMSL_M + 5.0)
    home = _home_of(plan_dir / "uav-1.plan")
    with _World([home]) as w:
        assert main(["upload", str(good), "--to", w.urls, "--quiet"]) == 0
        capsys.readouterr()
        bad = _amsl_waypoints(plan_dir, tmp_path, HOME_AMSL_M + 80.0)
        w.vehicles[0].server.plans[0] = []
        code = main(["upload", str(bad), "--to", w.urls, "--quiet"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert "-80.0 m in altitude" in err and f"{HOME_AMSL_M:.1f} m AMSL" in err
        assert _stored_count(w.vehicles[0]) == 0


class _NoStreamedHome(SimVehicle):
    """Sends HOME_POSITION only when asked (MAV_CMD_REQUEST_MESSAGE)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.streams[M.MAVLINK_MSG_ID_HOME_POSITION][:2] = [math.inf, math.inf]
        self.home_requests = 0

    def _command_result(self, cmd, p):
        if cmd == M.MAV_CMD_REQUEST_MESSAGE and int(p[0]) == M.MAVLINK_MSG_ID_HOME_POSITION:
            self.home_requests += 1
        return super()._command_result(cmd, p)


class _NoHome(SimVehicle):
    """A vehicle without a home (no GPS fix): never sends HOME_POSITION."""

    def _send_message(self, mid):
        if mid != M.MAVLINK_MSG_ID_HOME_POSITION:
            super()._send_message(mid)


def test_home_is_requested_when_not_streamed(plan_dir, capsys):
    f = plan_dir / "uav-1.plan"
    with _World([_home_of(f)], vehicle_cls=_NoStreamedHome) as w:
        assert main(["upload", str(f), "--to", w.urls, "--quiet"]) == 0
        assert w.vehicles[0].home_requests >= 1


def test_vehicle_without_home_is_refused_unless_forced(plan_dir, capsys):
    f = plan_dir / "uav-1.plan"
    with _World([_home_of(f)], vehicle_cls=_NoHome) as w:
        code = main(["upload", str(f), "--to", w.urls, "--quiet"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert "no home position" in err and _stored_count(w.vehicles[0]) == 0
        assert main(["upload", str(f), "--to", w.urls, "--quiet", "--force"]) == 0
        assert _stored_count(w.vehicles[0]) == len(_plan_json(f)["mission"]["items"])


def test_flavour_mismatch_is_refused(plan_dir, capsys):
    f = plan_dir / "uav-1.plan"
    with _World([_home_of(f)], flavour="px4") as w:
        code = main(["upload", str(f), "--to", w.urls, "--flavour", "ardupilot", "--quiet"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert "the vehicle is px4" in err and _stored_count(w.vehicles[0]) == 0


# ------------------------------------------------------------------- bad input: exit 2

def _not_ours(tmp_path: Path, plan_dir: Path) -> dict[str, list[str]]:
    empty = tmp_path / "empty"
    empty.mkdir()
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "report.json").write_text('{"something": 1}')
    broken = tmp_path / "broken"
    shutil.copytree(plan_dir, broken)
    (broken / "uav-2.plan").unlink()
    garbage = tmp_path / "x.plan"
    garbage.write_text("not json")
    structure = tmp_path / "structure.plan"
    doc = _plan_json(plan_dir / "uav-1.plan")
    doc["mission"]["items"].append({"type": "ComplexItem", "complexItemType": "StructureScan"})
    structure.write_text(json.dumps(doc))
    url = "udpout:127.0.0.1:9"
    return {
        "missing": [str(tmp_path / "nope"), "--to", url],
        "empty dir": [str(empty), "--to", url],
        "foreign report": [str(foreign), "--to", url],
        "listed file missing": [str(broken), "--to", f"{url},{url}"],
        "garbage file": [str(garbage), "--to", url],
        "unsaved complex item": [str(structure), "--to", url],
        "url count": [str(plan_dir), "--to", url],
        "bad url": [str(plan_dir / "uav-1.plan"), "--to", "bogus"],
        "tolerance": [str(plan_dir / "uav-1.plan"), "--to", url, "--home-tolerance-m", "nan"],
        "link timeout": [str(plan_dir / "uav-1.plan"), "--to", url, "--link-timeout", "0"],
        "capacity flag": [str(plan_dir / "uav-1.plan"), "--to", url, "--mission-capacity", "0"],
        "no --to": [str(plan_dir / "uav-1.plan")],
    }


CASES = ["missing", "empty dir", "foreign report", "listed file missing", "garbage file",
         "unsaved complex item", "url count", "bad url", "tolerance", "link timeout",
         "capacity flag", "no --to"]


@pytest.mark.parametrize("case", CASES)
def test_bad_plan_or_flag_is_one_line_exit_2(plan_dir, tmp_path, capsys, case):
    argv = _not_ours(tmp_path, plan_dir)[case]
    code = main(["upload", *argv])
    err = capsys.readouterr().err
    _one_line(err, code, 2)
    assert err.startswith("plan-survey upload: ")


# ------------------------------------------------------------------- mission capacity

def test_capacity_refused_before_any_link(plan_dir, tmp_path, capsys):
    """--mission-capacity below the mission: exit 2 naming the file, no vehicle needed."""
    f = plan_dir / "uav-1.plan"
    n = len(_plan_json(f)["mission"]["items"])
    code = main(["upload", str(f), "--to", "udpout:127.0.0.1:9", "--mission-capacity",
                 str(n - 1)])
    err = capsys.readouterr().err
    _one_line(err, code, 2)
    assert str(f) in err and f"{n} mission items" in err and "not truncated" in err


@pytest.mark.parametrize("flavour,limit", [("px4", 500), ("ardupilot", 718)])
def test_flavour_capacity_refused(plan_dir, tmp_path, capsys, flavour, limit):
    """A .waypoints with more items than the flavour stores (ArduPilot's count includes its
    home at seq 0): exit 2 at once."""
    lines = (plan_dir / "uav-1.waypoints").read_text().splitlines()
    header, home, wp = lines[0], lines[1], lines[-2]
    n = limit + 1 - (1 if flavour == "ardupilot" else 0)      # one over the limit
    body = ["\t".join([str(k)] + wp.split("\t")[1:]) for k in range(1, n + 1)]
    p = tmp_path / "long.waypoints"
    p.write_text("\n".join([header, home, *body]) + "\n")
    code = main(["upload", str(p), "--to", "udpout:127.0.0.1:9", "--flavour", flavour])
    err = capsys.readouterr().err
    _one_line(err, code, 2)
    assert f"{limit + 1} mission items" in err and f"capacity of {limit}" in err
    # one item fewer fits: the check passes and the (absent) vehicle is what fails
    p.write_text("\n".join([header, home, *body[:-1]]) + "\n")
    code = main(["upload", str(p), "--to", "udpout:127.0.0.1:9", "--flavour", flavour,
                 "--heartbeat-timeout", "0.3"])
    assert code == 4


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_vehicle_without_space_answers_no_space(plan_dir, capsys, flavour):
    """The simulator's mission capacity (max_items) below the mission: the vehicle answers
    MAV_MISSION_NO_SPACE, exit 4 naming it, nothing stored (not truncated)."""
    f = plan_dir / "uav-1.plan"
    n = len(_plan_json(f)["mission"]["items"])
    with _World([_home_of(f)], flavour=flavour, max_items=n - 5) as w:
        before = len(w.vehicles[0].server.mission)
        code = main(["upload", str(f), "--to", w.urls, "--quiet"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert "MAV_MISSION_NO_SPACE" in err and "uav-1" in err, err
        assert len(w.vehicles[0].server.mission) == before


def test_signed_upload_and_a_wrong_key(plan_dir, tmp_path, capsys):
    """--signing-key: the signing vehicle takes the signed upload; with another key nothing
    is stored and the exit is 4 (never a success)."""
    import os
    key = bytes(range(32))
    good, bad = tmp_path / "good.key", tmp_path / "bad.key"
    for p, k in ((good, key), (bad, bytes(32 - i for i in range(32)))):
        p.write_bytes(k)
        os.chmod(p, 0o600)
    f = plan_dir / "uav-1.plan"
    with _World([_home_of(f)], signing_key=key) as w:
        code = main(["upload", str(f), "--to", w.urls, "--quiet", "--signing-key", str(bad),
                     "--heartbeat-timeout", "1.5"])
        err = capsys.readouterr().err
        _one_line(err, code, 4)
        assert _stored_count(w.vehicles[0]) == 0
        code = main(["upload", str(f), "--to", w.urls, "--quiet", "--signing-key", str(good)])
        assert code == 0, capsys.readouterr().err
        assert _stored_count(w.vehicles[0]) == len(_plan_json(f)["mission"]["items"])
