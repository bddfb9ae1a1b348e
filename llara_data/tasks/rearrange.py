"""VIMA's rearrange: "Rearrange to this {scene}."

The scene image shows the dragged objects (one to three, as VIMA draws: 40 %, 40 %, 20 %)
at their goal poses. With a single dragged object, one distractor shares the table, and
half the time (VIMA's conflict rate) it stands on that object's goal, so the oracle first
moves it out of the way. Success: every dragged object within 0.1 m of its goal position
(VIMA checks positions only) and no distractor on a goal. The oracle also turns each object
to its goal yaw, so the demonstration looks like the scene. Failure: a dragged object left
the workspace, or a distractor was moved onto a goal it did not start on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from llara_data.episode import Action, ObjectInfo
from llara_data.sim.poses import Pose, quaternion_yaw, wrap_angle, yaw_quaternion
from llara_data.sim.shapes import DRAGGED, get_shape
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
)

GAP = 0.01  # metres between the footprint circles of any two spots
CLEAR = 0.02  # metres beyond the position tolerance that a spot keeps from a goal it is not


@dataclass
class RearrangeState(TaskState):
    """The goal of each dragged object (also the scene), and where everything started."""

    dragged: list[int] = field(default_factory=list)
    distractors: list[int] = field(default_factory=list)
    goals: dict[int, Pose] = field(default_factory=dict)
    starts: dict[int, Pose] = field(default_factory=dict)


def _xy(pose: Pose) -> np.ndarray:
    return np.array(pose[0][:2])


def at_pose(world: World, oid: int, pose: Pose, tolerance: float) -> bool:
    """Whether the object stands within `tolerance` (x, y) of a pose; VIMA ignores yaw here."""
    return bool(np.linalg.norm(np.array(world.pose(oid)[0][:2]) - _xy(pose)) <= tolerance)


def turn_to(world: World, oid: int, pose: Pose) -> float:
    """The smallest yaw change that makes the object look as turned as `pose`."""
    period = world.objects[oid].shape.symmetry
    if period == 0:
        return 0.0
    return wrap_angle(quaternion_yaw(pose[1]) - quaternion_yaw(world.pose(oid)[1]), period)


class Rearrange(Task):
    """Move the dragged objects to the poses of the scene image."""

    name: ClassVar[str] = "rearrange"
    prompt_template: ClassVar[str] = "Rearrange to this {scene}."
    max_steps: ClassVar[int] = 5  # at most three objects, or one object and a distractor to clear
    dragged_counts: ClassVar[tuple[tuple[int, float], ...]] = ((1, 0.4), (2, 0.4), (3, 0.2))
    conflict_rate: ClassVar[float] = 0.5

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> RearrangeState:
        textures, _ = partition_textures(partition)
        shapes = partition_shapes(partition, KIT_SHAPES)
        counts, weights = zip(*self.dragged_counts, strict=True)
        n = int(rng.choice(counts, p=weights))
        pairs = [(s, t) for s in shapes for t in textures]
        dragged = [pairs[int(i)] for i in rng.choice(len(pairs), size=n, replace=False)]
        others: list[tuple[str, str]] = []
        if n == 1:
            others = [(choose(rng, [s for s in shapes if s != dragged[0][0]]), choose(rng, textures))]
        conflict = bool(others) and rng.random() < self.conflict_rate
        radii = [get_shape(s).footprint_radius for s, _ in dragged]
        if conflict:  # the distractor will stand on the goal: keep room for the larger of the two
            radii[0] = max(radii[0], get_shape(others[0][0]).footprint_radius)

        goals: list[tuple[float, float, float]] = []
        for r in radii:
            goals.append((*free_spot(rng, r, [(x, y, r + q + GAP) for x, y, q in goals]), r))
        starts: list[tuple[float, float, float]] = []
        for i, r in enumerate(radii):
            # apart from every goal, and from its own by more than the tolerance (not solved already)
            taken = [(x, y, r + q + GAP) for x, y, q in goals + starts]
            taken[i] = (*taken[i][:2], max(taken[i][2], VIMA_TOLERANCE + CLEAR))
            starts.append((*free_spot(rng, r, taken), r))
        for shape, _ in others:
            r = get_shape(shape).footprint_radius
            if conflict:
                starts.append(goals[0])
            else:
                taken = [(x, y, max(r + q + GAP, VIMA_TOLERANCE + CLEAR)) for x, y, q in goals]
                starts.append((*free_spot(rng, r, taken + [(x, y, r + q + GAP) for x, y, q in starts]), r))

        state = self.new_state(rng)
        for k, ((shape, texture), (x, y, _)) in enumerate(zip(dragged + others, starts, strict=True)):
            role = DRAGGED if k < n else "distractor"
            oid = world.add_object(shape, texture, (x, y), float(rng.uniform(0, 2 * np.pi)))
            state.objects.append(ObjectInfo(oid, f"{texture} {shape}", shape, texture, role))
            (state.dragged if k < n else state.distractors).append(oid)
        world.step_until_settled()
        for oid, (shape, _), (x, y, _) in zip(state.dragged, dragged, goals, strict=True):
            state.goals[oid] = ((x, y, get_shape(shape).size[2] / 2), yaw_quaternion(float(rng.uniform(0, 2 * np.pi))))
        state.starts = world.poses()
        state.scenes = {"scene": dict(state.goals)}
        return state

    def new_state(self, rng: np.random.Generator) -> RearrangeState:
        """The state this task keeps (a subclass may keep more)."""
        return RearrangeState(rng=rng)

    def arranged(self, world: World, state: RearrangeState) -> bool:
        """Every dragged object at its goal and no distractor on any goal."""
        return all(at_pose(world, oid, state.goals[oid], VIMA_TOLERANCE) for oid in state.dragged) and not any(
            at_pose(world, d, goal, VIMA_TOLERANCE) for d in state.distractors for goal in state.goals.values()
        )

    def oracle(self, world: World, state: RearrangeState) -> Action | None:
        return self.arrange_step(world, state)

    def arrange_step(self, world: World, state: RearrangeState) -> Action | None:
        """Clear a distractor off a goal, else bring the first misplaced object to its goal."""
        for d in state.distractors:
            if any(at_pose(world, d, goal, VIMA_TOLERANCE) for goal in state.goals.values()):
                return move_to(world, d, self.clear_spot(world, state, d), state.rng)
        for oid in state.dragged:
            goal = state.goals[oid]
            if not at_pose(world, oid, goal, VIMA_TOLERANCE):
                return move_to(world, oid, goal[0][:2], state.rng, yaw_change=turn_to(world, oid, goal))
        return None

    def clear_spot(self, world: World, state: RearrangeState, oid: int) -> tuple[float, float]:
        """A free spot for an object, clear of every other object and of every goal."""
        r = world.objects[oid].shape.footprint_radius
        radius = {o: placed.shape.footprint_radius for o, placed in world.objects.items()}
        taken = [(*world.pose(o)[0][:2], r + radius[o] + GAP) for o in world.objects if o != oid]
        taken += [(*_xy(g), max(r + radius[o] + GAP, VIMA_TOLERANCE + CLEAR)) for o, g in state.goals.items()]
        return free_spot(state.rng, r, taken)

    def success(self, world: World, state: RearrangeState) -> bool:
        return self.arranged(world, state)

    def failure(self, world: World, state: RearrangeState) -> str | None:
        if not all(in_workspace(world.pose(oid)[0]) for oid in state.dragged):
            return "a dragged object left the workspace"
        for d in state.distractors:
            for goal in state.goals.values():
                started_there = np.linalg.norm(_xy(state.starts[d]) - _xy(goal)) <= VIMA_TOLERANCE
                if at_pose(world, d, goal, VIMA_TOLERANCE) and not started_there:
                    return "a distractor was moved onto a goal"
        return None


TASK = Rearrange
