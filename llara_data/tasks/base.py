"""The task interface, Ravens style, and the helpers tasks share.

A task owns everything episode-specific: which objects to place, the prompt, the oracle
and the success test. The world stays task-agnostic, so a task is one small module and a
policy under evaluation meets exactly the same world as the oracle did.

Writing a task: subclass `Task`; in `reset`, draw shapes (`sim.shapes`) and textures
(`partition_textures`, or `sim.textures` directly), place them with `place_objects` or
`World.add_object`, and fill the `TaskState`: `placeholders` for prompt images of one
object, `scenes` for prompt images of several objects at given poses (e.g. the goal of
rearrange). The oracle returns `Action`s (`"pick_place"` or `"push"`, see
`sim.primitives`), picking with `sample_pick_point` as VIMA's oracle does (`move_to`
builds the usual pick_place; kitting tasks drag `KIT_SHAPES`); `episode_loop` acts them
out and renders the prompt images.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, TypeVar

import numpy as np

from llara_data.episode import PARTITIONS, Action, ObjectInfo
from llara_data.sim.cameras import TOP
from llara_data.sim.poses import IDENTITY, Pose, yaw_quaternion
from llara_data.sim.shapes import DRAGGED, get_shape, shapes_of_kind
from llara_data.sim.textures import BASE_TRAIN, DRAGGED_TRAIN, UNSEEN
from llara_data.sim.workspace import TABLE_CENTRE, TABLE_X, TABLE_Y
from llara_data.sim.world import World

# VIMA-Bench's success tolerance: how near its target (in x and y, metres) an object must end.
VIMA_TOLERANCE = 0.1

__all__ = [
    "IDENTITY",
    "KIT_SHAPES",
    "NOVEL_SHAPES",
    "PARTITIONS",
    "Task",
    "TaskState",
    "choose",
    "free_spot",
    "in_workspace",
    "move_to",
    "partition_shapes",
    "partition_textures",
    "place_objects",
    "prompt_object",
    "sample_pick_point",
]

T = TypeVar("T")


def partition_textures(partition: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(dragged textures, base textures) for a partition.

    L1 uses the training split; L2 swaps the dragged and base sets; L3 uses textures never
    seen in training; L4 (unseen tasks) keeps L1's.
    """
    if partition in ("L1", "L4"):
        return DRAGGED_TRAIN, BASE_TRAIN
    if partition == "L2":
        return BASE_TRAIN, DRAGGED_TRAIN
    if partition == "L3":
        return UNSEEN, UNSEEN
    raise ValueError(f"unknown partition {partition!r}; known: {', '.join(PARTITIONS)}")


# VIMA's L3 holds these shapes out of training: they appear only in L3 episodes.
NOVEL_DRAGGED = ("letter R", "diamond", "hexagon", "round", "star")
NOVEL_BASE = ("pallet", "pan")
NOVEL_SHAPES = NOVEL_DRAGGED + NOVEL_BASE
# Dragged shapes of the kitting tasks (VIMA's "kit" objects): every dragged shape but the
# sweeping blocks.
KIT_SHAPES = tuple(s for s in shapes_of_kind(DRAGGED) if s not in ("shorter block", "small block"))
TRAIN_LEVELS = ("L1", "L2", "L3")  # levels a task with VIMA training data is evaluated at
NOVEL_TASK_LEVELS = ("L4",)  # the four tasks that only appear at L4


def partition_shapes(partition: str, candidates: Sequence[str]) -> tuple[str, ...]:
    """The candidates a partition may draw: L3 only the novel ones among them (all of them
    when none is novel), every other partition only the others."""
    novel = tuple(c for c in candidates if c in NOVEL_SHAPES)
    seen = tuple(c for c in candidates if c not in NOVEL_SHAPES)
    if partition == "L3":
        return novel or seen
    return seen or tuple(candidates)


def choose(rng: np.random.Generator, options: Sequence[T]) -> T:
    """One element of a sequence, as the element itself (numpy's choice would cast it)."""
    return options[int(rng.integers(len(options)))]


@dataclass
class TaskState:
    """What one episode of a task keeps between reset, oracle and success.

    rng: the episode's generator, so the oracle's random choices follow from the seed.
    placeholders: prompt placeholder (e.g. "dragged_obj") -> object id, shown alone.
    scenes: prompt placeholder (e.g. "scene") -> {object id: pose}, shown together on the
        workspace (poses of objects at rest, e.g. a rearrange goal).
    prompt: the prompt with its text words filled in ("Rotate the {dragged_obj} 120
        degrees."); image placeholders stay in braces. None means the class template.
    """

    rng: np.random.Generator
    objects: list[ObjectInfo] = field(default_factory=list)
    placeholders: dict[str, int] = field(default_factory=dict)
    scenes: dict[str, dict[int, Pose]] = field(default_factory=dict)
    prompt: str | None = None  # this episode's prompt when words are filled in, e.g. an angle


class Task(ABC):
    """A VIMA-style task: it resets a world into an episode, solves it and judges it."""

    name: ClassVar[str]
    prompt_template: ClassVar[str]  # placeholders in braces, e.g. "{dragged_obj}"
    end_effector: ClassVar[str] = "suction"
    max_steps: ClassVar[int]  # the oracle's steps plus 2, as the step limit of an episode
    levels: ClassVar[tuple[str, ...]] = TRAIN_LEVELS  # partitions the task exists in

    @abstractmethod
    def reset(self, world: World, rng: np.random.Generator, partition: str) -> TaskState:
        """Place this episode's objects in a fresh world; physics is settled on return."""

    @abstractmethod
    def oracle(self, world: World, state: TaskState) -> Action | None:
        """The next expert action (its `step` is set by the caller), or None when stuck."""

    @abstractmethod
    def success(self, world: World, state: TaskState) -> bool:
        """Whether the goal holds in the world as it is now."""

    def failure(self, world: World, state: TaskState) -> str | None:
        """Why the episode has failed for good (a target left the workspace, a constraint was
        broken), or None while it can still succeed."""
        return None


def place_objects(
    world: World,
    state: TaskState,
    specs: Sequence[tuple[str, str, str, float]],
    margin: float = 0.01,
    max_tries: int = 1000,
) -> list[int]:
    """Add (shape, texture, role, yaw) objects at random, non-overlapping table positions.

    Objects are kept `margin` inside the table and apart from each other by bounding
    circles, so each is fully on the table and in both views at any yaw. Returns their ids.
    """
    radii = [get_shape(shape).footprint_radius for shape, *_ in specs]
    centres: list[tuple[float, float, float]] = []
    for radius in radii:
        for _ in range(max_tries):
            x = state.rng.uniform(TABLE_X[0] + radius + margin, TABLE_X[1] - radius - margin)
            y = state.rng.uniform(TABLE_Y[0] + radius + margin, TABLE_Y[1] - radius - margin)
            if all(np.hypot(x - cx, y - cy) > radius + r + margin for cx, cy, r in centres):
                centres.append((float(x), float(y), radius))
                break
        else:
            raise RuntimeError(f"could not place {len(specs)} objects without overlap")
    ids = []
    for (shape, texture, role, yaw), (x, y, _) in zip(specs, centres, strict=True):
        oid = world.add_object(shape, texture, (x, y), yaw)
        state.objects.append(ObjectInfo(oid, f"{texture} {shape}", shape, texture, role))
        ids.append(oid)
    return ids


def prompt_object(world: World, state: TaskState, shape: str, texture: str) -> int:
    """An object only the prompt shows (a demonstration): it gets an id of its own and an
    ObjectInfo with role "prompt", but no place in the world; `episode_loop.prompt_assets`
    renders it from its ObjectInfo."""
    oid = world.add_object(shape, texture, TABLE_CENTRE)  # reserves the id, then leaves
    world.remove_object(oid)
    state.objects.append(ObjectInfo(oid, f"{texture} {shape}", shape, texture, "prompt"))
    return oid


def sample_pick_point(world: World, object_id: int, rng: np.random.Generator) -> tuple[float, float, float] | None:
    """A random point on the object's top, as VIMA's oracle picks a random pixel of its mask.

    The pixel comes from the top view (what the suction cup can reach), kept one pixel
    inside the mask's edge, and is mapped back to the table; the height is where a probe
    straight down meets the object there. None when the top camera cannot see the object.
    """
    mask = world.render(TOP.name).segm == object_id
    if not mask.any():
        return None
    inner = mask.copy()
    inner[1:, :] &= mask[:-1, :]
    inner[:-1, :] &= mask[1:, :]
    inner[:, 1:] &= mask[:, :-1]
    inner[:, :-1] &= mask[:, 1:]
    rows, cols = np.nonzero(inner if inner.any() else mask)
    k = int(rng.integers(len(rows)))
    top_z = float(world.aabb(object_id)[1][2])
    x, y, _ = TOP.unproject(np.array([[cols[k], rows[k]]]), top_z)[0]
    hit, z = world.first_hit_below(float(x), float(y))
    return float(x), float(y), (z if hit == object_id else top_z)


def free_spot(
    rng: np.random.Generator,
    radius: float,
    taken: Sequence[tuple[float, float, float]],
    margin: float = 0.01,
    max_tries: int = 1000,
) -> tuple[float, float]:
    """A random table position for an object of footprint `radius`, kept `margin` inside the
    table and farther than d from every (x, y, d) in `taken`.

    For layouts that `place_objects` cannot make: spots among objects or goal poses chosen
    before, or kept clear of a target by more than a success tolerance.
    """
    for _ in range(max_tries):
        x = float(rng.uniform(TABLE_X[0] + radius + margin, TABLE_X[1] - radius - margin))
        y = float(rng.uniform(TABLE_Y[0] + radius + margin, TABLE_Y[1] - radius - margin))
        if all(np.hypot(x - tx, y - ty) > d for tx, ty, d in taken):
            return x, y
    raise RuntimeError(f"no free spot for radius {radius:.3f} among {len(taken)} taken")


def in_workspace(position: Sequence[float]) -> bool:
    """Whether a point (x, y, ...) lies over the table: an object whose centre leaves it
    has left the workspace, the failure every task checks."""
    return TABLE_X[0] <= position[0] <= TABLE_X[1] and TABLE_Y[0] <= position[1] <= TABLE_Y[1]


def move_to(
    world: World,
    object_id: int,
    target: tuple[float, float],
    rng: np.random.Generator,
    yaw_change: float = 0.0,
) -> Action | None:
    """The pick_place that lands the object's centre on `target` (x, y), turned by
    `yaw_change` (radians, counter-clockwise); None when the top camera cannot see it.

    The cup picks a random top point (`sample_pick_point`) and turns the object about that
    point, so pose1 is the target shifted by the pick offset turned by `yaw_change`; its
    height is where the cup will be once the object rests on the support at the target.
    """
    pick = sample_pick_point(world, object_id, rng)
    if pick is None:
        return None
    centre = world.pose(object_id)[0]
    low = float(world.aabb(object_id)[0][2])
    dx, dy = pick[0] - centre[0], pick[1] - centre[1]
    c, s = np.cos(yaw_change), np.sin(yaw_change)
    hit, floor = world.first_hit_below(target[0], target[1])
    if hit == object_id:  # turning in place: the support is what the object stands on now
        floor = low
    place = (float(target[0] + c * dx - s * dy), float(target[1] + s * dx + c * dy), floor + pick[2] - low)
    return Action(
        step=0,
        primitive="pick_place",
        pose0_position=pick,
        pose0_rotation=IDENTITY,
        pose1_position=place,
        pose1_rotation=yaw_quaternion(yaw_change),
    )
