"""An episode (as read back from MCAP) to rows of the episodes, objects, prompt_assets,
frames, boxes and actions tables: the annotation stage, shared by simulated and imported
episodes."""

from __future__ import annotations

from typing import Any

import numpy as np

from llara_data.annotate.boxes import boxes_from_mask
from llara_data.annotate.moved import moved_object_from_masks
from llara_data.episode import Action, Episode, View
from llara_data.record.encoded import EXTENSIONS, EncodedView, image_format
from llara_data.record.layout import PNG_FORMAT
from llara_data.record.png import encode_png
from llara_data.text.coordinates import clockwise_degrees, table_to_front_norm

PROMPT_ONLY = "prompt"  # the role of objects shown only in prompt images, never on the table

Rows = dict[str, list[dict[str, Any]]]


def png_bytes(rgb: np.ndarray) -> bytes:
    """Lossless, deterministic PNG encoding of an RGB frame (the MCAP writer's encoding)."""
    return encode_png(np.asarray(rgb))


def view_image(view: View) -> bytes:
    """The view's encoded image: the bytes its MCAP file holds when it was read with them
    kept (no decoding, no re-encoding), else freshly encoded PNG."""
    return view.data if isinstance(view, EncodedView) else png_bytes(view.rgb)


def frame_ref(episode_id: str, view: str, frame: str, image_format: str | None = PNG_FORMAT) -> str:
    """The name an image goes by in `frames.image.path` and `conversations.images`; its
    extension says how the bytes are encoded. Trajectory frames (named by step) are in the
    episode's `image_format` (None, from a warehouse annotated before the column existed:
    PNG, the only format then); prompt images (named by placeholder) are always PNG."""
    encoded = image_format if frame.isdigit() and image_format else PNG_FORMAT
    return f"{episode_id}/{view}/{frame}.{EXTENSIONS[encoded]}"


def _image_rows(
    episode_id: str, frame: str, views: dict[str, View], names: dict[int, str], ids: list[int], convention: str
) -> Rows:
    out: Rows = {"frames": [], "boxes": []}
    for view_name, view in views.items():
        height, width = view.segm.shape
        boxes = boxes_from_mask(view.segm, ids, convention)
        visible = {b.object_id for b in boxes}
        out["frames"].append(
            {
                "episode_id": episode_id,
                "frame": frame,
                "view": view_name,
                "width": width,
                "height": height,
                "image": {"bytes": view_image(view), "path": frame_ref(episode_id, view_name, frame, image_format(view))},
                "hidden_object_ids": [i for i in ids if i not in visible],
            }
        )
        for box in boxes:
            out["boxes"].append(
                {
                    "episode_id": episode_id,
                    "frame": frame,
                    "view": view_name,
                    "object_id": box.object_id,
                    "name": names[box.object_id],
                    "x1": box.x1,
                    "y1": box.y1,
                    "x2": box.x2,
                    "y2": box.y2,
                    "cx": box.cx,
                    "cy": box.cy,
                    "w": box.w,
                    "h": box.h,
                }
            )
    return out


def action_row(action: Action) -> dict[str, Any]:
    """The `actions`-table form of an action (positions, clockwise rotation, front-image
    points: the source's own when it gave them, else VIMA's mapping of the positions).
    Evaluation writes its history from this too, so its queries match training's."""
    return {
        "step": action.step,
        "primitive": action.primitive,
        "pick_pos": list(action.pose0_position),
        "place_pos": list(action.pose1_position),
        "rotation_deg": clockwise_degrees(action.pose0_rotation, action.pose1_rotation),
        "pick_xy": list(action.pick_xy or table_to_front_norm(*action.pose0_position[:2])),
        "place_xy": list(action.place_xy or table_to_front_norm(*action.pose1_position[:2])),
        "moved_object_id": action.moved_object_id,
    }


def episode_rows(episode: Episode, episode_id: str, mcap_path: str, convention: str = "llara") -> Rows:
    """All table rows for one episode. Trajectory frames are named by step index ("0", "1",
    ...), reference images by their prompt placeholder ("dragged_obj", ...)."""
    names = {o.object_id: o.name for o in episode.objects}
    ids = sorted(o.object_id for o in episode.objects if o.role != PROMPT_ONLY)  # on the table
    rows: Rows = {
        "episodes": [
            {
                "episode_id": episode_id,
                "source": episode.source,
                "source_path": episode.source_path,
                "task": episode.task,
                "partition": episode.partition,
                "seed": episode.seed,
                "prompt": episode.prompt,
                "n_steps": len(episode.actions),
                "success": episode.success,
                "end_effector": episode.end_effector,
                "mcap_path": mcap_path,
                "image_format": image_format(episode.observations[0].views["front"]),
            }
        ],
        "objects": [
            {
                "episode_id": episode_id,
                "object_id": o.object_id,
                "name": o.name,
                "shape": o.shape,
                "texture": o.texture,
                "role": o.role,
            }
            for o in episode.objects
        ],
        "prompt_assets": [
            {"episode_id": episode_id, "name": a.name, "kind": a.kind, "object_ids": sorted(a.object_ids)}
            for a in episode.prompt_assets.values()
        ],
        "frames": [],
        "boxes": [],
        "actions": [],
    }
    images = [(str(i), obs.views, ids) for i, obs in enumerate(episode.observations)]
    images += [(name, asset.views, sorted(asset.object_ids)) for name, asset in episode.prompt_assets.items()]
    for frame, views, shown in images:
        for table, new in _image_rows(episode_id, frame, views, names, shown, convention).items():
            rows[table].extend(new)
    for action in episode.actions:
        moved, moved_from = action.moved_object_id, "simulator"
        if moved is None:
            moved, moved_from = moved_object_from_masks(episode, action.step), "masks"
        rows["actions"].append(
            {
                "episode_id": episode_id,
                **action_row(action),
                "moved_object_id": moved,
                "moved_object_from": moved_from if moved is not None else None,
            }
        )
    return rows
