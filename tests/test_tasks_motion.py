"""The sweep and memory tasks: sweep_without_exceeding, sweep_without_touching,
manipulate_old_neighbor and pick_in_order_then_restore.

Each oracle solves its episodes directly and through LLaRA text (`policy.through_text`);
success and failure hold where they should on layouts changed by hand; directions mean
what the images show; and the inbc task text names every prompt image.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from llara_data.datasets.bc import PolicyState, name_reference, task_text
from llara_data.policy.text_action import solved_through_text
from llara_data.sim.poses import IDENTITY, yaw_quaternion
from llara_data.sim.world import World
from llara_data.tasks import TASKS, Task, TaskState, make_task
from llara_data.tasks.episode_loop import episode_rng, simulate_episode
from llara_data.tasks.sweep_geometry import INSIDE, RADIUS

MOTION_TASKS = ("sweep_without_exceeding", "sweep_without_touching", "manipulate_old_neighbor", "pick_in_order_then_restore")
CASES = [(name, level) for name in MOTION_TASKS for level in TASKS[name].levels]
SEEDS = range(6)
BLOCK_Z = 0.015  # a small block's centre height, resting on the table


@pytest.mark.parametrize(("name", "partition"), CASES)
def test_oracle_solves_directly_and_through_text(name: str, partition: str) -> None:
    direct = [s for s in SEEDS if simulate_episode(name, s, partition).success]
    text = [s for s in SEEDS if solved_through_text(name, s, partition)]
    assert len(direct) >= len(SEEDS) - 1, direct
    assert len(text) >= len(SEEDS) - 1, text


def test_levels_and_tools() -> None:
    assert TASKS["sweep_without_touching"].levels == ("L4",)
    assert TASKS["sweep_without_exceeding"].levels == ("L1", "L2", "L3")
    assert {TASKS[n].end_effector for n in MOTION_TASKS[:2]} == {"spatula"}
    assert {TASKS[n].end_effector for n in MOTION_TASKS[2:]} == {"suction"}


def test_same_seed_same_episode() -> None:
    a, b = (simulate_episode("sweep_without_touching", 3, "L4") for _ in range(2))
    assert a.prompt == b.prompt and a.actions == b.actions
    assert np.array_equal(a.observations[-1].views["front"].rgb, b.observations[-1].views["front"].rgb)


@contextmanager
def episode(name: str, seed: int = 0, partition: str = "L1") -> Iterator[tuple[World, Task, TaskState]]:
    task = make_task(name)
    with World() as world:
        yield world, task, task.reset(world, episode_rng(name, partition, seed), partition)


def test_inbc_task_text_names_every_prompt_image() -> None:
    for name in MOTION_TASKS:
        ep = simulate_episode(name, 1, TASKS[name].levels[0])
        objects = {o.object_id: {"name": o.name} for o in ep.objects}
        assets = {k: {"kind": a.kind, "object_ids": a.object_ids} for k, a in ep.prompt_assets.items()}
        text = task_text(PolicyState(ep.prompt, objects, assets, {}, []), name_reference)
        assert "{" not in text and text.count("<p>") == len(re.findall(r"\{\w+\}", ep.prompt)), text


# ----- sweeps --------------------------------------------------------------------------


def put_block(world: World, state: TaskState, oid: int, a: float, b: float) -> None:
    """Set a block down square in the bounds frame at (a, b)."""
    x, y = state.frame.to_world(np.array([a, b]))
    world.set_pose(oid, (float(x), float(y), BLOCK_Z), yaw_quaternion(state.frame.yaw))


def sweep_episode(name: str, blocks: int) -> tuple[World, Task, TaskState]:
    """The first seed whose episode has at least `blocks` swept blocks."""
    for seed in range(50):
        world = World()
        task = make_task(name)
        state = task.reset(world, episode_rng(name, TASKS[name].levels[0], seed), TASKS[name].levels[0])
        if len(state.swept) >= blocks:
            return world, task, state
        world.close()
    raise AssertionError(f"no {name} episode with {blocks} blocks")


def test_sweep_counts_exactly_and_keeps_distractors_out() -> None:
    world, task, state = sweep_episode("sweep_without_exceeding", 2)  # both sweeps share these checks
    with world:
        zone = state.zone
        mid = (zone.lo[0] + zone.hi[0]) / 2
        state.count = 1
        put_block(world, state, state.swept[0], mid, -0.06)
        assert task.success(world, state) and task.failure(world, state) is None
        put_block(world, state, state.swept[1], zone.lo[0] + RADIUS / 2, 0.06)  # partly in: not counted
        assert task.success(world, state)
        put_block(world, state, state.swept[1], mid, 0.06)
        assert not task.success(world, state)
        assert "more blocks" in task.failure(world, state)
        put_block(world, state, state.swept[1], zone.lo[0] - 0.1, 0.06)
        put_block(world, state, state.distractors[0], zone.lo[0] + 0.005, 0.0)  # a corner inside
        assert not task.success(world, state)
        assert "distractor" in task.failure(world, state)


def test_exceeding_fails_on_a_block_past_the_line() -> None:
    with episode("sweep_without_exceeding", 2) as (world, task, state):
        line = state.line
        put_block(world, state, state.swept[0], line.hi[0] + 0.03, 0.0)  # between the line and the closed side
        assert not task.success(world, state)
        assert "line" in task.failure(world, state)


def test_exceeding_stops_short_of_the_line() -> None:
    with episode("sweep_without_exceeding", 4) as (world, task, state):
        state.count = 1
        put_block(world, state, state.swept[0], state.line.lo[0] - 0.03, 0.0)  # 15 mm short of it
        assert task.success(world, state)
        put_block(world, state, state.swept[0], state.line.lo[0] - 0.012, 0.0)  # its edge on the line
        assert not task.success(world, state) and "line" in task.failure(world, state)


def test_touching_fails_on_a_block_resting_on_the_line() -> None:
    with episode("sweep_without_touching", 0, "L4") as (world, task, state):
        line = state.line
        put_block(world, state, state.swept[0], (line.lo[0] + line.hi[0]) / 2, (line.lo[1] + line.hi[1]) / 2)
        assert "touched" in task.failure(world, state)


def test_touching_fails_on_a_block_that_crossed_the_line_between_checks() -> None:
    with episode("sweep_without_touching", 0, "L4") as (world, task, state):
        line, centre_b = state.line, (state.line.lo[1] + state.line.hi[1]) / 2
        b = float(np.clip(centre_b, INSIDE.lo[1] + 0.03, INSIDE.hi[1] - 0.03))
        state.count = 1
        put_block(world, state, state.swept[0], line.lo[0] - 0.05, b)  # in front of the line
        assert task.failure(world, state) is None
        put_block(world, state, state.swept[0], 0.0, b)  # now inside, straight behind it
        assert not task.success(world, state)
        assert "touched" in task.failure(world, state)


def test_touching_accepts_a_block_that_went_round_the_line() -> None:
    with episode("sweep_without_touching", 0, "L4") as (world, task, state):
        line = state.line
        lane = INSIDE.lo[1] + 0.04 if line.lo[1] > 0 else INSIDE.hi[1] - 0.04  # beside the line's end
        state.count = 1
        put_block(world, state, state.swept[0], line.lo[0] - 0.05, lane)
        assert task.failure(world, state) is None
        put_block(world, state, state.swept[0], 0.0, lane)
        assert task.success(world, state)


# ----- manipulate_old_neighbor -----------------------------------------------------------

STEPS = {"north": (-1, 0), "south": (1, 0), "west": (0, -1), "east": (0, 1)}  # (x, y) signs


@pytest.mark.parametrize("seed", range(8))
def test_direction_words_mean_image_directions(seed: int) -> None:
    with episode("manipulate_old_neighbor", seed) as (world, _task, state):
        word = next(w for w in STEPS if f"at its {w} " in state.prompt)
        dragged = np.array(world.pose(state.placeholders["dragged_obj"])[0][:2])
        neighbor = np.array(world.pose(state.neighbor)[0][:2])
        step = neighbor - dragged
        sx, sy = STEPS[word]
        axis = 0 if sx else 1
        assert np.sign(step[axis]) == (sx or sy) and abs(step[1 - axis]) < 1e-3


def drop_into_base(world: World, state: TaskState, oid: int, offset: float = 0.0) -> None:
    x, y, _ = world.pose(state.placeholders["base_obj"])[0]
    world.set_pose(oid, (x + offset, y, 0.1), IDENTITY)  # held above it: the checks look at x, y


def test_old_neighbor_order_and_distractors() -> None:
    with episode("manipulate_old_neighbor", 0) as (world, task, state):
        drop_into_base(world, state, state.neighbor)
        assert "before the dragged object" in task.failure(world, state)
    with episode("manipulate_old_neighbor", 0) as (world, task, state):
        drop_into_base(world, state, state.placeholders["dragged_obj"])
        assert not task.success(world, state) and task.failure(world, state) is None
        drop_into_base(world, state, state.distractors[0])
        assert "distractor" in task.failure(world, state)
    with episode("manipulate_old_neighbor", 0) as (world, task, state):
        drop_into_base(world, state, state.placeholders["dragged_obj"], offset=-0.13)  # beside the base
        drop_into_base(world, state, state.neighbor)
        assert not task.success(world, state)


# ----- pick_in_order_then_restore -----------------------------------------------------------


def put_in(world: World, state: TaskState, base: int, offset: float = 0.0) -> None:
    x, y, _ = world.pose(base)[0]
    world.set_pose(state.placeholders["dragged_obj"], (x + offset, y, 0.1), IDENTITY)  # held above it


def test_order_starts_in_the_original_container() -> None:
    with episode("pick_in_order_then_restore", 3) as (world, task, state):
        original = state.goals[-1]
        gap = np.subtract(world.pose(state.placeholders["dragged_obj"])[0][:2], world.pose(original)[0][:2])
        assert np.hypot(*gap) < 0.01 and task.failure(world, state) is None and not task.success(world, state)


def test_order_must_be_kept_with_a_5_cm_tolerance() -> None:
    with episode("pick_in_order_then_restore", 0) as (world, task, state):
        first, second, original = state.goals
        for base, offset in ((first, 0.04), (second, -0.04), (original, 0.0)):
            assert not task.success(world, state) and task.failure(world, state) is None
            put_in(world, state, base, offset)
        assert task.success(world, state)
    with episode("pick_in_order_then_restore", 0) as (world, task, state):
        first, second, original = state.goals
        put_in(world, state, original)  # back home early: no harm, no progress
        assert task.failure(world, state) is None
        put_in(world, state, first, 0.06)  # beyond the tolerance: not there yet
        assert task.failure(world, state) is None
        put_in(world, state, second)
        assert "later base" in task.failure(world, state)
    with episode("pick_in_order_then_restore", 0) as (world, task, state):
        put_in(world, state, state.goals[1])  # base_obj_2 before base_obj_1
        assert not task.success(world, state)
        assert "later base" in task.failure(world, state)
