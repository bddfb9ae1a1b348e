"""The scene, rotation and imitation tasks: scene_understanding, rotate, rearrange,
rearrange_then_restore, follow_order and follow_motion.

Each oracle solves its episodes directly and through LLaRA text (actions written at three
decimals, parsed back and acted out, as a policy's answer would be); success and failure
hold where they should, on layouts moved by hand; and the inbc task text names what the
prompt images show.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from llara_data.datasets.bc import PolicyState, name_reference, task_text
from llara_data.policy.text_action import solved_through_text
from llara_data.sim.poses import quaternion_yaw, yaw_quaternion
from llara_data.sim.primitives import execute
from llara_data.sim.shapes import BASE, SHAPES
from llara_data.sim.world import World
from llara_data.tasks import TASKS, Task, TaskState, make_task
from llara_data.tasks.base import VIMA_TOLERANCE
from llara_data.tasks.episode_loop import episode_rng, simulate_episode

SCENE_TASKS = ("scene_understanding", "rotate", "rearrange", "rearrange_then_restore", "follow_order", "follow_motion")
CASES = [(name, level) for name in SCENE_TASKS for level in TASKS[name].levels]
SEEDS = range(6)


@pytest.mark.parametrize(("name", "partition"), CASES)
def test_oracle_solves_directly_and_through_text(name: str, partition: str) -> None:
    direct = [s for s in SEEDS if simulate_episode(name, s, partition).success]
    text = [s for s in SEEDS if solved_through_text(name, s, partition)]
    assert len(direct) >= len(SEEDS) - 1, direct
    assert len(text) >= len(SEEDS) - 1, text


@contextmanager
def episode(name: str, seed: int = 0, partition: str = "L1") -> Iterator[tuple[World, Task, TaskState]]:
    task = make_task(name)
    with World() as world:
        yield world, task, task.reset(world, episode_rng(name, partition, seed), partition)


def first_seed(name: str, partition: str, wanted) -> int:
    """The first seed whose reset state satisfies `wanted(world, state)`."""
    for seed in range(200):
        with episode(name, seed, partition) as (world, _, state):
            if wanted(world, state):
                return seed
    raise AssertionError(f"no {name} seed has the layout asked for")


def move(world: World, oid: int, x: float, y: float, yaw: float | None = None) -> None:
    """Teleport an object in x, y (and yaw), keeping its height."""
    (_, _, z), orientation = world.pose(oid)
    world.set_pose(oid, (x, y, z), orientation if yaw is None else yaw_quaternion(yaw))


def roles(state: TaskState, role: str) -> list[int]:
    return [o.object_id for o in state.objects if o.role == role]


# ----- rotate ----------------------------------------------------------------------------------


def test_rotate_shapes_show_every_turn_and_prompt_says_the_angle() -> None:
    assert {SHAPES[s].symmetry for s in TASKS["rotate"].dragged_shapes} <= {math.pi, 2 * math.pi}
    with episode("rotate", 0) as (world, _, state):
        assert state.angle in (30, 60, 90, 120, 150)
        assert state.prompt == f"Rotate the {{dragged_obj}} {state.angle} degrees."
        yaw = quaternion_yaw(world.pose(state.placeholders["dragged_obj"])[1])
        assert math.remainder(yaw - state.target_yaw - math.radians(state.angle), 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_rotate_success_within_15_degrees_modulo_symmetry_and_in_place() -> None:
    seed = first_seed("rotate", "L3", lambda w, s: w.objects[s.placeholders["dragged_obj"]].shape.symmetry == math.pi)
    with episode("rotate", seed, "L3") as (world, task, state):
        oid = state.placeholders["dragged_obj"]
        x, y = state.start
        assert not task.success(world, state) and task.failure(world, state) is None
        for turn, ok in ((10, True), (-14, True), (20, False), (180 + 10, True), (90, False)):
            move(world, oid, x, y, state.target_yaw + math.radians(turn))
            assert task.success(world, state) is ok, turn
        move(world, oid, x + 0.15, y, state.target_yaw)
        assert not task.success(world, state)
        move(world, oid, x, y, state.target_yaw)
        move(world, roles(state, "distractor")[0], x + 0.05, y)
        assert "onto the target" in task.failure(world, state)
        move(world, oid, 0.9, y)
        assert "workspace" in task.failure(world, state)


# ----- scene_understanding -------------------------------------------------------------------


def test_scene_understanding_prompt_scene_and_checks() -> None:
    with episode("scene_understanding", 0) as (world, task, state):
        dragged, base = world.objects[state.dragged], world.objects[state.base]
        assert state.prompt == f"Put the {dragged.texture.name} object in {{scene}} into the {base.texture.name} object."
        ((shown, _), (extra, _)) = state.scenes["scene"].items()
        assert shown == state.dragged and roles(state, "prompt") == [extra] and extra not in world.objects
        assert next(o for o in state.objects if o.object_id == extra).texture != dragged.texture.name
        assert not task.success(world, state) and task.failure(world, state) is None
        bx, by, _ = world.pose(state.base)[0]
        move(world, state.dragged, bx + 0.15, by)
        assert not task.success(world, state)
        move(world, state.dragged, bx + 0.05, by)
        assert task.success(world, state)


def test_scene_understanding_fails_on_the_wrong_base_or_a_distractor_on_the_base() -> None:
    kit = first_seed("scene_understanding", "L1", lambda w, s: w.objects[s.distractor].shape.kind != BASE)
    with episode("scene_understanding", kit) as (world, task, state):
        move(world, state.distractor, *world.pose(state.base)[0][:2])
        assert "onto the base" in task.failure(world, state)
    twin = first_seed("scene_understanding", "L1", lambda w, s: w.objects[s.distractor].shape.kind == BASE)
    with episode("scene_understanding", twin) as (world, task, state):
        move(world, state.dragged, *world.pose(state.distractor)[0][:2])
        assert "distractor base" in task.failure(world, state) and not task.success(world, state)


# ----- rearrange and rearrange_then_restore --------------------------------------------------


def _conflict(world: World, state: TaskState) -> bool:
    return bool(state.distractors) and any(
        np.hypot(*np.subtract(world.pose(state.distractors[0])[0][:2], goal[0][:2])) < 0.01 for goal in state.goals.values()
    )


def test_rearrange_scene_is_the_goal_and_success_needs_every_object_there() -> None:
    with episode("rearrange", first_seed("rearrange", "L1", lambda w, s: not _conflict(w, s))) as (world, task, state):
        assert state.scenes == {"scene": state.goals} and set(state.goals) == set(state.dragged)
        assert not task.success(world, state)
        for oid, goal in state.goals.items():
            assert np.hypot(*np.subtract(world.pose(oid)[0][:2], goal[0][:2])) > VIMA_TOLERANCE
            move(world, oid, goal[0][0] + 0.15, goal[0][1])
        assert not task.success(world, state)
        for oid, goal in state.goals.items():
            move(world, oid, goal[0][0] + 0.05, goal[0][1])
        assert task.success(world, state)
        move(world, state.dragged[0], -0.1, 0.0)
        assert "workspace" in task.failure(world, state)


def test_rearrange_distractor_on_a_goal() -> None:
    seed = first_seed("rearrange", "L1", _conflict)
    with episode("rearrange", seed) as (world, task, state):
        (d,) = state.distractors
        assert task.failure(world, state) is None  # it stood there from the start: no failure
        (oid,) = state.dragged
        move(world, oid, *state.goals[oid][0][:2])
        assert not task.success(world, state)  # the distractor is still on the goal
        move(world, oid, *state.starts[oid][0][:2])
        assert execute(world, task.oracle(world, state)) == d  # the oracle clears it first
        assert not _conflict(world, state) and task.failure(world, state) is None
    seed = first_seed("rearrange", "L1", lambda w, s: bool(s.distractors) and not _conflict(w, s))
    with episode("rearrange", seed) as (world, task, state):
        assert task.failure(world, state) is None
        move(world, state.distractors[0], *next(iter(state.goals.values()))[0][:2])
        assert "onto a goal" in task.failure(world, state)


def test_rearrange_then_restore_needs_the_scene_first_then_the_start() -> None:
    seed = first_seed("rearrange_then_restore", "L1", lambda w, s: not _conflict(w, s))
    with episode("rearrange_then_restore", seed) as (world, task, state):
        assert state.prompt is None and task.prompt_template == "Rearrange objects to this setup {scene} and then restore."
        assert not task.success(world, state)  # everything is at its start, but the scene was never reached
        for oid, goal in state.goals.items():
            move(world, oid, *goal[0][:2])
        assert not task.success(world, state) and state.arranged_once
        for oid in state.dragged:
            move(world, oid, *state.starts[oid][0][:2])
        assert task.success(world, state)


# ----- follow_order and follow_motion --------------------------------------------------------


def test_follow_order_frames_show_the_stack_being_built() -> None:
    with episode("follow_order", 2) as (world, _, state):
        frames = [state.scenes[f"frame_{k}"] for k in range(3)]
        row = roles(state, "dragged")
        assert len({o.shape for o in state.objects if o.role == "dragged"}) == 1 and len(row) == 3
        assert all(set(f) == set(row) for f in frames)
        height = world.objects[row[0]].shape.size[2]
        for k, (oid, x, y) in enumerate(state.sequence):
            assert [o for o in row if frames[k + 1][o] != frames[k][o]] == [oid]
            below = [o for o in row if o != oid and np.hypot(frames[k][o][0][0] - x, frames[k][o][0][1] - y) < 0.01]
            assert frames[k + 1][oid][0] == pytest.approx((x, y, height * (len(below) + 0.5)))


@pytest.mark.parametrize("name", ["follow_order", "follow_motion"])
def test_sequence_in_order_succeeds_and_out_of_order_fails(name: str) -> None:
    partition = TASKS[name].levels[0]
    with episode(name, 3, partition) as (world, task, state):
        for k, (oid, x, y) in enumerate(state.sequence):
            assert not task.success(world, state)
            move(world, oid, x + 0.03, y)
            assert task.failure(world, state) is None and state.reached == k + 1
        assert task.success(world, state)
    with episode(name, 3, partition) as (world, task, state):
        second = state.sequence[1][0]
        move(world, second, 0.35, -0.4)  # before the first goal, and to no place the frames show
        assert not task.success(world, state) and "order" in task.failure(world, state)


def test_follow_motion_is_an_l4_task_walking_a_circle() -> None:
    assert TASKS["follow_motion"].levels == ("L4",)
    with pytest.raises(ValueError, match="L4"):
        simulate_episode("follow_motion", 0, "L1")
    with episode("follow_motion", 0, "L4") as (world, _, state):
        oid = state.placeholders["dragged_obj"]
        points = [state.scenes[f"frame_{k}"][oid][0][:2] for k in range(3)]
        assert np.hypot(*np.subtract(world.pose(oid)[0][:2], points[0])) < 0.01
        for k, (a, b) in enumerate(zip(points, points[1:], strict=False)):
            assert np.hypot(a[0] - 0.5, a[1]) == pytest.approx(0.18) and np.hypot(b[0] - 0.5, b[1]) == pytest.approx(0.18)
            assert np.hypot(*np.subtract(a, b)) == pytest.approx(2 * 0.18 * math.sin(math.pi / 5)), k


# ----- text and determinism ------------------------------------------------------------------


@pytest.mark.parametrize("name", SCENE_TASKS)
def test_inbc_task_text_names_objects_and_scenes(name: str) -> None:
    ep = simulate_episode(name, 0, TASKS[name].levels[0])
    state = PolicyState(
        prompt=ep.prompt,
        objects={o.object_id: {"name": o.name} for o in ep.objects},
        prompt_assets={k: {"kind": a.kind, "object_ids": a.object_ids} for k, a in ep.prompt_assets.items()},
        reference_boxes={},
        history=[],
    )
    text = task_text(state, name_reference)
    assert "{" not in text and "}" not in text
    for placeholder, asset in ep.prompt_assets.items():
        assert set(np.unique(asset.views["front"].segm)) >= set(asset.object_ids)  # every object it names shows
        if asset.kind == "object":
            assert f"<p>{ep.object(asset.object_ids[0]).name}</p>" in text
        else:
            assert placeholder in text
    if name == "rotate":
        assert text.endswith(" degrees.") and text.startswith("Rotate the <p>")


@pytest.mark.parametrize("name", SCENE_TASKS)
def test_same_seed_same_episode(name: str) -> None:
    partition = TASKS[name].levels[-1]
    a, b = simulate_episode(name, 4, partition), simulate_episode(name, 4, partition)
    assert repr(a.actions) == repr(b.actions) and a.objects == b.objects and a.prompt == b.prompt
    assert [o.poses for o in a.observations] == [o.poses for o in b.observations]
    for k in a.prompt_assets:
        assert np.array_equal(a.prompt_assets[k].views["top"].rgb, b.prompt_assets[k].views["top"].rgb)
