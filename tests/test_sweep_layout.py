"""The sweep tasks' layout is VIMA-Bench's: bounds and constraint line at a fixed heading.

In VIMA-Bench's front view the three-sided rectangle opens towards the camera and the line
runs left to right across the image, about 84 x 7 pixels; positions stay random.
"""

from __future__ import annotations

import numpy as np

from llara_data.annotate.boxes import Box, boxes_from_mask
from llara_data.sim.world import World
from llara_data.tasks import TASKS, make_task
from llara_data.tasks.episode_loop import episode_rng

SWEEPS = ("sweep_without_exceeding", "sweep_without_touching")
VIMA_LINE = (84, 7)  # front-view pixels, width x height
SEEDS = range(10)  # per task: 20 episodes


def _layouts() -> list[tuple[Box, Box, np.ndarray, tuple[float, float]]]:
    """(line box, bounds box, bounds mask, bounds centre) in the front view after each reset."""
    out = []
    for name in SWEEPS:
        task, partition = make_task(name), TASKS[name].levels[0]
        with World() as world:
            for seed in SEEDS:
                for oid in list(world.objects):
                    world.remove_object(oid)
                state = task.reset(world, episode_rng(name, partition, seed), partition)
                line, bounds = state.placeholders["constraint"], state.placeholders["bounds"]
                segm = world.render("front").segm
                (line_box,) = boxes_from_mask(segm, [line])
                (bounds_box,) = boxes_from_mask(segm, [bounds])
                out.append((line_box, bounds_box, segm == bounds, state.frame.centre))
    return out


def test_the_line_runs_across_the_front_view_and_the_bounds_open_towards_the_camera() -> None:
    layouts = _layouts()
    assert len(layouts) == 20
    widths = [line.x2 - line.x1 for line, *_ in layouts]
    heights = [line.y2 - line.y1 for line, *_ in layouts]
    median = (float(np.median(widths)), float(np.median(heights)))
    for got, want in zip(median, VIMA_LINE, strict=True):
        assert abs(got - want) <= 0.3 * want, (median, widths, heights)
    assert all(w > 5 * h for w, h in zip(widths, heights, strict=True)), (widths, heights)  # never upright
    for _line, box, mask, _centre in layouts:
        middle = mask[box.y1 : box.y2, (box.x1 + box.x2) // 2]
        assert middle[: len(middle) // 4].any() and not middle[-len(middle) // 4 :].any()  # far bar, open front
    centres = np.array([c for *_, c in layouts])
    # positions stay random: across the table freely; along it the layout (blocks in front
    # of the bounds) spans nearly the table's depth, so it has only millimetres to move
    assert np.ptp(centres[:, 1]) > 0.1 and np.ptp(centres[:, 0]) > 0.001
