"""RT-2-style action tokens as LLaRA writes them: five values per step, ids 31000..31255.

The five values are pick x, pick y, place x, place y and the rotation, each in [0, 1].
Positions come either from the table frame (x in [0.25, 0.75] m, y in [-0.5, 0.5] m: the
`rt2` dataset) or from the normalised front-image coordinates (`rt2_image`). A value `v`
is written as id 31000 + round(v * 255) with numpy's rounding (half to even, so 127.5 is
128 and 8.5 is 8) and read back as (id - 31000) / 255: the ids stand for the 256 values
0, 1/255, ..., 1, not for bins, so a checkpoint trained on LLaRA's RT-2 data reads right.

The rotation is the counter-clockwise yaw change in integer degrees, the negative of the
clockwise `<r>[deg]</r>` the text answers write, mapped by (deg + 180) / 360. LLaRA asserts
that the turn lies in [-180, 180); here a turn outside is wrapped into it instead (a
clockwise 270 is a counter-clockwise 90), since yaw-only turns that differ by 360 degrees
are the same action.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from llara_data.text.coordinates import TABLE_X, TABLE_Y

N_TOKENS = 256
FIRST_TOKEN = 31000
LAST_INDEX = N_TOKENS - 1  # 255: v * 255 is rounded to an index 0..255
VALUES_PER_STEP = 5

Pair = tuple[float, float]


def quantise(unit: float) -> int:
    """The index (0..255) of a value in [0, 1], round(v * 255) half to even; values
    outside [0, 1] are clipped to the end indices. Plain floats: Python's round() is
    numpy's (half to even, correctly rounded), and clipping to the integer ends before
    rounding gives the same index; on numpy scalars this was a tenth of generating."""
    return round(min(max(float(unit) * LAST_INDEX, 0.0), float(LAST_INDEX)))


def unquantise(index: int) -> float:
    """The value an index stands for: index / 255."""
    return index / LAST_INDEX


def counter_clockwise(clockwise_deg: float) -> int:
    """The counter-clockwise integer turn in [-180, 180) of a clockwise `<r>` value."""
    return (-int(round(clockwise_deg)) + 180) % 360 - 180


def rotation_unit(clockwise_deg: float) -> float:
    """A clockwise rotation (the `<r>` value) as LLaRA's value in [0, 1): the
    counter-clockwise turn `deg`, wrapped into [-180, 180), as (deg + 180) / 360."""
    return (counter_clockwise(clockwise_deg) + 180) / 360


def unit_rotation(unit: float) -> float:
    """Inverse of `rotation_unit`: the clockwise degrees (the `<r>` convention)."""
    return -(unit * 360.0 - 180.0)


def table_unit(x: float, y: float) -> Pair:
    """A table-frame point as values in [0, 1]."""
    return (x - TABLE_X[0]) / (TABLE_X[1] - TABLE_X[0]), (y - TABLE_Y[0]) / (TABLE_Y[1] - TABLE_Y[0])


def unit_table(u: float, v: float) -> Pair:
    """Inverse of `table_unit`."""
    return TABLE_X[0] + u * (TABLE_X[1] - TABLE_X[0]), TABLE_Y[0] + v * (TABLE_Y[1] - TABLE_Y[0])


def encode(pick: Pair, place: Pair, rotation_deg: float) -> list[int]:
    """Token ids of one step from values already in [0, 1] (pick, place) and the
    clockwise rotation in degrees (the `<r>` value)."""
    units = (*pick, *place, rotation_unit(rotation_deg))
    return [FIRST_TOKEN + quantise(u) for u in units]


def encode_table(pick_pos: Sequence[float], place_pos: Sequence[float], rotation_deg: float) -> list[int]:
    """Token ids of one step from table-frame positions (metres; z is ignored)."""
    return encode(table_unit(pick_pos[0], pick_pos[1]), table_unit(place_pos[0], place_pos[1]), rotation_deg)


def encode_image(pick_xy: Sequence[float], place_xy: Sequence[float], rotation_deg: float) -> list[int]:
    """Token ids of one step from normalised front-image coordinates."""
    return encode((pick_xy[0], pick_xy[1]), (place_xy[0], place_xy[1]), rotation_deg)


def decode(tokens: Sequence[int]) -> tuple[Pair, Pair, float]:
    """(pick, place, clockwise rotation degrees), positions as values in [0, 1]."""
    if len(tokens) != VALUES_PER_STEP:
        raise ValueError(f"an RT-2 step has {VALUES_PER_STEP} tokens, got {len(tokens)}")
    units = []
    for token in tokens:
        index = token - FIRST_TOKEN
        if not 0 <= index < N_TOKENS:
            raise ValueError(f"token {token} is outside {FIRST_TOKEN}..{FIRST_TOKEN + N_TOKENS - 1}")
        units.append(unquantise(index))
    return (units[0], units[1]), (units[2], units[3]), unit_rotation(units[4])


def decode_table(tokens: Sequence[int]) -> tuple[Pair, Pair, float]:
    """(pick, place, clockwise rotation degrees) with positions in the table frame (metres)."""
    pick, place, rotation = decode(tokens)
    return unit_table(*pick), unit_table(*place), rotation


def tokens_text(tokens: Sequence[int]) -> str:
    """The tokens as the answer writes them: ids separated by spaces."""
    return " ".join(str(t) for t in tokens)


STEP_TOKENS = re.compile(r"Step\s+(\d+)\s*:\s*((?:\d+\s*)+)")


def parse_steps(text: str) -> list[tuple[int, list[int]]]:
    """(step number, token ids) for every "Step k: t1 t2 t3 t4 t5" in `text`."""
    return [(int(m.group(1)), [int(t) for t in m.group(2).split()]) for m in STEP_TOKENS.finditer(text)]
