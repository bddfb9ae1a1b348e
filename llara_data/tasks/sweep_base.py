"""What sweep_without_exceeding and sweep_without_touching share: the task base (layout,
oracle, checks); the geometry is in `sweep_geometry`, the push planner in `push_planner`.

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

The oracle pushes one block at a time, as `push_planner` plans it from the world before
every push. A reset draws the number of blocks and {det} first, then layouts until that
plan reaches the count on paper (placed blocks taken as landing anywhere near their
aims), so the oracle starts from a solvable scene.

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
from llara_data.sim.shapes import BASE, DRAGGED
from llara_data.sim.workspace import TABLE_X, TABLE_Y
from llara_data.sim.world import World
from llara_data.tasks.base import Task, TaskState, choose, in_workspace, partition_textures
from llara_data.tasks.push_planner import BEHIND, BLADE_HALF_WIDTH, CLEAR, DRIFT, SLACK, next_legs
from llara_data.tasks.sweep_geometry import BLOCK, BOUNDS, INSIDE, LINE, OUTLINE, RADIUS, Box, Frame, fit_frame, line_at

DETERMINERS = {"any": 1, "one": 1, "two": 2, "three": 3}  # VIMA's words; "all" is every block
BLOCK_COUNTS = (1, 2, 3)
BLOCK_COUNT_P = (0.5, 0.25, 0.25)

TOUCH = 0.002  # a block resting against a bar of the bounds still counts as inside
PATH_STEP = 0.005  # resolution of the swept-footprint check
WORK_MARGIN = 0.02  # distractors keep this far from everything the sweep uses
MAX_LAYOUTS = 500
YAW = math.pi  # the bounds' (and the line's) heading: open towards the front camera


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
        frame = fit_frame(rng, YAW, extent)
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
            legs = next_legs(self.breaks, layout.line, layout.zone, layout.frame, centres, fixed)
            if legs is None:
                return False
            block = legs[-1].block
            fixed[block] = (legs[-1].aim, RADIUS + CLEAR + DRIFT)  # it lands somewhere near its aim
            del centres[block]
        return True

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
        legs = next_legs(self.breaks, state.line, state.zone, state.frame, movers, fixed)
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
