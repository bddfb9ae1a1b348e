"""temp: temporal relations. One sample per ordered pair of objects visible at both step t
and step t+1: the image at t, the scene at t+1 as text; the answer says whether the
reference moved away from or closer to the ego object (a distance change beyond 0.01) and
by how much the ego's centre offset from the reference and its length changed. The query
shows another pair's answer for the same steps as the exemplar.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from llara_data.datasets.answers import same
from llara_data.datasets.dinbc import scene_of
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import TRAJECTORY, Context, conversation, sid_of
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.formats import obj, temporal
from llara_data.text.parse import parse_temporal
from llara_data.text.relations import temporal as relation

NAME = "temp"


def answer(ref_t: Row, ego_t: Row, ref_next: Row, ego_next: Row) -> str:
    """The temp sentence for one ordered pair across two frames."""
    r = relation(ref_t, ego_t, ref_next, ego_next)
    return temporal(ref_t["name"], r.change, ego_t["name"], r.ddx, r.ddy, r.ddistance)


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """Samples for every action step whose two frames share at least two objects."""
    for ep in episodes:
        for t in range(len(ep.actions)):
            now = {b["object_id"]: b for b in ep.boxes_in(str(t))}
            later = ep.boxes_in(str(t + 1))
            after = {b["object_id"]: b for b in later if b["object_id"] in now}
            ids = [i for i in now if i in after]
            pairs = [(ref, ego) for ref in ids for ego in ids if ref != ego]
            if not pairs:
                continue
            answers = [answer(now[ref], now[ego], after[ref], after[ego]) for ref, ego in pairs]
            scene = scene_of(later)
            for i, (ref, ego) in enumerate(pairs):
                sid = sid_of(NAME, ep, t, "front", ref, ego)
                draw = ctx.draw(sid)
                template_id, template = ctx.template(NAME, draw)
                other = (draw >> 32) % (len(pairs) - 1)  # the draw's high bits: independent of the template
                example = answers[other + (other >= i)]
                query = template.format(scene=scene, ego=obj(now[ego]["name"]), ref=obj(now[ref]["name"]), example=example)
                yield conversation(ctx, NAME, ep, str(t), sid, query, answers[i], TRAJECTORY, template_id)


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """Some ordered pair of objects seen at both steps with the answer's names has its change."""
    p = parse_temporal(row["gpt"])
    t = row["step"]
    now = {b["object_id"]: b for b in ep.boxes_in(str(t))}
    after = {b["object_id"]: b for b in ep.boxes_in(str(t + 1))}
    ids = [i for i in now if i in after]
    for ref in (i for i in ids if now[i]["name"] == p.ref):
        for ego in (i for i in ids if now[i]["name"] == p.ego and i != ref):
            r = relation(now[ref], now[ego], after[ref], after[ego])
            if r.change == p.change and all(same(x, y) for x, y in ((r.ddx, p.ddx), (r.ddy, p.ddy), (r.ddistance, p.ddistance))):
                return []
    return [f"no pair {p.ref!r}, {p.ego!r} across frames {t} and {t + 1} has this change"]


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="how the relation of two objects changed over one step",
    role="auxiliary",
    rank=90,
    audit_rank=110,
    pools=(NAME,),
    mixtures=("D", "D*"),
    needs=("boxes",),
)
