"""VIMA's pick_in_order_then_restore: "Put {dragged_obj} into {base_obj_1} then {base_obj_2}.
Finally restore it into its original container."

As VIMA lays it out: six bases of one shape (six textures) on a 2 x 3 grid; the dragged
object starts in one of them (its original container), two others are the targets and
the remaining three are empty distractor bases. All placeholders are object images. The
goals come in order: base_obj_1, base_obj_2, then the original container; a goal counts
when the object's centre is within 0.05 m of that base's centre (VIMA checks positions
only). Success: all three reached in order. Failure: the object reached a later target
before an earlier one (coming back to its original container early is no failure, as in
VIMA), or it left the workspace.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from llara_data.episode import Action, ObjectInfo
from llara_data.sim.shapes import BASE, DRAGGED
from llara_data.sim.world import World
from llara_data.tasks.base import (
    KIT_SHAPES,
    Task,
    TaskState,
    choose,
    in_workspace,
    move_to,
    partition_shapes,
    partition_textures,
)

GRID_X = (0.375, 0.625)  # metres: VIMA's two rows, a quarter of the table from each edge
GRID_Y = (-0.25, 0.0, 0.25)  # VIMA's three columns
TARGETS = 2


@dataclass
class OrderState(TaskState):
    """The goals in order (base ids, the original container last) and how many of them
    the object has reached so far; `out_of_order` once it skipped ahead."""

    goals: list[int] = field(default_factory=list)
    reached: int = 0
    out_of_order: bool = False


class PickInOrderThenRestore(Task):
    """Visit two bases in order with one object, then bring it back where it started."""

    name: ClassVar[str] = "pick_in_order_then_restore"
    prompt_template: ClassVar[str] = (
        "Put {dragged_obj} into {base_obj_1} then {base_obj_2}. Finally restore it into its original container."
    )
    max_steps: ClassVar[int] = TARGETS + 1 + 2
    base_shapes: ClassVar[tuple[str, ...]] = ("bowl", "frame", "square", "container", "pallet")
    dragged_shapes: ClassVar[tuple[str, ...]] = tuple(s for s in KIT_SHAPES if s != "block")
    position_tolerance: ClassVar[float] = 0.05

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> OrderState:
        dragged_textures, base_textures = partition_textures(partition)
        state = OrderState(rng=rng)
        base_shape = choose(rng, partition_shapes(partition, self.base_shapes))
        cells = [(x, y) for x in GRID_X for y in GRID_Y]
        order = rng.permutation(len(cells))
        textures = rng.choice(len(base_textures), size=len(cells), replace=False)
        bases = []
        for cell, k in zip(order, textures, strict=True):
            texture = base_textures[int(k)]
            oid = world.add_object(base_shape, texture, cells[int(cell)])
            state.objects.append(ObjectInfo(oid, f"{texture} {base_shape}", base_shape, texture, BASE))
            bases.append(oid)
        original, *targets = bases[: TARGETS + 1]
        shape, texture = choose(rng, partition_shapes(partition, self.dragged_shapes)), choose(rng, dragged_textures)
        x, y, _ = world.pose(original)[0]
        _, floor = world.first_hit_below(x, y)
        dragged = world.add_object(shape, texture, (x, y), z=floor)
        state.objects.append(ObjectInfo(dragged, f"{texture} {shape}", shape, texture, DRAGGED))
        world.step_until_settled()
        state.goals = [*targets, original]
        state.placeholders = {"dragged_obj": dragged, **{f"base_obj_{k}": oid for k, oid in enumerate(targets, start=1)}}
        return state

    def oracle(self, world: World, state: OrderState) -> Action | None:
        """Carry the object to the centre of the next goal."""
        self._track(world, state)
        if state.reached >= len(state.goals):
            return None
        target = world.pose(state.goals[state.reached])[0]
        return move_to(world, state.placeholders["dragged_obj"], (target[0], target[1]), state.rng)

    def success(self, world: World, state: OrderState) -> bool:
        self._track(world, state)
        return not state.out_of_order and state.reached == len(state.goals)

    def failure(self, world: World, state: OrderState) -> str | None:
        self._track(world, state)
        if state.out_of_order:
            return "the object went to a later base before an earlier one"
        if not in_workspace(world.pose(state.placeholders["dragged_obj"])[0]):
            return "the dragged object left the workspace"
        return None

    def _at(self, world: World, state: OrderState) -> int | None:
        """The goal base the object is in now (centre within the tolerance), if any."""
        x, y, _ = world.pose(state.placeholders["dragged_obj"])[0]
        for base in state.goals:
            bx, by, _ = world.pose(base)[0]
            if np.hypot(x - bx, y - by) <= self.position_tolerance:
                return base
        return None

    def _track(self, world: World, state: OrderState) -> None:
        """Count the next goal once the object is in it, and note a skip ahead; calling it
        again on the same world changes nothing, so every check may call it."""
        if state.out_of_order or state.reached >= len(state.goals):
            return
        at = self._at(world, state)
        if at == state.goals[state.reached]:
            state.reached += 1
        elif at in state.goals[state.reached + 1 : -1]:
            state.out_of_order = True


TASK = PickInOrderThenRestore
