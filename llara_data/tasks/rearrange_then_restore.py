"""VIMA's rearrange_then_restore: "Rearrange objects to this setup {scene} and then restore."

The layout is rearrange's (one to three dragged objects, a distractor beside a single one,
half the time on its goal). First every dragged object must reach the pose the scene shows
(and no distractor stand on a goal); then everything must go back where it started: the
dragged objects, and a distractor the oracle cleared off a goal. Both phases check positions
within 0.1 m, as VIMA does. The first phase is remembered in the state: success is judged
after every action, and the episode succeeds once the arrangement was reached and the
table is back in its first layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from llara_data.episode import Action
from llara_data.sim.world import World
from llara_data.tasks.base import VIMA_TOLERANCE, in_workspace, move_to
from llara_data.tasks.rearrange import Rearrange, RearrangeState, at_pose, turn_to


@dataclass
class RestoreState(RearrangeState):
    """Rearrange's state, whether the arrangement was reached, and the order of restoring."""

    arranged_once: bool = False
    restore_order: list[int] = field(default_factory=list)


class RearrangeThenRestore(Rearrange):
    """Reach the scene's arrangement, then put every object back."""

    name: ClassVar[str] = "rearrange_then_restore"
    prompt_template: ClassVar[str] = "Rearrange objects to this setup {scene} and then restore."
    max_steps: ClassVar[int] = 8  # three objects there and back, as VIMA allows

    def new_state(self, rng: np.random.Generator) -> RestoreState:
        return RestoreState(rng=rng)

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> RestoreState:
        state = super().reset(world, rng, partition)
        # VIMA restores the dragged objects in a random order, then what was cleared away
        state.restore_order = [state.dragged[int(i)] for i in rng.permutation(len(state.dragged))] + state.distractors
        return state

    def _note_arranged(self, world: World, state: RestoreState) -> None:
        """Remember the first phase once it holds (idempotent: safe to call at any time)."""
        if not state.arranged_once and self.arranged(world, state):
            state.arranged_once = True

    def restored(self, world: World, state: RestoreState) -> bool:
        """Every object back at its start."""
        return all(at_pose(world, oid, state.starts[oid], VIMA_TOLERANCE) for oid in state.restore_order)

    def oracle(self, world: World, state: RestoreState) -> Action | None:
        self._note_arranged(world, state)
        if not state.arranged_once:
            return self.arrange_step(world, state)
        for oid in state.restore_order:
            start = state.starts[oid]
            if not at_pose(world, oid, start, VIMA_TOLERANCE):
                return move_to(world, oid, start[0][:2], state.rng, yaw_change=turn_to(world, oid, start))
        return None

    def success(self, world: World, state: RestoreState) -> bool:
        self._note_arranged(world, state)
        return state.arranged_once and self.restored(world, state)

    def failure(self, world: World, state: RestoreState) -> str | None:
        if not all(in_workspace(world.pose(oid)[0]) for oid in state.restore_order):
            return "an object left the workspace"
        return super().failure(world, state)


TASK = RearrangeThenRestore
