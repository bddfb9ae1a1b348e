"""det: every object in the image. One sample per front-view image with a visible object."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from llara_data.datasets.answers import scene_problems
from llara_data.datasets.dinbc import scene_of
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context, conversation, sid_of, variant_of
from llara_data.datasets.spec import MIXTURES, SIMULATED_AND_VIMA, DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.parse import parse_scene

NAME = "det"


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """Samples for every trajectory frame and reference image that shows an object."""
    for ep in episodes:
        for frame in ep.image_frames():
            sid = sid_of(NAME, ep, frame, "front")
            template_id, template = ctx.template(NAME, ctx.draw(sid))
            yield conversation(
                ctx, NAME, ep, frame, sid, template.format(), scene_of(ep.boxes_in(frame)), variant_of(frame), template_id
            )


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """The answer's scene must be the image's boxes, in order."""
    return scene_problems(parse_scene(row["gpt"]), ep.boxes_in(row["frame"]), row["frame"])


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="every object in the image, with its box",
    role="auxiliary",
    rank=50,
    audit_rank=70,
    pools=(NAME,),
    sources=(*SIMULATED_AND_VIMA, "coco"),
    mixtures=MIXTURES,
    needs=("boxes",),
)
