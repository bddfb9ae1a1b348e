"""spa: spatial relations. One sample per ordered pair of objects visible in one image.

The answer says whether the ego object is left, right or horizontally containing, and
top, bottom or vertically containing, relative to the reference object, with the centre
offset and distance (`llara_data.text.relations`). The query shows, as the exemplar of
the format, the answer for another pair of the same image, chosen from the seed.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from llara_data.datasets.answers import same
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context, conversation, sid_of, variant_of
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.formats import obj, spatial
from llara_data.text.parse import parse_spatial
from llara_data.text.relations import spatial as relation

NAME = "spa"


def answer(ego: Row, ref: Row) -> str:
    """The spa sentence for one ordered pair of boxes."""
    r = relation(ego, ref)
    return spatial(ego["name"], r.horizontal, r.vertical, ref["name"], r.dx, r.dy, r.distance)


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """Samples for every image (trajectory frame or reference image) with two or more objects."""
    for ep in episodes:
        for frame in ep.image_frames():
            boxes = ep.boxes_in(frame)
            pairs = [(ego, ref) for ego in boxes for ref in boxes if ego is not ref]
            if not pairs:
                continue
            answers = [answer(ego, ref) for ego, ref in pairs]
            variant = variant_of(frame)
            for i, (ego, ref) in enumerate(pairs):
                sid = sid_of(NAME, ep, frame, "front", ego["object_id"], ref["object_id"])
                draw = ctx.draw(sid)
                template_id, template = ctx.template(NAME, draw)
                other = (draw >> 32) % (len(pairs) - 1)  # the draw's high bits: independent of the template
                example = answers[other + (other >= i)]
                query = template.format(ego=obj(ego["name"]), ref=obj(ref["name"]), example=example)
                yield conversation(ctx, NAME, ep, frame, sid, query, answers[i], variant, template_id)


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """Some ordered pair of the image's boxes with the answer's names has its relation."""
    p = parse_spatial(row["gpt"])
    boxes = ep.boxes_in(row["frame"])
    for ego in (b for b in boxes if b["name"] == p.ego):
        for ref in (b for b in boxes if b["name"] == p.ref and b is not ego):
            r = relation(ego, ref)
            if (r.horizontal, r.vertical) == (p.horizontal, p.vertical) and all(
                same(x, y) for x, y in ((r.dx, p.dx), (r.dy, p.dy), (r.distance, p.distance))
            ):
                return []
    return [f"no pair {p.ego!r}, {p.ref!r} in frame {row['frame']} has this relation"]


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="the spatial relation of two objects in one image",
    role="auxiliary",
    rank=80,
    audit_rank=100,
    pools=(NAME,),
    mixtures=("C", "D", "D*"),
    needs=("boxes",),
)
