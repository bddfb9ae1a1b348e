"""Actions through LLaRA text and back (`policy.text_action`): the text is what a trained
model writes, and reading it back loses only what the format cannot hold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from llara_data.episode import Action
from llara_data.policy import action_from_text, action_text, through_text
from llara_data.sim.poses import IDENTITY, quaternion_yaw, yaw_quaternion
from llara_data.text.coordinates import front_norm_to_table, table_to_front_norm
from llara_data.text.parse import ParseError

PIXEL_X, PIXEL_Y = 1 / 178, 1 / 251  # metres per front-image pixel along x (rows) and y (columns)


def pick_place(turn_deg: float = 0.0, step: int = 2) -> Action:
    return Action(step, "pick_place", (0.41, -0.2, 0.03), IDENTITY, (0.62, 0.21, 0.05), yaw_quaternion(math.radians(turn_deg)))


def test_text_is_llara_format_at_three_decimals() -> None:
    text = action_text(pick_place(-45), "red letter A")
    u0, v0 = table_to_front_norm(0.41, -0.2)
    u1, v1 = table_to_front_norm(0.62, 0.21)
    assert text == (
        f"Pick up the <p>red letter A</p> at <b>({u0:.3f}, {v0:.3f})</b>, rotate <r>[45]</r> degrees, "
        f"and drop it at <b>({u1:.3f}, {v1:.3f})</b>."
    )
    assert action_text(pick_place(), None).startswith("Pick up the object at <b>(")


def test_push_reads_as_a_sweep_and_comes_back_a_push() -> None:
    push = Action(0, "push", (0.7, 0.1, 0.0), IDENTITY, (0.45, 0.1, 0.0), IDENTITY)
    text = action_text(push, "red small block")
    assert text.startswith("Sweep the <p>red small block</p> at") and "and stop at" in text
    back = action_from_text(text)
    assert back.primitive == "push" and back.pose0_rotation == IDENTITY == back.pose1_rotation


@pytest.mark.parametrize("turn_deg", [0, 30, -45, 120, -150, 179.6])
def test_round_trip_keeps_points_to_a_pixel_and_the_turn_to_a_degree(turn_deg: float) -> None:
    action = pick_place(turn_deg)
    back = through_text(action)
    for was, now in ((action.pose0_position, back.pose0_position), (action.pose1_position, back.pose1_position)):
        assert abs(now[0] - was[0]) <= PIXEL_X and abs(now[1] - was[1]) <= PIXEL_Y
        assert now[2] == 0.0  # heights are not in the text: the primitives probe for them
    assert back.pose0_rotation == IDENTITY
    turn = math.degrees(quaternion_yaw(back.pose1_rotation))
    assert abs((turn - turn_deg + 180) % 360 - 180) <= 0.5
    assert back.step == action.step and back.primitive == "pick_place"


def test_clockwise_degrees_become_a_negative_yaw() -> None:
    text = action_text(pick_place(-90))  # a -90 degree yaw is a quarter turn clockwise
    assert "<r>[90]</r>" in text
    assert math.degrees(quaternion_yaw(action_from_text(text).pose1_rotation)) == pytest.approx(-90)


def test_relative_turn_counts_not_the_absolute_yaws() -> None:
    turned = Action(0, "pick_place", (0.5, 0.0, 0.0), yaw_quaternion(1.0), (0.6, 0.1, 0.0), yaw_quaternion(1.5))
    back = through_text(turned)
    assert math.degrees(quaternion_yaw(back.pose1_rotation)) == pytest.approx(math.degrees(0.5), abs=0.5)


def test_step_labels_and_model_spacing_are_read() -> None:
    text = (
        "Step 3: Pick up the <p>red block</p> at <b>( 0.250 ,0.500)</b>, rotate <r>[ -30 ]</r> degrees, "
        "and drop it at <b>(0.750, 0.600)</b>."
    )
    back = action_from_text(text, step=2)
    assert back.step == 2
    assert back.pose0_position[:2] == pytest.approx(front_norm_to_table(0.25, 0.5))
    assert math.degrees(quaternion_yaw(back.pose1_rotation)) == pytest.approx(30)


def test_text_without_an_action_raises() -> None:
    with pytest.raises(ParseError):
        action_from_text("I would pick up the red block.")


def test_every_table_point_maps_back_within_a_pixel() -> None:
    xs, ys = np.meshgrid(np.linspace(0.25, 0.75, 11), np.linspace(-0.5, 0.5, 11))
    for x, y in zip(xs.ravel(), ys.ravel(), strict=True):
        action = Action(0, "pick_place", (x, y, 0.0), IDENTITY, (x, y, 0.0), IDENTITY)
        bx, by, _ = through_text(action).pose0_position
        assert abs(bx - x) <= PIXEL_X and abs(by - y) <= PIXEL_Y
