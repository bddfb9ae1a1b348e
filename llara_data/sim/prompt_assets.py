"""Prompt images, as VIMA shows them for placeholders: one object alone (`{dragged_obj}`)
or a whole scene (`{scene}` in rearrange, the frames of follow_order).

A `Studio` is an empty world kept for one episode's prompt images: each image places
its objects, renders both views and takes them out again, so nothing there ever moves.
An object alone looks the same in every episode, so each process renders each (shape,
texture) once and keeps the rectangle it fills (`_alone`).
Segmentation holds the episode's object ids. An object alone lies on a white backdrop
with 0 elsewhere (VIMA's own prompt masks use 0 for the object and 255 elsewhere; an
Episode keeps one id meaning throughout, so importers convert VIMA's masks); a scene lies
on the workspace, with 0 for the ground and 1 for the table as in episode frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from llara_data.episode import VIEWS, View
from llara_data.sim import rendering
from llara_data.sim.poses import Pose
from llara_data.sim.workspace import TABLE_CENTRE
from llara_data.sim.world import World


@dataclass(frozen=True)
class SceneItem:
    """One object of a scene image: its episode id, what it is and where it stands."""

    object_id: int
    shape: str
    texture: str
    pose: Pose


ALONE_CACHE = 4096  # (shape, texture) pairs kept per process: VIMA has 29 x 82, about 11 kB each


@lru_cache(maxsize=ALONE_CACHE)
def _alone(shape: str, texture: str) -> dict[str, tuple[int, int, int, int, np.ndarray, np.ndarray]]:
    """An object alone, per view: the rectangle its pixels fill (rows r0:r1, columns c0:c1),
    its RGB there and its mask. The image depends on the shape and texture alone, and
    episodes ask for the same ones again and again."""
    out = {}
    with World(with_table=False) as world:
        oid = world.add_object(shape, texture, TABLE_CENTRE, yaw=0.0)
        for view in VIEWS:
            frame = world.render(view, rendering.BLANK)
            mask = frame.segm == oid
            rows, cols = np.nonzero(mask)
            r0, r1, c0, c1 = (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1) if len(rows) else (0, 0, 0, 0)
            crop = frame.rgb[r0:r1, c0:c1].copy(), mask[r0:r1, c0:c1].copy()
            for array in crop:
                array.flags.writeable = False
            out[view] = (int(r0), int(r1), int(c0), int(c1), *crop)
    return out


class Studio:
    """An empty world for prompt images; use as a context manager or call close()."""

    def __init__(self) -> None:
        self._world = World(with_table=False)

    def __enter__(self) -> Studio:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._world.close()

    def object_alone(self, shape: str, texture: str, object_id: int) -> dict[str, View]:
        """Both views of one object at the table centre, yaw 0, on a white backdrop."""
        views = {}
        for view, (r0, r1, c0, c1, rgb, mask) in _alone(shape, texture).items():
            back = rendering.backdrop(view, rendering.BLANK)
            frame = View(rgb=back.rgb.copy(), segm=back.segm.copy())
            frame.rgb[r0:r1, c0:c1] = rgb
            frame.segm[r0:r1, c0:c1][mask] = object_id
            views[view] = frame
        return views

    def scene(self, items: Sequence[SceneItem]) -> dict[str, View]:
        """Both views of the workspace holding these objects at these poses (as placed, no
        physics: give poses of objects at rest)."""
        for item in items:
            self._world.add_object(item.shape, item.texture, TABLE_CENTRE, object_id=item.object_id)
            self._world.set_pose(item.object_id, *item.pose)
        try:
            return {view: self._world.render(view, rendering.WORKSPACE) for view in VIEWS}
        finally:
            for item in items:
                self._world.remove_object(item.object_id)
