"""VIMA's rotate: "Rotate the {dragged_obj} {angle} degrees."

The dragged object is shown as an object image; the angle (30 to 150 in steps of 30,
clockwise, as VIMA draws it) is a word in the prompt. One distractor of another texture
shares the table. Success: the object's yaw is within 15 degrees of its start yaw turned
clockwise by the angle, modulo the shape's symmetry, and it stayed within 0.1 m of where
it was. Only shapes for which every such turn is visible take part: a period of 2 pi (no
symmetry: letters, heart, L-shaped block) or pi (cross, diamond); a block (pi/2) turned by
90 degrees, say, would look unmoved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from llara_data.episode import Action
from llara_data.sim.poses import quaternion_yaw, wrap_angle, yaw_error
from llara_data.sim.shapes import DRAGGED, SHAPES
from llara_data.sim.world import World
from llara_data.tasks.base import (
    KIT_SHAPES,
    VIMA_TOLERANCE,
    Task,
    TaskState,
    choose,
    in_workspace,
    move_to,
    partition_shapes,
    partition_textures,
    place_objects,
)

ANGLES = (30, 60, 90, 120, 150)  # degrees clockwise, VIMA's choices
ROTATION_TOLERANCE = math.radians(15)


def _visible_under_every_angle(shape: str) -> bool:
    """Whether each of ANGLES leaves the shape looking turned (beyond the tolerance)."""
    period = SHAPES[shape].symmetry
    return period > 0 and all(yaw_error(math.radians(a), 0.0, period) > ROTATION_TOLERANCE for a in ANGLES)


@dataclass
class RotateState(TaskState):
    """Where the dragged object started and the yaw it must reach."""

    start: tuple[float, float] = (0.0, 0.0)
    target_yaw: float = 0.0
    angle: int = 0


class Rotate(Task):
    """Turn one object clockwise in place by the angle of the prompt."""

    name: ClassVar[str] = "rotate"
    prompt_template: ClassVar[str] = "Rotate the {dragged_obj} {angle} degrees."
    max_steps: ClassVar[int] = 3
    dragged_shapes: ClassVar[tuple[str, ...]] = tuple(s for s in KIT_SHAPES if _visible_under_every_angle(s))
    distractor_shapes: ClassVar[tuple[str, ...]] = KIT_SHAPES

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> RotateState:
        textures, _ = partition_textures(partition)
        state = RotateState(rng=rng)
        dragged = (choose(rng, partition_shapes(partition, self.dragged_shapes)), choose(rng, textures))
        other = (
            choose(rng, partition_shapes(partition, self.distractor_shapes)),
            choose(rng, [t for t in textures if t != dragged[1]]),
        )
        specs = [(*dragged, DRAGGED, float(rng.uniform(0, 2 * np.pi))), (*other, "distractor", float(rng.uniform(0, 2 * np.pi)))]
        dragged_id, _ = place_objects(world, state, specs, margin=0.02)
        world.step_until_settled()
        state.angle = choose(rng, ANGLES)
        (x, y, _), orientation = world.pose(dragged_id)
        state.start = (x, y)
        state.target_yaw = quaternion_yaw(orientation) - math.radians(state.angle)
        state.placeholders = {"dragged_obj": dragged_id}
        state.prompt = self.prompt_template.replace("{angle}", str(state.angle))
        return state

    def oracle(self, world: World, state: RotateState) -> Action | None:
        """Pick the object and put it back where it started, turned to the target yaw: the
        prompt's clockwise turn at first, the shortest correction on a second try."""
        oid = state.placeholders["dragged_obj"]
        turn = wrap_angle(state.target_yaw - quaternion_yaw(world.pose(oid)[1]))
        return move_to(world, oid, state.start, state.rng, yaw_change=turn)

    def success(self, world: World, state: RotateState) -> bool:
        oid = state.placeholders["dragged_obj"]
        (x, y, _), orientation = world.pose(oid)
        period = world.objects[oid].shape.symmetry
        placed = np.hypot(x - state.start[0], y - state.start[1]) <= VIMA_TOLERANCE
        return bool(placed and yaw_error(quaternion_yaw(orientation), state.target_yaw, period) <= ROTATION_TOLERANCE)

    def failure(self, world: World, state: RotateState) -> str | None:
        oid = state.placeholders["dragged_obj"]
        if not in_workspace(world.pose(oid)[0]):
            return "the dragged object left the workspace"
        for other in world.objects:
            x, y, _ = world.pose(other)[0]
            if other != oid and np.hypot(x - state.start[0], y - state.start[1]) <= VIMA_TOLERANCE:
                return "a distractor was moved onto the target"
        return None


TASK = Rotate
