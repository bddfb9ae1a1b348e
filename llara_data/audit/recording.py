"""Write sampled episodes and their training conversations to one Rerun `.rrd` for review.

A reviewer checks, step by step, that the boxes sit on the objects, that the action points
and rotation match what moved, and that the conversations say what the images show. So one
recording holds every audited episode of a run (one file to open, one tab per episode), with
a single sequence timeline `step` (the trajectory step index) shared by all of them.

Entity layout (stable: tests, screenshots and users' own blueprints rely on it). `<ep>` is
`episode/<episode_id>`, each path part escaped with `rr.escape_entity_path_part`:

    <ep>                                   AnnotationContext (static): class id = segmentation id,
                                           label = object name (0 ground, 1 table, 2-4 robot)
    <ep>/front, <ep>/top                   Transform3D and Pinhole (static): each camera placed in
                                           the table frame from the file's calibration, when it has one
    <ep>/front/rgb, <ep>/top/rgb           EncodedImage, the stored PNG or JPEG bytes, at every step
                                           (Image where the episode is in memory, decoded)
    <ep>/front/segmentation, .../top/...   SegmentationImage (object ids), at every step
    <ep>/front/boxes, <ep>/top/boxes       Boxes2D, pixel edges, labels = names, class ids = object ids
    <ep>/front/action/points               Points2D pick (green) and place (red), at front-image pixel centres
    <ep>/front/action/labels               Points2D "pick" and "place", small markers above the moved object
    <ep>/front/action/arrow                Arrows2D pick -> place, labelled "<primitive> <object>: rotate N°"
    <ep>/rotation_deg                      Scalars, the action's rotation in degrees
    <ep>/table                             Boxes3D (static), the workspace (with cameras only)
    <ep>/objects                           Points3D, each object's position at every step, labelled
    <ep>/prompt                            TextDocument (markdown, static): prompt, task, objects
    <ep>/prompt/<asset>/<view>/rgb         EncodedImage (static) of each prompt asset
    <ep>/prompt/<asset>/<view>/segmentation  SegmentationImage (static): episode object ids, 0 elsewhere
    <ep>/prompt/<asset>/<view>/boxes       Boxes2D (static) from the boxes rows of that asset
    <ep>/conversations/<dataset>           TextDocument (markdown) per step: every sample of that
                                           dataset for the step, query and answer verbatim, then
                                           the dataset's samples on the prompt images

Actions are logged at their own step (the observation they start from). Samples with no step
take it from a numeric `frame` (loc, det); samples on a prompt image (frame = placeholder name)
are shown at every step, after that step's own. Where a step has no action, boxes or samples,
the entity is cleared (or says so) so nothing stale from an earlier step shows. The timeline
`log_time` is disabled: wall-clock time means nothing in an audit. The text of the prompt
and conversation panels is rendered by `audit.markdown`; this module only logs it.

Segmentation opacity is not logged: the viewer's fallback draws a mask at half opacity over
an image in the same view and opaque alone, so the default layout can show masks in their own
views while a user who drags one onto the RGB view still sees the picture through it.
"""

from __future__ import annotations

import colorsys
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import rerun as rr

from llara_data import storage
from llara_data.audit.blueprint import STEP_TIMELINE, AssetView, EpisodeLayout, audit_blueprint, opening_blueprint
from llara_data.audit.markdown import conversation_markdown, object_name, prompt_markdown
from llara_data.datasets import registry
from llara_data.episode import SEG_GROUND, SEG_ROBOT, SEG_TABLE, VIEWS, Episode, Observation, PromptAsset, View
from llara_data.sim.workspace import TABLE_CENTRE, TABLE_X, TABLE_Y

Row = Mapping[str, Any]

# Background classes, drawn faintly so the segmentation highlights the objects.
_BACKGROUND_CLASSES: tuple[tuple[int, str, tuple[int, int, int, int]], ...] = (
    (SEG_GROUND, "ground", (128, 128, 128, 40)),
    (SEG_TABLE, "table", (70, 90, 160, 40)),
    *((robot, "robot", (200, 200, 200, 120)) for robot in SEG_ROBOT),
)
_PICK_COLOR = (40, 220, 80)
_PLACE_COLOR = (240, 60, 60)
_ARROW_COLOR = (255, 255, 255)


# The "pick" / "place" words: this many pixels above the moved object's box, or above the
# point where the box is unknown (a label is about 5 image pixels tall at the default zoom).
_LABEL_GAP = 8.0
_LABEL_LIFT = 20.0

# Margin (pixels) kept around a prompt object when its reference view is framed on it.
_ASSET_MARGIN = 10


class Camera(Protocol):
    """A calibrated camera (`record.read_cameras` gives them): intrinsics and pose in the table frame."""

    K: Sequence[float]  # 3x3, row-major, pixels
    width: int
    height: int
    position: Sequence[float]  # metres
    rotation: Sequence[float]  # xyzw, the optical frame (x right, y down, z forward)


@dataclass
class AuditEpisode:
    """One episode to audit with the warehouse rows that were derived from it."""

    episode: Episode
    episode_id: str
    boxes: list[dict[str, Any]] = field(default_factory=list)  # `boxes` table rows
    actions: list[dict[str, Any]] = field(default_factory=list)  # `actions` table rows
    conversations: list[dict[str, Any]] = field(default_factory=list)  # `conversations` table rows
    cameras: Mapping[str, Camera] = field(default_factory=dict)  # view -> its calibrated camera


def episode_root(episode_id: str) -> str:
    """The entity path under which one episode is logged (no leading slash)."""
    return f"episode/{rr.escape_entity_path_part(episode_id)}"


def dataset_sort_key(dataset: str) -> tuple[int, str]:
    """Where a dataset's tab goes: the registry's audit order (policy datasets first, then
    the auxiliary ones), then names the registry does not know, alphabetically."""
    order = registry.audit_order()
    try:
        return order.index(dataset), dataset
    except ValueError:
        return len(order), dataset


def write_audit(
    items: Iterable[AuditEpisode],
    out: str | Path,
    application_id: str = "llara-data",
    recording_name: str | None = None,
) -> str:
    """Log every item to one `.rrd` at `out` (a local path or an fsspec URL), with the
    default blueprint, and return its location.

    The recording is made in memory (`record_audit`) and written with the storage layer's
    atomic write, so `out` is either the old file or a complete new one, and a write error
    (a full disk) is an ordinary OSError naming `out`; Rerun's own file sink is not used, as
    it reports such errors only on its console.
    """
    loc = storage.location(out)
    storage.write_bytes(loc, record_audit(items, application_id, recording_name))
    return loc


def record_audit(items: Iterable[AuditEpisode], application_id: str = "llara-data", recording_name: str | None = None) -> bytes:
    """The `.rrd` bytes of every item logged with the default blueprint, made in memory, so
    a run can make its audit before it commits and write it only once it has. Items are
    consumed one at a time, so a lazy iterable keeps only one episode's inputs in memory
    (the encoded recording grows with the episodes)."""
    rec = rr.RecordingStream(application_id)
    try:
        rec.set_log_time_enabled(False)
        memory = rec.memory_recording()
        # Before any data: a viewer that met a step first would follow it to the last one.
        rec.send_blueprint(opening_blueprint(), make_active=True, make_default=False)
        layouts: list[EpisodeLayout] = []
        seen: set[str] = set()
        for item in items:
            if item.episode_id in seen:
                raise ValueError(f"episode {item.episode_id!r} is given twice")
            seen.add(item.episode_id)
            layouts.append(_log_episode(rec, item))
        if not layouts:
            raise ValueError("no episodes to audit")
        rec.send_recording_name(recording_name or f"llara-data audit: {len(layouts)} episode(s)")
        rec.send_blueprint(audit_blueprint(layouts), make_active=True, make_default=True)
        return memory.drain_as_bytes()
    finally:
        rec.disconnect()


def _log_episode(rec: rr.RecordingStream, item: AuditEpisode) -> EpisodeLayout:
    """Log one episode under its root and return what its blueprint tab needs to show."""
    episode = item.episode
    root = episode_root(item.episode_id)
    rec.log(root, _annotation_context(episode), static=True)

    boxes_by_frame: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for row in item.boxes:
        boxes_by_frame[(str(row["frame"]), row["view"])].append(row)
    actions_by_step = {int(row["step"]): row for row in item.actions}
    samples = _samples_by_dataset_and_step(item.conversations)
    if actions_by_step:
        # Points, not the default line: most episodes have one or two actions.
        rec.log(
            f"{root}/rotation_deg",
            rr.SeriesPoints(names=["rotation_deg"], markers=["circle"], marker_sizes=[5.0]),
            static=True,
        )

    front_size = _size(episode.observations[0].views["front"])
    asset_views = _log_prompt(rec, root, episode, boxes_by_frame)
    _log_cameras(rec, root, item.cameras)

    n_steps = len(episode.observations)
    for step, observation in enumerate(episode.observations):
        rec.set_time(STEP_TIMELINE, sequence=step)
        for view_name in VIEWS:
            view = observation.views.get(view_name)
            if view is None:
                continue
            rec.log(f"{root}/{view_name}/rgb", _image(view))
            rec.log(f"{root}/{view_name}/segmentation", rr.SegmentationImage(view.segm))
            _log_boxes(rec, f"{root}/{view_name}/boxes", boxes_by_frame.get((str(step), view_name), []))
        if item.cameras:
            _log_objects(rec, root, episode, observation)
        front_boxes = boxes_by_frame.get((str(step), "front"), [])
        _log_action(rec, root, episode, actions_by_step.get(step), front_boxes, view_size=front_size)
        for dataset, by_step in samples.items():
            text = conversation_markdown(dataset, step, n_steps, by_step.get(step, []), by_step.get(None, []))
            rec.log(f"{root}/conversations/{rr.escape_entity_path_part(dataset)}", _markdown(text))

    return EpisodeLayout(
        root=root,
        title=f"{episode.task} · {episode.partition} · {item.episode_id}",
        image_size=front_size,
        datasets=[rr.escape_entity_path_part(dataset) for dataset in samples],
        asset_views=asset_views,
        has_actions=bool(actions_by_step),
        has_cameras=bool(item.cameras),
    )


def _size(view: View) -> tuple[int, int]:
    """(height, width) of a view's image, from the header of one still encoded."""
    encoded = getattr(view, "size", None)  # `record.encoded.EncodedView`
    return (int(encoded[0]), int(encoded[1])) if encoded else (int(view.rgb.shape[0]), int(view.rgb.shape[1]))


def _image(view: View) -> rr.Image | rr.EncodedImage:
    """A view's image as the warehouse stores it: its PNG or JPEG bytes, not decoded, when it
    is still encoded (`read_episode(keep_encoded=True)`), else its pixels."""
    data, format = getattr(view, "data", None), getattr(view, "format", None)
    if data is not None and format is not None:
        return rr.EncodedImage(contents=data, media_type=f"image/{format}")
    return rr.Image(view.rgb)


def _log_cameras(rec: rr.RecordingStream, root: str, cameras: Mapping[str, Camera]) -> None:
    """Each calibrated camera at its pose, its image drawn at the table's distance (VIMA's
    cameras stand about a kilometre away), and the workspace for the images to fall on."""
    for view, camera in cameras.items():
        position = np.asarray(camera.position, dtype=np.float64)
        pose = rr.Transform3D(translation=position, quaternion=rr.Quaternion(xyzw=camera.rotation))
        rec.log(f"{root}/{view}", pose, static=True)
        distance = float(np.linalg.norm(position - (*TABLE_CENTRE, 0.0)))
        pinhole = rr.Pinhole(
            image_from_camera=np.asarray(camera.K, dtype=np.float64).reshape(3, 3),
            width=camera.width,
            height=camera.height,
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=distance,
        )
        rec.log(f"{root}/{view}", pinhole, static=True)
    if cameras:
        size = (TABLE_X[1] - TABLE_X[0], TABLE_Y[1] - TABLE_Y[0], 0.0)
        rec.log(f"{root}/table", rr.Boxes3D(centers=[(*TABLE_CENTRE, 0.0)], sizes=[size], labels=["table"]), static=True)


def _log_objects(rec: rr.RecordingStream, root: str, episode: Episode, observation: Observation) -> None:
    """The objects at their positions of this step, named and coloured as in the masks."""
    ids = sorted(observation.poses)
    if not ids:
        rec.log(f"{root}/objects", rr.Clear(recursive=False))
        return
    rec.log(
        f"{root}/objects",
        rr.Points3D(
            [observation.poses[i][0] for i in ids],
            labels=[object_name(episode, i) for i in ids],
            class_ids=ids,
            radii=0.02,
        ),
    )


def _palette(n: int) -> list[tuple[int, int, int]]:
    """`n` well separated bright colours (golden-ratio hue steps), the same for every run."""
    colors = []
    for i in range(n):
        r, g, b = colorsys.hsv_to_rgb((0.1 + i * 0.618033988749895) % 1.0, 0.8, 0.95)
        colors.append((int(r * 255), int(g * 255), int(b * 255)))
    return colors


def _annotation_context(episode: Episode) -> rr.AnnotationContext:
    """Class id = segmentation id, so segmentation pixels and boxes both show object names."""
    objects = sorted(episode.objects, key=lambda obj: obj.object_id)
    taken = {obj.object_id for obj in objects}  # an imported episode may number objects from 0
    infos = [rr.AnnotationInfo(id=i, label=label, color=color) for i, label, color in _BACKGROUND_CLASSES if i not in taken]
    infos += [
        rr.AnnotationInfo(id=obj.object_id, label=obj.name, color=color)
        for obj, color in zip(objects, _palette(len(objects)), strict=True)
    ]
    return rr.AnnotationContext(infos)


def _log_boxes(rec: rr.RecordingStream, path: str, rows: Sequence[Row], static: bool = False) -> None:
    """Boxes as stored hold x2/y2 as the last pixel (inclusive); Rerun draws pixel edges, so +1.

    No rows clears the entity, so a frame without boxes does not show the previous step's.
    """
    if not rows:
        rec.log(path, rr.Clear(recursive=False), static=static)
        return
    rec.log(
        path,
        rr.Boxes2D(
            array=np.array([[row["x1"], row["y1"], row["x2"] + 1, row["y2"] + 1] for row in rows], dtype=np.float32),
            array_format=rr.Box2DFormat.XYXY,
            labels=[str(row["name"]) for row in rows],
            class_ids=[int(row["object_id"]) for row in rows],
        ),
        static=static,
    )


def pixel_centre(u: float, v: float, width: int, height: int) -> tuple[float, float]:
    """Where a normalised image point is drawn: the centre of the pixel it falls in.

    Action points are stored as `pixel / size` (DESIGN.md's VIMA mapping), and Rerun puts
    pixel (i, j) on the square [i, i+1] x [j, j+1], so the point is that pixel's index + 0.5
    (the same centre `front_norm_to_table` acts on). The epsilon keeps a product like
    0.203 * 256 = 51.968 in pixel 51 but 0.25 * 256 - 1e-12 in pixel 64.
    """
    return math.floor(u * width + 1e-6) + 0.5, math.floor(v * height + 1e-6) + 0.5


def label_anchors(pick: np.ndarray, place: np.ndarray, moved_box: Row | None) -> np.ndarray:
    """Where the "pick" and "place" words go: above the moved object, each the same height
    over its point (the picked pixel lands on the place point, so, rotation aside, the
    object's top is as far above the place point as it was above the pick point).

    Rerun writes a point's label just under the point and a box's label just under the box,
    so a label on the pick point itself sits over the object and under the labels of the
    boxes around it. Above the moved object's box nothing of the object is written. Without
    its box (an imported episode, an unknown object) the words go a fixed height above."""
    lift = pick[1] - float(moved_box["y1"]) + _LABEL_GAP if moved_box is not None else _LABEL_LIFT
    anchors = np.array([pick, place], dtype=np.float32)
    anchors[:, 1] = np.maximum(anchors[:, 1] - lift, 0.0)
    return anchors


def _log_action(
    rec: rr.RecordingStream, root: str, episode: Episode, row: Row | None, boxes: Sequence[Row], view_size: tuple[int, int]
) -> None:
    """Pick and place points and the arrow between them on the front image, their words
    above the moved object, and the rotation."""
    action = f"{root}/front/action"
    if row is None:
        rec.log(action, rr.Clear(recursive=True))
        return
    height, width = view_size
    pick = np.array(pixel_centre(*row["pick_xy"], width, height), dtype=np.float32)
    place = np.array(pixel_centre(*row["place_xy"], width, height), dtype=np.float32)
    rotation = int(row["rotation_deg"])
    moved = row.get("moved_object_id")
    what = row["primitive"] if moved is None else f"{row['primitive']} {object_name(episode, int(moved))}"
    label = f"{what}: rotate {rotation}°"
    moved_box = next((b for b in boxes if moved is not None and int(b["object_id"]) == int(moved)), None)
    rec.log(f"{action}/points", rr.Points2D([pick, place], colors=[_PICK_COLOR, _PLACE_COLOR], radii=2.5))
    rec.log(
        f"{action}/labels",
        rr.Points2D(
            label_anchors(pick, place, moved_box), labels=["pick", "place"], colors=[_PICK_COLOR, _PLACE_COLOR], radii=0.5
        ),
    )
    rec.log(
        f"{action}/arrow",
        rr.Arrows2D(origins=[pick], vectors=[place - pick], labels=[label], colors=[_ARROW_COLOR], radii=0.75),
    )
    rec.log(f"{root}/rotation_deg", rr.Scalars(float(rotation)))


def _log_prompt(
    rec: rr.RecordingStream,
    root: str,
    episode: Episode,
    boxes_by_frame: Mapping[tuple[str, str], Sequence[Row]],
) -> list[AssetView]:
    """The prompt and episode facts as markdown, and each prompt asset's images, masks and boxes."""
    rec.log(f"{root}/prompt", _markdown(prompt_markdown(episode)), static=True)

    asset_views: list[AssetView] = []
    for name in sorted(episode.prompt_assets):
        asset = episode.prompt_assets[name]
        part = rr.escape_entity_path_part(name)
        for view_name in VIEWS:
            view = asset.views.get(view_name)
            if view is None:
                continue
            base = f"{root}/prompt/{part}/{view_name}"
            rec.log(f"{base}/rgb", _image(view), static=True)
            rec.log(f"{base}/segmentation", rr.SegmentationImage(view.segm), static=True)
            rows = boxes_by_frame.get((name, view_name), [])
            if rows:
                _log_boxes(rec, f"{base}/boxes", rows, static=True)
            asset_views.append(AssetView(part, view_name, _asset_bounds(asset, view_name)))
    return asset_views


def _asset_bounds(asset: PromptAsset, view_name: str) -> tuple[float, float, float, float]:
    """The part of a reference image worth showing, (x0, x1, y0, y1): its objects with a margin
    for an object image (they are small in a large, empty frame), the whole frame for a scene."""
    segm = asset.views[view_name].segm
    height, width = segm.shape
    whole = (0.0, float(width), 0.0, float(height))
    if asset.kind == "scene" or not asset.object_ids:
        return whole
    rows, cols = np.nonzero(np.isin(segm, asset.object_ids))
    if rows.size == 0:
        return whole
    x0, x1 = max(0, int(cols.min()) - _ASSET_MARGIN), min(width, int(cols.max()) + 1 + _ASSET_MARGIN)
    # More room below: the boxes' labels are drawn under them.
    y0, y1 = max(0, int(rows.min()) - _ASSET_MARGIN), min(height, int(rows.max()) + 1 + 2 * _ASSET_MARGIN)
    return float(x0), float(x1), float(y0), float(y1)


def _sample_step(row: Row) -> int | None:
    """The step a sample belongs to: its own, else a numeric frame (loc, det); None for a
    sample on a prompt image (its frame is the placeholder name)."""
    if row.get("step") is not None:
        return int(row["step"])
    frame = str(row.get("frame") or "")
    return int(frame) if frame.isdigit() else None


def _samples_by_dataset_and_step(rows: Iterable[Row]) -> dict[str, dict[int | None, list[Row]]]:
    """Samples grouped by dataset (in tab order, the same every run) and step; within a step
    by sample id, so that the text does not depend on the order rows were read in."""
    grouped: dict[str, dict[int | None, list[Row]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        grouped[str(row["dataset"])][_sample_step(row)].append(row)
    for by_step in grouped.values():
        for samples in by_step.values():
            samples.sort(key=lambda r: str(r["sample_id"]))
    return {dataset: grouped[dataset] for dataset in sorted(grouped, key=dataset_sort_key)}


def _markdown(text: str) -> rr.TextDocument:
    """A text document the viewer renders as markdown."""
    return rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN)
