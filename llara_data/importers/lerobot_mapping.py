"""The mapping file of `llara-data import lerobot --mapping FILE.toml`: how another robot's
LeRobot dataset becomes pick-and-place episodes.

    camera = "observation.images.front"     # the image or video feature seen as the front view
    instruction = "Put the cube in the box." # optional: one instruction for every episode
                                             # (default: each episode's LeRobot task)
    boxes = "boxes.json"                     # optional: COCO-style boxes per frame (below)

    [points]                                 # either: features holding image points, one step per frame
    feature = "action"
    pick = [0, 1]                            # indices of the pick point's x and y
    place = [2, 3]
    normalised = true                        # [0, 1] of the image; false: pixels

    [end_effector]                           # or: a trajectory; pick where the gripper closes,
    feature = "observation.state"            #     place where it opens again
    position = [0, 1, 2]                     # indices of x, y, z (metres, world frame)
    gripper_feature = "observation.state"    # default: `feature`
    gripper = 6                              # index of the gripper signal
    closed_above = 0.5                       # closed when the signal is above this (or closed_below)

    [camera_model]                           # with [end_effector]: projects positions into the image
    intrinsics = [fx, fy, cx, cy]            # pixels
    position = [x, y, z]                     # the camera's pose in the world frame,
    rotation_xyzw = [qx, qy, qz, qw]         # optical axes x right, y down, z forward

The boxes file is COCO's layout (`images`, `annotations`, `categories`), each image entry
naming its frame with `episode_index` and `frame_index`; an annotation's optional
`track_id` tells objects of one category apart (default: one object per category).
Relative paths are relative to the mapping file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

KEYS = {"camera", "instruction", "boxes", "points", "end_effector", "camera_model"}


class MappingError(ValueError):
    """A mapping file that cannot be used; the message names the field."""


@dataclass(frozen=True)
class Points:
    feature: str
    pick: tuple[int, int]
    place: tuple[int, int]
    normalised: bool


@dataclass(frozen=True)
class EndEffector:
    feature: str
    position: tuple[int, int, int]
    gripper_feature: str
    gripper: int
    threshold: float
    closed_above: bool  # else: closed below the threshold

    def closed(self, signal: np.ndarray) -> np.ndarray:
        return signal > self.threshold if self.closed_above else signal < self.threshold


@dataclass(frozen=True)
class CameraModel:
    fx: float
    fy: float
    cx: float
    cy: float
    position: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # xyzw

    def project(self, point: np.ndarray) -> tuple[float, float] | None:
        """Pixel (u, v) of a world point, or None behind the camera."""
        x, y, z, w = self.rotation
        r = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        cam = r.T @ (np.asarray(point, np.float64) - np.asarray(self.position))
        if cam[2] <= 0:
            return None
        return float(self.fx * cam[0] / cam[2] + self.cx), float(self.fy * cam[1] / cam[2] + self.cy)


@dataclass(frozen=True)
class Mapping:
    camera: str
    instruction: str | None
    boxes: Path | None
    points: Points | None
    end_effector: EndEffector | None
    camera_model: CameraModel | None


def _get(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str, default: Any = ...) -> Any:
    if key not in table:
        if default is ...:
            raise MappingError(f"{where}: needs {key!r}")
        return default
    value = table[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (bool not in kinds and isinstance(value, bool)):
        raise MappingError(f"{where}: {key!r} must be {' or '.join(k.__name__ for k in kinds)}, got {value!r}")
    return value


def _indices(table: dict[str, Any], key: str, n: int, where: str) -> tuple[int, ...]:
    value = _get(table, key, list, where)
    if len(value) != n or not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in value):
        raise MappingError(f"{where}: {key!r} must be {n} indices (non-negative integers), got {value!r}")
    return tuple(value)


def _numbers(table: dict[str, Any], key: str, n: int, where: str) -> tuple[float, ...]:
    value = _get(table, key, list, where)
    if len(value) != n or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise MappingError(f"{where}: {key!r} must be {n} finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def load_mapping(path: Path) -> Mapping:
    """The mapping in `path`, checked field by field."""
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise MappingError(f"mapping file {path} not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise MappingError(f"mapping file {path}: not readable TOML ({exc})") from None
    unknown = sorted(set(data) - KEYS)
    if unknown:
        raise MappingError(f"mapping file {path}: unknown field {unknown[0]!r}; known: {', '.join(sorted(KEYS))}")
    where = f"mapping file {path}"
    camera = _get(data, "camera", str, where)
    instruction = _get(data, "instruction", str, where, None)
    boxes = _get(data, "boxes", str, where, None)
    points = end_effector = model = None
    if "points" in data:
        t, w = _get(data, "points", dict, where), f"{where} [points]"
        pick, place = _indices(t, "pick", 2, w), _indices(t, "place", 2, w)
        points = Points(_get(t, "feature", str, w), pick, place, _get(t, "normalised", bool, w, True))  # type: ignore[arg-type]
    if "end_effector" in data:
        t, w = _get(data, "end_effector", dict, where), f"{where} [end_effector]"
        feature = _get(t, "feature", str, w)
        if ("closed_above" in t) == ("closed_below" in t):
            raise MappingError(f"{w}: give one of 'closed_above' or 'closed_below'")
        above = "closed_above" in t
        threshold = float(_get(t, "closed_above" if above else "closed_below", (int, float), w))
        gripper = _get(t, "gripper", int, w)
        end_effector = EndEffector(feature, _indices(t, "position", 3, w), _get(t, "gripper_feature", str, w, feature),  # type: ignore[arg-type]
                                   gripper, threshold, above)  # fmt: skip
        if "camera_model" not in data:
            raise MappingError(f"{where}: [end_effector] needs [camera_model] to project positions into the image")
        t, w = _get(data, "camera_model", dict, where), f"{where} [camera_model]"
        fx, fy, cx, cy = _numbers(t, "intrinsics", 4, w)
        rotation = _numbers(t, "rotation_xyzw", 4, w)
        if abs(math.sqrt(sum(v * v for v in rotation)) - 1) > 1e-3:
            raise MappingError(f"{w}: 'rotation_xyzw' must be a unit quaternion, got {list(rotation)}")
        model = CameraModel(fx, fy, cx, cy, _numbers(t, "position", 3, w), rotation)  # type: ignore[arg-type]
    if (points is None) == (end_effector is None):
        raise MappingError(f"{where}: give one of [points] or [end_effector] (where pick and place come from)")
    box_path = None if boxes is None else (path.parent / boxes).resolve()
    if box_path is not None and not box_path.is_file():
        raise MappingError(f"{where}: boxes file {box_path} not found")
    return Mapping(camera, instruction, box_path, points, end_effector, model)
