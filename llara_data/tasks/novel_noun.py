"""VIMA's novel_noun: "This is a dax {dragged_obj_1}. This is a zup {base_obj}. Put a dax
into a zup."

Two made-up nouns are bound to the objects shown in the two images (in shuffled order);
the instruction then names them by the words alone. One base, one dragged object and one
distractor whose shape is neither of theirs (a dragged or a base shape, either texture
set), as VIMA draws it.

The module also holds what the put-into-the-base tasks share (novel_adj,
novel_adj_and_noun, same_shape, same_texture): `PutInto`, whose oracle, success and
failure follow the objects' roles.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from llara_data.episode import Action
from llara_data.sim.shapes import BASE, DRAGGED
from llara_data.sim.world import World
from llara_data.tasks.base import (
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
from llara_data.tasks.visual_manipulation import VisualManipulation

NOUNS = ("dax", "blicket", "wug", "zup")  # VIMA's novel nouns
DISTRACTOR = "distractor"
LAYOUT_ATTEMPTS = 20  # fresh layouts `place_all` draws before giving up


def ids_of(state: TaskState, role: str) -> list[int]:
    """The ids of the episode's objects with this role, in the order they were added."""
    return [o.object_id for o in state.objects if o.role == role]


def centre_distance(world: World, a: int, b: int) -> float:
    """Distance (x, y) between two objects' centres."""
    (ax, ay, _), _ = world.pose(a)
    (bx, by, _), _ = world.pose(b)
    return float(np.hypot(ax - bx, ay - by))


def random_yaw(rng: np.random.Generator) -> float:
    """A heading drawn uniformly, as VIMA turns every dragged object it places."""
    return float(rng.uniform(0, 2 * np.pi))


def place_all(world: World, state: TaskState, specs: list[tuple[str, str, str, float]]) -> list[int]:
    """`place_objects`, drawing a fresh layout when one gets stuck: with several bases
    among the objects, the first ones can leave no room for the last."""
    for _ in range(LAYOUT_ATTEMPTS - 1):
        try:
            return place_objects(world, state, specs)
        except RuntimeError:
            continue
    return place_objects(world, state, specs)


class PutInto(Task):
    """Tasks whose goal is every "dragged" object inside the one "base" object, with the
    "distractor" objects kept out of it; the prompt says which objects those are."""

    max_steps: ClassVar[int] = 3

    def _inside(self, world: World, state: TaskState, oid: int) -> bool:
        return centre_distance(world, oid, ids_of(state, BASE)[0]) <= VIMA_TOLERANCE

    def oracle(self, world: World, state: TaskState) -> Action | None:
        """Put the first dragged object that is not in the base yet onto the base's centre
        (a second one lands on the first, as VIMA's oracle stacks them)."""
        base = ids_of(state, BASE)[0]
        for oid in ids_of(state, DRAGGED):
            if not self._inside(world, state, oid):
                (x, y, _), _ = world.pose(base)
                return move_to(world, oid, (x, y), state.rng)
        return None

    def success(self, world: World, state: TaskState) -> bool:
        return all(self._inside(world, state, oid) for oid in ids_of(state, DRAGGED))

    def failure(self, world: World, state: TaskState) -> str | None:
        for oid in ids_of(state, DRAGGED):
            if not in_workspace(world.pose(oid)[0]):
                return f"object {oid} left the workspace"
        for oid in ids_of(state, DISTRACTOR):
            if self._inside(world, state, oid):
                return f"distractor {oid} was put into the base"
        return None


def noun_prompt(rng: np.random.Generator, dragged: str, base: str) -> tuple[str, str, str]:
    """(dragged noun, base noun, the two definitions in shuffled order) for the image
    placeholders `dragged` and `base`, e.g. "This is a dax {dragged_obj}."."""
    dragged_noun, base_noun = (NOUNS[int(i)] for i in rng.choice(len(NOUNS), size=2, replace=False))
    definitions = [f"This is a {dragged_noun} {{{dragged}}}.", f"This is a {base_noun} {{{base}}}."]
    order = rng.permutation(2)
    return dragged_noun, base_noun, " ".join(definitions[int(i)] for i in order)


def geometric_distractors(
    rng: np.random.Generator, partition: str, exclude: tuple[str, ...], count: int
) -> list[tuple[str, str, str, float]]:
    """`count` distractor specs whose shapes are none of `exclude`: any dragged or base
    shape of the task family, in either texture set of the partition (VIMA's geometric
    distractors)."""
    dragged_textures, base_textures = partition_textures(partition)
    shapes = [
        s
        for s in partition_shapes(partition, VisualManipulation.dragged_shapes + VisualManipulation.base_shapes)
        if s not in exclude
    ]
    textures = list(dict.fromkeys(dragged_textures + base_textures))
    return [(choose(rng, shapes), choose(rng, textures), DISTRACTOR, random_yaw(rng)) for _ in range(count)]


class NovelNoun(PutInto):
    """Ground two new nouns in their images, then follow an instruction that uses only them."""

    name: ClassVar[str] = "novel_noun"
    prompt_template: ClassVar[str] = (
        "This is a {noun_dragged} {dragged_obj_1}. This is a {noun_base} {base_obj}. Put a {noun_dragged} into a {noun_base}."
    )
    base_shapes: ClassVar[tuple[str, ...]] = VisualManipulation.base_shapes
    dragged_shapes: ClassVar[tuple[str, ...]] = VisualManipulation.dragged_shapes

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> TaskState:
        dragged_textures, base_textures = partition_textures(partition)
        state = TaskState(rng=rng)
        base = (choose(rng, partition_shapes(partition, self.base_shapes)), choose(rng, base_textures))
        dragged = (choose(rng, partition_shapes(partition, self.dragged_shapes)), choose(rng, dragged_textures))
        specs = [(*base, BASE, 0.0), (*dragged, DRAGGED, random_yaw(rng))]
        specs += geometric_distractors(rng, partition, (base[0], dragged[0]), 1)
        base_id, dragged_id, _ = place_all(world, state, specs)
        state.placeholders = {"dragged_obj_1": dragged_id, "base_obj": base_id}
        dragged_noun, base_noun, definitions = noun_prompt(rng, "dragged_obj_1", "base_obj")
        state.prompt = f"{definitions} Put a {dragged_noun} into a {base_noun}."
        world.step_until_settled()
        return state


TASK = NovelNoun
