"""The task layer's one episode loop (`tasks.episode_loop.roll_out`) with actors plugged in:
a step counts whether or not an action was sent or carried out, a dropped action leaves
the world as it was but stays in what was sent, and an actor's None ends the episode."""

from __future__ import annotations

import numpy as np
import pytest

from llara_data.tasks import TASKS
from llara_data.tasks.episode_loop import Rollout, Turn, oracle, roll_out, simulate_episode

TASK, LEVEL, SEED = "visual_manipulation", "L1", 0


def test_the_oracle_actor_is_what_collection_records() -> None:
    run = roll_out(TASK, LEVEL, SEED, oracle())
    episode = simulate_episode(TASK, SEED, LEVEL)
    assert run.success and episode.success
    assert run.actions == episode.actions and len(episode.observations) == len(episode.actions) + 1
    assert [a.step for a in run.actions] == list(range(len(run.actions)))
    assert all(a.moved_object_id == run.state.placeholders["dragged_obj"] for a in run.actions)
    for mine, theirs in zip(run.observations, episode.observations, strict=True):
        assert np.array_equal(mine.views["front"].rgb, theirs.views["front"].rgb)


def test_steps_without_an_action_count_up_to_the_limit() -> None:
    run = roll_out(TASK, LEVEL, SEED, lambda run: lambda step: Turn(None))
    assert run.sent == [None] * TASKS[TASK].max_steps and run.actions == []
    assert not run.success and run.failure is None
    assert len(run.observations) == TASKS[TASK].max_steps + 1
    assert all(o is run.observations[0] for o in run.observations)  # nothing moved, nothing re-rendered


def test_a_dropped_action_is_sent_but_leaves_the_world_still() -> None:
    def dropping(run: Rollout):
        act = oracle()(run)

        def step(k: int) -> Turn | None:
            turn = act(k)
            return turn if turn is None else Turn(turn.action, carried_out=False)

        return step

    run = roll_out(TASK, LEVEL, SEED, dropping)
    assert len(run.actions) == TASKS[TASK].max_steps and not run.success
    assert all(a.moved_object_id is None for a in run.actions)
    assert [a.step for a in run.actions] == list(range(TASKS[TASK].max_steps))
    assert all(o.poses == run.observations[0].poses for o in run.observations)


def test_an_actor_that_gives_up_ends_the_episode_and_images_are_optional() -> None:
    run = roll_out(TASK, LEVEL, SEED, lambda run: lambda step: None, observe=False, prompt_images=False)
    assert run.sent == [] and run.observations == [] and run.assets == {} and not run.success


@pytest.mark.parametrize(("partition", "message"), [("L9", "unknown partition 'L9'"), ("L4", "exists in L1, L2, L3, not in L4")])
def test_a_partition_the_task_lacks_is_refused(partition: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        roll_out(TASK, partition, SEED, oracle())
