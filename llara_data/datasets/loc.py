"""loc: where is one object? One sample per visible object per front-view image.

Objects that share a name stay separate samples (each is keyed by its object id)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from llara_data.datasets.answers import box_matches
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context, conversation, sid_of, variant_of
from llara_data.datasets.spec import MIXTURES, SIMULATED_AND_VIMA, DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.formats import located, num, obj
from llara_data.text.parse import parse_located

NAME = "loc"


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """Samples for every object visible in every trajectory frame and reference image."""
    for ep in episodes:
        for frame in ep.image_frames():
            variant = variant_of(frame)
            for b in ep.boxes_in(frame):
                sid = sid_of(NAME, ep, frame, "front", b["object_id"])
                template_id, template = ctx.template(NAME, ctx.draw(sid))
                answer = located(b["name"], b["cx"], b["cy"], b["w"], b["h"]) + "."
                yield conversation(
                    ctx, NAME, ep, frame, sid, template.format(object=obj(b["name"])), answer, variant, template_id
                )


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """The answer must be one of the boxes of the sample's image."""
    p = parse_located(row["gpt"])
    if any(box_matches(p, b) for b in ep.boxes_in(row["frame"])):
        return []
    return [f"no box of {p.name!r} in frame {row['frame']} at ({num(p.cx)}, {num(p.cy)}), {{{num(p.w)}, {num(p.h)}}}"]


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="where one object is: its box in the image",
    role="auxiliary",
    rank=40,
    audit_rank=60,
    pools=(NAME,),
    sources=(*SIMULATED_AND_VIMA, "coco"),
    mixtures=MIXTURES,
    needs=("boxes",),
)
