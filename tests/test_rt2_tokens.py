"""RT-2-style token ids as LLaRA writes them, against ids computed by hand.

id = 31000 + round(v * 255), numpy rounding (half to even); the rotation value is
(ccw + 180) / 360 with ccw the counter-clockwise integer turn, minus the clockwise `<r>`.
"""

from __future__ import annotations

import math

import pytest

from llara_data.annotate.rows import action_row
from llara_data.datasets import rt2, rt2_image
from llara_data.episode import Action
from llara_data.policy.prompting import dialect
from llara_data.sim.poses import IDENTITY, yaw_quaternion
from llara_data.text.parse import ParseError
from llara_data.text.rt2 import decode, decode_table, encode_image, encode_table

CENTRE = (0.5, 0.0, 0.0)  # the table's centre: both values 0.5, 127.5 rounds to 128


@pytest.mark.parametrize(
    ("clockwise", "token"),
    [
        (0, 31128),  # ccw 0 -> 0.5 -> 127.5 -> 128 (half to even)
        (90, 31064),  # ccw -90 -> 0.25 -> 63.75 -> 64
        (-90, 31191),  # ccw +90 -> 0.75 -> 191.25 -> 191
        (270, 31191),  # ccw -270 wraps to +90
        (-270, 31064),  # ccw +270 wraps to -90
        (180, 31000),  # ccw -180 -> 0
        (-180, 31000),  # ccw +180 wraps to -180
        (-179, 31254),  # ccw 179 -> 359/360 -> 254.29 -> 254
        (168, 31008),  # ccw -168 -> 12/360 -> 8.5 -> 8 (half to even; half up would be 9)
        (-168, 31246),  # ccw 168 -> 348/360 -> 246.5 -> 246
    ],
)
def test_rotation_token(clockwise: int, token: int) -> None:
    assert encode_table(CENTRE, CENTRE, clockwise) == [31128, 31128, 31128, 31128, token]


def test_table_corners_and_centre() -> None:
    assert encode_table((0.25, -0.5, 0.0), (0.75, 0.5, 0.0), 0)[:4] == [31000, 31000, 31255, 31255]
    assert encode_table((0.25, 0.5, 0.0), (0.75, -0.5, 0.0), 0)[:4] == [31000, 31255, 31255, 31000]
    assert encode_table((0.2, 0.6, 0.0), (0.8, -0.7, 0.0), 0)[:4] == [31000, 31255, 31255, 31000]  # clipped


def test_image_values_round_half_to_even() -> None:
    # 2.5/255 * 255 == 2.5 -> 2 and 4.5 -> 4 (not 3 and 5); 0.5 -> 127.5 -> 128
    assert encode_image((2.5 / 255, 4.5 / 255), (0.5, 1.0), 0)[:4] == [31002, 31004, 31128, 31255]
    assert encode_image((0.1, 0.9), (0.0, 0.3), 0)[:4] == [31026, 31230, 31000, 31076]  # 25.5->26, 229.5->230, 76.5->76


def test_decode_is_id_over_255_and_turns_back_to_clockwise() -> None:
    (px, py), (qx, qy), rotation = decode([31000, 31051, 31255, 31128, 31191])
    assert (px, py, qx, qy) == (0.0, 51 / 255, 1.0, 128 / 255)
    assert rotation == pytest.approx(-(191 / 255 * 360 - 180))  # ccw 89.6 -> clockwise -89.6
    pick, place, rotation = decode_table([31000, 31255, 31255, 31000, 31064])
    assert pick == (0.25, 0.5) and place == (0.75, -0.5) and rotation == pytest.approx(89.647, abs=1e-3)


@pytest.mark.parametrize(("yaw_deg", "token"), [(90, 31191), (-90, 31064)])
def test_a_counter_clockwise_turn_of_the_poses_is_a_high_token(yaw_deg: float, token: int) -> None:
    """From poses to ids as the datasets do it: a +90 degree yaw (counter-clockwise) is
    `<r>[-90]</r>` in the text answers and 0.75 in LLaRA's RT-2 data."""
    action = Action(0, "pick_place", CENTRE, IDENTITY, CENTRE, yaw_quaternion(math.radians(yaw_deg)))
    row = action_row(action)
    assert row["rotation_deg"] == -yaw_deg
    assert rt2.tokens(row)[4] == token and rt2_image.tokens(row)[4] == token
    back = dialect("rt2").parse(f"Step 1: {' '.join(map(str, rt2.tokens(row)))}", 0, "suction")
    assert round(action_row(back)["rotation_deg"]) == -yaw_deg


@pytest.mark.parametrize("outside", [30999, 31256])
def test_a_token_next_to_the_256_ids_is_refused_not_decoded(outside: int) -> None:
    """31255 is the last id (value 1); 31256 would decode to 256/255, outside [0, 1]."""
    assert decode([31000, 31255, 31000, 31255, 31128])[0] == (0.0, 1.0)
    with pytest.raises(ValueError, match=f"token {outside} is outside 31000..31255"):
        decode([31128, 31128, 31128, 31128, outside])
    with pytest.raises(ParseError, match="outside"):
        dialect("rt2_image").parse(f"Step 1: {outside} 31128 31128 31128 31128", 0, "suction")
