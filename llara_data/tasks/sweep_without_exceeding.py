"""VIMA's sweep_without_exceeding: "Sweep {det} {swept_obj} into {bounds} without exceeding
{constraint}."

As in VIMA, the line lies across the inside of the bounds, parallel to their open side,
and the zone is the part of the bounds between the open side and the line: its depth is
drawn from 0.10 to 0.16 m (VIMA puts the line at 25-60 % of the bounds' length from the
closed side). A swept block breaks the constraint when any point of it touches the line
or lies past it. The blocks start in front of the opening, each in a lane of its own, so
that every block goes straight in and is stopped short of the line; shared parts (layout,
planner, checks, {det}) are in `sweep_base`.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from llara_data.tasks.sweep_base import SweepTask
from llara_data.tasks.sweep_geometry import INSIDE, LINE_HALF, Box, line_at, polygon_overlaps

ZONE_DEPTH = (0.10, 0.16)  # metres from the open side to the line
FAR = 10.0  # metres: "past the line" reaches this far along the bounds' axis


class SweepWithoutExceeding(SweepTask):
    """Sweep the asked number of blocks into the bounds, stopping short of the line."""

    name: ClassVar[str] = "sweep_without_exceeding"
    prompt_template: ClassVar[str] = "Sweep {det} {swept_obj} into {bounds} without exceeding {constraint}."
    max_steps: ClassVar[int] = 3 + 2
    block_region: ClassVar[Box] = Box((-0.285, -0.096), (-0.175, 0.096))
    block_lanes: ClassVar[bool] = True
    broken_reason: ClassVar[str] = "a swept block touched or went past the line"

    def line_box(self, rng: np.random.Generator) -> Box:
        return line_at(INSIDE.lo[0] + float(rng.uniform(*ZONE_DEPTH)) + LINE_HALF[0], 0.0)

    def zone(self, line: Box) -> Box:
        return Box(INSIDE.lo, (line.lo[0], INSIDE.hi[1]))

    def breaks(self, footprint: np.ndarray, line: Box) -> bool:
        return polygon_overlaps(footprint, Box(line.lo, (FAR, line.hi[1])))


TASK = SweepWithoutExceeding
