"""Vantage stage: where the camera must be, so that every point of the area is seen.

Strategies: :mod:`.lattice` (triangular lattice at a fixed altitude, flat open ground) and
:mod:`.colouring` (triangulation and 3-colouring at varying altitudes, with obstacles or a
DEM); :mod:`.disk_cover` is their shared disk-cover geometry. Each is a
:class:`VantageGenerator`; the pipeline picks one by name (``generate_vantage_set``).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from ...models import Camera, Limits
    from ...terrain.model import Terrain
    from ..types import VantageSet


class VantageGenerator(Protocol):
    """``(terrain, camera, limits, *, seed) -> VantageSet``: vantage points (local x, y m and
    altitude AGL m) meant to see the whole area; the coverage stage certifies them."""

    def __call__(self, terrain: "Terrain", camera: "Camera", limits: "Limits", *,
                 seed: int = 0) -> "VantageSet": ...
