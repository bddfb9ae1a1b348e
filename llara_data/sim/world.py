"""The tabletop world: a pybullet DIRECT client holding the workspace, objects and cameras.

The world knows nothing of tasks: it places objects, steps physics, answers geometric
questions (what lies under a point, how high the support below is) and renders both
cameras. Every world holds its own client (leased from a per-process pool, emptied, and
given back by `close`), so many can live in one process, one after another or side by
side (threads included), and in several processes at once.

What task authors call:

- `add_object(shape, texture, (x, y), yaw)` -> segmentation id (5, 6, ... in order);
  the object rests on the table (or at `z`, its underside's height). Static shapes
  (bases, props) stay put; dragged ones fall and collide. `remove_object(id)`.
- `objects` (id -> PlacedObject with its Shape and Texture), `pose`, `poses`,
  `set_pose` (teleport and stop), `aabb`, `footprint` (outline on the table),
  `step`, `step_until_settled`.
- `first_hit_below(x, y)` and `heights_below(points)`: straight-down probes, as the
  suction cup finds what it touches.
- `render(view)` -> View (RGB and segmentation with episode ids; 0 ground, 1 table)
  and `observe()` -> both views and every pose.

Physics follows VIMA-Bench: 240 Hz, gravity -9.8, and after an action the world steps
until every body moves slower than 5 mm/s (at most 1000 steps).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from llara_data.episode import FIRST_OBJECT_ID, VIEWS, Observation, View
from llara_data.sim import rendering
from llara_data.sim.bullet import BulletClient, pybullet
from llara_data.sim.cameras import CAMERAS
from llara_data.sim.poses import Pose, Position, Quaternion, quaternion_yaw, yaw_quaternion
from llara_data.sim.shapes import BoxPart, CylinderPart, HullPart, Shape, get_shape
from llara_data.sim.textures import Texture, get_texture, texture_file
from llara_data.sim.workspace import TABLE_CENTRE, TABLE_SIZE, TABLE_X, TABLE_Y, add_floor

__all__ = ["TABLE_CENTRE", "TABLE_SIZE", "TABLE_X", "TABLE_Y", "PlacedObject", "Pose", "World"]

PHYSICS_HZ = 240
GRAVITY = -9.8
SETTLED_SPEED = 5e-3  # m/s: every body slower than this counts as at rest
MAX_SETTLE_STEPS = 1000
RAY_TOP = 2.0  # metres: rays looking down start here, above anything on the table
RAY_BOTTOM = -1.0
MAX_OBJECT_ID = 255  # segmentation masks hold one byte per pixel
WINDOW_MARGIN = 2  # pixels around the objects' projected bounds that a frame also draws


@cache
def _mesh_arguments(shape: str) -> dict[str, list]:
    """A shape's visual mesh as the lists pybullet takes, converted once per process."""
    mesh = get_shape(shape).mesh
    return {
        "vertices": mesh.vertices.tolist(),
        "indices": mesh.indices.tolist(),
        "normals": mesh.normals.tolist(),
        "uvs": mesh.uvs.tolist(),
    }


@cache
def _mesh_corners(shape: str) -> np.ndarray:
    """The 8 corners (8, 3) of a shape's visual mesh's bounds, in its body frame."""
    vertices = get_shape(shape).mesh.vertices
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    return np.array([[(low, high)[i >> k & 1][k] for k in range(3)] for i in range(8)])


@dataclass(frozen=True)
class PlacedObject:
    """An object in the world: its segmentation id, pybullet body and what it looks like."""

    object_id: int
    body: int
    shape: Shape
    texture: Texture


class World:
    """One tabletop scene in its own pybullet client; use as a context manager or call close().

    `with_table=False` makes an empty world, without even a floor, whose frames lie on a
    white backdrop: for prompt images, where nothing is stepped. `render(view, backdrop=...)`
    can choose the backdrop per frame.
    """

    def __init__(self, with_table: bool = True) -> None:
        self._client: BulletClient | None = BulletClient.lease()
        self._client.setPhysicsEngineParameter(fixedTimeStep=1.0 / PHYSICS_HZ, deterministicOverlappingPairs=1)
        self._client.setGravity(0, 0, GRAVITY)
        self._segmentation: dict[int, int] = {}
        self._objects: dict[int, PlacedObject] = {}
        self._next_id = FIRST_OBJECT_ID
        self._edits = 0  # objects added or removed, client handed out: what a pose snapshot cannot tell
        self._last_frames: dict[tuple[str, str], tuple[tuple, View]] = {}
        self.backdrop = rendering.WORKSPACE if with_table else rendering.BLANK
        if with_table:
            self._segmentation.update(add_floor(self._client))

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Give the client back (emptied); the world is unusable afterwards."""
        if self._client is not None:
            self._client.release()
            self._client = None

    @property
    def client(self) -> BulletClient:
        """The pybullet client, for primitives that need calls the world does not wrap (which
        may change anything, so the last frames no longer count)."""
        self._edits += 1
        return self._client

    @property
    def objects(self) -> dict[int, PlacedObject]:
        """Placed objects by segmentation id, in the order they were added."""
        return dict(self._objects)

    # ----- building -------------------------------------------------------------------

    def add_object(
        self,
        shape: str,
        texture: str,
        position: tuple[float, float],
        yaw: float = 0.0,
        object_id: int | None = None,
        z: float = 0.0,
    ) -> int:
        """Place a shape at (x, y) turned by `yaw`, its underside at height `z` (0: on the
        table); returns its segmentation id.

        Ids run from FIRST_OBJECT_ID in the order objects are added unless one is given
        (prompt images reuse the episode's ids); an id given out is never given again.
        """
        spec, look = get_shape(shape), get_texture(texture)
        oid = object_id if object_id is not None else self._next_id
        if oid in self._objects or not FIRST_OBJECT_ID <= oid <= MAX_OBJECT_ID:
            raise ValueError(f"object id {oid} is taken, reserved or beyond {MAX_OBJECT_ID}")
        collision, visual = self._shape_ids(spec)
        c = self._client
        body = c.createMultiBody(
            baseMass=spec.mass,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=(position[0], position[1], z + spec.size[2] / 2),
            baseOrientation=yaw_quaternion(yaw),
        )
        if look.draw is None:
            c.changeVisualShape(body, -1, rgbaColor=look.rgba)
        else:
            c.changeVisualShape(body, -1, rgbaColor=look.rgba, textureUniqueId=self._texture_id(look.name))
        self._segmentation[body] = oid
        self._objects[oid] = PlacedObject(oid, body, spec, look)
        self._edits += 1
        self._next_id = max(self._next_id, oid + 1)
        return oid

    def remove_object(self, object_id: int) -> None:
        """Take an object out of the world."""
        placed = self._objects.pop(object_id)
        del self._segmentation[placed.body]
        self._client.removeBody(placed.body)
        self._edits += 1

    def _texture_id(self, name: str) -> int:
        c = self._client
        return c.cached(("texture", name), lambda: c.loadTexture(texture_file(name)))

    def _shape_ids(self, shape: Shape) -> tuple[int, int]:
        """pybullet (collision, visual) shape ids, made once per client and shape: bodies
        share them, and each body gets its own colour or texture."""
        c = self._client
        visual = c.cached(
            ("visual", shape.name),
            lambda: c.createVisualShape(pybullet.GEOM_MESH, rgbaColor=(1.0, 1.0, 1.0, 1.0), **_mesh_arguments(shape.name)),
        )
        return c.cached(("collision", shape.name), lambda: self._collision(shape.collision)), visual

    def _collision(self, parts: tuple[BoxPart | CylinderPart | HullPart, ...]) -> int:
        c = self._client
        if len(parts) == 1 and isinstance(parts[0], HullPart):
            return c.createCollisionShape(pybullet.GEOM_MESH, vertices=list(parts[0].points))
        if len(parts) == 1 and isinstance(parts[0], BoxPart) and parts[0].position == (0.0, 0.0, 0.0):
            return c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=parts[0].half_extents)
        return self._compound(parts)

    def _compound(self, parts: tuple[BoxPart | CylinderPart | HullPart, ...]) -> int:
        c = self._client
        types, halves, radii, lengths, turns = [], [], [], [], []
        for part in parts:
            if isinstance(part, BoxPart):
                types.append(pybullet.GEOM_BOX)
                halves.append(part.half_extents)
                radii.append(0.0)
                lengths.append(0.0)
                turns.append(c.getQuaternionFromEuler((0.0, part.tilt, part.yaw)))
            elif isinstance(part, CylinderPart):
                types.append(pybullet.GEOM_CYLINDER)
                halves.append((0.0, 0.0, 0.0))
                radii.append(part.radius)
                lengths.append(part.height)
                turns.append((0.0, 0.0, 0.0, 1.0))
            else:
                raise ValueError("a convex hull cannot be part of a compound collision shape")
        return c.createCollisionShapeArray(
            shapeTypes=types,
            halfExtents=halves,
            radii=radii,
            lengths=lengths,
            collisionFramePositions=[p.position for p in parts],
            collisionFrameOrientations=turns,
        )

    # ----- state ----------------------------------------------------------------------

    def pose(self, object_id: int) -> Pose:
        """Position (metres) and xyzw orientation of an object's frame."""
        body = self._objects[object_id].body
        position, orientation = self._client.getBasePositionAndOrientation(body)
        return tuple(map(float, position)), tuple(map(float, orientation))

    def poses(self) -> dict[int, Pose]:
        """The pose of every object, by segmentation id."""
        return {oid: self.pose(oid) for oid in self._objects}

    def set_pose(self, object_id: int, position: Position, orientation: Quaternion) -> None:
        """Teleport an object and stop it, as the kinematic suction gripper does."""
        body = self._objects[object_id].body
        self._client.resetBasePositionAndOrientation(body, position, orientation)
        self._client.resetBaseVelocity(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def aabb(self, object_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (min xyz, max xyz) of an object as placed now."""
        low, high = self._client.getAABB(self._objects[object_id].body)
        return np.array(low), np.array(high)

    def footprint(self, object_id: int) -> np.ndarray:
        """The convex outline (K, 2) an upright object covers on the table now, in x, y."""
        (x, y, _), orientation = self.pose(object_id)
        yaw = quaternion_yaw(orientation)
        c, s = np.cos(yaw), np.sin(yaw)
        return self._objects[object_id].shape.footprint @ np.array([[c, s], [-s, c]]) + (x, y)

    def movable_bodies(self) -> list[int]:
        """pybullet bodies of the objects physics moves (the dragged ones)."""
        return [o.body for o in self._objects.values() if o.shape.mass > 0]

    def step(self, steps: int = 1) -> None:
        """Advance physics by `steps` ticks of 1/240 s."""
        for _ in range(steps):
            self._client.stepSimulation()

    def step_until_settled(self, max_steps: int = MAX_SETTLE_STEPS) -> int:
        """Step physics until every movable body is slower than 5 mm/s; returns steps taken."""
        moving = self.movable_bodies()
        if not moving:
            return 0
        step, velocity = self._client.stepSimulation, self._client.getBaseVelocity
        limit = SETTLED_SPEED**2
        for count in range(1, max_steps + 1):
            step()
            for body in moving:
                vx, vy, vz = velocity(body)[0]
                if vx * vx + vy * vy + vz * vz >= limit:
                    break
            else:
                return count
        return max_steps

    # ----- geometric queries ------------------------------------------------------------

    def first_hit_below(self, x: float, y: float) -> tuple[int | None, float]:
        """What a straight-down probe at (x, y) touches first: (object id or None, height)."""
        hit = self._client.rayTest((x, y, RAY_TOP), (x, y, RAY_BOTTOM))[0]
        body, position = hit[0], hit[3]
        if body < 0:
            return None, 0.0
        oid = self._segmentation.get(body)
        return (oid if oid in self._objects else None), float(position[2])

    def heights_below(self, points: np.ndarray, start_z: float | np.ndarray = RAY_TOP) -> tuple[np.ndarray, np.ndarray]:
        """Height of the first surface below each (x, y) in `points`, looking down from start_z.

        Returns (N,) heights with NaN where nothing was hit, and the hit object ids (N,) with
        -1 for the table, the ground or nothing.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        starts = np.column_stack([pts[:, :2], np.broadcast_to(start_z, len(pts))])
        ends = np.column_stack([pts[:, :2], np.full(len(pts), RAY_BOTTOM)])
        hits = self._client.rayTestBatch(starts.tolist(), ends.tolist())
        heights = np.array([h[3][2] if h[0] >= 0 else np.nan for h in hits])
        ids = np.array([self._segmentation.get(h[0], -1) if h[0] >= 0 else -1 for h in hits])
        ids[ids < FIRST_OBJECT_ID] = -1
        return heights, ids

    # ----- rendering ------------------------------------------------------------------

    def render(self, view: str, backdrop: str | None = None) -> View:
        """RGB and instance segmentation of one camera, ids as in the Episode.

        `backdrop` defaults to the world's (`rendering.WORKSPACE` with a table, else
        `rendering.BLANK`). A frame asked for again while nothing changed (the oracle looks
        at the top view right after an observation did) is the last one, copied.
        """
        name = backdrop or self.backdrop
        c = self._client
        bodies = tuple(c.getBodyUniqueId(index) for index in range(c.getNumBodies()))
        poses = tuple(c.getBasePositionAndOrientation(body) for body in bodies)
        state = (self._edits, bodies, poses)
        last = self._last_frames.get((view, name))
        if last is None or last[0] != state:
            known = all(body in self._segmentation for body in bodies)  # else a body added on the client itself
            window = self._window(view, dict(zip(bodies, poses, strict=True))) if known else None
            frame = rendering.render(c, view, self._segmentation, name, window)
            last = state, View(rgb=frame.rgb.copy(), segm=frame.segm.copy())
            self._last_frames[(view, name)] = last
            return frame
        return View(rgb=last[1].rgb.copy(), segm=last[1].segm.copy())

    def _window(self, view: str, poses: dict[int, Pose]) -> rendering.Window:
        """The pixels of a view that the objects can cover: their visual meshes' bounds, as
        placed now, projected, and a margin. With only its floor (invisible) and objects in
        the client, the objects are all a world draws."""
        camera = CAMERAS[view]
        corners = []
        for placed in self._objects.values():
            position, orientation = poses[placed.body]
            turn = np.array(self._client.getMatrixFromQuaternion(orientation)).reshape(3, 3)
            corners.append(_mesh_corners(placed.shape.name) @ turn.T + position)
        if not corners:
            return rendering.Window(0, 0, 0, 0)
        uv = camera.project(np.concatenate(corners))
        (u0, v0), (u1, v1) = np.floor(uv.min(axis=0)), np.ceil(uv.max(axis=0))
        return rendering.Window(
            max(int(v0) - WINDOW_MARGIN, 0),
            min(int(v1) + 1 + WINDOW_MARGIN, camera.height),
            max(int(u0) - WINDOW_MARGIN, 0),
            min(int(u1) + 1 + WINDOW_MARGIN, camera.width),
        )

    def observe(self) -> Observation:
        """Both views and every object's pose, now."""
        return Observation(views={v: self.render(v) for v in VIEWS}, poses=self.poses())
