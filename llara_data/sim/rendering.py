"""Camera images from pybullet's TinyRenderer, laid over a backdrop rendered once.

TinyRenderer's cost grows with the pixels it covers, and the ground and table cover every
pixel of both views without ever changing: drawn in each frame they took about 8 of a
frame's 9 ms. So worlds keep them invisible, a frame draws only the objects, and pixels
no object covers come from a backdrop rendered once per process and view. With no
shadows or transparency a pixel's colour comes from the nearest surface alone, so the
result is the full render wherever objects rest on or above the table.

Backdrops: `WORKSPACE` (ground and table, segmentation 0 and 1, as in episode frames)
and `BLANK` (white, segmentation 0, as VIMA's prompt images of one object).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from llara_data.episode import SEG_GROUND, View
from llara_data.sim.bullet import BulletClient, pybullet
from llara_data.sim.cameras import CAMERAS, CameraSpec
from llara_data.sim.workspace import draw_workspace

WORKSPACE = "workspace"
BLANK = "blank"
BACKDROPS = (WORKSPACE, BLANK)


def _raw(client: BulletClient, camera: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """(RGB (H, W, 3), body id per pixel (H, W), -1 where nothing was drawn)."""
    _, _, rgba, _, seg = client.getCameraImage(
        camera.width,
        camera.height,
        camera.view_matrix,
        camera.projection_matrix,
        shadow=0,
        renderer=pybullet.ER_TINY_RENDERER,
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)[..., :3]
    return rgb, np.asarray(seg).reshape(camera.height, camera.width)


@cache
def backdrop(view: str, name: str) -> View:
    """The backdrop image of a view (read-only arrays, shared by every frame)."""
    camera = CAMERAS[view]
    if name == BLANK:
        rgb = np.full((camera.height, camera.width, 3), 255, np.uint8)
        segm = np.full((camera.height, camera.width), SEG_GROUND, np.uint8)
    elif name == WORKSPACE:
        client = BulletClient.lease()
        try:
            ids = draw_workspace(client)
            drawn, bodies = _raw(client, camera)
        finally:
            client.release()
        rgb = np.ascontiguousarray(drawn)
        segm = np.vectorize(lambda b: ids.get(int(b), SEG_GROUND), otypes=[np.uint8])(bodies)
    else:
        raise ValueError(f"unknown backdrop {name!r}; known: {', '.join(BACKDROPS)}")
    for array in (rgb, segm):
        array.flags.writeable = False
    return View(rgb=rgb, segm=segm)


def render(client: BulletClient, view: str, segmentation: dict[int, int], backdrop_name: str) -> View:
    """RGB and instance segmentation of one camera: bodies map to ids by `segmentation`
    (bodies it lacks, and the backdrop, keep the backdrop's ids)."""
    if view not in CAMERAS:
        raise ValueError(f"unknown view {view!r}; known: {', '.join(CAMERAS)}")
    back = backdrop(view, backdrop_name)
    drawn, bodies = _raw(client, CAMERAS[view])
    rgb, segm = back.rgb.copy(), back.segm.copy()
    rows, cols = np.nonzero(bodies >= 0)  # objects cover a few percent of the frame: work on those pixels
    hit = bodies[rows, cols]
    rgb[rows, cols] = drawn[rows, cols]
    lut = np.full(max(max(segmentation, default=0), int(hit.max(initial=0))) + 1, -1, dtype=np.int16)
    for body, oid in segmentation.items():
        lut[body] = oid
    ids = lut[hit]
    known = ids >= 0
    segm[rows[known], cols[known]] = ids[known]
    return View(rgb=rgb, segm=segm)
