"""Camera images from pybullet's TinyRenderer, laid over a backdrop rendered once.

TinyRenderer's cost grows with the pixels it covers, and the ground and table cover every
pixel of both views without ever changing: drawn in each frame they took about 8 of a
frame's 9 ms. So worlds keep them invisible, a frame draws only the objects, and pixels
no object covers come from a backdrop rendered once per process and view. With no
shadows or transparency a pixel's colour comes from the nearest surface alone, so the
result is the full render wherever objects rest on or above the table.

The objects cover a fifth of a frame at most, and TinyRenderer clears, draws and reads
back every pixel it is given, drawn or not: so a frame draws only the window the world
says its objects can cover (`Window`), through the same camera's projection narrowed to
that window, whose pixels are sampled where the whole image's are. The frame is the whole
render's but for rounding: where two surfaces in contact meet at the same depth, the tie
can go the other way (12 mask pixels in 137 million over 390 episodes of the 13 training
tasks, none of them moving a box), and 2 texture samples in 100,000 land on the next
texel. A window that turns out too small (an object drawn on its edge) is drawn again whole.

Backdrops: `WORKSPACE` (ground and table, segmentation 0 and 1, as in episode frames)
and `BLANK` (white, segmentation 0, as VIMA's prompt images of one object).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from llara_data.episode import SEG_GROUND, View
from llara_data.sim.bullet import BulletClient, pybullet
from llara_data.sim.cameras import CAMERAS, CameraSpec
from llara_data.sim.workspace import draw_workspace

WORKSPACE = "workspace"
BLANK = "blank"
BACKDROPS = (WORKSPACE, BLANK)


@dataclass(frozen=True)
class Window:
    """Pixel rows r0:r1 and columns c0:c1 of a view."""

    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def empty(self) -> bool:
        return self.r1 <= self.r0 or self.c1 <= self.c0


def _raw(client: BulletClient, camera: CameraSpec, window: Window | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(RGB (h, w, 3), body id per pixel (h, w), -1 where nothing was drawn) of the whole
    image, or of a window of it."""
    win = window or Window(0, camera.height, 0, camera.width)
    height, width = win.r1 - win.r0, win.c1 - win.c0
    _, _, rgba, _, seg = client.getCameraImage(
        width,
        height,
        camera.view_matrix,
        camera.projection_matrix if window is None else _narrowed(camera, win),
        shadow=0,
        renderer=pybullet.ER_TINY_RENDERER,
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3]
    return rgb, np.asarray(seg).reshape(height, width)


def _narrowed(camera: CameraSpec, window: Window) -> tuple[float, ...]:
    """The camera's projection, column-major, mapping the window onto the whole clip square:
    its pixels then fall where the full image's do (TinyRenderer's rows run top-down)."""
    height, width = window.r1 - window.r0, window.c1 - window.c0
    narrow = np.eye(4)
    narrow[0, 0], narrow[0, 3] = camera.width / width, (camera.width - 2 * window.c0) / width - 1
    narrow[1, 1], narrow[1, 3] = camera.height / height, 1 - (camera.height - 2 * window.r0) / height
    full = np.array(camera.projection_matrix).reshape(4, 4, order="F")
    return tuple((narrow @ full).flatten(order="F").tolist())


def _draw(client: BulletClient, camera: CameraSpec, window: Window | None) -> tuple[np.ndarray, np.ndarray, Window]:
    """The bodies drawn in the window (or the whole image), and the window they fill: the
    whole image when something drawn touches an inner edge of the window."""
    whole = Window(0, camera.height, 0, camera.width)
    if window is None or window == whole:
        return (*_raw(client, camera), whole)
    drawn, bodies = _raw(client, camera, window)
    edges = (
        (window.r0 > 0 and (bodies[0] >= 0).any())
        or (window.r1 < camera.height and (bodies[-1] >= 0).any())
        or (window.c0 > 0 and (bodies[:, 0] >= 0).any())
        or (window.c1 < camera.width and (bodies[:, -1] >= 0).any())
    )
    if edges:
        return (*_raw(client, camera), whole)
    return drawn, bodies, window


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


def render(
    client: BulletClient, view: str, segmentation: dict[int, int], backdrop_name: str, window: Window | None = None
) -> View:
    """RGB and instance segmentation of one camera: bodies map to ids by `segmentation`
    (bodies it lacks, and the backdrop, keep the backdrop's ids). With `window`, the
    bodies cover only that window of the view (an empty one: the backdrop alone)."""
    if view not in CAMERAS:
        raise ValueError(f"unknown view {view!r}; known: {', '.join(CAMERAS)}")
    back = backdrop(view, backdrop_name)
    rgb, segm = back.rgb.copy(), back.segm.copy()
    if window is not None and window.empty:
        return View(rgb=rgb, segm=segm)
    drawn, bodies, at = _draw(client, CAMERAS[view], window)
    rows, cols = np.nonzero(bodies >= 0)  # objects cover a few percent of the frame: work on those pixels
    hit = bodies[rows, cols]
    drawn_at = drawn[rows, cols]
    rows += at.r0
    cols += at.c0
    rgb[rows, cols] = drawn_at
    lut = np.full(max(max(segmentation, default=0), int(hit.max(initial=0))) + 1, -1, dtype=np.int16)
    for body, oid in segmentation.items():
        lut[body] = oid
    ids = lut[hit]
    known = ids >= 0
    segm[rows[known], cols[known]] = ids[known]
    return View(rgb=rgb, segm=segm)
