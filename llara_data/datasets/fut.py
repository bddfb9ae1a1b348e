"""fut: future prediction. The image at step t and the action taken there; the answer is
the scene at step t+1."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from llara_data.datasets.answers import scene_problems
from llara_data.datasets.bc import action_text, moved_name
from llara_data.datasets.dinbc import scene_of
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import TRAJECTORY, Context, conversation, sid_of
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.parse import parse_scene

NAME = "fut"


def action_clause(text: str) -> str:
    """An action sentence as a clause inside a query: lower-case start, no full stop."""
    return text[0].lower() + text[1:].removesuffix(".")


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """One sample per action step."""
    for ep in episodes:
        for t, a in enumerate(ep.actions):
            sid = sid_of(NAME, ep, a["step"])
            template_id, template = ctx.template(NAME, ctx.draw(sid))
            query = template.format(action=action_clause(action_text(a, moved_name(ep, a))))
            yield conversation(ctx, NAME, ep, str(t), sid, query, scene_of(ep.boxes_in(str(t + 1))), TRAJECTORY, template_id)


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """The answer's scene must be the next frame's boxes."""
    return scene_problems(parse_scene(row["gpt"]), ep.boxes_in(str(row["step"] + 1)), str(row["step"] + 1))


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="the scene after a step's action",
    role="auxiliary",
    rank=70,
    audit_rank=90,
    pools=(NAME,),
    mixtures=("B", "C", "D", "D*"),
)
