"""The in-memory episode: the one shape that simulation, import, MCAP and annotation share.

Simulated and imported episodes both become an `Episode`, are written to MCAP, and are read
back as an `Episode`; every later stage works from what the MCAP file holds, never from the
simulator's memory, so both sources go through the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

VIEWS: tuple[str, ...] = ("front", "top")
# VIMA-Bench's generalisation levels an episode belongs to (`tasks.base.partition_textures`).
PARTITIONS: tuple[str, ...] = ("L1", "L2", "L3", "L4")
IMAGE_HEIGHT = 128
IMAGE_WIDTH = 256

# Segmentation ids, as in VIMA-Bench: 0 ground, 1 workspace, 2-4 robot, 5 and up objects.
SEG_GROUND = 0
SEG_TABLE = 1
SEG_ROBOT = (2, 3, 4)  # the robot's parts, hidden in VIMA's views
FIRST_OBJECT_ID = 5


@dataclass
class ObjectInfo:
    """One object placed in the episode; `object_id` is its segmentation id."""

    object_id: int
    name: str  # "texture shape", e.g. "red letter T"
    shape: str  # e.g. "letter T", "bowl"
    texture: str  # e.g. "red", "wooden"
    role: str  # "dragged", "base" or "distractor"


@dataclass
class View:
    """One camera image with its instance segmentation (ids as in `ObjectInfo`)."""

    rgb: np.ndarray  # (H, W, 3) uint8
    segm: np.ndarray  # (H, W) uint8


@dataclass
class Observation:
    """Everything seen and known at one step: both views and the pose of every object."""

    views: dict[str, View]
    poses: dict[int, tuple[tuple[float, float, float], tuple[float, float, float, float]]] = field(
        default_factory=dict
    )  # object_id -> (position xyz in metres, quaternion xyzw)


@dataclass
class PromptAsset:
    """A reference image named by a prompt placeholder, e.g. `{dragged_obj}`."""

    name: str
    kind: str  # "object" (one object alone) or "scene"
    views: dict[str, View]
    object_ids: list[int]  # objects shown, with ids as in the episode's `ObjectInfo`


@dataclass
class Action:
    """One primitive action, VIMA style: two poses in the table frame."""

    step: int
    primitive: str  # "pick_place" or "push"
    pose0_position: tuple[float, float, float]
    pose0_rotation: tuple[float, float, float, float]  # xyzw
    pose1_position: tuple[float, float, float]
    pose1_rotation: tuple[float, float, float, float]  # xyzw
    moved_object_id: int | None = None  # simulator ground truth when known
    # The pick and place points in the front image, normalised to [0, 1], when the source
    # gives them (another robot's data, projected through its own camera); None: VIMA's
    # mapping of the table-frame positions, which holds for the VIMA-Bench cameras only.
    pick_xy: tuple[float, float] | None = None
    place_xy: tuple[float, float] | None = None


@dataclass
class Episode:
    """A whole trajectory: `observations` has one more entry than `actions`."""

    source: str  # "sim", "vima" or "coco"
    task: str
    partition: str
    seed: int
    prompt: str  # template with placeholders, e.g. "Put the {dragged_obj} into the {base_obj}."
    objects: list[ObjectInfo]
    prompt_assets: dict[str, PromptAsset]
    observations: list[Observation]
    actions: list[Action]
    success: bool
    end_effector: str = "suction"
    source_path: str | None = None

    def object(self, object_id: int) -> ObjectInfo:
        """The object with this segmentation id."""
        for obj in self.objects:
            if obj.object_id == object_id:
                return obj
        raise KeyError(f"episode has no object with id {object_id}")
