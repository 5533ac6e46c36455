"""The output directory: checked before planning, replaced as a whole after it.

:func:`check_output_dir` says, before any planning, whether ``--out`` can receive a plan
(nothing is created: one probe directory is made and removed in the nearest existing
ancestor). :func:`write_all` writes every file into a fresh sibling directory, then swaps
it in with two renames (old → ``.plan-survey-old-*``, new → target) and only then removes
the old directory: a failure at any point before the swap leaves the old set as it was,
and after it nothing of an older plan survives beside the new one.

Replacement rule: a directory that exists may be replaced only if it is empty, or if it
is a plan-survey plan — it holds a ``report.json`` with ``plan_survey_version`` and
nothing but regular files with the names a plan writes (``report.json``,
``plan.geojson``, ``plan.html``, ``plan.png``, ``uav-<k>.plan``, ``uav-<k>.waypoints``
and any name the old report lists under ``output_files``). Anything else is refused
(InputError naming ``--out``), so a mistyped ``--out ~`` never deletes anything.
"""
from __future__ import annotations

import errno
import json
import os
import re
import secrets
import shutil
import stat
from pathlib import Path
from typing import Callable, Mapping

from ..errors import InputError

FLAG = "--out"
PLAN_FILE = re.compile(r"^(report\.json|plan\.geojson|plan\.html|plan\.png"
                       r"|uav-[0-9]+\.plan|uav-[0-9]+\.waypoints)$")
#: report.json of an older plan read to recognise it: larger is not one of ours
_MAX_REPORT_BYTES = 64 * 2**20
_NEW, _OLD, _PROBE = ".plan-survey-new-", ".plan-survey-old-", ".plan-survey-probe-"


def _fail(path, problem: str):
    raise InputError(FLAG, f"'{path}' {problem}")


def _name_max(existing_dir: str) -> int:
    try:
        return int(os.pathconf(existing_dir, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _nearest_existing(path: str) -> str:
    cur = path
    while not os.path.lexists(cur):
        up = os.path.dirname(cur)
        if up == cur:
            break
        cur = up
    return cur


def _probe(directory: str, target) -> None:
    """Make and remove one directory in ``directory``: writable, not read-only, real."""
    name = os.path.join(directory, _PROBE + secrets.token_hex(6))
    try:
        os.mkdir(name, 0o700)
    except OSError as exc:
        why = {errno.EROFS: "is on a read-only file system",
               errno.EACCES: "is not writable (permission denied)",
               errno.EPERM: "is not writable (operation not permitted)",
               errno.ENOSPC: "is on a full file system"}.get(exc.errno)
        if why is None:
            why = f"cannot hold new directories ({exc.strerror or exc})"
        if os.path.abspath(directory) == os.path.abspath(os.fspath(target)):
            _fail(target, why)
        _fail(target, f"cannot be written: '{directory}' {why}")
    os.rmdir(name)


def _plan_files_in(directory: Path) -> tuple[bool, list[str]]:
    """(is a plan-survey plan or empty, names that stop it being one)."""
    try:
        entries = sorted(os.listdir(directory))
    except OSError as exc:
        _fail(directory, f"cannot be read: {exc.strerror or exc}")
    if not entries:
        return True, []
    listed: set[str] = set()
    report = directory / "report.json"
    ok_report = False
    try:
        st = os.stat(report, follow_symlinks=False)
        if stat.S_ISREG(st.st_mode) and st.st_size <= _MAX_REPORT_BYTES:
            doc = json.loads(report.read_text(encoding="utf-8"))
            ok_report = isinstance(doc, dict) and "plan_survey_version" in doc
            if ok_report and isinstance(doc.get("output_files"), list):
                listed = {n for n in doc["output_files"]
                          if isinstance(n, str) and "/" not in n and n not in (".", "..")}
    except (OSError, ValueError, RecursionError):
        ok_report = False
    foreign = []
    for name in entries:
        st = os.stat(directory / name, follow_symlinks=False)
        if not stat.S_ISREG(st.st_mode) or not (PLAN_FILE.match(name) or name in listed):
            foreign.append(name)
    if not ok_report:
        return False, foreign or ["no report.json written by plan-survey"]
    return not foreign, foreign


def check_output_dir(directory) -> Path:
    """The directory a plan will be written to (symbolic links followed), or InputError
    naming ``--out`` and the problem. Nothing is created or changed."""
    text = os.fspath(directory)
    if not text:
        raise InputError(FLAG, "is empty")
    if "\0" in text:
        raise InputError(FLAG, "contains a NUL character")
    path = os.path.abspath(text)
    base = _nearest_existing(path)
    limit = _name_max(base if os.path.isdir(base) else os.path.dirname(base) or "/")
    for part in Path(path).parts:
        size = len(os.fsencode(part))
        if size > limit:
            _fail(text, f"has a name of {size} bytes, above this file system's limit of "
                        f"{limit}")
    if len(os.fsencode(path)) >= 4096:
        _fail(text, "is longer than the 4096-byte path limit")
    if os.path.islink(path):
        real = os.path.realpath(path)
        if not os.path.exists(real):
            _fail(text, f"is a dangling symbolic link (to '{os.readlink(path)}')")
        if not os.path.isdir(real):
            _fail(text, f"is a symbolic link to '{real}', which is not a directory")
        path = real
    if os.path.lexists(path):
        st = os.stat(path)
        if not stat.S_ISDIR(st.st_mode):
            kind = ("a regular file" if stat.S_ISREG(st.st_mode) else
                    "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                    "a FIFO" if stat.S_ISFIFO(st.st_mode) else "not a directory")
            _fail(text, f"exists and is {kind}, not a directory")
        if os.path.ismount(path):
            _fail(text, "is a mount point; give a directory inside it")
        ok, foreign = _plan_files_in(Path(path))
        if not ok:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more"
                                              if len(foreign) > 3 else "")
            _fail(text, f"is a directory that is not a plan-survey plan ({shown}); give an "
                        f"empty or new directory, or one written by plan-survey")
        _probe(os.path.dirname(path), text)
        if not os.access(path, os.W_OK | os.X_OK):
            _fail(text, "is not writable (its old files could not be removed)")
        return Path(path)
    # does not exist: every existing ancestor must be a directory we can write in
    if not os.path.isdir(base):
        _fail(text, f"cannot be created: '{base}' is not a directory")
    _probe(base, text)
    return Path(path)


def _fresh_sibling(parent: Path, prefix: str) -> Path:
    for _ in range(100):
        p = parent / (prefix + secrets.token_hex(6))
        if not os.path.lexists(p):
            return p
    raise FileExistsError(parent / prefix)


def write_all(directory: Path, writers: Mapping[str, Callable[[Path], None]]) -> list[Path]:
    """Call ``writers[name](staging_path)`` for each file in a sibling staging directory,
    then swap it in for ``directory`` as a whole (see the module docstring). Returns the
    written paths under ``directory`` as given."""
    target = check_output_dir(directory)
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = _fresh_sibling(parent, _NEW)
        os.mkdir(staging, 0o777)  # the umask applies, as for any new directory
    except OSError as exc:
        raise InputError(FLAG, f"'{directory}' cannot be created: {exc.strerror or exc}")
    try:
        for name, write in writers.items():
            try:
                write(staging / name)
            except OSError as exc:
                raise InputError(FLAG, f"cannot write '{name}' in '{directory}': "
                                       f"{exc.strerror or exc}") from exc
        if os.path.lexists(target):
            old = _fresh_sibling(parent, _OLD)
            os.rename(target, old)
            try:
                os.rename(staging, target)
            except BaseException:
                os.rename(old, target)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(staging, target)
    finally:
        if os.path.lexists(staging):
            shutil.rmtree(staging, ignore_errors=True)
    return [Path(directory) / name for name in writers]
