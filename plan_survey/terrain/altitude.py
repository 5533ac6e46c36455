"""Mission altitudes: AGL (the planners' altitudes) to the reference of a MAVLink frame.

* ``relative`` → MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6): metres above **home**,
  z = AGL + ground(x, y) − ground(home). On flat ground this is the AGL itself.
* ``amsl`` → MAV_FRAME_GLOBAL_INT (5): metres above mean sea level, z = AGL + ground(x, y).
  The ground comes from the DEM; SRTM-like DEMs give EGM96 geoid heights, which we treat as
  AMSL (docs/terrain.md). Without a DEM it is ``terrain.ground_amsl_m`` + AGL.
* ``terrain`` → MAV_FRAME_GLOBAL_TERRAIN_ALT_INT (11): AGL as is; the autopilot follows its
  own terrain data. ArduPilot only (PX4 rejects terrain frames).

"ground" is the terrain surface (DEM or flat ground), never a roof: vantage altitudes are
AGL above the terrain beneath.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..mavlink import enums as mav
from .model import Terrain

FRAMES = {
    "relative": mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    "amsl": mav.MAV_FRAME_GLOBAL_INT,
    "terrain": mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}


def mission_altitude_m(x_m, y_m, alt_agl_m, terrain: Terrain, frame: str = "relative"):
    """(z_m, mav_frame) for local (x, y) at ``alt_agl_m`` above the ground beneath.

    Scalars or arrays (z has the broadcast shape of the inputs). Raises InputError for an
    unknown ``frame``.
    """
    if frame not in FRAMES:
        raise InputError("alt_frame", f"unknown altitude frame {frame!r} "
                         f"(use relative, amsl or terrain)")
    agl = np.asarray(alt_agl_m, float)
    if frame == "terrain":
        z = agl + 0.0 * np.asarray(x_m, float)
    else:
        ground = terrain.ground_amsl(x_m, y_m)
        z = agl + ground
        if frame == "relative":
            z = z - terrain.home_ground_amsl_m
    if np.ndim(z) == 0:
        z = float(z)
    return z, FRAMES[frame]
