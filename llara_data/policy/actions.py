"""Actions between the simulator and what a policy reads and writes, beyond LLaRA text
(which `policy.text_action` writes and parses): the `actions`-row form that queries' history
and answers are written from, actions from RT-2 token values, and random actions.

The image side is DESIGN.md's VIMA mapping: `table_to_front_norm` one way and
`front_norm_to_table` (to the pixel's centre) the other. Only the yaw of an action matters
to the primitives (and only x, y of its positions: the suction cup and the spatula find
heights by contact), so a decoded action starts at yaw 0 and turns by the clockwise
degrees, with heights 0, as `action_from_text` builds its actions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from llara_data.episode import Action
from llara_data.sim.poses import IDENTITY, yaw_quaternion
from llara_data.text.coordinates import TABLE_X, TABLE_Y, front_norm_to_table

Row = dict[str, Any]


def table_action(
    step: int, primitive: str, pick: Sequence[float], place: Sequence[float], rotation_deg: float
) -> Action:
    """An action from table-frame (x, y) points and a clockwise rotation in degrees."""
    return Action(
        step=step,
        primitive=primitive,
        pose0_position=(float(pick[0]), float(pick[1]), 0.0),
        pose0_rotation=IDENTITY,
        pose1_position=(float(place[0]), float(place[1]), 0.0),
        pose1_rotation=yaw_quaternion(-math.radians(rotation_deg)),
    )


def image_action(step: int, primitive: str, pick_xy: Sequence[float], place_xy: Sequence[float], rotation_deg: float) -> Action:
    """An action from normalised front-image points (the inverse mapping) and a rotation."""
    return table_action(step, primitive, front_norm_to_table(*pick_xy), front_norm_to_table(*place_xy), rotation_deg)


def clip_to_image(action: Action) -> Action:
    """The action with its points moved into the front image (normalised 0..1, as the
    instruction tells a policy), so that no answer sends the arm, or a push, far away."""
    (x0, y0), (x1, y1) = front_norm_to_table(0.0, 0.0), front_norm_to_table(1.0, 1.0)

    def inside(p: tuple[float, float, float]) -> tuple[float, float, float]:
        return float(np.clip(p[0], x0, x1)), float(np.clip(p[1], y0, y1)), p[2]

    return replace(action, pose0_position=inside(action.pose0_position), pose1_position=inside(action.pose1_position))


def random_action(step: int, primitive: str, rng: np.random.Generator) -> Action:
    """A uniformly random action over the table with a random whole-degree rotation: what the
    reference evaluation executes in place of an answer it cannot read."""
    pick, place = (rng.uniform((TABLE_X[0], TABLE_Y[0]), (TABLE_X[1], TABLE_Y[1])) for _ in range(2))
    return table_action(step, primitive, pick, place, int(rng.integers(-180, 180)))
