"""VIMA's sweep_without_touching: "Sweep {det} {swept_obj} into {bounds} without touching
{constraint}." A novel task: it exists at L4 only, with L1's objects and textures.

As in VIMA, the line lies just outside the bounds' open side, across it, so a straight
sweep from the blocks into the bounds runs into it. Our line (0.33 m) is longer than the
bounds are wide (0.30 m), so it is shifted sideways by 0.155-0.185 m: it covers about
half the opening and leaves a lane beside its end. The zone is the whole inside of the
bounds. A swept block breaks the constraint when any point of it touches the line, at
rest or on its way. The blocks start in front of the line; the oracle pushes each one
sideways into the lane if need be and then straight in (`push_planner` plans it).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from llara_data.tasks.base import NOVEL_TASK_LEVELS
from llara_data.tasks.sweep_base import SweepTask
from llara_data.tasks.sweep_geometry import INSIDE, LINE_HALF, Box, line_at, polygon_overlaps

LINE_GAP = 0.003  # metres between the line and the bounds' open side
LINE_SHIFT = (0.155, 0.185)  # metres sideways, to either side


class SweepWithoutTouching(SweepTask):
    """Sweep the asked number of blocks into the bounds around the line, never touching it."""

    name: ClassVar[str] = "sweep_without_touching"
    prompt_template: ClassVar[str] = "Sweep {det} {swept_obj} into {bounds} without touching {constraint}."
    max_steps: ClassVar[int] = 2 * 3 + 2
    levels: ClassVar[tuple[str, ...]] = NOVEL_TASK_LEVELS
    block_region: ClassVar[Box] = Box((-0.285, -0.18), (-0.229, 0.18))
    broken_reason: ClassVar[str] = "a swept block touched the line"

    def line_box(self, rng: np.random.Generator) -> Box:
        side = 1.0 if rng.random() < 0.5 else -1.0
        return line_at(INSIDE.lo[0] - LINE_GAP - LINE_HALF[0], side * float(rng.uniform(*LINE_SHIFT)))

    def zone(self, line: Box) -> Box:
        return INSIDE

    def breaks(self, footprint: np.ndarray, line: Box) -> bool:
        return polygon_overlaps(footprint, line)


TASK = SweepWithoutTouching
