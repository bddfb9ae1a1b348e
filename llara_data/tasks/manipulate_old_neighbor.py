"""VIMA's manipulate_old_neighbor: "First put {dragged_obj} into {base_obj} then put the
object that was previously at its {direction} into the same {base_obj}."

As VIMA lays it out: a 3 x 2 array of cells (three rows along x, two columns along y)
beside one base; five cells hold objects of distinct (shape, texture), one stays empty.
The neighbour is the object in the cell next to the dragged object's in the prompt's
direction, so after the first step the policy must remember where the dragged object
was. Directions are in image terms, as in VIMA: north is up in both camera images (-x,
away from the front camera), south down (+x), west left (-y), east right (+y). The base
stands on the right of the array, as in VIMA, or (mirrored, half the time) on its left.

Success: both objects within 0.1 m of the base centre. Failure: the neighbour went in
first, a distractor was moved into the base, or either target left the workspace.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from llara_data.episode import Action, ObjectInfo
from llara_data.sim.shapes import BASE, DRAGGED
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
)

ROWS_X = (0.375, 0.5, 0.625)  # metres: VIMA's rows, the table's depth split in four
COLUMNS_Y = (-0.25, 0.0)  # VIMA's columns, the table's width split in four; the base at 0.25
BASE_Y = 0.25
DIRECTIONS = {"north": (-1, 0), "south": (1, 0), "west": (0, -1), "east": (0, 1)}  # (row, column) steps
EMPTY_CELLS = 1


@dataclass
class NeighborState(TaskState):
    """The object to move second (the dragged object's old neighbour) and the others."""

    neighbor: int = 0
    distractors: tuple[int, ...] = ()


class ManipulateOldNeighbor(Task):
    """Put one object into the base, then the one that stood next to it."""

    name: ClassVar[str] = "manipulate_old_neighbor"
    prompt_template: ClassVar[str] = (
        "First put {dragged_obj} into {base_obj} then put the object that was previously at its {direction} "
        "into the same {base_obj}."
    )
    max_steps: ClassVar[int] = 4
    base_shapes: ClassVar[tuple[str, ...]] = ("pan", "bowl", "frame", "square", "container", "pallet")
    dragged_shapes: ClassVar[tuple[str, ...]] = KIT_SHAPES

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> NeighborState:
        dragged_textures, base_textures = partition_textures(partition)
        state = NeighborState(rng=rng)
        mirror = -1.0 if rng.random() < 0.5 else 1.0  # the base on the right (1) or the left (-1)
        columns = COLUMNS_Y if mirror > 0 else tuple(-y for y in reversed(COLUMNS_Y))
        cells = [(r, c) for r in range(len(ROWS_X)) for c in range(len(columns))]
        dragged_cell = cells[int(rng.integers(len(cells)))]
        options = [
            (word, (dragged_cell[0] + dr, dragged_cell[1] + dc))
            for word, (dr, dc) in DIRECTIONS.items()
            if (dragged_cell[0] + dr, dragged_cell[1] + dc) in cells
        ]
        direction, neighbor_cell = choose(rng, options)
        others = [c for c in cells if c not in (dragged_cell, neighbor_cell)]
        empty = {others[int(i)] for i in rng.choice(len(others), size=EMPTY_CELLS, replace=False)}
        filled = [dragged_cell, neighbor_cell, *(c for c in others if c not in empty)]
        shapes = partition_shapes(partition, self.dragged_shapes)
        combos = [(s, t) for s in shapes for t in dragged_textures]
        picks = rng.choice(len(combos), size=len(filled), replace=False)
        base_shape, base_texture = choose(rng, partition_shapes(partition, self.base_shapes)), choose(rng, base_textures)
        base = world.add_object(base_shape, base_texture, (ROWS_X[1], mirror * BASE_Y))
        state.objects.append(ObjectInfo(base, f"{base_texture} {base_shape}", base_shape, base_texture, BASE))
        ids = []
        for k, ((row, column), pick) in enumerate(zip(filled, picks, strict=True)):
            shape, texture = combos[int(pick)]
            oid = world.add_object(shape, texture, (ROWS_X[row], columns[column]))
            state.objects.append(ObjectInfo(oid, f"{texture} {shape}", shape, texture, DRAGGED if k < 2 else "distractor"))
            ids.append(oid)
        world.step_until_settled()
        dragged, state.neighbor, *distractors = ids
        state.distractors = tuple(distractors)
        state.placeholders = {"dragged_obj": dragged, "base_obj": base}
        state.prompt = self.prompt_template.replace("{direction}", direction)
        return state

    def oracle(self, world: World, state: NeighborState) -> Action | None:
        """The dragged object onto the base centre, then its old neighbour on top of it."""
        base = world.pose(state.placeholders["base_obj"])[0]
        first = state.placeholders["dragged_obj"]
        oid = state.neighbor if self._in_base(world, state, first) else first
        return move_to(world, oid, (base[0], base[1]), state.rng)

    def success(self, world: World, state: NeighborState) -> bool:
        return self._in_base(world, state, state.placeholders["dragged_obj"]) and self._in_base(world, state, state.neighbor)

    def failure(self, world: World, state: NeighborState) -> str | None:
        if self._in_base(world, state, state.neighbor) and not self._in_base(world, state, state.placeholders["dragged_obj"]):
            return "the old neighbour went into the base before the dragged object"
        if any(self._in_base(world, state, oid) for oid in state.distractors):
            return "a distractor was moved into the base"
        if not all(in_workspace(world.pose(oid)[0]) for oid in (state.placeholders["dragged_obj"], state.neighbor)):
            return "a target left the workspace"
        return None

    def _in_base(self, world: World, state: NeighborState, oid: int) -> bool:
        x, y, _ = world.pose(oid)[0]
        bx, by, _ = world.pose(state.placeholders["base_obj"])[0]
        return bool(np.hypot(x - bx, y - by) <= VIMA_TOLERANCE)


TASK = ManipulateOldNeighbor
