"""VIMA's visual_manipulation: "Put the {dragged_obj} into the {base_obj}."

Both placeholders are shown as object images, so the policy must ground them visually.
One base object, one dragged object and one or two distractors, each distractor a
dragged-kind object with a (shape, texture) pair other than the dragged one's. The shape
lists are VIMA-Bench's for this task.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from llara_data.episode import Action
from llara_data.sim.shapes import BASE, DRAGGED
from llara_data.sim.world import World
from llara_data.tasks.base import (
    KIT_SHAPES,
    VIMA_TOLERANCE,
    Task,
    TaskState,
    choose,
    move_to,
    partition_shapes,
    partition_textures,
    place_objects,
)


class VisualManipulation(Task):
    """Put the dragged object into the base object with one pick-and-place."""

    name: ClassVar[str] = "visual_manipulation"
    prompt_template: ClassVar[str] = "Put the {dragged_obj} into the {base_obj}."
    max_steps: ClassVar[int] = 3
    base_shapes: ClassVar[tuple[str, ...]] = ("pan", "bowl", "frame", "square", "container", "pallet")
    dragged_shapes: ClassVar[tuple[str, ...]] = KIT_SHAPES

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> TaskState:
        dragged_textures, base_textures = partition_textures(partition)
        base_shapes = partition_shapes(partition, self.base_shapes)
        dragged_shapes = partition_shapes(partition, self.dragged_shapes)
        state = TaskState(rng=rng)
        base = (choose(rng, base_shapes), choose(rng, base_textures))
        dragged = (choose(rng, dragged_shapes), choose(rng, dragged_textures))
        others = [(s, t) for s in dragged_shapes for t in dragged_textures if (s, t) != dragged]
        picks = rng.choice(len(others), size=int(rng.integers(1, 3)), replace=False)
        specs = [(*base, BASE, 0.0), (*dragged, DRAGGED, float(rng.uniform(0, 2 * np.pi)))]
        specs += [(*others[int(i)], "distractor", float(rng.uniform(0, 2 * np.pi))) for i in picks]
        base_id, dragged_id, *_ = place_objects(world, state, specs)
        state.placeholders = {"dragged_obj": dragged_id, "base_obj": base_id}
        world.step_until_settled()
        return state

    def oracle(self, world: World, state: TaskState) -> Action | None:
        """Pick a random top point of the dragged object; place its centre on the base's."""
        base = world.pose(state.placeholders["base_obj"])[0]
        return move_to(world, state.placeholders["dragged_obj"], (base[0], base[1]), state.rng)

    def success(self, world: World, state: TaskState) -> bool:
        dragged = world.pose(state.placeholders["dragged_obj"])[0]
        base = world.pose(state.placeholders["base_obj"])[0]
        return bool(np.hypot(dragged[0] - base[0], dragged[1] - base[1]) <= VIMA_TOLERANCE)


TASK = VisualManipulation
