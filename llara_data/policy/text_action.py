"""Actions through LLaRA text and back: what a policy that answers in text can do.

A trained VLM writes an action as text in normalised front-image coordinates at three
decimals, with a clockwise rotation in whole degrees; nothing else survives. Acting on
that text needs the inverse: parse it, map the image points back to the table, and
rebuild the two poses. Heights are not in the text (z is 0: the primitives find heights
by contact) and only the yaw change of the rotation is (pose0 gets identity, pose1 the
turn). `through_text` chains both ways, so the oracle's own actions can be run exactly
as a text policy would run them: the `oracle-text` evaluation policy, and the check that
the text formats lose nothing a task needs.
"""

from __future__ import annotations

import math

from llara_data.episode import Action
from llara_data.sim.poses import IDENTITY, yaw_quaternion
from llara_data.tasks.episode_loop import oracle, roll_out
from llara_data.text.coordinates import clockwise_degrees, front_norm_to_table, table_to_front_norm
from llara_data.text.formats import action as format_action
from llara_data.text.parse import parse_action


def action_text(action: Action, name: str | None = None) -> str:
    """One action as LLaRA writes it (`name` None writes "the object")."""
    return format_action(
        action.primitive,
        name,
        table_to_front_norm(action.pose0_position[0], action.pose0_position[1]),
        clockwise_degrees(action.pose0_rotation, action.pose1_rotation),
        table_to_front_norm(action.pose1_position[0], action.pose1_position[1]),
    )


def action_from_text(text: str, step: int = 0) -> Action:
    """The first action in `text` as an Action to execute; raises `ParseError` when the
    text holds none.

    Clockwise-positive degrees are a negative yaw; positions lie on the table (z 0).
    """
    parsed = parse_action(text)
    x0, y0 = front_norm_to_table(*parsed.pick)
    x1, y1 = front_norm_to_table(*parsed.place)
    return Action(
        step=step,
        primitive=parsed.primitive,
        pose0_position=(x0, y0, 0.0),
        pose0_rotation=IDENTITY,
        pose1_position=(x1, y1, 0.0),
        pose1_rotation=yaw_quaternion(-math.radians(parsed.rotation_deg)),
    )


def through_text(action: Action, name: str | None = None) -> Action:
    """`action` as a text policy would act it out: written as LLaRA text and read back."""
    return action_from_text(action_text(action, name), action.step)


def solved_through_text(task: str, seed: int, partition: str) -> bool:
    """Whether the oracle still solves an episode when each of its actions is acted out as
    a text policy would give it (`through_text`), in the loop `simulate_episode` runs. This
    is the check that image-coordinate text is a sufficient action space for the task."""
    return roll_out(task, partition, seed, oracle(through_text), observe=False, prompt_images=False).success
