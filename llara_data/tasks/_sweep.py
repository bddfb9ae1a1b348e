"""What sweep_without_exceeding and sweep_without_touching share: the layout, a push
planner that keeps blocks clear of the constraint line, and the checks.

VIMA's sweep tasks: "Sweep {det} {swept_obj} into {bounds} without exceeding|touching
{constraint}." One to three small blocks of one texture (the swept object; 1, 2 or 3 with
probabilities 0.5, 0.25, 0.25, VIMA's draw) and as many distractor blocks of another
texture; the bounds are a three-sided rectangle, the constraint a line of another base
texture. {det} is a word: "any" and "one" mean one block, "two" and "three" that many,
"all" every swept block; only counts up to the number of swept blocks are drawn, and the
count must be met exactly (VIMA's rule: more blocks in the zone is a failure).

Everything is laid out in the bounds' own frame: a points into the bounds from their open
side (the shape's -x side, so at yaw 0 the opening faces the far edge of the table), b
across. The swept blocks start in a region in front of the opening; the task module says
where the line lies and what the zone is (`line_box`, `zone`) and what breaks the
constraint (`breaks`). As in VIMA-Bench, the bounds and the line never turn: VIMA sets
both at a fixed yaw of -pi/2 of its own assets, so in the front view the bounds open
towards the camera and the line runs across the image, left to right (about 84 x 7 px).
In our bounds frame, whose open side is the shape's -x side, that is YAW = pi. Only the
position is drawn, at random where the whole layout fits the table, and the swept
objects as VIMA draws them. Distractors stand anywhere else on the table, clear of
everything the sweep uses.

The oracle pushes one block at a time along the bounds' axes: straight into the zone, or
first sideways into a lane whose straight path keeps clear of the line, then straight in.
Each push is planned against a model of the spatula (`sim.primitives.push`) measured on
small blocks: the block ends PUSH_OFFSET ahead of where the blade stops, give or take
OVERSHOOT / UNDERSHOOT along the push and DRIFT across it; no push may come near another
block, and a block's swept path keeps SLACK (text coordinates included) from the line.
A reset draws the number of blocks and {det} first, then layouts until that plan reaches
the count on paper (placed blocks taken as landing anywhere near their aims), so the
oracle, which replans from the world before every push, starts from a solvable scene.

Checks: a block counts when every point of its footprint lies in the zone (2 mm of give,
for a block resting against a bar). The constraint
is tracked from check to check: each swept block's footprint is swept along the segment
from where it was at the previous check to where it is, so a block that crossed the line
during a push breaks it too (VIMA checks during the simulation; a task sees the world only
between actions). Failure: the constraint broke, more blocks than the count are in the
zone, a distractor has any point in the zone, or a swept block left the workspace.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from llara_data.episode import Action, ObjectInfo
from llara_data.sim.poses import IDENTITY
from llara_data.sim.primitives import BLADE_HALF
from llara_data.sim.shapes import BASE, DRAGGED, get_shape
from llara_data.sim.workspace import TABLE_X, TABLE_Y
from llara_data.sim.world import World
from llara_data.tasks.base import Task, TaskState, choose, in_workspace, partition_textures

BOUNDS = "three-sided rectangle"
LINE = "line"
BLOCK = "small block"
DETERMINERS = {"any": 1, "one": 1, "two": 2, "three": 3}  # VIMA's words; "all" is every block
BLOCK_COUNTS = (1, 2, 3)
BLOCK_COUNT_P = (0.5, 0.25, 0.25)

# The push model, measured on `sim.primitives.push` with small blocks (metres).
LEAD = 0.015  # gap between the blade and the block when the blade is set down
PUSH_OFFSET = 0.025  # block centre ahead of the blade's stop, on average
UNDERSHOOT = 0.006  # the block may stop this much short of its aim
OVERSHOOT_SHORT = 0.03  # ... or slide this much past it on a push shorter than SHORT_PUSH
OVERSHOOT = 0.015  # ... or on a longer one
SHORT_PUSH = 0.06
MIN_PUSH = 0.02  # shorter pushes may leave a block where it was
DRIFT = 0.014  # across the push, either way
SLACK = 0.01  # kept beyond the model's errors (text coordinates move points ~3 mm)
ZONE_SLACK = 0.003  # kept between a landed block and the zone's edges
CLEAR = 0.005  # between the blade's sweep and any block it must leave alone
TOUCH = 0.002  # a block resting against a bar of the bounds still counts as inside
BLADE_HALF_WIDTH = BLADE_HALF[1]
BLADE_HALF_THICKNESS = BLADE_HALF[0]
PLAN_STEP = 0.005  # resolution of target and lane searches
PATH_STEP = 0.005  # resolution of the swept-footprint check
WORK_MARGIN = 0.02  # distractors keep this far from everything the sweep uses
MAX_LAYOUTS = 500
YAW = math.pi  # the bounds' (and the line's) heading: open towards the front camera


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
BEHIND = RADIUS + BLADE_HALF_THICKNESS + LEAD  # blade centre behind the block centre at the start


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


@dataclass(frozen=True)
class Leg:
    """One planned push of one block, from `start` towards `aim` (bounds frame), along
    `direction`, one of the frame's four axis directions."""

    block: int
    start: np.ndarray
    aim: np.ndarray
    direction: np.ndarray

    @property
    def length(self) -> float:
        return float(np.dot(self.aim - self.start, self.direction))

    @property
    def overshoot(self) -> float:
        return OVERSHOOT_SHORT if self.length < SHORT_PUSH else OVERSHOOT

    @property
    def blade(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the blade is set down and where it stops."""
        return self.start - self.direction * BEHIND, self.aim - self.direction * PUSH_OFFSET

    def box(self, behind: float, ahead: float, across: float) -> Box:
        """A box from `behind` behind the start to `ahead` past the aim, `across` to either side."""
        return _span(self.start - self.direction * behind, self.aim + self.direction * ahead, self.direction, across)

    def landing(self) -> Box:
        """Where the block's centre may end up."""
        return _span(self.aim - self.direction * UNDERSHOOT, self.aim + self.direction * self.overshoot, self.direction, DRIFT)


def _span(p: np.ndarray, q: np.ndarray, direction: np.ndarray, across: float) -> Box:
    """The box from p to q along an axis direction, `across` wide to either side."""
    side = np.abs(direction[::-1]) * across
    return Box(tuple(np.minimum(p, q) - side), tuple(np.maximum(p, q) + side))


Others = list[tuple[np.ndarray, float]]  # block centres and how far a blade's sweep keeps from each
A_AXIS = np.array([1.0, 0.0])
B_AXIS = np.array([0.0, 1.0])


@dataclass
class SweepState(TaskState):
    """The bounds' frame, zone and line (in that frame), the blocks, the count to reach, and
    what the constraint check has seen so far."""

    frame: Frame = Frame((0.5, 0.0), 0.0)
    zone: Box = INSIDE
    line: Box = line_at(0.0, 0.0)
    swept: list[int] = field(default_factory=list)
    distractors: list[int] = field(default_factory=list)
    count: int = 1
    seen: dict[int, np.ndarray] = field(default_factory=dict)  # swept block -> centre (frame) at the last check
    broken: str | None = None


class SweepTask(Task):
    """The sweep tasks' reset, planner, oracle and checks; a subclass places the line and
    says what breaks the constraint."""

    end_effector: ClassVar[str] = "spatula"
    block_region: ClassVar[Box]  # where swept blocks start, bounds frame
    block_lanes: ClassVar[bool] = False  # swept blocks start in lanes of their own (b apart)
    broken_reason: ClassVar[str]  # what `failure` says once the constraint broke

    @abstractmethod
    def line_box(self, rng: np.random.Generator) -> Box:
        """Where this episode's line lies (bounds frame)."""

    @abstractmethod
    def zone(self, line: Box) -> Box:
        """Where swept blocks must end up, for a line."""

    @abstractmethod
    def breaks(self, footprint: np.ndarray, line: Box) -> bool:
        """Whether a swept block's footprint (K, 2, bounds frame) breaks the constraint."""

    # ----- reset ------------------------------------------------------------------------

    def reset(self, world: World, rng: np.random.Generator, partition: str) -> SweepState:
        dragged_textures, base_textures = partition_textures(partition)
        swept_texture = choose(rng, dragged_textures)
        distractor_texture = choose(rng, [t for t in dragged_textures if t != swept_texture])
        bounds_texture = choose(rng, base_textures)
        line_texture = choose(rng, [t for t in base_textures if t != bounds_texture])
        n = BLOCK_COUNTS[int(rng.choice(len(BLOCK_COUNTS), p=BLOCK_COUNT_P))]
        det = choose(rng, [w for w, k in DETERMINERS.items() if k <= n] + ["all"])
        count = n if det == "all" else DETERMINERS[det]
        for _ in range(MAX_LAYOUTS):
            layout = self._layout(rng, n, count)
            if layout is not None:
                break
        else:
            raise RuntimeError(f"{self.name}: no solvable layout in {MAX_LAYOUTS} draws")
        frame = layout.frame
        prompt = self.prompt_template.replace("{det}", det)
        state = SweepState(rng=rng, prompt=prompt, frame=frame, zone=layout.zone, line=layout.line, count=count)
        line_centre = frame.to_world((np.array(layout.line.lo) + layout.line.hi) / 2)
        bounds = self._add(world, state, BOUNDS, bounds_texture, frame.centre, frame.yaw, BASE)
        line = self._add(world, state, LINE, line_texture, line_centre, frame.yaw, BASE)
        state.swept = [
            self._add(world, state, BLOCK, swept_texture, frame.to_world(p), float(rng.uniform(0, 2 * np.pi)), DRAGGED)
            for p in layout.blocks
        ]
        state.distractors = [
            self._add(world, state, BLOCK, distractor_texture, frame.to_world(p), float(rng.uniform(0, 2 * np.pi)), "distractor")
            for p in layout.distractors
        ]
        world.step_until_settled()
        state.seen = self._centres(world, state, state.swept)
        state.placeholders = {"swept_obj": state.swept[0], "bounds": bounds, "constraint": line}
        return state

    @staticmethod
    def _add(world: World, state: SweepState, shape: str, texture: str, xy: np.ndarray, yaw: float, role: str) -> int:
        oid = world.add_object(shape, texture, (float(xy[0]), float(xy[1])), yaw)
        state.objects.append(ObjectInfo(oid, f"{texture} {shape}", shape, texture, role))
        return oid

    def _layout(self, rng: np.random.Generator, n: int, count: int) -> Layout | None:
        """One draw of the layout of n swept blocks (and n distractors), or None when it
        does not fit the table or the planner cannot sweep `count` blocks in from it."""
        line = self.line_box(rng)
        zone = self.zone(line)
        region = self.block_region
        reach = region.grown(BEHIND + DRIFT)  # where blades may be set down
        extent = np.vstack([reach.corners(), OUTLINE.corners(), line.corners()])
        frame = _fit(rng, YAW, extent)
        if frame is None:
            return None
        blocks = self._blocks(rng, n, region)
        work = Box(tuple(extent.min(axis=0)), tuple(extent.max(axis=0))).grown(WORK_MARGIN)
        distractors = _distractors(rng, n, frame, work)
        if blocks is None or distractors is None:
            return None
        layout = Layout(frame, zone, line, blocks, distractors)
        return layout if self._plan_reaches(layout, count) else None

    def _blocks(self, rng: np.random.Generator, n: int, region: Box) -> list[np.ndarray] | None:
        """n block centres in the region, apart by more than two radii (and, for
        `block_lanes`, by more than a blade's sweep across the push)."""
        (a0, b0), (a1, b1) = region.lo, region.hi
        if self.block_lanes:
            gap = BLADE_HALF_WIDTH + RADIUS + CLEAR + DRIFT
            slack = (b1 - b0) - (n - 1) * gap
            if slack < 0:
                return None
            bs = b0 + np.sort(rng.uniform(0, slack, size=n)) + gap * np.arange(n)
            return [np.array([rng.uniform(a0, a1), b]) for b in rng.permutation(bs)]
        points: list[np.ndarray] = []
        for _ in range(100 * n):
            p = np.array([rng.uniform(a0, a1), rng.uniform(b0, b1)])
            if all(np.hypot(*(p - q)) > 2 * RADIUS + CLEAR for q in points):
                points.append(p)
                if len(points) == n:
                    return points
        return None

    def _plan_reaches(self, layout: Layout, count: int) -> bool:
        """Whether pushing planned blocks, each landing on its aim, reaches the count."""
        centres = dict(enumerate(layout.blocks))
        fixed = {len(centres) + k: (p, RADIUS + CLEAR) for k, p in enumerate(layout.distractors)}
        for _ in range(count):
            legs = self._plan(layout.line, layout.zone, layout.frame, centres, fixed)
            if legs is None:
                return False
            block = legs[-1].block
            fixed[block] = (legs[-1].aim, RADIUS + CLEAR + DRIFT)  # it lands somewhere near its aim
            del centres[block]
        return True

    # ----- planning -----------------------------------------------------------------------

    def _plan(
        self,
        line: Box,
        zone: Box,
        frame: Frame,
        movers: dict[int, np.ndarray],
        fixed: dict[int, tuple[np.ndarray, float]],
    ) -> list[Leg] | None:
        """The legs for the next block to push (fewest legs, then nearest the zone), or None.

        `movers` are swept blocks still to place (centres in the bounds frame), `fixed`
        every other block with how far a blade's sweep must keep from its centre; each leg
        keeps away from all of them but its own block.
        """
        plan = Plan(self, line, zone, frame)
        best: tuple[tuple[int, float, int], list[Leg]] | None = None
        for oid, centre in sorted(movers.items()):
            others = [(p, RADIUS + CLEAR) for k, p in movers.items() if k != oid] + list(fixed.values())
            legs = plan.route(oid, centre, others)
            if legs is not None:
                key = (len(legs), -float(centre[0]), oid)
                if best is None or key < best[0]:
                    best = (key, legs)
        return None if best is None else best[1]

    # ----- acting and checking -------------------------------------------------------------

    def oracle(self, world: World, state: SweepState) -> Action | None:
        """The first leg of the planned route of the next block to sweep in."""
        self._track(world, state)
        centres = self._centres(world, state, state.swept + state.distractors)
        inside = {oid for oid in state.swept if state.zone.grown(TOUCH).holds(self._footprint(world, state, oid))}
        if len(inside) >= state.count:
            return None
        movers = {k: v for k, v in centres.items() if k in state.swept and k not in inside}
        fixed = {k: (v, RADIUS + CLEAR) for k, v in centres.items() if k not in movers}
        legs = self._plan(state.line, state.zone, state.frame, movers, fixed)
        if legs is None:
            return None
        start, stop = (state.frame.to_world(p) for p in legs[0].blade)
        return Action(
            step=0,
            primitive="push",
            pose0_position=(float(start[0]), float(start[1]), 0.0),
            pose0_rotation=IDENTITY,
            pose1_position=(float(stop[0]), float(stop[1]), 0.0),
            pose1_rotation=IDENTITY,
        )

    def success(self, world: World, state: SweepState) -> bool:
        self._track(world, state)
        if state.broken is not None or self._distractor_in_zone(world, state):
            return False
        return self._count_in_zone(world, state) == state.count

    def failure(self, world: World, state: SweepState) -> str | None:
        self._track(world, state)
        if state.broken is not None:
            return state.broken
        if self._count_in_zone(world, state) > state.count:
            return "more blocks than asked for were swept into the bounds"
        if self._distractor_in_zone(world, state):
            return "a distractor was swept into the bounds"
        if not all(in_workspace(world.pose(oid)[0]) for oid in state.swept):
            return "a swept block left the workspace"
        return None

    def _count_in_zone(self, world: World, state: SweepState) -> int:
        return sum(state.zone.grown(TOUCH).holds(self._footprint(world, state, oid)) for oid in state.swept)

    def _distractor_in_zone(self, world: World, state: SweepState) -> bool:
        zone = state.zone
        return any(
            np.any(np.all((fp >= zone.lo) & (fp <= zone.hi), axis=1))
            for fp in (self._footprint(world, state, oid) for oid in state.distractors)
        )

    def _track(self, world: World, state: SweepState) -> None:
        """Sweep each swept block's footprint from its centre at the last check to its centre
        now and note the first break of the constraint. Idempotent on an unchanged world."""
        now = self._centres(world, state, state.swept)
        for oid in state.swept:
            footprint = self._footprint(world, state, oid)
            was = state.seen.get(oid, now[oid])
            steps = max(1, math.ceil(np.hypot(*(now[oid] - was)) / PATH_STEP))
            for t in np.linspace(0.0, 1.0, steps + 1):
                if state.broken is None and self.breaks(footprint + (was - now[oid]) * (1 - t), state.line):
                    state.broken = self.broken_reason
        state.seen = now

    @staticmethod
    def _centres(world: World, state: SweepState, ids: list[int]) -> dict[int, np.ndarray]:
        return {oid: state.frame.to_local(world.pose(oid)[0][:2]) for oid in ids}

    @staticmethod
    def _footprint(world: World, state: SweepState, oid: int) -> np.ndarray:
        return state.frame.to_local(world.footprint(oid))


@dataclass(frozen=True)
class Layout:
    """One drawn episode layout, in the bounds frame, before anything is placed."""

    frame: Frame
    zone: Box
    line: Box
    blocks: list[np.ndarray]
    distractors: list[np.ndarray]


@dataclass(frozen=True)
class Plan:
    """Routes for single blocks in one scene: the task (what breaks the constraint), the
    line and zone (bounds frame) and where the bounds stand on the table."""

    task: SweepTask
    line: Box
    zone: Box
    frame: Frame

    def route(self, oid: int, centre: np.ndarray, others: Others) -> list[Leg] | None:
        """Straight in, or sideways into the nearest lane and then straight in."""
        straight = self.straight(oid, centre, others)
        if straight is not None:
            return [straight]
        side = RADIUS + DRIFT + ZONE_SLACK
        lanes = np.arange(self.zone.lo[1] + side, self.zone.hi[1] - side + 1e-9, PLAN_STEP)
        lanes = [b for b in lanes if abs(b - centre[1]) >= MIN_PUSH]
        for b in sorted(lanes, key=lambda b: (abs(b - centre[1]), b)):
            side = Leg(oid, centre, np.array([centre[0], b]), B_AXIS * np.sign(b - centre[1]))
            if not self.clear(side, others):
                continue
            landing = side.landing()
            ends = (np.array([centre[0], landing.lo[1]]), np.array([centre[0], landing.hi[1]]))
            if all(self.straight(oid, end, others) is not None for end in ends):
                return [side, self.straight(oid, side.aim, others)]
        return None

    def straight(self, oid: int, centre: np.ndarray, others: Others) -> Leg | None:
        """A push along +a whose block lands wholly in the zone, as deep as it can go, or None."""
        side = DRIFT + RADIUS + ZONE_SLACK
        if not self.zone.lo[1] + side <= centre[1] <= self.zone.hi[1] - side:
            return None
        shallowest = max(centre[0] + MIN_PUSH, self.zone.lo[0] + UNDERSHOOT + RADIUS + ZONE_SLACK)
        if not self.clear(Leg(oid, centre, np.array([shallowest, centre[1]]), A_AXIS), others):
            return None  # a deeper push sweeps all that this one does, and more
        deepest = self.zone.hi[0] - OVERSHOOT - RADIUS - ZONE_SLACK  # a long push's landing fits
        for a in np.arange(deepest, shallowest - 1e-9, -PLAN_STEP):
            leg = Leg(oid, centre, np.array([a, centre[1]]), A_AXIS)
            if self.zone.holds(leg.landing().grown(RADIUS + ZONE_SLACK).corners()) and self.clear(leg, others):
                return leg
        return None

    def clear(self, leg: Leg, others: Others) -> bool:
        """Whether a leg's blade and block keep clear of the other blocks, its block's path
        keeps clear of the line, and the blade stays over the table."""
        sweep = leg.box(BEHIND + BLADE_HALF_THICKNESS, RADIUS + leg.overshoot, BLADE_HALF_WIDTH)
        if any(sweep.distance(p) <= keep for p, keep in others):
            return False
        path = leg.box(RADIUS + SLACK, RADIUS + leg.overshoot + SLACK, RADIUS + DRIFT + SLACK)
        if self.task.breaks(path.corners(), self.line):
            return False
        return all(in_workspace(self.frame.to_world(p)) for p in leg.blade)


def _fit(rng: np.random.Generator, yaw: float, extent: np.ndarray, margin: float = 0.005) -> Frame | None:
    """A frame at this yaw, its centre drawn so that every extent point lies on the table."""
    turned = Frame((0.0, 0.0), yaw).to_world(extent)
    low = np.array([TABLE_X[0], TABLE_Y[0]]) + margin - turned.min(axis=0)
    high = np.array([TABLE_X[1], TABLE_Y[1]]) - margin - turned.max(axis=0)
    if np.any(low > high):
        return None
    return Frame(tuple(float(v) for v in rng.uniform(low, high)), yaw)


def _distractors(rng: np.random.Generator, n: int, frame: Frame, work: Box) -> list[np.ndarray] | None:
    """n distractor centres (bounds frame) on the table, outside the work area and apart."""
    points: list[np.ndarray] = []
    keep = RADIUS + SLACK
    for _ in range(200 * n):
        world = np.array([rng.uniform(TABLE_X[0] + keep, TABLE_X[1] - keep), rng.uniform(TABLE_Y[0] + keep, TABLE_Y[1] - keep)])
        p = frame.to_local(world)
        if work.distance(p) > keep and all(np.hypot(*(p - q)) > 2 * RADIUS + CLEAR for q in points):
            points.append(p)
            if len(points) == n:
                return points
    return None
