"""Import images with boxes in COCO format (e.g. an open-vocabulary detector's output on
real robot images) as one-frame episodes, so loc, det and the two real-world action
datasets (`llara_data.datasets.coco_rotation`, `coco_put_on_top`) come out of the usual
annotate and generate stages.

Each COCO image becomes an `Episode` with source "coco", task "coco", partition "train",
seed = the COCO image id, `source_path` = the resolved image file, one observation with
the single view "front" (the image as RGB, any size), one object per annotation (ids 5,
6, ... in file order, named by the category name, role "detected"), no prompt, no
actions, and success True (nothing failed; nothing was attempted).

The boxes reach the warehouse the way every box does, through a segmentation mask the
annotator reads (`boxes_mask`), so they need no second path through MCAP and the
annotator. The mask is built so that every object's pixel extent is exactly its box;
what the boxes table then holds (x1..x2, y1..y2 inclusive) is the COCO box rounded out to
whole pixels: columns floor(x) to ceil(x + w) - 1, rows likewise. Boxes may overlap; the
mask gives up a box only when overlapping boxes leave one of its edges no pixel at all,
and such an image is rejected rather than stored with a wrong box.

Bad input becomes `Rejected` results, never an exception: a file that is not COCO JSON
(one reject for the file), a malformed image or annotation entry (one reject for the
entry, `<annotations>#images[i]` / `#annotations[i]`), and per image a missing or
unreadable file, a size other than the entry's width and height, a box outside the image
or with no area, or an unknown category id (one reject for the image; a partly labelled
image would teach det to miss objects).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from llara_data.annotate.boxes import pixel_extents
from llara_data.episode import FIRST_OBJECT_ID, Episode, ObjectInfo, Observation, View
from llara_data.importers.results import IMPORT_PARTITION, Imported, ImportResult, ImportSummary, Rejected, record_results
from llara_data.warehouse.layout import Warehouse

SOURCE = "coco"
TASK = "coco"
ROLE = "detected"
MAX_OBJECTS = 255 - FIRST_OBJECT_ID + 1  # object ids must fit the uint8 mask
EDGE_TOLERANCE = 0.5  # pixels a box may stick out of the image (float rounding); clipped


class CocoError(ValueError):
    """One image (or entry) that cannot be imported; the message is the reject reason."""


@dataclass(frozen=True)
class PixelBox:
    """One object's box in whole pixels, inclusive on all four sides."""

    object_id: int
    x1: int
    y1: int
    x2: int
    y2: int

    @property
    def area(self) -> int:
        return (self.x2 - self.x1 + 1) * (self.y2 - self.y1 + 1)


def boxes_mask(height: int, width: int, boxes: Sequence[PixelBox]) -> np.ndarray:
    """A uint8 mask in which every box's object covers exactly its box's extent.

    Filled rectangles, largest first, so smaller boxes stay visible on top of larger ones;
    then every object marks one pixel on each of its four edges that no other object has
    marked, so an overlap cannot hide an edge. Check the result with `pixel_extents`: an
    edge with no free pixel at all (many boxes sharing it) stays hidden.
    """
    mask = np.zeros((height, width), np.uint8)
    order = sorted(boxes, key=lambda b: -b.area)
    for b in order:
        mask[b.y1 : b.y2 + 1, b.x1 : b.x2 + 1] = b.object_id
    marked = np.zeros((height, width), np.uint8)  # object id of the marker on a pixel, 0 for none
    for b in order:
        edges = (
            (np.full(b.x2 - b.x1 + 1, b.y1), np.arange(b.x1, b.x2 + 1)),
            (np.full(b.x2 - b.x1 + 1, b.y2), np.arange(b.x1, b.x2 + 1)),
            (np.arange(b.y1, b.y2 + 1), np.full(b.y2 - b.y1 + 1, b.x1)),
            (np.arange(b.y1, b.y2 + 1), np.full(b.y2 - b.y1 + 1, b.x2)),
        )
        for rows, cols in edges:
            free = np.flatnonzero((marked[rows, cols] == 0) | (marked[rows, cols] == b.object_id))
            if free.size:
                row, col = rows[free[0]], cols[free[0]]
                marked[row, col] = mask[row, col] = b.object_id
    return mask


def iter_coco_episodes(annotations: str | Path, images: str | Path) -> Iterator[ImportResult]:
    """One result per image of the COCO file (and per malformed entry): an `Imported`
    one-frame episode, or a `Rejected` one with its reason."""
    annotations, images = Path(annotations).resolve(), Path(images).resolve()
    try:
        data = json.loads(annotations.read_bytes())
    except FileNotFoundError:
        yield Rejected(str(annotations), "annotations file not found")
        return
    except (OSError, ValueError) as exc:
        yield Rejected(str(annotations), f"not valid JSON ({type(exc).__name__}: {exc})")
        return
    if not isinstance(data, dict) or not all(isinstance(data.get(k), list) for k in ("images", "annotations", "categories")):
        yield Rejected(str(annotations), "not a COCO annotations file: needs the lists 'images', 'annotations' and 'categories'")
        return
    try:
        categories = _categories(data["categories"])
    except CocoError as exc:
        yield Rejected(str(annotations), str(exc))
        return

    entries: dict[int, dict[str, Any]] = {}
    for i, entry in enumerate(data["images"]):
        where = f"{annotations}#images[{i}]"
        if not isinstance(entry, dict) or not _is_int(entry.get("id")) or not isinstance(entry.get("file_name"), str):
            yield Rejected(where, "image entry needs an integer 'id' and a string 'file_name'")
        elif entry["id"] in entries:
            yield Rejected(where, f"image id {entry['id']} appears twice")
        else:
            entries[entry["id"]] = entry
    by_image: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for i, ann in enumerate(data["annotations"]):
        where = f"{annotations}#annotations[{i}]"
        if not isinstance(ann, dict) or not _is_int(ann.get("image_id")):
            yield Rejected(where, "annotation needs an integer 'image_id'")
        elif ann["image_id"] not in entries:
            yield Rejected(where, f"annotation refers to unknown image id {ann['image_id']}")
        else:
            by_image[ann["image_id"]].append(ann)

    for image_id, entry in entries.items():
        path = (images / entry["file_name"]).resolve()
        try:
            yield Imported(_episode(image_id, entry, by_image[image_id], categories, path))
        except CocoError as exc:
            yield Rejected(str(path), str(exc))


def import_coco(annotations: str | Path, images: str | Path, warehouse: Warehouse, run_id: str) -> ImportSummary:
    """Import every image of the COCO file into `<warehouse>/mcap/coco/<episode_id>.mcap`;
    returns the files written and the `rejects` rows (the caller writes those)."""
    return record_results(iter_coco_episodes(annotations, images), warehouse, run_id)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _categories(entries: list[Any]) -> dict[int, str]:
    categories = {}
    for i, entry in enumerate(entries):
        if (
            not isinstance(entry, dict)
            or not _is_int(entry.get("id"))
            or not isinstance(entry.get("name"), str)
            or not entry["name"]
        ):
            raise CocoError(f"categories[{i}] needs an integer 'id' and a non-empty string 'name'")
        categories[entry["id"]] = entry["name"]
    return categories


def _read_rgb(path: Path) -> np.ndarray:
    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("RGB"))
    except FileNotFoundError:
        raise CocoError("image file not found") from None
    except (OSError, ValueError, Image.DecompressionBombError) as exc:
        raise CocoError(f"not a readable image ({type(exc).__name__}: {exc})") from None


def _pixel_box(object_id: int, ann: dict[str, Any], width: int, height: int) -> PixelBox:
    """The whole pixels a COCO [x, y, w, h] box touches, after checking it lies in the image."""
    label = f"annotation {ann.get('id', '?')}"
    bbox = ann.get("bbox")
    if (
        not isinstance(bbox, list)
        or len(bbox) != 4
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in bbox)
    ):
        raise CocoError(f"{label}: bbox must be [x, y, width, height], got {bbox!r}")
    x, y, w, h = (float(v) for v in bbox)
    if not all(math.isfinite(v) for v in (x, y, w, h)) or w <= 0 or h <= 0:
        raise CocoError(f"{label}: bbox {bbox} has no area")
    tol = EDGE_TOLERANCE
    if x < -tol or y < -tol or x + w > width + tol or y + h > height + tol:
        raise CocoError(f"{label}: bbox {bbox} lies outside the {width}x{height} image")
    x1, y1 = max(0, math.floor(x)), max(0, math.floor(y))
    x2, y2 = min(width - 1, math.ceil(x + w) - 1), min(height - 1, math.ceil(y + h) - 1)
    return PixelBox(object_id, x1, y1, max(x1, x2), max(y1, y2))


def _episode(image_id: int, entry: dict[str, Any], anns: list[dict[str, Any]], categories: dict[int, str], path: Path) -> Episode:
    rgb = _read_rgb(path)
    height, width = rgb.shape[:2]
    declared = (entry.get("width"), entry.get("height"))
    if declared != (None, None) and declared != (width, height):
        raise CocoError(f"image is {width}x{height} pixels but its entry says {declared[0]}x{declared[1]}")
    if len(anns) > MAX_OBJECTS:
        raise CocoError(f"{len(anns)} boxes; at most {MAX_OBJECTS} fit the uint8 mask")
    objects, boxes = [], []
    for object_id, ann in enumerate(anns, start=FIRST_OBJECT_ID):
        category = ann.get("category_id")
        if not _is_int(category) or category not in categories:
            raise CocoError(f"annotation {ann.get('id', '?')}: unknown category id {category!r}")
        name = categories[category]
        objects.append(ObjectInfo(object_id, name, name, "", ROLE))
        boxes.append(_pixel_box(object_id, ann, width, height))
    segm = boxes_mask(height, width, boxes)
    extents = pixel_extents(segm)
    for b in boxes:
        if extents.get(b.object_id) != (b.x1, b.y1, b.x2, b.y2):
            raise CocoError(f"overlapping boxes hide an edge of object {b.object_id}'s box; it cannot be stored exactly")
    return Episode(
        source=SOURCE,
        task=TASK,
        partition=IMPORT_PARTITION,
        seed=image_id,
        prompt="",
        objects=objects,
        prompt_assets={},
        observations=[Observation(views={"front": View(rgb=rgb, segm=segm)})],
        actions=[],
        success=True,
        source_path=str(path),
    )
