"""coco_rotation (xArm-Action): one sample per imported image with a box. Rotate one
object, chosen at random, by a random whole angle in [-180, 180] degrees (clockwise
positive) and leave it where it is: pick and place both at the centre of its box, rotation
= the angle. The rest is shared with coco_put_on_top (`image_actions`)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from llara_data.datasets.answers import same
from llara_data.datasets.image_actions import COCO_SOURCE, DRAGGED, check_step, images, sample
from llara_data.datasets.inbc import INSTRUCTION_POOL
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.formats import action, step
from llara_data.text.parse import ParsedAction

NAME = "coco_rotation"
MAX_ANGLE = 180


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """One rotation sample per imported image that shows an object."""
    for ep, boxes, sid in images(episodes, NAME, 1):
        draw = ctx.draw(sid)
        rng = np.random.default_rng(draw)
        box = boxes[rng.integers(len(boxes))]
        angle = int(rng.integers(-MAX_ANGLE, MAX_ANGLE + 1))
        template_id, template = ctx.template(NAME, draw)
        centre = (box["cx"], box["cy"])
        answer = step(1, action("pick_place", box["name"], centre, angle, centre))
        task = template.format(object=f"{{{DRAGGED}}}", angle=angle)
        yield sample(ctx, NAME, ep, sid, draw, task, {DRAGGED: box}, answer, template_id)


def _in_place(p: ParsedAction, _boxes: Sequence[Row], _moved: list[Row], _frame: str) -> list[str]:
    problems = []
    if not (same(p.place[0], p.pick[0]) and same(p.place[1], p.pick[1])):
        problems.append("place differs from pick: a rotation leaves the object where it is")
    if not -MAX_ANGLE <= p.rotation_deg <= MAX_ANGLE:
        problems.append(f"rotation {p.rotation_deg} is outside [-{MAX_ANGLE}, {MAX_ANGLE}]")
    return problems


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """One step, picking at a box of the named object and placing there, within +-MAX_ANGLE."""
    return check_step(row, ep, _in_place)


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="COCO images: rotate one object where it is (the paper's xArm-Action)",
    role="action",
    rank=120,
    audit_rank=130,
    pools=(NAME, INSTRUCTION_POOL),
    sources=(COCO_SOURCE,),
    needs=("boxes",),
)
