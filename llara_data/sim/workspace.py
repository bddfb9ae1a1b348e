"""The fixed part of every scene: VIMA's dark-grey workspace (table) on a light-grey ground.

The table top is the plane z = 0, spanning VIMA's action bounds (x 0.25..0.75 m,
y -0.5..0.5 m); the ground lies just below it and reaches past both cameras' views.
Physics and looks are kept apart: a world holds one invisible collision plane at z = 0
(one static body for everything to rest on, half the contact work of a table box on a
ground box), and `rendering` draws the table and ground once, as a backdrop.
"""

from __future__ import annotations

from functools import partial

from llara_data.episode import SEG_GROUND, SEG_TABLE
from llara_data.sim.bullet import BulletClient, pybullet

TABLE_CENTRE = (0.5, 0.0)
TABLE_SIZE = (0.5, 1.0)  # metres along x and y
TABLE_X = (0.25, 0.75)
TABLE_Y = (-0.5, 0.5)
TABLE_RGBA = (0.2, 0.2, 0.2, 1.0)  # renders 47, as VIMA's table does
GROUND_RGBA = (1.0, 1.0, 1.0, 1.0)  # shaded, renders light grey (239) as VIMA's ground does
TABLE_THICKNESS = 0.001
GROUND_HALF = (5.0, 5.0, TABLE_THICKNESS / 2)
TABLE_HALF = (TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2, TABLE_THICKNESS / 2)
INVISIBLE = (1.0, 1.0, 1.0, 0.0)  # TinyRenderer skips bodies of alpha 0 altogether


def add_floor(client: BulletClient) -> dict[int, int]:
    """The collision plane z = 0 that objects rest on (invisible); returns {body: segmentation id}.

    A body without a visual shape would be drawn from its collision shape, hence the
    transparent one.
    """
    body = client.createMultiBody(
        baseMass=0,
        baseCollisionShapeIndex=client.cached("floor collision", lambda: client.createCollisionShape(pybullet.GEOM_PLANE)),
        baseVisualShapeIndex=client.cached(
            "floor visual", lambda: client.createVisualShape(pybullet.GEOM_BOX, halfExtents=TABLE_HALF, rgbaColor=INVISIBLE)
        ),
    )
    return {body: SEG_TABLE}


def draw_workspace(client: BulletClient) -> dict[int, int]:
    """The ground and the table as visible boxes, for the backdrop; returns {body: segmentation id}."""
    bodies = {}
    for half, z, rgba, seg_id in (
        (GROUND_HALF, -1.5 * TABLE_THICKNESS, GROUND_RGBA, SEG_GROUND),
        (TABLE_HALF, -TABLE_THICKNESS / 2, TABLE_RGBA, SEG_TABLE),
    ):
        make = partial(client.createVisualShape, pybullet.GEOM_BOX, halfExtents=half, rgbaColor=rgba)
        visual = client.cached(("workspace", seg_id), make)
        bodies[client.createMultiBody(baseMass=0, baseVisualShapeIndex=visual, basePosition=(*TABLE_CENTRE, z))] = seg_id
    return bodies
