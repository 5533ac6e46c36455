"""Mission client (ground-station side) over pymavlink: connect, upload, verify, start.

The link is three layers, each a class on the one below: :mod:`.transport` (socket, MAVLink 2
framing and signing, telemetry, the one retrying request helper), :mod:`.mission_protocol`
(upload, download, clear, the verified upload) and :mod:`.commands` (COMMAND_LONG, arming,
modes, mission start). This module joins them into :class:`MavlinkLink` and uploads to
several vehicles at once.
"""
from __future__ import annotations

import threading
import time
from typing import Optional, Sequence

from ..errors import InputError, LinkError
from .commands import Commands
from .mission_protocol import (LINK_DEADLINE_BASE_S, LINK_DEADLINE_PER_ITEM_S,  # noqa: F401
                               MissionProtocol, UploadResult, link_deadline_s)
from .transport import (DEFAULT_TIMEOUT_S, GCS_COMPID, GCS_SYSID,  # noqa: F401
                        ITEM_TIMEOUT_S, MAX_RETRIES, MAX_USELESS_REPLIES, TRANSFER_POLL_S,
                        Telemetry, TransferTimeout, VehicleMisbehaves, load_signing_key,
                        parse_url)


class MavlinkLink(MissionProtocol, Commands):
    """One ground-station connection to one vehicle: transport, mission protocol, commands.

    Use :func:`connect`. Not thread-safe: use one link per thread.
    """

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
