"""Per dataset, how a policy is asked and how its answer is read back.

A policy trained on a dataset expects that dataset's query and answers in that dataset's
form, so each `Dialect` asks with the dataset's own public `query` (never a copy of it) and
writes an answer with the dataset's own action writer; it reads an answer back with the
matching parser: LLaRA text (`policy.text_action`) for inbc and dinbc, token ids (`text.rt2`) for
rt2 (table frame) and rt2_image (image frame). The primitive is the task's end effector's
(VIMA-Bench's robot has one tool per task; token ids carry none, and a text answer's verb
does not change the tool).

The optional action prompt (the paper's inference-time ablation) is a sentence from the
`action_prompt` pool placed before the dataset's instruction; rt2 queries have no
instruction, so they take none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from llara_data.datasets import bc, dinbc, inbc, registry, rt2, rt2_image
from llara_data.episode import Action
from llara_data.policy.actions import Row, clip_to_image, image_action, table_action
from llara_data.policy.text_action import action_from_text
from llara_data.text.formats import step
from llara_data.text.parse import ParseError
from llara_data.text.rt2 import decode, decode_table, parse_steps
from llara_data.text.templates import Templates

DATASETS = registry.eval_datasets()
DESCRIPTIONS = ("names", "boxes")  # how reference images are written: object names, or boxes
ACTION_PROMPT_POOL = "action_prompt"
PRIMITIVES = {"suction": "pick_place", "spatula": "push"}  # end effector -> primitive
WRITERS: dict[str, bc.ActionWriter] = {
    "inbc": bc.action_text,
    "dinbc": bc.action_text,
    "rt2": rt2.writer(rt2.tokens),
    "rt2_image": rt2.writer(rt2_image.tokens),
}


@dataclass(frozen=True)
class Dialect:
    """One dataset's query builder and answer parser."""

    dataset: str
    describe: str  # "names" or "boxes"
    query: Callable[[bc.PolicyState, str | None], str]  # (state, action prompt) -> query text
    read: Callable[[str, int, str], Action]  # (answer, step, primitive) -> its first action

    def parse(self, text: str, step_index: int, end_effector: str) -> Action:
        """The first action of an answer, executable (points outside the image are moved to
        its edge); raises ParseError."""
        return clip_to_image(self.read(text, step_index, PRIMITIVES[end_effector]))


def answer_step(dataset: str, row: Row, name: str | None, k: int) -> str:
    """Step `k` of an answer in `dataset`'s form, as its training answers write it."""
    return step(k, WRITERS[dataset](row, name))


def _read_text(text: str, step_index: int, primitive: str) -> Action:
    return replace(action_from_text(text, step_index), primitive=primitive)


def _first_tokens(text: str) -> list[int]:
    steps = parse_steps(text)
    if not steps:
        raise ParseError(f"no 'Step k: t1 t2 t3 t4 t5' in {text[:80]!r}")
    return steps[0][1]


def _read_table_tokens(text: str, step_index: int, primitive: str) -> Action:
    try:
        pick, place, rotation = decode_table(_first_tokens(text))
    except ValueError as exc:  # a wrong count of tokens, or one outside the bins
        raise ParseError(str(exc)) from None
    return table_action(step_index, primitive, pick, place, rotation)


def _read_image_tokens(text: str, step_index: int, primitive: str) -> Action:
    try:
        pick, place, rotation = decode(_first_tokens(text))
    except ValueError as exc:
        raise ParseError(str(exc)) from None
    return image_action(step_index, primitive, pick, place, rotation)


def dialect(dataset: str, describe: str | None = None, templates: Templates | None = None) -> Dialect:
    """The dialect of `dataset`; `describe` defaults to the dataset's own (inbc names, dinbc
    boxes, rt2 names). Raises ValueError for a combination no dataset was built with."""
    if dataset not in DATASETS:
        raise ValueError(f"unknown dataset {dataset!r} for evaluation; known: {', '.join(DATASETS)}")
    own = {"inbc": "names", "dinbc": "boxes"}.get(dataset)
    describe = describe or own or "names"
    if describe not in DESCRIPTIONS:
        raise ValueError(f"unknown description {describe!r}; known: {', '.join(DESCRIPTIONS)}")
    if own is not None and describe != own:
        other = "dinbc" if own == "names" else "inbc"
        raise ValueError(f"{dataset} describes reference images by {own}; use --dataset {other} for {describe}")
    templates = templates or Templates()
    if dataset in ("inbc", "dinbc"):
        instruction = inbc.instruction(templates)
        build = inbc.query if dataset == "inbc" else dinbc.query

        def text_query(state: bc.PolicyState, prompt: str | None) -> str:
            return build(state, f"{prompt} {instruction}" if prompt else instruction)

        return Dialect(dataset, describe, text_query, _read_text)
    module = rt2 if dataset == "rt2" else rt2_image

    def token_query(state: bc.PolicyState, prompt: str | None) -> str:
        if prompt:
            raise ValueError(f"{dataset} queries have no instruction to add an action prompt to")
        return module.query(state, describe)

    read = _read_table_tokens if dataset == "rt2" else _read_image_tokens
    return Dialect(dataset, describe, token_query, read)


def action_prompts(templates: Templates | None = None) -> tuple[str, ...]:
    """The action-prompt pool (`llara_data/schemas/templates/action_prompt.json`, or the user's)."""
    return (templates or Templates()).pool(ACTION_PROMPT_POOL).templates
