"""A minimal PNG encoder (8-bit RGBA, no filtering) for images inlined into plan.html.

Hand-written to keep the HTML writer free of matplotlib/Pillow imports (the planning path
without --plot must stay light); it is the PNG spec's simplest valid form: IHDR, one zlib
IDAT with filter type 0 on every row, IEND. Tests decode it with Pillow.
"""
from __future__ import annotations

import base64
import struct
import zlib

import numpy as np


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))


def png_rgba(rgba: np.ndarray) -> bytes:
    """PNG bytes of an (h, w, 4) uint8 array, row 0 at the top."""
    a = np.ascontiguousarray(rgba, dtype=np.uint8)
    if a.ndim != 3 or a.shape[2] != 4:
        raise ValueError(f"expected an (h, w, 4) array, got {a.shape}")
    h, w, _ = a.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), a.reshape(h, w * 4)], axis=1).tobytes()
    return (b"\x89PNG\r\n\x1a\n"
            + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + _chunk(b"IDAT", zlib.compress(raw, 6)) + _chunk(b"IEND", b""))


def png_data_uri(rgba: np.ndarray) -> str:
    return "data:image/png;base64," + base64.b64encode(png_rgba(rgba)).decode("ascii")
