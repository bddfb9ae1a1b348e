"""Motion primitives, VIMA style: an action is two poses, and a primitive acts them out.

The arm is not modelled (VIMA hides it from its cameras too); only its end effector acts.

`pick_place` (suction): the cup comes straight down at pose0 and holds whatever it
touches first. The held object is carried kinematically, keeping its offset to the cup,
turned by the yaw of pose1 relative to pose0 about the cup, lowered at pose1 until it is
just above the surface below it, released, and physics runs until everything rests.
Only x, y of the positions matter (the cup finds heights by contact) and only the yaw of
the quaternions (the cup turns about the vertical).

`push` (spatula): a thin blade stands on the table at pose0, across the direction to
pose1, and slides to pose1, pushing what it meets (it passes through static bodies: the
table, bases, props); it starts and stops gently, so what it pushes stops with it rather
than sliding on. Then it is lifted away and physics settles.
The quaternions are kept in the action (VIMA writes the blade's heading there) but the
blade always faces its direction of travel. Start pose0 a little behind what is to be
pushed: a blade placed on top of an object would shove it aside.
"""

from __future__ import annotations

import math

import numpy as np

from llara_data.episode import Action
from llara_data.sim.bullet import pybullet
from llara_data.sim.poses import Position, Quaternion, quaternion_yaw, yaw_quaternion
from llara_data.sim.world import PHYSICS_HZ, World

CARRY_HEIGHT = 1.0  # metres: where the held object travels, clear of everything
DROP_GAP = 0.002  # metres between the held object and its support at release
SUPPORT_PROBES = 9  # probes per side of the held object's footprint when finding support

BLADE_HALF = (0.005, 0.05, 0.02)  # spatula blade: thin along the push, 10 cm across, 4 cm tall
BLADE_LIFT = 0.002  # metres between the blade and the table
PUSH_SPEED = 0.3  # metres per second, on average: the blade eases in and out
BLADE_MASS = 1.0
BLADE_FORCE = 200.0  # newtons the blade's drive may use


def pick_place(
    world: World,
    pose0_position: Position,
    pose0_rotation: Quaternion,
    pose1_position: Position,
    pose1_rotation: Quaternion,
) -> int | None:
    """Suction-pick at pose0 and place at pose1; returns the moved object's id, or None.

    Nothing moves when the cup touches the table, the ground or a static (base) object.
    """
    oid, touch_z = world.first_hit_below(pose0_position[0], pose0_position[1])
    if oid is None or world.objects[oid].shape.mass == 0:
        return None
    c = world.client
    turn0 = yaw_quaternion(quaternion_yaw(pose0_rotation))
    turn1 = yaw_quaternion(quaternion_yaw(pose1_rotation))
    cup_inv = c.invertTransform((pose0_position[0], pose0_position[1], touch_z), turn0)
    held = c.multiplyTransforms(*cup_inv, *world.pose(oid))
    carried = (pose1_position[0], pose1_position[1], CARRY_HEIGHT)
    position, orientation = c.multiplyTransforms(carried, turn1, *held)
    world.set_pose(oid, position, orientation)
    drop = _height_above_support(world, oid) - DROP_GAP
    world.set_pose(oid, (position[0], position[1], position[2] - drop), orientation)
    world.step_until_settled()
    return oid


def _height_above_support(world: World, oid: int) -> float:
    """Gap between a lifted object's underside and the highest surface under its footprint.

    Probes on a grid over the object's bounding box look down from just below it; only
    those inside its convex footprint count, so a round or turned object is not held up
    by something that only its bounding box overlaps.
    """
    low, high = world.aabb(oid)
    xs = np.linspace(low[0], high[0], SUPPORT_PROBES + 2)[1:-1]
    ys = np.linspace(low[1], high[1], SUPPORT_PROBES + 2)[1:-1]
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    inside = _inside_convex(grid, world.footprint(oid))
    heights, _ = world.heights_below(grid[inside] if inside.any() else grid, start_z=low[2] - 1e-4)
    support = float(np.nanmax(heights)) if np.any(~np.isnan(heights)) else 0.0
    return float(low[2]) - support


def _inside_convex(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Which points (N, 2) lie inside a counter-clockwise convex polygon (K, 2)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    rel = points[:, None, :] - polygon[None, :, :]
    return np.all(edges[None, :, 0] * rel[:, :, 1] - edges[None, :, 1] * rel[:, :, 0] >= 0, axis=1)


def push(world: World, pose0_position: Position, pose1_position: Position) -> list[int]:
    """Slide the spatula blade from pose0 to pose1 along the table; returns the ids of the
    objects that moved more than 5 mm, in id order."""
    start = np.array([pose0_position[0], pose0_position[1]], dtype=float)
    travel = np.array([pose1_position[0], pose1_position[1]], dtype=float) - start
    length = float(np.hypot(*travel))
    before = {oid: np.array(world.pose(oid)[0]) for oid in world.objects}
    if length > 0:
        _slide_blade(world, start, travel, length)
    world.step_until_settled()
    return [oid for oid, was in before.items() if np.linalg.norm(np.array(world.pose(oid)[0]) - was) > 0.005]


def _slide_blade(world: World, start: np.ndarray, travel: np.ndarray, length: float) -> None:
    """A heavy blade, held by a fixed constraint whose anchor moves a little each tick, so
    contacts push objects as a real spatula would; it collides with dragged objects only."""
    c = world.client
    heading = yaw_quaternion(math.atan2(travel[1], travel[0]))
    z = BLADE_HALF[2] + BLADE_LIFT
    blade = c.createMultiBody(
        baseMass=BLADE_MASS,
        baseCollisionShapeIndex=c.cached("blade", lambda: c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=BLADE_HALF)),
        basePosition=(*start, z),
        baseOrientation=heading,
    )
    movable = set(world.movable_bodies())
    for body in range(c.getNumBodies()):
        other = c.getBodyUniqueId(body)
        if other != blade and other not in movable:
            c.setCollisionFilterPair(blade, other, -1, -1, 0)
    anchor = c.createConstraint(
        blade, -1, -1, -1, pybullet.JOINT_FIXED, (0, 0, 0), (0, 0, 0), (*start, z), childFrameOrientation=heading
    )
    ticks = max(1, math.ceil(length / PUSH_SPEED * PHYSICS_HZ))
    for k in range(1, ticks + 1):
        t = k / ticks
        point = start + travel * (t * t * (3 - 2 * t))  # smoothstep: no jolt at either end
        pivot = (float(point[0]), float(point[1]), z)
        c.changeConstraint(anchor, jointChildPivot=pivot, jointChildFrameOrientation=heading, maxForce=BLADE_FORCE)
        c.stepSimulation()
    c.removeConstraint(anchor)
    c.removeBody(blade)


def execute(world: World, action: Action) -> int | None:
    """Act out one Action; returns the id of the object it moved (for a push, the first
    of those it moved), or None."""
    if action.primitive == "pick_place":
        return pick_place(
            world,
            action.pose0_position,
            action.pose0_rotation,
            action.pose1_position,
            action.pose1_rotation,
        )
    if action.primitive == "push":
        moved = push(world, action.pose0_position, action.pose1_position)
        return moved[0] if moved else None
    raise ValueError(f"unknown primitive {action.primitive!r}; known: pick_place, push")
