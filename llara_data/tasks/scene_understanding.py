"""VIMA's scene_understanding: "Put the {dragged_texture} object in {scene} into the {base_texture} object."

The two textures are words in the prompt; the scene image shows the dragged object (same
shape and texture as on the table, elsewhere and turned) beside one object that only the
prompt shows, of any shape and of another texture. On the table, besides the dragged
object and the base, stands one distractor, as VIMA draws it: half the time a dragged-kind
object of another shape in the dragged texture (so the texture alone does not say which
object is meant), else a second base of the same shape in another texture (so the shape
alone does not say which base). Success: the dragged object's centre within 0.1 m of the
base's. Failure: it left the workspace or went into the distractor base, or a distractor
was moved onto the base.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from llara_data.episode import Action
from llara_data.sim.poses import Pose, yaw_quaternion
from llara_data.sim.shapes import BASE, DRAGGED, get_shape, shapes_of_kind
from llara_data.sim.world import World
from llara_data.tasks.base import (
    KIT_SHAPES,
    VIMA_TOLERANCE,
    Task,
    TaskState,
    choose,
    free_spot,
    in_workspace,
    move_to,
    partition_shapes,
    partition_textures,
    place_objects,
    prompt_object,
)

GAP = 0.01  # metres between footprint circles in the scene image


def _scene(rng: np.random.Generator, items: list[tuple[int, str]]) -> dict[int, Pose]:
    """(object id, shape) items at fresh, non-overlapping, turned poses on the table."""
    spots: list[tuple[float, float, float]] = []
    poses = {}
    for oid, shape in sorted(items, key=lambda item: -get_shape(item[1]).footprint_radius):  # big ones first
        r = get_shape(shape).footprint_radius
        x, y = free_spot(rng, r, [(sx, sy, r + q + GAP) for sx, sy, q in spots])
        spots.append((x, y, r))
        poses[oid] = ((x, y, get_shape(shape).size[2] / 2), yaw_quaternion(float(rng.uniform(0, 2 * np.pi))))
    return {oid: poses[oid] for oid, _ in items}


def _centre_distance(world: World, a: int, b: int) -> float:
    (ax, ay, _), (bx, by, _) = world.pose(a)[0], world.pose(b)[0]
    return float(np.hypot(ax - bx, ay - by))


@dataclass
class SceneState(TaskState):
    """Which object is which: the task names them by texture only, not by placeholder."""

    dragged: int = 0
    base: int = 0
    distractor: int = 0


class SceneUnderstanding(Task):
    """Find the object of the named texture that the scene shows; put it into the named base."""

    name: ClassVar[str] = "scene_understanding"
    prompt_template: ClassVar[str] = "Put the {dragged_texture} object in {scene} into the {base_texture} object."
    max_steps: ClassVar[int] = 3
    base_shapes: ClassVar[tuple[str, ...]] = shapes_of_kind(BASE)
    dragged_shapes: ClassVar[tuple[str, ...]] = KIT_SHAPES

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> SceneState:
        dragged_textures, base_textures = partition_textures(partition)
        dragged_shapes = partition_shapes(partition, self.dragged_shapes)
        base = (choose(rng, partition_shapes(partition, self.base_shapes)), choose(rng, base_textures))
        dragged = (choose(rng, dragged_shapes), choose(rng, [t for t in dragged_textures if t != base[1]]))
        if rng.random() < 0.5:
            other = (choose(rng, [s for s in dragged_shapes if s != dragged[0]]), dragged[1])
        else:
            other = (base[0], choose(rng, [t for t in dragged_textures + base_textures if t != base[1]]))
        state = SceneState(rng=rng)
        yaws = rng.uniform(0, 2 * np.pi, size=3)
        specs = [(*base, BASE, float(yaws[0])), (*dragged, DRAGGED, float(yaws[1])), (*other, "distractor", float(yaws[2]))]
        order = sorted(range(3), key=lambda i: -get_shape(specs[i][0]).footprint_radius)  # big ones first: they fit
        placed = dict(zip(order, place_objects(world, state, [specs[i] for i in order]), strict=True))
        world.step_until_settled()
        state.base, state.dragged, state.distractor = placed[0], placed[1], placed[2]
        # the scene's other object, as VIMA draws it: any shape, any texture but the dragged one
        looks = [t for t in dragged_textures + base_textures if t != dragged[1]]
        shown = (choose(rng, dragged_shapes + partition_shapes(partition, self.base_shapes)), choose(rng, looks))
        extra = prompt_object(world, state, *shown)
        state.scenes = {"scene": _scene(rng, [(state.dragged, dragged[0]), (extra, shown[0])])}
        state.prompt = self.prompt_template.replace("{dragged_texture}", dragged[1]).replace("{base_texture}", base[1])
        return state

    def oracle(self, world: World, state: SceneState) -> Action | None:
        """Pick the dragged object and drop its centre on the base's (yaw unchanged)."""
        return move_to(world, state.dragged, world.pose(state.base)[0][:2], state.rng)

    def success(self, world: World, state: SceneState) -> bool:
        return _centre_distance(world, state.dragged, state.base) <= VIMA_TOLERANCE

    def failure(self, world: World, state: SceneState) -> str | None:
        if not in_workspace(world.pose(state.dragged)[0]):
            return "the dragged object left the workspace"
        if world.objects[state.distractor].shape.kind == BASE:
            if _centre_distance(world, state.dragged, state.distractor) <= VIMA_TOLERANCE:
                return "the dragged object went into the distractor base"
        elif _centre_distance(world, state.distractor, state.base) <= VIMA_TOLERANCE:
            return "a distractor was moved onto the base"
        return None


TASK = SceneUnderstanding
