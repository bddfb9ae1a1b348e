"""The sweep tasks' geometry: the bounds' own frame, axis-aligned boxes in it, and the
footprints of the props (the three-sided bounds, the line, the small blocks).

Everything is laid out in the bounds' frame: a points into the bounds from their open
side (the shape's -x side, so at yaw 0 the opening faces the far edge of the table), b
across. Sizes come from the shapes themselves (`sim.shapes`), so a change there moves
the zone and the line with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from llara_data.sim.shapes import get_shape
from llara_data.sim.workspace import TABLE_X, TABLE_Y

BOUNDS = "three-sided rectangle"
LINE = "line"
BLOCK = "small block"


@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle in the bounds' frame: lo and hi are (a, b)."""

    lo: tuple[float, float]
    hi: tuple[float, float]

    def grown(self, d: float) -> Box:
        return Box((self.lo[0] - d, self.lo[1] - d), (self.hi[0] + d, self.hi[1] + d))

    def overlaps(self, other: Box) -> bool:
        return all(self.lo[i] < other.hi[i] and other.lo[i] < self.hi[i] for i in (0, 1))

    def holds(self, points: np.ndarray) -> bool:
        """Whether every point (N, 2) lies inside."""
        return bool(np.all((points >= self.lo) & (points <= self.hi)))

    def distance(self, point: np.ndarray) -> float:
        """From a point outside to the box (0 inside)."""
        d = np.maximum(np.maximum(np.array(self.lo) - point, point - np.array(self.hi)), 0.0)
        return float(np.hypot(*d))

    def corners(self) -> np.ndarray:
        (a0, b0), (a1, b1) = self.lo, self.hi
        return np.array([[a0, b0], [a1, b0], [a1, b1], [a0, b1]])


def polygon_overlaps(polygon: np.ndarray, box: Box) -> bool:
    """Whether a convex polygon (K, 2) and a box share a point: no separating axis among
    the box's axes and the polygon's edge normals."""
    if not box.overlaps(Box(tuple(polygon.min(axis=0)), tuple(polygon.max(axis=0)))):
        return False
    corners = box.corners()
    edges = np.roll(polygon, -1, axis=0) - polygon
    for normal in np.column_stack([edges[:, 1], -edges[:, 0]]):
        p, q = polygon @ normal, corners @ normal
        if p.max() < q.min() or q.max() < p.min():
            return False
    return True


def _inside() -> Box:
    """The bounds' inside: from the open side to the closed bar's inner face, between the
    side bars' inner faces (from the shape's collision bars)."""
    shape = get_shape(BOUNDS)
    bars = shape.collision
    closed = min(p.position[0] - p.half_extents[0] for p in bars if p.half_extents[0] < p.half_extents[1])
    side = min(abs(p.position[1]) - p.half_extents[1] for p in bars if p.half_extents[0] > p.half_extents[1])
    return Box((-shape.size[0] / 2, -side), (closed, side))


INSIDE = _inside()
_HALF = (get_shape(BOUNDS).size[0] / 2, get_shape(BOUNDS).size[1] / 2)
OUTLINE = Box((-_HALF[0], -_HALF[1]), _HALF)  # the bounds' footprint
LINE_HALF = (get_shape(LINE).size[0] / 2, get_shape(LINE).size[1] / 2)
RADIUS = get_shape(BLOCK).footprint_radius  # a block's footprint at any yaw lies within it


def line_at(a: float, b: float) -> Box:
    """The line's footprint with its centre at (a, b), lying across the bounds' axis."""
    return Box((a - LINE_HALF[0], b - LINE_HALF[1]), (a + LINE_HALF[0], b + LINE_HALF[1]))


@dataclass(frozen=True)
class Frame:
    """The bounds' frame in the table frame: world = centre + R(yaw) (a, b)."""

    centre: tuple[float, float]
    yaw: float

    @property
    def _rotation(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s], [s, c]])

    def to_world(self, local: np.ndarray) -> np.ndarray:
        return np.asarray(local) @ self._rotation.T + self.centre

    def to_local(self, world: np.ndarray) -> np.ndarray:
        return (np.asarray(world) - self.centre) @ self._rotation


def fit_frame(rng: np.random.Generator, yaw: float, extent: np.ndarray, margin: float = 0.005) -> Frame | None:
    """A frame at this yaw, its centre drawn so that every extent point lies on the table."""
    turned = Frame((0.0, 0.0), yaw).to_world(extent)
    low = np.array([TABLE_X[0], TABLE_Y[0]]) + margin - turned.min(axis=0)
    high = np.array([TABLE_X[1], TABLE_Y[1]]) - margin - turned.max(axis=0)
    if np.any(low > high):
        return None
    return Frame(tuple(float(v) for v in rng.uniform(low, high)), yaw)
