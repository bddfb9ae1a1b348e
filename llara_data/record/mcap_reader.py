"""Read an episode MCAP file (layout: `llara_data.record.layout`) back into an `Episode`.

Everything downstream trusts what comes out of here, so the reader checks that the file
is whole and self-consistent and turns every problem with the input into one
`McapEpisodeError` with a one-line reason, never a library traceback.
"""

from __future__ import annotations

import io
import json
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple, NoReturn

import numpy as np
import zstandard
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.well_known import MessageEncoding
from PIL import Image

from llara_data import storage
from llara_data.episode import Action, Episode, ObjectInfo, Observation, PromptAsset, View
from llara_data.record import layout
from llara_data.record.encoded import EncodedView, decode, rgb_size
from llara_data.record.mcap_file import read_messages

MCAP_MAGIC = b"\x89MCAP0\r\n"

Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]


class McapEpisodeError(ValueError):
    """An MCAP file that is not a whole, consistent llara-data episode."""


# Errors that bad bytes can raise inside the mcap, protobuf, zstd and Pillow libraries.
_INPUT_ERRORS = (
    McapError,
    DecodeError,
    zstandard.ZstdError,
    struct.error,
    EOFError,
    OSError,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    Image.DecompressionBombError,
)


def read_episode(path: str | Path, keep_encoded: bool = False) -> Episode:
    """The episode stored in `path`, equal to the one written (images bit-exact).

    With `keep_encoded`, RGB images whose PNG or JPEG header checks out stay encoded
    (`EncodedView`); their data is covered by the MCAP chunk CRCs, which the reader checks.
    Raises McapEpisodeError for a missing, truncated or corrupt file, a missing required
    topic, a mask whose size differs from its image, or observation/action counts that
    disagree.
    """
    with _input_errors(str(path)):
        return _EpisodeReader(str(path), keep_encoded).episode()


def read_episode_meta(path: str | Path) -> dict[str, Any]:
    """The /episode fields plus "objects" (a list of ObjectInfo) and "recorded" (the
    `llara-data` metadata record, {} when the file has none), without decoding images.

    Cheap enough for listing many files: only the chunks holding those two topics are read.
    Raises McapEpisodeError like `read_episode`.
    """
    with _input_errors(str(path)):
        return _EpisodeReader(str(path)).meta()


class CameraModel(NamedTuple):
    """A camera as the file's calibration and transform place it: intrinsics and pose in the world."""

    K: tuple[float, ...]  # 3x3, row-major, pixels
    width: int
    height: int
    position: tuple[float, float, float]  # metres, table frame
    rotation: tuple[float, float, float, float]  # xyzw; the optical frame: x right, y down, z forward


def read_cameras(path: str | Path) -> dict[str, CameraModel]:
    """The views whose camera the file calibrates (`/camera/<view>/calibration` and its
    `/tf` transform), with their model; {} for a file without calibration (imports of
    another image size). Raises McapEpisodeError like `read_episode`."""
    with _input_errors(str(path)):
        return _EpisodeReader(str(path)).cameras()


@contextmanager
def _input_errors(path: str) -> Iterator[None]:
    """Report library errors on bad input as McapEpisodeError naming the file."""
    try:
        yield
    except McapEpisodeError:
        raise
    except _INPUT_ERRORS as exc:
        raise McapEpisodeError(f"{path}: corrupt MCAP file ({type(exc).__name__}: {exc})") from exc


class _EpisodeReader:
    """One pass over one file, collecting messages by topic, then checks and assembly."""

    def __init__(self, path: str, keep_encoded: bool = False) -> None:
        self.path, self.keep_encoded = path, keep_encoded
        try:
            data = storage.read_bytes(storage.location(path))
        except FileNotFoundError:
            self.fail("file not found")
        except OSError as exc:
            self.fail(f"cannot read file ({exc.strerror or exc})")
        if data[: len(MCAP_MAGIC)] != MCAP_MAGIC:
            self.fail("not an MCAP file (bad magic bytes at the start)")
        if len(data) < 2 * len(MCAP_MAGIC) or data[-len(MCAP_MAGIC) :] != MCAP_MAGIC:
            self.fail("truncated MCAP file (no closing magic bytes; the write did not finish)")
        self.data = data
        self.reader = SeekingReader(io.BytesIO(data), validate_crcs=True)

    def fail(self, reason: str) -> NoReturn:
        raise McapEpisodeError(f"{self.path}: {reason}")

    # --- whole episode -------------------------------------------------------------

    def meta(self) -> dict[str, Any]:
        singles: dict[str, list[dict[str, Any]]] = {layout.TOPIC_EPISODE: [], layout.TOPIC_OBJECTS: []}
        for schema, channel, message in self.reader.iter_messages(topics=list(singles), log_time_order=False):
            singles[channel.topic].append(self.json(schema, channel, message))
        meta = self.episode_fields(self.single(singles, layout.TOPIC_EPISODE))
        meta["objects"] = self.objects(self.single(singles, layout.TOPIC_OBJECTS))
        meta["recorded"] = next((dict(m.metadata) for m in self.reader.iter_metadata() if m.name == layout.METADATA_NAME), {})
        return meta

    def cameras(self) -> dict[str, CameraModel]:
        calibrations: dict[str, CameraCalibration] = {}
        poses: dict[str, Pose] = {}
        for schema, channel, message in self.reader.iter_messages(log_time_order=False):
            if channel.topic == layout.TOPIC_TF:
                transform = self.proto(schema, channel, message, FrameTransform)
                t, r = transform.translation, transform.rotation
                poses[transform.child_frame_id] = ((t.x, t.y, t.z), (r.x, r.y, r.z, r.w))
            elif channel.topic.startswith("/camera/") and channel.topic.endswith("/" + layout.CALIBRATION_KIND):
                calibration = self.proto(schema, channel, message, CameraCalibration)
                calibrations[channel.topic.split("/")[2]] = calibration
        return {
            view: CameraModel(tuple(c.K), c.width, c.height, *poses[c.frame_id])
            for view, c in sorted(calibrations.items())
            if c.frame_id in poses
        }

    def episode(self) -> Episode:
        singles: dict[str, list[dict[str, Any]]] = {layout.TOPIC_EPISODE: [], layout.TOPIC_OBJECTS: []}
        actions: list[Action] = []
        asset_messages: list[dict[str, Any]] = []
        frames: dict[tuple[str, str], dict[int, Pixels]] = {}  # (view, kind) -> step -> pixels
        prompt_frames: dict[tuple[str, str, str], Pixels] = {}  # (asset, view, kind) -> pixels
        poses: dict[int, dict[int, Pose]] = {}  # step -> object id -> pose

        fast = read_messages(self.data)  # None: the library reads it (and says what is wrong)
        for schema, channel, message in fast if fast is not None else self.reader.iter_messages(log_time_order=False):
            topic = channel.topic
            if topic in singles:
                singles[topic].append(self.json(schema, channel, message))
            elif topic == layout.TOPIC_ACTION:
                if self.step(message, topic) != len(actions):
                    self.fail(f"{topic}: action {len(actions)} is not logged at {len(actions)} s")
                actions.append(self.action(self.json(schema, channel, message)))
            elif topic == layout.TOPIC_PROMPT_ASSETS:
                asset_messages.append(self.json(schema, channel, message))
            elif match := layout.CAMERA_TOPIC_RE.fullmatch(topic):
                view, kind = match.groups()
                step = self.step(message, topic)
                by_step = frames.setdefault((view, kind), {})
                if step in by_step:
                    self.fail(f"{topic}: two messages for observation {step}")
                by_step[step] = self.pixels(schema, channel, message, kind)
            elif match := layout.PROMPT_TOPIC_RE.fullmatch(topic):
                asset, view, kind = match.groups()
                if (asset, view, kind) in prompt_frames:
                    self.fail(f"{topic}: more than one message")
                prompt_frames[asset, view, kind] = self.pixels(schema, channel, message, kind)
            elif topic == layout.TOPIC_TF:
                transform = self.proto(schema, channel, message, FrameTransform)
                if match := layout.OBJECT_FRAME_RE.fullmatch(transform.child_frame_id):
                    t, r = transform.translation, transform.rotation
                    poses.setdefault(self.step(message, topic), {})[int(match.group(1))] = (
                        (t.x, t.y, t.z),
                        (r.x, r.y, r.z, r.w),
                    )
            # other topics (calibration, anything added later) are for viewers only

        fields = self.episode_fields(self.single(singles, layout.TOPIC_EPISODE))
        objects = self.objects(self.single(singles, layout.TOPIC_OBJECTS))
        if len(actions) != fields["n_steps"]:
            self.fail(f"/episode says n_steps={fields['n_steps']} but {layout.TOPIC_ACTION} has {len(actions)} actions")
        observations = self.observations(frames, poses, len(actions))
        return Episode(
            source=fields["source"],
            task=fields["task"],
            partition=fields["partition"],
            seed=fields["seed"],
            prompt=fields["prompt"],
            objects=objects,
            prompt_assets=self.prompt_assets(asset_messages, prompt_frames),
            observations=observations,
            actions=actions,
            success=fields["success"],
            end_effector=fields["end_effector"],
            source_path=fields["source_path"],
        )

    def observations(
        self,
        frames: dict[tuple[str, str], dict[int, Pixels]],
        poses: dict[int, dict[int, Pose]],
        n_actions: int,
    ) -> list[Observation]:
        front = layout.camera_topic("front", layout.IMAGE_KIND)
        if ("front", layout.IMAGE_KIND) not in frames:
            self.fail(f"missing required topic {front}")
        n = len(frames["front", layout.IMAGE_KIND])
        if n != n_actions + 1:
            self.fail(
                f"inconsistent observation count: {n} observations on {front} for {n_actions} actions (expected {n_actions + 1})"
            )
        views = list(dict.fromkeys(view for view, _ in frames))
        for view in views:
            for kind in (layout.IMAGE_KIND, layout.SEGMENTATION_KIND):
                steps = sorted(frames.get((view, kind), {}))
                if steps != list(range(n)):
                    self.fail(
                        f"inconsistent observation count: {layout.camera_topic(view, kind)} has "
                        f"observations {steps[:5]}{'...' if len(steps) > 5 else ''}, expected 0..{n - 1}"
                    )
        if poses and max(poses) >= n:
            self.fail(f"{layout.TOPIC_TF}: object pose at {max(poses)} s but only {n} observations")
        observations = []
        for step in range(n):
            step_views = {}
            for view in views:
                where = f"{layout.camera_topic(view, layout.SEGMENTATION_KIND)} at observation {step}"
                step_views[view] = self.view(
                    frames[view, layout.IMAGE_KIND][step], frames[view, layout.SEGMENTATION_KIND][step], where
                )
            observations.append(Observation(views=step_views, poses=poses.get(step, {})))
        return observations

    def prompt_assets(
        self, messages: list[dict[str, Any]], frames: dict[tuple[str, str, str], Pixels]
    ) -> dict[str, PromptAsset]:
        assets: dict[str, PromptAsset] = {}
        topic = layout.TOPIC_PROMPT_ASSETS
        for message in messages:
            name = self.field(message, "name", str, topic)
            if name in assets:
                self.fail(f"{topic}: prompt asset {name!r} appears twice")
            views = {}
            for view in self.list_field(message, "views", str, topic):
                pixels = {kind: frames.pop((name, view, kind), None) for kind in (layout.IMAGE_KIND, layout.SEGMENTATION_KIND)}
                for kind, array in pixels.items():
                    if array is None:
                        self.fail(f"missing topic {layout.prompt_topic(name, view, kind)} of prompt asset {name!r}")
                where = f"{layout.prompt_topic(name, view, layout.SEGMENTATION_KIND)}"
                views[view] = self.view(pixels[layout.IMAGE_KIND], pixels[layout.SEGMENTATION_KIND], where)
            assets[name] = PromptAsset(
                name=name,
                kind=self.field(message, "kind", str, topic),
                views=views,
                object_ids=self.list_field(message, "object_ids", int, topic),
            )
        if frames:
            asset, view, kind = next(iter(frames))
            self.fail(f"{layout.prompt_topic(asset, view, kind)} belongs to no asset on {topic}")
        return assets

    def view(self, rgb: Pixels, segm: np.ndarray, where: str) -> View:
        size = rgb.size if isinstance(rgb, _Encoded) else rgb.shape[:2]
        if segm.shape != size:
            self.fail(
                f"segmentation size mismatch: {where} is {segm.shape[1]}x{segm.shape[0]} "
                f"but its image is {size[1]}x{size[0]}"
            )
        if isinstance(rgb, _Encoded):
            return EncodedView(rgb.data, rgb.format, segm, size)
        return View(rgb=rgb, segm=segm)

    # --- JSON messages -------------------------------------------------------------

    def single(self, singles: dict[str, list[dict[str, Any]]], topic: str) -> dict[str, Any]:
        messages = singles[topic]
        if not messages:
            self.fail(f"missing required topic {topic}")
        if len(messages) > 1:
            self.fail(f"{topic}: expected one message, found {len(messages)}")
        return messages[0]

    def episode_fields(self, message: dict[str, Any]) -> dict[str, Any]:
        topic = layout.TOPIC_EPISODE
        version = self.field(message, "format_version", int, topic)
        if version not in layout.READABLE_FORMAT_VERSIONS:
            readable = " or ".join(map(str, layout.READABLE_FORMAT_VERSIONS))
            self.fail(f"{topic}: format_version {version} is not supported (expected {readable})")
        fields: dict[str, Any] = {
            key: self.field(message, key, kind, topic)
            for key, kind in (
                ("source", str),
                ("task", str),
                ("partition", str),
                ("seed", int),
                ("prompt", str),
                ("success", bool),
                ("end_effector", str),
                ("n_steps", int),
            )
        }
        fields["source_path"] = self.field(message, "source_path", str, topic, optional=True)
        return fields

    def objects(self, message: dict[str, Any]) -> list[ObjectInfo]:
        topic = layout.TOPIC_OBJECTS
        return [
            ObjectInfo(
                object_id=self.field(obj, "object_id", int, topic),
                name=self.field(obj, "name", str, topic),
                shape=self.field(obj, "shape", str, topic),
                texture=self.field(obj, "texture", str, topic),
                role=self.field(obj, "role", str, topic),
            )
            for obj in self.list_field(message, "objects", dict, topic)
        ]

    def action(self, message: dict[str, Any]) -> Action:
        topic = layout.TOPIC_ACTION
        return Action(
            step=self.field(message, "step", int, topic),
            primitive=self.field(message, "primitive", str, topic),
            pose0_position=self.floats(message, "pose0_position", 3),
            pose0_rotation=self.floats(message, "pose0_rotation", 4),
            pose1_position=self.floats(message, "pose1_position", 3),
            pose1_rotation=self.floats(message, "pose1_rotation", 4),
            moved_object_id=self.field(message, "moved_object_id", int, topic, optional=True),
            pick_xy=self.floats(message, "pick_xy", 2) if message.get("pick_xy") is not None else None,
            place_xy=self.floats(message, "place_xy", 2) if message.get("place_xy") is not None else None,
        )

    def field(self, message: dict[str, Any], key: str, kind: type, topic: str, optional: bool = False) -> Any:
        """`message[key]`, checked to be of `kind` (JSON true is not an integer here)."""
        if key not in message:
            self.fail(f"{topic}: message lacks field {key!r}")
        value = message[key]
        if value is None and optional:
            return None
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            self.fail(f"{topic}: field {key!r} must be {kind.__name__}, got {value!r}")
        return value

    def list_field(self, message: dict[str, Any], key: str, kind: type, topic: str) -> list[Any]:
        values = self.field(message, key, list, topic)
        for value in values:
            if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
                self.fail(f"{topic}: field {key!r} must hold only {kind.__name__}, got {value!r}")
        return values

    def floats(self, message: dict[str, Any], key: str, n: int) -> Any:
        values = self.field(message, key, list, layout.TOPIC_ACTION)
        if len(values) != n or not all(isinstance(v, float) for v in values):
            self.fail(f"{layout.TOPIC_ACTION}: field {key!r} must be {n} floats, got {values!r}")
        return tuple(values)

    # --- raw messages --------------------------------------------------------------

    def step(self, message: Message, topic: str) -> int:
        step, rest = divmod(message.log_time, layout.NS_PER_STEP)
        if rest:
            self.fail(f"{topic}: log time {message.log_time} ns is not a whole observation step")
        return step

    def json(self, schema: Schema | None, channel: Channel, message: Message) -> dict[str, Any]:
        if channel.message_encoding != MessageEncoding.JSON:
            self.fail(f"{channel.topic}: expected JSON messages, got {channel.message_encoding!r}")
        try:
            value = json.loads(message.data)
        except ValueError as exc:
            self.fail(f"{channel.topic}: message is not valid JSON ({exc})")
        if not isinstance(value, dict):
            self.fail(f"{channel.topic}: message must be a JSON object")
        return value

    def proto(self, schema: Schema | None, channel: Channel, message: Message, kind: Any) -> Any:
        name = kind.DESCRIPTOR.full_name
        if channel.message_encoding != MessageEncoding.Protobuf or schema is None or schema.name != name:
            got = schema.name if schema else "no schema"
            self.fail(f"{channel.topic}: expected protobuf {name}, got {channel.message_encoding} {got}")
        try:
            return kind.FromString(message.data)
        except DecodeError:
            self.fail(f"{channel.topic}: message is not a valid {name}")

    def pixels(self, schema: Schema | None, channel: Channel, message: Message, kind: str) -> Pixels:
        """An image's RGB pixels (or, with `keep_encoded`, its checked PNG or JPEG bytes), or a
        mask's ids: a RawImage mono8 (format 2) or a greyscale PNG (format 1). Masks are ids,
        so only lossless encodings hold them."""
        want = "RGB" if kind == layout.IMAGE_KIND else "L"
        if kind == layout.SEGMENTATION_KIND and schema is not None and schema.name == RawImage.DESCRIPTOR.full_name:
            raw = self.proto(schema, channel, message, RawImage)
            if raw.encoding != layout.MASK_ENCODING or raw.step != raw.width or len(raw.data) != raw.width * raw.height:
                self.fail(f"{channel.topic}: expected a {layout.MASK_ENCODING} mask of {raw.width}x{raw.height} bytes")
            return np.frombuffer(raw.data, np.uint8).reshape(raw.height, raw.width).copy()
        image = self.proto(schema, channel, message, CompressedImage)
        allowed = layout.IMAGE_FORMATS if kind == layout.IMAGE_KIND else (layout.PNG_FORMAT,)
        if image.format not in allowed:
            self.fail(f"{channel.topic}: image format is {image.format!r}, expected {' or '.join(allowed)}")
        if kind == layout.IMAGE_KIND and self.keep_encoded and (size := rgb_size(image.data, image.format)):
            return _Encoded(image.data, image.format, size)
        try:
            return decode(image.data, image.format, want)
        except ValueError as exc:
            self.fail(f"{channel.topic}: {exc}")


class _Encoded(NamedTuple):
    """Image bytes whose header was checked, their format and the (height, width) it gives."""

    data: bytes
    format: str
    size: tuple[int, int]


Pixels = np.ndarray | _Encoded
