"""Per dataset, how a policy is asked and how its answer is read back.

A policy trained on a dataset expects that dataset's query and answers in that dataset's
form, so a `Dialect` is built from the dataset's own `spec.Evaluation` (its public query,
its answer reader and its action writer), never from a copy of them, and knows no dataset
by name: an evaluable dataset added as a module is evaluated like the shipped ones. The
primitive is the task's end effector's (VIMA-Bench's robot has one tool per task; token
ids carry none, and a text answer's verb does not change the tool).

The optional action prompt (the paper's inference-time ablation) is a sentence from the
`action_prompt` pool placed before the dataset's instruction; a dataset whose queries have
no instruction (rt2) takes none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from llara_data.datasets import registry
from llara_data.datasets.bc import PolicyState
from llara_data.datasets.spec import DESCRIPTIONS, Evaluation
from llara_data.episode import Action
from llara_data.policy.actions import Row, clip_to_image, table_action
from llara_data.text.formats import step
from llara_data.text.templates import Templates

ACTION_PROMPT_POOL = "action_prompt"
PRIMITIVES = {"suction": "pick_place", "spatula": "push"}  # end effector -> primitive


@dataclass(frozen=True)
class Dialect:
    """One dataset's query builder and answer parser."""

    dataset: str
    describe: str  # "names" or "boxes"
    query: Callable[[PolicyState, str | None], str]  # (state, action prompt) -> query text
    read: Callable[[str, int, str], Action]  # (answer, step, primitive) -> its first action

    def parse(self, text: str, step_index: int, end_effector: str) -> Action:
        """The first action of an answer, executable (points outside the image are moved to
        its edge); raises ParseError."""
        return clip_to_image(self.read(text, step_index, PRIMITIVES[end_effector]))


def evaluation(dataset: str) -> Evaluation:
    """The evaluation side of `dataset`'s spec; ValueError for a dataset no policy can be scored through."""
    found = registry.spec(dataset).evaluation if dataset in registry.GENERATORS else None
    if found is None:
        raise ValueError(f"unknown dataset {dataset!r} for evaluation; known: {', '.join(registry.eval_datasets())}")
    return found


def answer_step(dataset: str, row: Row, name: str | None, k: int) -> str:
    """Step `k` of an answer in `dataset`'s form, as its training answers write it."""
    return step(k, evaluation(dataset).write(row, name))


def dialect(dataset: str, describe: str | None = None, templates: Templates | None = None) -> Dialect:
    """The dialect of `dataset`; `describe` defaults to the dataset's own (inbc names, dinbc
    boxes, rt2 names). Raises ValueError for a combination no dataset was built with."""
    spec = evaluation(dataset)
    describe = describe or spec.describe or "names"
    if describe not in DESCRIPTIONS:
        raise ValueError(f"unknown description {describe!r}; known: {', '.join(DESCRIPTIONS)}")
    if spec.describe is not None and describe != spec.describe:
        others = [name for name in registry.eval_datasets() if evaluation(name).describe == describe]
        use = " or ".join(others)
        raise ValueError(f"{dataset} describes reference images by {spec.describe}; use --dataset {use} for {describe}")
    templates = templates or Templates()
    instruction = templates.pool(spec.instruction_pool).templates[0] if spec.instruction_pool else None

    def ask(state: PolicyState, prompt: str | None) -> str:
        if prompt and instruction is None:
            raise ValueError(f"{dataset} queries have no instruction to add an action prompt to")
        return spec.query(state, describe, f"{prompt} {instruction}" if prompt else instruction)

    def read(text: str, step_index: int, primitive: str) -> Action:
        return table_action(step_index, primitive, *spec.read(text))

    return Dialect(dataset, describe, ask, read)


def action_prompts(templates: Templates | None = None) -> tuple[str, ...]:
    """The action-prompt pool (`llara_data/schemas/templates/action_prompt.json`, or the user's)."""
    return (templates or Templates()).pool(ACTION_PROMPT_POOL).templates
