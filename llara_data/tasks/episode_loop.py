"""One episode of a task from reset to its end, with the acting step plugged in.

Collection (the oracle), the text round-trip check (the oracle's actions written as LLaRA
text and read back) and evaluation (a policy's answers) run this one loop, so the three
meet the same reset, step limit and checks. `roll_out` resets the task in a fresh world
from the episode's seed, then at each step asks its actor for a `Turn`, carries it out,
and checks success and failure, until success, failure, the actor giving up (None) or the
task's `max_steps`.

An actor is made per episode by a start function given the `Rollout` once the task is
reset (the world, the task's state, the prompt images); it may read the rollout between
steps (the latest observation, the actions sent so far). A step counts whether or not an
action was sent (an answer that does not parse sends none) or carried out (a dropped
action is sent, so it stays in `sent`, but the world does not move).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from llara_data.episode import PARTITIONS, Action, Episode, Observation, PromptAsset
from llara_data.ids import stable_seed
from llara_data.sim.primitives import execute
from llara_data.sim.prompt_assets import SceneItem, Studio
from llara_data.sim.world import World
from llara_data.tasks import Task, TaskState, make_task


@dataclass(frozen=True)
class Turn:
    """What an actor does at one step."""

    action: Action | None  # what is sent; None: nothing (the step still counts)
    carried_out: bool = True  # False: sent but ignored (a dropped action; the robot does not know)


Actor = Callable[[int], Turn | None]  # step index -> this step's turn; None ends the episode


@dataclass
class Rollout:
    """One episode as it runs (what an actor reads) and as it ended (what the caller keeps).

    `world` is live only inside `roll_out`. `observations` holds one after reset and one
    after each step (the world as it was then), or none when the loop does not observe;
    `sent` holds, per step, the action sent (step numbered, `moved_object_id` what really
    moved when it was carried out) or None.
    """

    task: str
    partition: str
    seed: int
    runner: Task
    world: World
    state: TaskState
    assets: dict[str, PromptAsset]
    observations: list[Observation] = field(default_factory=list)
    sent: list[Action | None] = field(default_factory=list)
    success: bool = False
    failure: str | None = None

    @property
    def actions(self) -> list[Action]:
        """The actions sent, in order (steps that sent none left out)."""
        return [a for a in self.sent if a is not None]

    @property
    def prompt(self) -> str:
        """This episode's prompt, image placeholders in braces."""
        return self.state.prompt or self.runner.prompt_template

    def episode(self) -> Episode:
        """The rollout as a simulated Episode (as recorded to MCAP)."""
        return Episode(
            source="sim",
            task=self.task,
            partition=self.partition,
            seed=self.seed,
            prompt=self.prompt,
            objects=self.state.objects,
            prompt_assets=self.assets,
            observations=self.observations,
            actions=self.actions,
            success=self.success,
            end_effector=self.runner.end_effector,
        )


Start = Callable[[Rollout], Actor]  # makes an episode's actor once its task is reset


def episode_rng(task: str, partition: str, seed: int) -> np.random.Generator:
    """The episode's generator, from a content hash (never Python's salted hash()).

    The partition is part of it so that L1 and L2 episodes of one seed do not share layouts.
    """
    return np.random.default_rng(stable_seed("sim", task, partition, seed))


def prompt_assets(world: World, state: TaskState) -> dict[str, PromptAsset]:
    """The images behind the prompt's placeholders: each object placeholder shows its object
    alone, each scene placeholder the workspace with the objects at the poses it names.

    An object may be one the prompt alone shows (a demonstration, role "prompt"): it is
    known by its ObjectInfo, not placed in the world.
    """
    if not state.placeholders and not state.scenes:
        return {}
    looks = {o.object_id: (o.shape, o.texture) for o in state.objects}
    looks.update({oid: (placed.shape.name, placed.texture.name) for oid, placed in world.objects.items()})
    assets = {}
    with Studio() as studio:
        for placeholder, oid in state.placeholders.items():
            views = studio.object_alone(*looks[oid], oid)
            assets[placeholder] = PromptAsset(placeholder, "object", views, [oid])
        for placeholder, poses in state.scenes.items():
            items = [SceneItem(oid, *looks[oid], pose) for oid, pose in poses.items()]
            assets[placeholder] = PromptAsset(placeholder, "scene", studio.scene(items), list(poses))
    return assets


def roll_out(
    task: str, partition: str, seed: int, start: Start, observe: bool = True, prompt_images: bool = True
) -> Rollout:
    """Run one episode of `task` with the actor `start` makes.

    `observe` False takes no observation (nothing is rendered but what the task itself
    looks at); `prompt_images` False renders no prompt images. Raises ValueError for a
    task or partition that does not exist. The same (task, partition, seed) and the same
    turns give the same rollout in any process.
    """
    runner = make_task(task)
    if partition not in PARTITIONS:
        raise ValueError(f"unknown partition {partition!r}; known: {', '.join(PARTITIONS)}")
    if partition not in runner.levels:
        raise ValueError(f"task {task} exists in {', '.join(runner.levels)}, not in {partition}")
    with World() as world:
        state = runner.reset(world, episode_rng(task, partition, seed), partition)
        assets = prompt_assets(world, state) if prompt_images else {}
        run = Rollout(task, partition, seed, runner, world, state, assets)
        if observe:
            run.observations.append(world.observe())
        act = start(run)
        run.success = runner.success(world, state)
        while not run.success and run.failure is None and len(run.sent) < runner.max_steps:
            turn = act(len(run.sent))
            if turn is None:
                break
            sent = _carry_out(world, turn, len(run.sent))
            run.sent.append(sent)
            if observe:
                moved = sent is not None and turn.carried_out
                run.observations.append(world.observe() if moved else run.observations[-1])
            run.success = runner.success(world, state)
            run.failure = None if run.success else runner.failure(world, state)
    return run


def _carry_out(world: World, turn: Turn, step: int) -> Action | None:
    """The turn's action as sent at `step`, acted out in the world unless it is ignored."""
    if turn.action is None:
        return None
    if not turn.carried_out:
        return replace(turn.action, step=step)
    return replace(turn.action, step=step, moved_object_id=execute(world, turn.action))


def oracle(convert: Callable[[Action], Action] | None = None) -> Start:
    """The task's own oracle as the actor (each action passed through `convert` first, if
    given); the episode ends when the oracle has no action."""

    def start(run: Rollout) -> Actor:
        def act(step: int) -> Turn | None:
            action = run.runner.oracle(run.world, run.state)
            if action is None:
                return None
            return Turn(convert(action) if convert else action)

        return act

    return start


def simulate_episode(task: str, seed: int, partition: str = "L1") -> Episode:
    """Reset `task` from `seed` in a fresh world and roll its oracle out: the `collect`
    stage's episodes.

    Observation 0 is taken after reset, then one after each action; every observation holds
    both views and every object's pose. Each action's moved_object_id is what the suction
    cup really moved. The same (task, seed, partition) gives byte-identical episodes in any
    process.
    """
    return roll_out(task, partition, seed, oracle()).episode()
