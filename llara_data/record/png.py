"""Lossless PNG encoding of frames, and a header check that needs no decoding.

Every RGB frame is encoded once, when its episode is recorded, and those bytes serve both
the MCAP file and the `frames` table (annotation passes them through undecoded), so the
encoder sits on the hot path. Pillow's PNG encoder at level 1 still tries its adaptive row
filters; our frames (flat-shaded objects on a fixed backdrop) compress as well with no
filter, and zlib alone is about 3-4x faster. The output is a plain 8-bit PNG (one IHDR,
one IDAT, IEND) that any decoder reads; the same array always gives the same bytes.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
ZLIB_LEVEL = 3  # as fast as level 1 here, and about 7% smaller
_COLOR_TYPES = {1: 0, 3: 2}  # channels -> PNG colour type: greyscale, truecolour
_MODES = {0: "L", 2: "RGB"}


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))


def encode_png(array: np.ndarray) -> bytes:
    """PNG bytes of an (H, W) greyscale or (H, W, 3) RGB uint8 array."""
    if array.dtype != np.uint8 or array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] != 3):
        raise ValueError(f"PNG frames must be (H, W) or (H, W, 3) uint8, got {array.shape} {array.dtype}")
    height, width = array.shape[:2]
    channels = 1 if array.ndim == 2 else 3
    scanlines = np.zeros((height, 1 + width * channels), np.uint8)  # first byte of a row: filter 0, none
    scanlines[:, 1:] = array.reshape(height, width * channels)
    header = struct.pack(">IIBBBBB", width, height, 8, _COLOR_TYPES[channels], 0, 0, 0)
    idat = zlib.compress(scanlines.tobytes(), ZLIB_LEVEL)
    return SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")


def png_header(data: bytes) -> tuple[int, int, str]:
    """(width, height, mode) of 8-bit greyscale ("L") or RGB PNG bytes, from the IHDR chunk
    alone; raises ValueError for anything else."""
    if data[:8] != SIGNATURE or data[12:16] != b"IHDR" or len(data) < 33:
        raise ValueError("not a PNG (no signature and IHDR chunk)")
    (length,) = struct.unpack(">I", data[8:12])
    width, height, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", data[16:29])
    if length != 13 or struct.unpack(">I", data[29:33])[0] != zlib.crc32(data[12:29]):
        raise ValueError("PNG header chunk is corrupt")
    if depth != 8 or color not in _MODES or interlace:
        raise ValueError(f"PNG is not 8-bit greyscale or RGB (bit depth {depth}, colour type {color})")
    return width, height, _MODES[color]
