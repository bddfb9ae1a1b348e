"""Table frame <-> front-image coordinates, and rotations as LLaRA writes them.

The mapping is VIMA-Bench's (DESIGN.md): it ignores height, exactly as LLaRA's data does,
so that simulated and imported episodes share one coordinate meaning.
"""

from __future__ import annotations

import math

from llara_data.episode import IMAGE_HEIGHT, IMAGE_WIDTH

TABLE_X = (0.25, 0.75)
TABLE_Y = (-0.5, 0.5)
# VIMA's front-image mapping (DESIGN.md): column = int((y + 0.5) * 251 + 3), row = int((x - 0.25) * 178 + 34)
FRONT_COLUMNS_PER_METRE = 251  # along the table's y
FRONT_FIRST_COLUMN = 3  # the column of y = TABLE_Y[0]
FRONT_ROWS_PER_METRE = 178  # along the table's x
FRONT_FIRST_ROW = 34  # the row of x = TABLE_X[0]


def table_to_front_pixel(x: float, y: float) -> tuple[int, int]:
    """Front-image pixel (column, row) of a table point, as VIMA maps it."""
    column = (y - TABLE_Y[0]) * FRONT_COLUMNS_PER_METRE + FRONT_FIRST_COLUMN
    return int(column), int((x - TABLE_X[0]) * FRONT_ROWS_PER_METRE + FRONT_FIRST_ROW)


def table_to_front_norm(x: float, y: float) -> tuple[float, float]:
    """Normalised front-image (x, y) in [0, 1] from the top-left corner."""
    px, py = table_to_front_pixel(x, y)
    return px / IMAGE_WIDTH, py / IMAGE_HEIGHT


def front_norm_to_table(u: float, v: float) -> tuple[float, float]:
    """Inverse of `table_to_front_norm`, to the centre of the pixel, for acting on parsed text."""
    px, py = u * IMAGE_WIDTH, v * IMAGE_HEIGHT  # + 0.5: the pixel's centre
    x = (py + 0.5 - FRONT_FIRST_ROW) / FRONT_ROWS_PER_METRE + TABLE_X[0]
    return x, (px + 0.5 - FRONT_FIRST_COLUMN) / FRONT_COLUMNS_PER_METRE + TABLE_Y[0]


def yaw_of(quaternion_xyzw: tuple[float, float, float, float]) -> float:
    """Rotation about the world z axis, radians, counter-clockwise seen from above."""
    x, y, z, w = quaternion_xyzw
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def clockwise_degrees(pick_rotation: tuple[float, float, float, float], place_rotation: tuple[float, float, float, float]) -> int:
    """Integer clockwise rotation between the two poses, in [-359, 359].

    Seen from above (and in the front image) a positive yaw turns counter-clockwise, so
    the clockwise angle LLaRA writes is the negated yaw change.
    """
    degrees = -math.degrees(yaw_of(place_rotation) - yaw_of(pick_rotation))
    value = int(round(degrees))
    return int(math.copysign(abs(value) % 360, value))
