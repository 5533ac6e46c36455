"""--out and --signing-key are checked before any planning (exit 2, one line, nothing done),
and the output set is replaced as a whole: all or nothing, nothing of an older plan left."""
from __future__ import annotations

import errno
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from plan_survey import Camera, load_terrain, plan_survey, write_plan
from plan_survey.cli import main
from plan_survey.errors import InputError
from plan_survey.io import output_dir

REPO = Path(__file__).resolve().parents[1]
TERRAIN = str(REPO / "examples" / "holed-area.geojson")


def _small_terrain(folder: Path) -> str:
    """A 240 × 160 m area with a hole: what a whole-set test needs of a plan (files written
    and replaced) in a fraction of the shipped holed area's planning time."""
    from terrain_files import box_m, collection, feature, polygon, write
    folder.mkdir()
    return str(write(folder, collection(feature(
        polygon(box_m(0, 0, 240, 160), box_m(90, 60, 130, 90)), role="area"))))


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under root (relative path -> bytes; symlinks as their target text)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in filenames + [d for d in dirnames if os.path.islink(Path(dirpath, d))]:
            p = Path(dirpath, name)
            rel = str(p.relative_to(root))
            out[rel] = (b"-> " + os.fsencode(os.readlink(p))) if p.is_symlink() else \
                (p.read_bytes() if p.is_file() else b"<special>")
    return out


@pytest.fixture
def no_planning(monkeypatch):
    """Fail the test if the terrain is even loaded."""
    import plan_survey.io.terrain_in as gi  # the loader the CLI calls

    def boom(*a, **k):
        raise AssertionError("terrain loaded: the bad flag was not checked first")
    monkeypatch.setattr(gi, "load_terrain", boom)


def _refused(capsys, flag: str, argv: list[str], *words: str) -> str:
    capsys.readouterr()
    code = main([TERRAIN, "--fov", "90", *argv])
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert code == 2, cap.err
    assert cap.out == "" and "Traceback" not in cap.err
    assert len(lines) == 1, cap.err
    assert flag in lines[0]
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------ item 4: --out

def _make_out_case(tmp_path: Path, case: str) -> tuple[str, str]:
    """(the --out value, a word the message must contain)."""
    f = tmp_path / "file.txt"
    f.write_text("not a directory\n")
    if case == "existing-file":
        return str(f), "regular file"
    if case == "dev-null":
        return "/dev/null", "device"
    if case == "under-a-file":
        return str(f / "sub" / "out"), "not a directory"
    if case == "dangling-symlink":
        (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
        return str(tmp_path / "dangling"), "dangling"
    if case == "symlink-to-file":
        (tmp_path / "link").symlink_to(f)
        return str(tmp_path / "link"), "not a directory"
    if case == "proc":
        return "/proc/x", "/proc"
    if case == "long-name":
        return str(tmp_path / ("n" * 300)), "300 bytes"
    if case == "foreign-directory":
        d = tmp_path / "home"
        d.mkdir()
        (d / "thesis.tex").write_text("years of work\n")
        return str(d), "not a plan-survey plan"
    if case == "report-not-ours":
        d = tmp_path / "other"
        d.mkdir()
        (d / "report.json").write_text('{"quarter": 3}\n')
        return str(d), "not a plan-survey plan"
    raise KeyError(case)


OUT_CASES = ["existing-file", "dev-null", "under-a-file", "dangling-symlink",
             "symlink-to-file", "proc", "long-name", "foreign-directory", "report-not-ours"]


@pytest.mark.parametrize("case", OUT_CASES)
def test_bad_out_is_refused_before_planning(tmp_path, capsys, no_planning, case):
    out, word = _make_out_case(tmp_path, case)
    before = _tree(tmp_path)
    _refused(capsys, "--out", ["--out", out], word)
    assert _tree(tmp_path) == before  # nothing written, nothing removed


def test_read_only_file_system_is_refused(tmp_path, capsys, no_planning, monkeypatch):
    """EROFS from the probe (a real read-only mount needs privileges the tests lack)."""
    real_mkdir = os.mkdir

    def mkdir(path, *a, **k):
        if str(path).startswith(str(tmp_path)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real_mkdir(path, *a, **k)
    monkeypatch.setattr(os, "mkdir", mkdir)
    _refused(capsys, "--out", ["--out", str(tmp_path / "ro" / "out")], "read-only")
    assert list(tmp_path.iterdir()) == []


def test_symlink_to_a_plan_directory_is_followed(tmp_path, capsys):
    src = _small_terrain(tmp_path / "in")
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    assert main([src, "--fov", "90", "--out", str(tmp_path / "link"), "--quiet"]) == 0
    assert (tmp_path / "link").is_symlink() and (real / "report.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in", "link", "real"]


# --------------------------------------------------------------- item 5: --signing-key

def _key_case(tmp_path: Path, case: str) -> tuple[str, str]:
    k = tmp_path / "key"
    if case == "31-bytes":
        k.write_bytes(os.urandom(31))
        return str(k), "31 bytes"
    if case == "33-bytes":
        k.write_bytes(os.urandom(33))
        return str(k), "33 bytes"
    if case == "empty":
        k.write_bytes(b"")
        return str(k), "empty"
    if case == "not-hex":
        k.write_text("zz" * 32 + "\n")
        return str(k), "hex"
    if case == "directory":
        k.mkdir()
        return str(k), "directory"
    if case == "missing":
        return str(tmp_path / "missing.key"), "No such file"
    if case == "dev-zero":
        return "/dev/zero", "not a regular file"
    if case == "too-large":
        k.write_bytes(b"0" * 10_000)
        return str(k), "10000 bytes"
    raise KeyError(case)


KEY_CASES = ["31-bytes", "33-bytes", "empty", "not-hex", "directory", "missing",
             "dev-zero", "too-large"]


@pytest.mark.parametrize("case", KEY_CASES)
def test_bad_signing_key_is_refused_before_planning(tmp_path, capsys, no_planning, case):
    key, word = _key_case(tmp_path, case)
    before = _tree(tmp_path)
    line = _refused(capsys, "--signing-key", ["--out", str(tmp_path / "o"),
                                              "--upload", "udpout:127.0.0.1:9",
                                              "--signing-key", key], word)
    assert key in line
    assert _tree(tmp_path) == before and not (tmp_path / "o").exists()


def test_fifo_signing_key_does_not_block(tmp_path):
    """A FIFO with no writer would block a plain open() forever: refused at once."""
    fifo = tmp_path / "key.fifo"
    os.mkfifo(fifo)
    r = subprocess.run([sys.executable, "-c",
                        "import sys; from plan_survey.io.signing_key import read_signing_key; "
                        "read_signing_key(sys.argv[1])", str(fifo)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "not a regular file" in r.stderr


@pytest.mark.parametrize("mode,warned", [(0o644, True), (0o640, True), (0o600, False)])
def test_key_readable_by_others_gets_one_warning_line(tmp_path, capsys, monkeypatch,
                                                      mode, warned):
    import plan_survey.io.terrain_in as gi  # the loader the CLI calls

    def stop(*a, **k):  # planning is not what this test is about
        raise InputError("terrain", "stopped by the test")
    monkeypatch.setattr(gi, "load_terrain", stop)
    key = tmp_path / "key"
    key.write_text("ab" * 32 + "\n")
    os.chmod(key, mode)
    capsys.readouterr()
    main([TERRAIN, "--out", str(tmp_path / "o"), "--signing-key", str(key)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[-1] == "plan-survey: terrain: stopped by the test"
    warnings = [ln for ln in lines if "warning" in ln]
    assert len(warnings) == int(warned)
    if warned:
        assert "--signing-key" in warnings[0] and str(key) in warnings[0]


def test_valid_keys_read_both_forms(tmp_path):
    from plan_survey.io.signing_key import read_signing_key
    raw = os.urandom(32)
    (tmp_path / "raw").write_bytes(raw)
    (tmp_path / "hex").write_text("  " + raw.hex().upper() + "\r\n")
    os.chmod(tmp_path / "raw", 0o600)
    assert read_signing_key(tmp_path / "raw") == (raw, False)
    assert read_signing_key(tmp_path / "hex")[0] == raw


# ------------------------------------------------------- item 6: the set as a whole

@pytest.fixture(scope="module")
def plans():
    terrain = load_terrain(TERRAIN)
    cam = Camera(fov_deg=90)
    one = plan_survey(terrain, camera=cam, uavs=1, fleet="partition")
    # the vantage stage does not depend on the UAV count: the 3-UAV plan reuses the
    # 1-UAV plan's certified vantage set (as `plan-survey resume` does) instead of
    # planning it again; these tests are about the written set, not the vantage points
    three = plan_survey(terrain, camera=cam, uavs=3, fleet="partition",
                        vantage_set=(one.vantage, one.certificate))
    return {1: one, 3: three}


def _listed(out: Path) -> list[str]:
    return json.loads((out / "report.json").read_text())["output_files"]


def test_one_uav_plan_over_three_leaves_nothing_of_the_old(tmp_path, plans):
    out = tmp_path / "o"
    write_plan(plans[3], out)
    assert {"uav-2.plan", "uav-3.waypoints"} <= set(os.listdir(out))
    write_plan(plans[1], out)
    names = sorted(os.listdir(out))
    assert names == sorted(_listed(out))
    report = json.loads((out / "report.json").read_text())
    assert sorted(n for u in report["uavs"] for n in u["files"]) == \
        sorted(n for n in names if n.startswith("uav-"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging or old left


def test_new_directory_gets_ordinary_permissions(tmp_path, plans):
    old = os.umask(0o022)
    try:
        write_plan(plans[1], tmp_path / "o")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "o").st_mode) == 0o755


@pytest.mark.parametrize("fail_at", ["uav-2.waypoints", "report.json"])
def test_writer_failing_midway_leaves_the_old_set_intact(tmp_path, plans, monkeypatch,
                                                        fail_at):
    import plan_survey.io.report as rep

    out = tmp_path / "o"
    write_plan(plans[1], out)
    before = _tree(tmp_path)
    real_wpl, real_json = rep.write_wpl, json.dumps

    def wpl(m, p):
        if Path(p).name == fail_at:
            raise RuntimeError("disk on fire")
        return real_wpl(m, p)

    def dumps(obj, *a, **k):
        if fail_at == "report.json" and isinstance(obj, dict) and "output_files" in obj:
            raise RuntimeError("disk on fire")
        return real_json(obj, *a, **k)
    monkeypatch.setattr(rep, "write_wpl", wpl)
    monkeypatch.setattr(rep.json, "dumps", dumps)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_plan(plans[3], out)
    assert _tree(tmp_path) == before  # old set byte for byte, no staging directory left


def test_swap_failing_puts_the_old_set_back(tmp_path, plans, monkeypatch):
    out = tmp_path / "o"
    write_plan(plans[3], out)
    before = _tree(tmp_path)
    real_rename = os.rename

    def rename(src, dst):
        if Path(src).name.startswith(".plan-survey-new-"):
            raise OSError(errno.EIO, "I/O error")
        return real_rename(src, dst)
    monkeypatch.setattr(output_dir.os, "rename", rename)
    with pytest.raises(OSError):
        write_plan(plans[1], out)
    assert _tree(tmp_path) == before


def test_write_refuses_a_directory_that_is_not_a_plan(tmp_path, plans):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    with pytest.raises(InputError, match="notes.txt"):
        write_plan(plans[1], out)
    assert os.listdir(out) == ["notes.txt"]
    # a plan directory with a file added by hand is not replaced either
    write_plan(plans[1], tmp_path / "p")
    (tmp_path / "p" / "uav-1.plan.bak").write_text("x")
    with pytest.raises(InputError, match="uav-1.plan.bak"):
        write_plan(plans[3], tmp_path / "p")
    assert "uav-3.plan" not in os.listdir(tmp_path / "p")


def test_plot_is_part_of_the_set(tmp_path, capsys):
    src = _small_terrain(tmp_path / "in")
    out = tmp_path / "o"
    assert main([src, "--fov", "90", "--out", str(out), "--quiet", "--plot"]) == 0
    assert "plan.png" in _listed(out)
    assert main([src, "--fov", "90", "--out", str(out), "--quiet"]) == 0
    assert "plan.png" not in os.listdir(out)  # the new set has no picture: the old one went


def test_inspect_into_a_closed_pipe_ends_quietly(tmp_path, plans):
    """``plan-survey inspect FILE | head -1``: no BrokenPipeError traceback."""
    write_plan(plans[3], tmp_path / "o")
    files = [str(p) for p in sorted((tmp_path / "o").glob("uav-*"))] * 60
    proc = subprocess.Popen([sys.executable, "-m", "plan_survey.cli", "inspect", *files],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()  # the reader goes away after one line, as head does
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert proc.returncode in (0, 141)
