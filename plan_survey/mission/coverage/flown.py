"""Coverage and separation of flown tracks (from the simulator or a real flight log).

Tracks are (k, 4) arrays of time (s), x, y (local frame, m) and altitude AGL (m). Two flown
coverage certificates, both by the same certifier that proved the plan:

* from the captures (:func:`capture_certificate`): every photo's camera position (x, y,
  altitude AGL; its heading is recorded for rectangle footprints) is a vantage point; a
  picture not taken covers nothing. This is the flown coverage.
* from the track (:func:`flown_certificate`): every track sample is a camera position, as if
  the camera filmed the whole flight — what the aircraft could have seen.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from ...models import Camera
from ...terrain.model import Terrain
from ..types import CoverageCertificate, VantageSet


def resample_track(track: np.ndarray, spacing_m: float) -> np.ndarray:
    """Samples of a (k, 4) track at most ``spacing_m`` apart in 3-D (linear interpolation)."""
    track = np.asarray(track, float)
    if len(track) < 2:
        return track
    seg = np.linalg.norm(np.diff(track[:, 1:4], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s[-1] / spacing_m)) + 1)
    si = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(si, s, track[:, c]) for c in range(4)])


def flown_vantage_set(tracks: Sequence[np.ndarray], camera: Camera, *, min_alt_m: float,
                      spacing_m: float) -> VantageSet:
    """Camera positions along the tracks at or above ``min_alt_m`` AGL (take-off and landing
    legs below it do not count), ``spacing_m`` apart."""
    pts = []
    for tr in tracks:
        r = resample_track(tr, spacing_m)
        if len(r):
            pts.append(r[r[:, 3] >= min_alt_m])
    p = np.vstack(pts) if pts else np.empty((0, 4))
    radii = camera.footprint_radius_m(1.0) * p[:, 3]
    return VantageSet(xy_m=p[:, 1:3].copy(), alt_m=p[:, 3].copy(), footprint_radius_m=radii,
                      method="flown-track")


def flown_certificate(tracks: Sequence[np.ndarray], terrain: Terrain, camera: Camera,
                      certify: Callable[..., CoverageCertificate], *, min_alt_m: float,
                      spacing_m: float) -> CoverageCertificate:
    """The certificate of what the camera saw along the flown tracks."""
    return certify(flown_vantage_set(tracks, camera, min_alt_m=min_alt_m, spacing_m=spacing_m),
                   terrain, camera)


def capture_vantage_set(captures_m: np.ndarray, camera: Camera) -> VantageSet:
    """The photos as a vantage set: ``captures_m`` (k, 3) is x, y (local frame, m) and the
    camera's altitude AGL (m) at each capture."""
    p = np.asarray(captures_m, float).reshape(-1, 3)
    return VantageSet(xy_m=p[:, :2].copy(), alt_m=p[:, 2].copy(),
                      footprint_radius_m=camera.footprint_radius_m(1.0) * p[:, 2],
                      method="flown-captures")


def capture_certificate(captures_m: np.ndarray, terrain: Terrain, camera: Camera,
                        certify: Callable[..., CoverageCertificate]) -> CoverageCertificate:
    """The certificate of what the photos see (no photo: nothing seen)."""
    vs = capture_vantage_set(captures_m, camera)
    if len(vs) == 0:
        area = float(terrain.area_m2)
        return CoverageCertificate(fraction_seen=0.0, uncovered_area_m2=area, area_m2=area,
                                   method="no-captures")
    return certify(vs, terrain, camera)


def min_pairwise_separation_m(tracks: Sequence[np.ndarray], *, dt_s: float = 0.1,
                              min_alt_m: float = 0.0) -> float:
    """Smallest 3-D distance between any two UAVs at the same time (tracks interpolated on a
    common clock), counting only instants when both are at or above ``min_alt_m`` AGL, so the
    shared take-off and landing spot does not count. ``inf`` for fewer than two tracks."""
    if len(tracks) < 2:
        return float("inf")
    t0 = max(float(tr[0, 0]) for tr in tracks)
    t1 = min(float(tr[-1, 0]) for tr in tracks)
    if t1 <= t0:
        return float("inf")
    t = np.arange(t0, t1, dt_s)
    pos = [np.column_stack([np.interp(t, tr[:, 0], tr[:, c]) for c in (1, 2, 3)])
           for tr in tracks]
    best = float("inf")
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            both_up = (pos[i][:, 2] >= min_alt_m) & (pos[j][:, 2] >= min_alt_m)
            if both_up.any():
                d = np.linalg.norm(pos[i][both_up] - pos[j][both_up], axis=1)
                best = min(best, float(d.min()))
    return best
