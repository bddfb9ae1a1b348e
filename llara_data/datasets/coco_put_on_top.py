"""coco_put_on_top (xArm-Action): one sample per imported image with at least two boxes.
Put one object on top of another, both chosen at random: pick at the centre of the first
box, place at the centre of the second, no rotation. The rest is shared with
coco_rotation (`image_actions`)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from llara_data.datasets.answers import centred
from llara_data.datasets.image_actions import BASE, COCO_SOURCE, DRAGGED, check_step, images, sample
from llara_data.datasets.inbc import INSTRUCTION_POOL
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.formats import action, num, step
from llara_data.text.parse import ParsedAction

NAME = "coco_put_on_top"


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """One put-on-top sample per imported image that shows two objects or more."""
    for ep, boxes, sid in images(episodes, NAME, 2):
        draw = ctx.draw(sid)
        rng = np.random.default_rng(draw)
        moved, target = (boxes[i] for i in rng.choice(len(boxes), size=2, replace=False))
        template_id, template = ctx.template(NAME, draw)
        answer = step(1, action("pick_place", moved["name"], (moved["cx"], moved["cy"]), 0, (target["cx"], target["cy"])))
        task = template.format(object=f"{{{DRAGGED}}}", target=f"{{{BASE}}}")
        yield sample(ctx, NAME, ep, sid, draw, task, {DRAGGED: moved, BASE: target}, answer, template_id)


def _on_another(p: ParsedAction, boxes: Sequence[Row], moved: list[Row], frame: str) -> list[str]:
    problems = []
    if not [b for b in centred(boxes, p.place) if all(b is not m for m in moved)]:
        problems.append(f"no other box in frame {frame} is centred at the place ({num(p.place[0])}, {num(p.place[1])})")
    if p.rotation_deg != 0:
        problems.append(f"rotation {p.rotation_deg}, putting on top rotates 0")
    return problems


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """One step, picking at a box of the named object, placing at another box's centre, no rotation."""
    return check_step(row, ep, _on_another)


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="COCO images: put one object on top of another (the paper's xArm-Action)",
    role="action",
    rank=130,
    audit_rank=120,
    pools=(NAME, INSTRUCTION_POOL),
    sources=(COCO_SOURCE,),
    needs=("boxes",),
)
