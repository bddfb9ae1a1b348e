"""The MCAP layout of one episode: topics, timing, cameras and our JSON schemas.

Writer and reader share these names so that the file format is defined in one place.
One MCAP file holds one `Episode`:

Time: observation `i` and action `i` are logged at `i` seconds (`i * 1e9` ns) from 0;
everything episode-level is logged at time 0. No wall clock is used, so the same
episode always gives the same bytes.

Episode-level, JSON (message encoding "json", schema encoding "jsonschema"; the schemas
are package data in `llara_data/record/schemas/`):

    /episode          one message: source, task, partition, seed, prompt, success,
                      end_effector, source_path, n_steps, format_version
    /objects          one message: {"objects": [ObjectInfo fields, ...]}
    /prompt_assets    one message per PromptAsset: name, kind, object_ids, views
    /action           one message per Action, at the time of the observation it acts on

Images, protobuf foxglove.CompressedImage, and masks, protobuf foxglove.RawImage with
encoding "mono8" (one uint8 object id per pixel, rows of `width` bytes; the chunk's zstd
compresses them). An image is PNG when we encode it (simulated frames, prompt images) and
the source's own JPEG bytes when an importer found it so (VIMA-Data's frames): kept as they
came, never decoded and re-encoded. All of one episode's observation images share one
format; prompt images are always PNG.

    /camera/<view>/image                 RGB, one per observation
    /camera/<view>/segmentation          object-id mask, one per observation
    /prompt/<asset>/<view>/image         a prompt asset's RGB image, at time 0
    /prompt/<asset>/<view>/segmentation  its mask, at time 0

Format version 1 stored masks as greyscale PNG in foxglove.CompressedImage; version 2
allowed only PNG images. The reader still reads both.

Observation images carry frame id "camera_<view>"; prompt images carry none, since they
are reference pictures rather than views of this scene.

Geometry, for viewers only (the reader does not need it):

    /camera/<view>/calibration   foxglove.CameraCalibration, at time 0
    /tf                          foxglove.FrameTransform: "world" -> "camera_<view>" at
                                 time 0, and "world" -> "object_<id>" for every object
                                 pose of every observation

Calibration and camera transforms are written only for the VIMA-Bench cameras
(front, top) and only when the frames have VIMA's 128 x 256 size, because only then
does that camera model describe the pixels. Asset and view names must match `NAME_RE`
so that they make clean topic names.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

from llara_data.episode import IMAGE_HEIGHT, IMAGE_WIDTH

FORMAT_VERSION = 3  # written; 2: masks as RawImage mono8; 3: RGB frames may be JPEG (kept as imported)
READABLE_FORMAT_VERSIONS = (1, 2, 3)
NS_PER_STEP = 1_000_000_000
METADATA_NAME = "llara-data"  # the metadata record of how an episode was made (e.g. the collect key)

TOPIC_EPISODE = "/episode"
TOPIC_OBJECTS = "/objects"
TOPIC_PROMPT_ASSETS = "/prompt_assets"
TOPIC_ACTION = "/action"
TOPIC_TF = "/tf"
WORLD_FRAME = "world"

NAME_RE = re.compile(r"[A-Za-z0-9_]+")
CAMERA_TOPIC_RE = re.compile(r"/camera/([A-Za-z0-9_]+)/(image|segmentation)")
PROMPT_TOPIC_RE = re.compile(r"/prompt/([A-Za-z0-9_]+)/([A-Za-z0-9_]+)/(image|segmentation)")
OBJECT_FRAME_RE = re.compile(r"object_(\d+)")

IMAGE_KIND = "image"
SEGMENTATION_KIND = "segmentation"
CALIBRATION_KIND = "calibration"
PNG_FORMAT = "png"
JPEG_FORMAT = "jpeg"
IMAGE_FORMATS = (PNG_FORMAT, JPEG_FORMAT)  # RGB frames; masks are ids, so PNG or raw only
MASK_ENCODING = "mono8"


def camera_topic(view: str, kind: str) -> str:
    """Topic of an observation image ("image"), mask ("segmentation") or calibration."""
    return f"/camera/{view}/{kind}"


def prompt_topic(asset: str, view: str, kind: str) -> str:
    """Topic of a prompt asset's image or mask."""
    return f"/prompt/{asset}/{view}/{kind}"


def camera_frame(view: str) -> str:
    """Frame id of a camera, used by its images, calibration and transform."""
    return f"camera_{view}"


def object_frame(object_id: int) -> str:
    """Frame id of an object, the child frame of its pose transform."""
    return f"object_{object_id}"


def _quaternion_from_euler_xyz(rx: float, ry: float, rz: float) -> tuple[float, float, float, float]:
    """xyzw quaternion of R = Rz @ Ry @ Rx, the convention of pybullet's getQuaternionFromEuler,
    in which VIMA-Bench states its camera orientations."""
    cx, sx = math.cos(rx / 2), math.sin(rx / 2)
    cy, sy = math.cos(ry / 2), math.sin(ry / 2)
    cz, sz = math.cos(rz / 2), math.sin(rz / 2)
    return (
        sx * cy * cz - cx * sy * sz,
        cx * sy * cz + sx * cy * sz,
        cx * cy * sz - sx * sy * cz,
        cx * cy * cz + sx * sy * sz,
    )


@dataclass(frozen=True)
class Camera:
    """A VIMA-Bench pinhole camera. Its frame is the optical one (+x right, +y down,
    +z forward), as in pybullet/VIMA and in Foxglove, so its pose is the transform as is."""

    position: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # xyzw
    focal: float  # pixels
    width: int = IMAGE_WIDTH
    height: int = IMAGE_HEIGHT

    @property
    def K(self) -> list[float]:
        """Intrinsics, principal point at the image centre."""
        return [self.focal, 0.0, self.width / 2, 0.0, self.focal, self.height / 2, 0.0, 0.0, 1.0]

    @property
    def P(self) -> list[float]:
        """Projection of a monocular camera: K with a zero fourth column."""
        k = self.K
        return [*k[0:3], 0.0, *k[3:6], 0.0, *k[6:9], 0.0]


CAMERAS: dict[str, Camera] = {
    "front": Camera(
        position=(1000.41, 0.0, 1000.0),
        rotation=_quaternion_from_euler_xyz(math.pi / 4, math.pi, -math.pi / 2),
        focal=640000 / 1.8,
    ),
    "top": Camera(
        position=(0.5, 0.0, 1000.0),
        rotation=_quaternion_from_euler_xyz(0.0, math.pi, -math.pi / 2),
        focal=640000 / 2.55,
    ),
}


@dataclass(frozen=True)
class JsonSchema:
    """One of our JSON message schemas, as stored in the MCAP Schema record."""

    name: str
    data: bytes


# topic -> schema file under llara_data/record/schemas/
_SCHEMA_FILES: dict[str, str] = {
    TOPIC_EPISODE: "episode.json",
    TOPIC_OBJECTS: "objects.json",
    TOPIC_PROMPT_ASSETS: "prompt_asset.json",
    TOPIC_ACTION: "action.json",
}


@cache
def json_schema(topic: str) -> JsonSchema:
    """The schema of one of our JSON topics, read from package data so it works from a
    source checkout and from an installed wheel alike."""
    data = resources.files("llara_data.record").joinpath("schemas", _SCHEMA_FILES[topic]).read_bytes()
    return JsonSchema(name=json.loads(data)["title"], data=data)


def encode_json(message: dict[str, Any]) -> bytes:
    """Compact, deterministic JSON; floats keep their exact value (repr round-trips) and
    NaN or infinity are refused because JSON has no such numbers."""
    return json.dumps(message, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()
