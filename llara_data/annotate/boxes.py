"""Oracle boxes from instance segmentation, in one vectorised pass per mask.

Convention (LLaRA's, the default, so our data compares with theirs): x1, y1 are the first
and x2, y2 the last pixel column and row holding the object (inclusive); the normalised
centre is the integer pixel centre `(x1 + x2) // 2` and the size `x2 - x1` without +1,
divided by the image width (256) and height (128). The `exact` convention instead uses the
true centre `(x1 + x2 + 1) / 2` and size `x2 - x1 + 1`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

CONVENTIONS = ("llara", "exact")


@dataclass(frozen=True)
class Box:
    """One object's box in one image: pixels (inclusive) and normalised centre and size."""

    object_id: int
    x1: int
    y1: int
    x2: int
    y2: int
    cx: float
    cy: float
    w: float
    h: float


def pixel_extents(segm: np.ndarray, ids: Iterable[int] | None = None) -> dict[int, tuple[int, int, int, int]]:
    """(x1, y1, x2, y2) of every id present in a uint8 mask, or of those of `ids` present.

    One counting pass finds the ids present; then each wanted id costs a comparison and two
    reductions, cheaper than marking all 256 ids by column and row when, as in our frames,
    a mask holds a handful of ids.
    """
    counts = np.bincount(segm.ravel(), minlength=256)
    wanted = np.flatnonzero(counts) if ids is None else sorted({i for i in ids if 0 <= i < 256 and counts[i]})
    out = {}
    for object_id in wanted:
        mask = segm == object_id
        rows = np.flatnonzero(mask.any(axis=1))
        y1, y2 = int(rows[0]), int(rows[-1])
        cols = np.flatnonzero(mask[y1 : y2 + 1].any(axis=0))
        out[int(object_id)] = (int(cols[0]), y1, int(cols[-1]), y2)
    return out


def boxes_from_mask(segm: np.ndarray, object_ids: list[int], convention: str = "llara") -> list[Box]:
    """Boxes of the listed objects that are visible in the mask, in the order listed.

    Ids not listed (ground, table, robot) are ignored; a listed object with no pixel is
    simply absent: hidden objects are not an error.
    """
    if convention not in CONVENTIONS:
        raise ValueError(f"unknown box convention {convention!r}; use one of {CONVENTIONS}")
    if segm.dtype != np.uint8 or segm.ndim != 2:
        raise ValueError(f"segmentation must be a 2-D uint8 mask, got {segm.dtype} {segm.shape}")
    height, width = segm.shape
    extents = pixel_extents(segm, object_ids)
    out = []
    for object_id in object_ids:
        if object_id not in extents:
            continue
        x1, y1, x2, y2 = extents[object_id]
        if convention == "llara":
            cx, cy = (x1 + x2) // 2, (y1 + y2) // 2
            w, h = x2 - x1, y2 - y1
        else:
            cx, cy = (x1 + x2 + 1) / 2, (y1 + y2 + 1) / 2
            w, h = x2 - x1 + 1, y2 - y1 + 1
        out.append(Box(object_id, x1, y1, x2, y2, cx / width, cy / height, w / width, h / height))
    return out
