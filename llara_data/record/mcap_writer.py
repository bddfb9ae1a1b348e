"""Write one `Episode` to one MCAP file (topic layout: `llara_data.record.layout`).

Every later stage reads episodes back from these files, so writing must be lossless
(PNG images, raw masks, exact JSON floats), deterministic (same episode, same bytes: no
wall clock, fixed field order) and atomic (readers never see a half-written file).

Each image is encoded once, here (or arrives encoded: an importer's JPEG frames are
written as they came): annotation copies these bytes into the `frames` table as they are.
Masks are stored raw (foxglove.RawImage, mono8) and left to the MCAP
chunk's zstd, which compresses them smaller than PNG does, at a fraction of the cost.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import replace
from functools import cache
from pathlib import Path
from typing import IO, Any

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.message import Message as ProtoMessage
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap_protobuf.schema import build_file_descriptor_set

from llara_data import storage
from llara_data.episode import Action, Episode, ObjectInfo, PromptAsset, View
from llara_data.record import layout
from llara_data.record.encoded import EncodedView, image_format
from llara_data.record.mcap_file import EpisodeMcap
from llara_data.record.png import encode_png


def write_episode(episode: Episode, path: str | Path, recorded: dict[str, str] | None = None, durable: bool = True) -> str:
    """Write `episode` to `path` (a local path or an fsspec URL) atomically; returns its location.

    `recorded` goes into the file's `llara-data` metadata record (`layout.METADATA_NAME`):
    facts about how the episode was made, such as the collect stage's key.

    Locally the file is written under a temporary name in the same directory, fsynced and
    then renamed over `path`; remotely it is uploaded whole (`llara_data.storage`). So a
    crash or an invalid episode never leaves a partial file, and an existing file at
    `path` stays untouched unless the write succeeds. `durable=False` leaves out the fsync
    (two of them cost about as much as writing a small episode) for the pipeline's stages,
    whose files the run's commit syncs at once before any table names them.
    Raises ValueError for an episode that cannot be recorded (bad image shape or dtype,
    NaN pose, names unfit for topics, observation count not len(actions) + 1, views that
    differ between observations or lack "front", observation images of more than one
    format, a prompt image that is not PNG).
    """
    loc = storage.location(path)
    if len(episode.observations) != len(episode.actions) + 1:
        raise ValueError(
            f"episode has {len(episode.observations)} observations for {len(episode.actions)} "
            "actions; expected one more observation than actions"
        )
    views = episode.observations[0].views.keys()
    if "front" not in views:
        raise ValueError("observations need a 'front' view")
    for step, observation in enumerate(episode.observations):
        if observation.views.keys() != views:
            raise ValueError(f"observation {step} has views {list(observation.views)}, observation 0 has {list(views)}")
    formats = {image_format(v) for observation in episode.observations for v in observation.views.values()}
    if len(formats) > 1:
        raise ValueError(f"observation images mix formats {sorted(formats)}; an episode's frames share one")
    with storage.open_atomic(loc, durable) as stream:
        _write(episode, stream, recorded or {})
    return loc


def encoded_episode(episode: Episode) -> Episode:
    """`episode` with every view's image encoded as its MCAP file will hold it (checked as
    `write_episode` checks it; its pixels kept, so they are never decoded back): written
    as is, and annotated from memory with the file's own bytes."""

    def encoded(views: dict[str, View], where: str) -> dict[str, View]:
        out: dict[str, View] = {}
        for name, view in views.items():
            data, format, segm = _encoded_pair(view, f"{where} view {name!r}")
            out[name] = view if isinstance(view, EncodedView) else EncodedView(data, format, segm, segm.shape, view.rgb)
        return out

    observations = [replace(o, views=encoded(o.views, f"observation {step}")) for step, o in enumerate(episode.observations)]
    assets = {name: replace(a, views=encoded(a.views, f"prompt asset {name!r}")) for name, a in episode.prompt_assets.items()}
    return replace(episode, observations=observations, prompt_assets=assets)


@cache
def _protobuf_schema(message_class: type[ProtoMessage]) -> bytes:
    """A protobuf schema's FileDescriptorSet bytes, built once per process, not per file."""
    return build_file_descriptor_set(message_class).SerializeToString()


class _EpisodeWriter:
    """An MCAP writer that registers each topic's schema and channel on first use.

    `mcap` makes the MCAP writer: ours (`mcap_file.EpisodeMcap`), or for comparison the
    mcap library's `Writer` with zstd, which writes the same bytes."""

    def __init__(self, stream: IO[bytes], mcap: Callable[[IO[bytes]], Any] = EpisodeMcap) -> None:
        self._mcap = mcap(stream)
        self._mcap.start(profile="", library="llara-data")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sequence: dict[int, int] = {}

    def _channel(self, topic: str, schema_key: str, register: Callable[[], int], encoding: str) -> int:
        channel_id = self._channels.get(topic)
        if channel_id is None:
            schema_id = self._schemas.get(schema_key)
            if schema_id is None:
                schema_id = self._schemas[schema_key] = register()
            channel_id = self._channels[topic] = self._mcap.register_channel(
                topic=topic, message_encoding=encoding, schema_id=schema_id
            )
        return channel_id

    def _add(self, channel_id: int, step: int, data: bytes) -> None:
        sequence = self._sequence.get(channel_id, 0)
        self._sequence[channel_id] = sequence + 1
        log_time = step * layout.NS_PER_STEP
        self._mcap.add_message(channel_id=channel_id, log_time=log_time, publish_time=log_time, sequence=sequence, data=data)

    def proto(self, topic: str, step: int, message: ProtoMessage) -> None:
        name = message.DESCRIPTOR.full_name
        register = lambda: self._mcap.register_schema(name, SchemaEncoding.Protobuf, _protobuf_schema(type(message)))  # noqa: E731
        channel_id = self._channel(topic, name, register, MessageEncoding.Protobuf)
        self._add(channel_id, step, message.SerializeToString(deterministic=True))

    def json(self, topic: str, step: int, message: dict[str, Any]) -> None:
        schema = layout.json_schema(topic)
        channel_id = self._channel(
            topic,
            schema.name,
            lambda: self._mcap.register_schema(schema.name, SchemaEncoding.JSONSchema, schema.data),
            MessageEncoding.JSON,
        )
        self._add(channel_id, step, layout.encode_json(message))

    def finish(self, recorded: dict[str, str]) -> None:
        if recorded:
            self._mcap.add_metadata(layout.METADATA_NAME, dict(sorted(recorded.items())))
        self._mcap.finish()


def _write(episode: Episode, stream: IO[bytes], recorded: dict[str, str], mcap: Callable[[IO[bytes]], Any] = EpisodeMcap) -> None:
    out = _EpisodeWriter(stream, mcap)
    out.json(layout.TOPIC_EPISODE, 0, _episode_message(episode))
    out.json(layout.TOPIC_OBJECTS, 0, {"objects": [_object_message(obj) for obj in episode.objects]})
    for name, asset in episode.prompt_assets.items():
        _write_prompt_asset(out, name, asset)
    first = episode.observations[0].views
    for view, camera in layout.CAMERAS.items():
        if view in first and np.shape(first[view].segm) == (camera.height, camera.width):  # the image's size too
            _write_camera(out, view, camera)
    for step, observation in enumerate(episode.observations):
        for view, frame in observation.views.items():
            _check_name(view, "view")
            where = f"observation {step} view {view!r}"
            data, format, segm = _encoded_pair(frame, where)
            frame_id = layout.camera_frame(view)
            out.proto(layout.camera_topic(view, layout.IMAGE_KIND), step, _image(data, format, frame_id, step))
            out.proto(layout.camera_topic(view, layout.SEGMENTATION_KIND), step, _mask(segm, frame_id, step))
        for object_id, (position, rotation) in observation.poses.items():
            child = layout.object_frame(int(object_id))
            out.proto(layout.TOPIC_TF, step, _transform(child, position, rotation, step, f"pose of {child}"))
        if step < len(episode.actions):
            out.json(layout.TOPIC_ACTION, step, _action_message(episode.actions[step]))
    out.finish(recorded)


def _episode_message(episode: Episode) -> dict[str, Any]:
    return {
        "format_version": layout.FORMAT_VERSION,
        "source": episode.source,
        "task": episode.task,
        "partition": episode.partition,
        "seed": int(episode.seed),
        "prompt": episode.prompt,
        "success": bool(episode.success),
        "end_effector": episode.end_effector,
        "source_path": episode.source_path,
        "n_steps": len(episode.actions),
    }


def _object_message(obj: ObjectInfo) -> dict[str, Any]:
    return {
        "object_id": int(obj.object_id),
        "name": obj.name,
        "shape": obj.shape,
        "texture": obj.texture,
        "role": obj.role,
    }


def _action_message(action: Action) -> dict[str, Any]:
    return {
        "step": int(action.step),
        "primitive": action.primitive,
        "pose0_position": _floats(action.pose0_position, 3, "pose0_position"),
        "pose0_rotation": _floats(action.pose0_rotation, 4, "pose0_rotation"),
        "pose1_position": _floats(action.pose1_position, 3, "pose1_position"),
        "pose1_rotation": _floats(action.pose1_rotation, 4, "pose1_rotation"),
        "moved_object_id": None if action.moved_object_id is None else int(action.moved_object_id),
        **{
            key: _floats(value, 2, key)
            for key, value in (("pick_xy", action.pick_xy), ("place_xy", action.place_xy))
            if value is not None
        },
    }


def _write_prompt_asset(out: _EpisodeWriter, name: str, asset: PromptAsset) -> None:
    _check_name(name, "prompt asset name")
    if asset.name != name:
        raise ValueError(f"prompt asset stored under {name!r} is named {asset.name!r}")
    out.json(
        layout.TOPIC_PROMPT_ASSETS,
        0,
        {
            "name": name,
            "kind": asset.kind,
            "object_ids": [int(i) for i in asset.object_ids],
            "views": list(asset.views),
        },
    )
    for view, frame in asset.views.items():
        _check_name(view, "view")
        data, format, segm = _encoded_pair(frame, f"prompt asset {name!r} view {view!r}")
        if format != layout.PNG_FORMAT:
            raise ValueError(f"prompt asset {name!r} view {view!r}: a prompt image must be PNG, got {format}")
        # no frame id: a prompt image is a reference picture, not a view of this scene in 3-D
        out.proto(layout.prompt_topic(name, view, layout.IMAGE_KIND), 0, _image(data, format, "", 0))
        out.proto(layout.prompt_topic(name, view, layout.SEGMENTATION_KIND), 0, _mask(segm, "", 0))


def _write_camera(out: _EpisodeWriter, view: str, camera: layout.Camera) -> None:
    frame_id = layout.camera_frame(view)
    calibration = CameraCalibration(
        timestamp=Timestamp(seconds=0),
        frame_id=frame_id,
        width=camera.width,
        height=camera.height,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=camera.K,
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=camera.P,
    )
    out.proto(layout.camera_topic(view, layout.CALIBRATION_KIND), 0, calibration)
    out.proto(layout.TOPIC_TF, 0, _transform(frame_id, camera.position, camera.rotation, 0, frame_id))


def _check_name(name: str, what: str) -> None:
    if not isinstance(name, str) or not layout.NAME_RE.fullmatch(name):
        raise ValueError(f"{what} {name!r} must be letters, digits or '_' to form an MCAP topic")


def _floats(values: Iterable[float], n: int, what: str) -> list[float]:
    """Plain finite floats (numpy scalars included), so JSON and protobuf store them exactly."""
    out = [float(v) for v in values]
    if len(out) != n:
        raise ValueError(f"{what} has {len(out)} values, expected {n}")
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} is not finite: {out}")
    return out


def _encoded_pair(frame: View, where: str) -> tuple[bytes, str, np.ndarray]:
    """A view's image as encoded bytes and their format (those it came with, if it is still
    encoded, else fresh PNG), and its mask, after checking both."""
    segm = np.asarray(frame.segm)
    if isinstance(frame, EncodedView):
        height, width = frame.size
    else:
        rgb = np.asarray(frame.rgb)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"{where}: image must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        height, width = rgb.shape[:2]
    if segm.dtype != np.uint8 or segm.shape != (height, width):
        raise ValueError(f"{where}: segmentation must be {(height, width)} uint8 like its image, got {segm.shape} {segm.dtype}")
    if isinstance(frame, EncodedView):
        return frame.data, frame.format, segm
    return encode_png(rgb), layout.PNG_FORMAT, segm


def _image(data: bytes, format: str, frame_id: str, step: int) -> CompressedImage:
    return CompressedImage(timestamp=Timestamp(seconds=step), frame_id=frame_id, data=data, format=format)


def _mask(segm: np.ndarray, frame_id: str, step: int) -> RawImage:
    height, width = segm.shape
    return RawImage(
        timestamp=Timestamp(seconds=step),
        frame_id=frame_id,
        width=width,
        height=height,
        encoding=layout.MASK_ENCODING,
        step=width,
        data=np.ascontiguousarray(segm).tobytes(),
    )


def _transform(child: str, position: Iterable[float], rotation: Iterable[float], step: int, what: str) -> FrameTransform:
    x, y, z = _floats(position, 3, f"{what} position")
    qx, qy, qz, qw = _floats(rotation, 4, f"{what} rotation")
    return FrameTransform(
        timestamp=Timestamp(seconds=step),
        parent_frame_id=layout.WORLD_FRAME,
        child_frame_id=child,
        translation=Vector3(x=x, y=y, z=z),
        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )
