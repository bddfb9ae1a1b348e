"""act: action prediction. The image at step t and the scene at t+1 as text; the answer is
the action that leads from one to the other, in inbc's action text (without a step label)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from llara_data.datasets.answers import scene_problems
from llara_data.datasets.bc import action_problems, action_text, moved_name
from llara_data.datasets.dinbc import scene_of
from llara_data.datasets.inbc import INSTRUCTION_POOL
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import TRAJECTORY, Context, conversation, sid_of
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.describe import Describer
from llara_data.text.parse import parse_action, parse_scene

NAME = "act"


def generate(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """One sample per action step; the query ends with inbc's action-format instruction."""
    for ep in episodes:
        for t, a in enumerate(ep.actions):
            sid = sid_of(NAME, ep, a["step"])
            draw = ctx.draw(sid)
            template_id, template = ctx.template(NAME, draw)
            _, instruction = ctx.template(INSTRUCTION_POOL, draw >> 16)
            query = template.format(scene=scene_of(ep.boxes_in(str(t + 1)))) + "\n" + instruction
            answer = action_text(a, moved_name(ep, a))
            yield conversation(ctx, NAME, ep, str(t), sid, query, answer, TRAJECTORY, template_id)


def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """The answer must be the step's action, and the query's scene the next frame's boxes."""
    t = row["step"]
    problems = action_problems(parse_action(row["gpt"]), ep.actions[t], ep, "action")
    return problems + scene_problems(parse_scene(row["human"]), ep.boxes_in(str(t + 1)), str(t + 1))


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="the action between a step's image and the next step's scene",
    role="auxiliary",
    rank=60,
    audit_rank=80,
    pools=(NAME, INSTRUCTION_POOL),
    mixtures=("B", "C", "D", "D*"),
)
