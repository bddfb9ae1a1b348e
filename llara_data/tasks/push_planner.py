"""A push planner for the sweep tasks: which block to push next and along which legs, so
that it lands wholly in the zone and its path keeps clear of the constraint line.

The oracle pushes one block at a time along the bounds' axes: straight into the zone, or
first sideways into a lane whose straight path keeps clear of the line, then straight in.
Each push is planned against a model of the spatula (`sim.primitives.push`) measured on
small blocks: the block ends PUSH_OFFSET ahead of where the blade stops, give or take
OVERSHOOT / UNDERSHOOT along the push and DRIFT across it; no push may come near another
block, and a block's swept path keeps SLACK (text coordinates included) from the line.
What breaks the line is the task's (`Breaks`); all points are in the bounds' frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from llara_data.sim.primitives import BLADE_HALF
from llara_data.tasks.base import in_workspace
from llara_data.tasks.sweep_geometry import RADIUS, Box, Frame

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
BLADE_HALF_WIDTH = BLADE_HALF[1]
BLADE_HALF_THICKNESS = BLADE_HALF[0]
PLAN_STEP = 0.005  # resolution of target and lane searches
BEHIND = RADIUS + BLADE_HALF_THICKNESS + LEAD  # blade centre behind the block centre at the start
A_AXIS = np.array([1.0, 0.0])
B_AXIS = np.array([0.0, 1.0])

Others = list[tuple[np.ndarray, float]]  # block centres and how far a blade's sweep keeps from each
Breaks = Callable[[np.ndarray, Box], bool]  # (points (K, 2), line) -> whether they break the constraint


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


def next_legs(
    breaks: Breaks,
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
    plan = Plan(breaks, line, zone, frame)
    best: tuple[tuple[int, float, int], list[Leg]] | None = None
    for oid, centre in sorted(movers.items()):
        others = [(p, RADIUS + CLEAR) for k, p in movers.items() if k != oid] + list(fixed.values())
        legs = plan.route(oid, centre, others)
        if legs is not None:
            key = (len(legs), -float(centre[0]), oid)
            if best is None or key < best[0]:
                best = (key, legs)
    return None if best is None else best[1]


@dataclass(frozen=True)
class Plan:
    """Routes for single blocks in one scene: what breaks the constraint, the line and zone
    (bounds frame) and where the bounds stand on the table."""

    breaks: Breaks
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
        if self.breaks(path.corners(), self.line):
            return False
        return all(in_workspace(self.frame.to_world(p)) for p in leg.blade)
