"""VIMA's follow_order: "Stack objects in this order {frame_0} {frame_1} {frame_2}."

Three objects of one shape in three textures stand in a row across the table (x 0.5 m,
y -0.25, 0 and 0.25 m, unturned), with one distractor of another shape elsewhere. The
frames are scene images of the row before and after each of two moves, each taking the
top object of one place onto another place (VIMA's random sequence of stacking moves).
Success: each move's object reached its place (within 0.1 m in x, y, as VIMA checks), in
the order shown. The order is kept in the state (`SequenceState`), which `follow_motion`
shares: a move that reaches the next goal counts; one that moves something anywhere else
breaks the order, the failure VIMA declares when a step makes no progress.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from llara_data.episode import Action, ObjectInfo
from llara_data.sim.poses import IDENTITY, Pose, quaternion_yaw, wrap_angle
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

ROW = ((0.5, -0.25), (0.5, 0.0), (0.5, 0.25))  # VIMA's places: the table split evenly along y
GAP = 0.01  # metres between footprint circles
MOVED = 0.02  # metres an object must shift for a check to count it as moved


@dataclass
class SequenceState(TaskState):
    """Goals to reach one after another: (object id, x, y) each; how many are reached; where
    every object stood at the last check; and whether a move broke the order."""

    sequence: list[tuple[int, float, float]] = field(default_factory=list)
    reached: int = 0
    seen: dict[int, tuple[float, float]] = field(default_factory=dict)
    broken: bool = False


def _positions(world: World) -> dict[int, tuple[float, float]]:
    return {oid: pose[0][:2] for oid, pose in world.poses().items()}


def start_sequence(world: World, state: SequenceState, sequence: list[tuple[int, float, float]]) -> None:
    """Set the goals and remember where everything stands now."""
    state.sequence = sequence
    state.seen = _positions(world)


def advance(world: World, state: SequenceState) -> None:
    """Count the next goal as reached if it holds now; else, if anything moved since the
    last check, the order is broken. Idempotent: a check that sees no change changes nothing."""
    now = _positions(world)
    if state.reached < len(state.sequence) and not state.broken:
        oid, x, y = state.sequence[state.reached]
        if np.hypot(now[oid][0] - x, now[oid][1] - y) <= VIMA_TOLERANCE:
            state.reached += 1
        elif any(np.hypot(now[o][0] - p[0], now[o][1] - p[1]) > MOVED for o, p in state.seen.items()):
            state.broken = True
    state.seen = now


def next_move(world: World, state: SequenceState) -> Action | None:
    """The pick_place that reaches the next goal, its object turned back to yaw 0 (as the
    frames show it); None when every goal is reached."""
    advance(world, state)
    if state.reached == len(state.sequence):
        return None
    oid, x, y = state.sequence[state.reached]
    period = world.objects[oid].shape.symmetry
    turn = wrap_angle(-quaternion_yaw(world.pose(oid)[1]), period) if period else 0.0
    return move_to(world, oid, (x, y), state.rng, yaw_change=turn)


def sequence_failure(world: World, state: SequenceState) -> str | None:
    """A goal object left the workspace, or a move broke the order."""
    advance(world, state)
    if not all(in_workspace(world.pose(oid)[0]) for oid, _, _ in state.sequence):
        return "an object left the workspace"
    return "an object was moved out of the shown order" if state.broken else None


class FollowOrder(Task):
    """Make the two stacking moves that the frames show, in their order."""

    name: ClassVar[str] = "follow_order"
    prompt_template: ClassVar[str] = "Stack objects in this order {frame_0} {frame_1} {frame_2}."
    max_steps: ClassVar[int] = 4
    shapes: ClassVar[tuple[str, ...]] = KIT_SHAPES

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> SequenceState:
        textures, _ = partition_textures(partition)
        shapes = partition_shapes(partition, self.shapes)
        shape = choose(rng, shapes)
        looks = [textures[int(i)] for i in rng.choice(len(textures), size=len(ROW), replace=False)]
        state = SequenceState(rng=rng)
        row = []
        for texture, (x, y) in zip(looks, ROW, strict=True):
            row.append(world.add_object(shape, texture, (x, y), 0.0))
            state.objects.append(ObjectInfo(row[-1], f"{texture} {shape}", shape, texture, DRAGGED))
        other = (choose(rng, [s for s in shapes if s != shape]), choose(rng, textures))
        r, q = get_shape(other[0]).footprint_radius, get_shape(shape).footprint_radius
        spot = free_spot(rng, r, [(x, y, r + q + GAP) for x, y in ROW])
        oid = world.add_object(*other, spot, float(rng.uniform(0, 2 * np.pi)))
        state.objects.append(ObjectInfo(oid, f"{other[1]} {other[0]}", other[0], other[1], "distractor"))
        world.step_until_settled()

        stacks = [[o] for o in row]
        first = [(i, j) for i in range(3) for j in range(3) if i != j]
        moves = [choose(rng, first)]
        stacks_after = [list(s) for s in stacks]
        stacks_after[moves[0][1]].append(stacks_after[moves[0][0]].pop())
        moves.append(choose(rng, [(i, j) for i, j in first if stacks_after[i]]))
        frames: list[dict[int, Pose]] = [{o: world.pose(o) for o in row}]
        height = get_shape(shape).size[2]
        sequence = []
        for i, j in moves:
            moved = stacks[i].pop()
            x, y = ROW[j]
            frame = dict(frames[-1])
            frame[moved] = ((x, y, height * (len(stacks[j]) + 0.5)), IDENTITY)
            stacks[j].append(moved)
            frames.append(frame)
            sequence.append((moved, x, y))
        state.scenes = {f"frame_{k}": frame for k, frame in enumerate(frames)}
        start_sequence(world, state, sequence)
        return state

    def oracle(self, world: World, state: SequenceState) -> Action | None:
        return next_move(world, state)

    def success(self, world: World, state: SequenceState) -> bool:
        advance(world, state)
        return state.reached == len(state.sequence)

    def failure(self, world: World, state: SequenceState) -> str | None:
        return sequence_failure(world, state)


TASK = FollowOrder
