"""Coverage stage: an independent certificate that the vantage points see the whole area.

Strategies: :mod:`.flat` (exact disk union on flat open ground; also repair and prune) and
:mod:`.los` (line of sight over obstacles and DEMs; also its repair); :mod:`.flown` certifies
what a flight saw, :mod:`.cell_map` counts views for the map. Each certifier is a
:class:`CoverageCertifier`; the pipeline picks one (``choose_certifier``).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from ...models import Camera
    from ...terrain.model import Terrain
    from ..types import CoverageCertificate, VantageSet


class CoverageCertifier(Protocol):
    """``(vantage, terrain, camera) -> CoverageCertificate``: what fraction of the area the
    vantage points see, computed without the generators' code."""

    def __call__(self, vantage: "VantageSet", terrain: "Terrain",
                 camera: "Camera") -> "CoverageCertificate": ...
