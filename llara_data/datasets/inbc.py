"""inbc: instruction-tuned behaviour cloning, one sample per action step.

The query holds the current front image, the task with each reference image named by its
object (`<p>texture shape</p>`) or, for a scene, by its placeholder, the action-format
instruction, and the steps already done with object names replaced by "object"; the answer
plans every remaining step. A policy calls `query` with its own state, so inference sees
exactly the training query. `history=False` and `multi_step=False` give the paper's
ablations (variants "no-history" and "single-step").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from functools import partial

from llara_data.datasets.bc import (
    NO_HISTORY,
    SINGLE_STEP,
    PolicyState,
    action_text,
    build_query,
    check_plan,
    generate_bc,
    name_reference,
    option_variant,
    text_move,
)
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context
from llara_data.datasets.spec import DatasetSpec, Evaluation
from llara_data.text.templates import Templates

NAME = "inbc"
INSTRUCTION_POOL = "inbc"  # one entry: training and inference queries stay identical


def instruction(templates: Templates | None = None) -> str:
    """The action-format instruction a policy appends (the pool's first entry)."""
    return (templates or Templates()).pool(INSTRUCTION_POOL).templates[0]


def query(state: PolicyState, instruction: str, history: bool = True) -> str:
    """The inbc query for `state` (the text after the image token)."""
    return build_query(state, name_reference, action_text, instruction, history)


def generate_steps(
    dataset: str,
    query_of: Callable[[PolicyState, str, bool], str],
    episodes: Iterable[EpisodeTables],
    ctx: Context,
    history: bool,
    multi_step: bool,
) -> Iterator[Row]:
    """inbc and dinbc samples: the dataset's query with the shared instruction, and the
    remaining steps as LLaRA text; they differ only in how reference images are written."""
    return generate_bc(
        episodes,
        ctx,
        dataset,
        lambda state, text: query_of(state, text or "", history),
        action_text,
        INSTRUCTION_POOL,
        option_variant(history, multi_step),
        multi_step,
    )


def generate(episodes: Iterable[EpisodeTables], ctx: Context, history: bool = True, multi_step: bool = True) -> Iterator[Row]:
    """One sample per action step of every episode."""
    return generate_steps(NAME, query, episodes, ctx, history, multi_step)


def text_evaluation(query_of: Callable[[PolicyState, str], str], describe: str) -> Evaluation:
    """How a policy is scored through inbc's or dinbc's form: the dataset's query ending in
    the shared instruction, answers in LLaRA text."""
    return Evaluation(
        query=lambda state, _describe, instruction: query_of(state, instruction or ""),
        read=text_move,
        write=action_text,
        describe=describe,
        instruction_pool=INSTRUCTION_POOL,
    )


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check_plan,
    summary="behaviour cloning: the task, objects by name, every remaining step as text",
    role="main",
    rank=10,
    audit_rank=10,
    pools=(INSTRUCTION_POOL,),
    variants={NO_HISTORY: partial(generate, history=False), SINGLE_STEP: partial(generate, multi_step=False)},
    evaluation=text_evaluation(query, "names"),
    needs=("actions",),
)
