"""Behaviour-cloning samples, shared by inbc, dinbc, dinbc_l, rt2 and rt2_image.

A query is built from a `PolicyState`, what a policy knows before it acts: the prompt,
the objects, the prompt assets with the boxes of their reference images, and the actions
done so far. Generators build the state from the tables (`state_at`); a policy builds it
from the live episode and calls the same dataset's public `query`, so inference sees
exactly the training query for the same state. The datasets differ only in how a
reference image is written (`Reference`) and how an action is written (`ActionWriter`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

from llara_data.datasets.answers import same
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context, conversation, sid_of
from llara_data.datasets.spec import Move
from llara_data.text.coordinates import front_norm_to_table
from llara_data.text.describe import Describer
from llara_data.text.formats import action, num, obj, step
from llara_data.text.parse import ParsedAction, parse_action, parse_steps

PLACEHOLDER = re.compile(r"\{(\w+)\}")
NO_HISTORY = "no-history"
SINGLE_STEP = "single-step"


@dataclass(frozen=True)
class PolicyState:
    """Everything a query depends on at one step of one episode."""

    prompt: str  # with placeholders, e.g. "Put the {dragged_obj} into the {base_obj}."
    objects: Mapping[int, Row]  # object_id -> objects row (name, shape, texture)
    prompt_assets: Mapping[str, Row]  # placeholder -> prompt_assets row (kind, object_ids)
    reference_boxes: Mapping[str, Sequence[Row]]  # placeholder -> its reference image's front-view boxes
    history: Sequence[Row]  # actions rows already done, in order


# (state, placeholder, its prompt_assets row) -> the text standing for the reference image
Reference = Callable[[PolicyState, str, Row], str]
# (actions row, object name or None for the history form) -> one action as text
ActionWriter = Callable[[Row, str | None], str]


def text_move(answer: str) -> Move:
    """The first action of a LLaRA text answer, its points back on the table (to the centre
    of their pixels); raises ParseError when the answer holds none."""
    parsed = parse_action(answer)
    return front_norm_to_table(*parsed.pick), front_norm_to_table(*parsed.place), parsed.rotation_deg


def state_at(ep: EpisodeTables, t: int) -> PolicyState:
    """The state before action `t` (0-based) of a stored episode."""
    return PolicyState(
        prompt=ep.episode["prompt"],
        objects=ep.objects,
        prompt_assets=ep.prompt_assets,
        reference_boxes={name: ep.boxes_in(name) for name in ep.prompt_assets},
        history=ep.actions[:t],
    )


def single_object(asset: Row) -> int | None:
    """The object id of an object asset showing exactly one object, else None."""
    ids = asset["object_ids"]
    return ids[0] if asset["kind"] == "object" and len(ids) == 1 else None


def name_reference(state: PolicyState, placeholder: str, asset: Row) -> str:
    """inbc's form: an object by its name `<p>texture shape</p>`, a scene by its placeholder."""
    oid = single_object(asset)
    return placeholder if oid is None else obj(state.objects[oid]["name"])


def task_text(state: PolicyState, reference: Reference) -> str:
    """The prompt with each placeholder written by `reference`; a placeholder with no
    prompt asset stays as its bare name."""

    def write(match: re.Match[str]) -> str:
        asset = state.prompt_assets.get(match.group(1))
        return match.group(1) if asset is None else reference(state, match.group(1), asset)

    return PLACEHOLDER.sub(write, state.prompt)


def action_text(a: Row, name: str | None) -> str:
    """An action in LLaRA text, at the front-image coordinates of the actions table."""
    return action(
        a["primitive"], name, (a["pick_xy"][0], a["pick_xy"][1]), a["rotation_deg"], (a["place_xy"][0], a["place_xy"][1])
    )


def build_query(
    state: PolicyState, reference: Reference, write: ActionWriter, instruction: str | None, history: bool = True
) -> str:
    """`<task>...</task>`, the instruction (if any), and "You have finished: Step 1: ..."
    with object names replaced by "object" (if `history` and anything was done)."""
    lines = [f"<task>{task_text(state, reference)}</task>"]
    if instruction:
        lines.append(instruction)
    if history and state.history:
        done = " ".join(step(k, write(a, None)) for k, a in enumerate(state.history, start=1))
        lines.append(f"You have finished: {done}")
    return "\n".join(lines)


def option_variant(history: bool, multi_step: bool) -> str:
    """The variant of the ablation options; empty for the default (both on)."""
    return ",".join(v for v, on in ((NO_HISTORY, history), (SINGLE_STEP, multi_step)) if not on)


def moved_name(ep: EpisodeTables, a: Row) -> str | None:
    """The name of the object an action moved, None when unknown ("the object")."""
    moved = a["moved_object_id"]
    return None if moved is None else ep.object_name(moved)


def generate_bc(
    episodes: Iterable[EpisodeTables],
    ctx: Context,
    dataset: str,
    query: Callable[[PolicyState, str | None], str],
    write: ActionWriter,
    instruction_pool: str | None,
    variant: str,
    multi_step: bool,
    tokens: Callable[[Row], list[int]] | None = None,
) -> Iterator[Row]:
    """One sample per action step: `query(state, instruction)` and the remaining steps
    (only the next one unless `multi_step`). `tokens`, when given, fills `action_tokens`
    with the answer's token ids, step after step."""
    for ep in episodes:
        for t, a in enumerate(ep.actions):
            sid = sid_of(dataset, ep, a["step"], variant) if variant else sid_of(dataset, ep, a["step"])
            template_id, instruction = ctx.template(instruction_pool, ctx.draw(sid)) if instruction_pool else (None, None)
            todo = ep.actions[t:] if multi_step else ep.actions[t : t + 1]
            answer = "\n".join(step(k, write(later, moved_name(ep, later))) for k, later in enumerate(todo, start=t + 1))
            extra = {"action_tokens": [i for later in todo for i in tokens(later)]} if tokens else {}
            yield conversation(
                ctx, dataset, ep, str(a["step"]), sid, query(state_at(ep, t), instruction), answer, variant, template_id, **extra
            )


def action_problems(p: ParsedAction, a: Row, ep: EpisodeTables, label: str) -> list[str]:
    """A parsed action against the `actions` row it should say."""
    expected = moved_name(ep, a)
    problems = []
    if p.primitive != ("push" if a["primitive"] == "push" else "pick_place"):
        problems.append(f"{label}: primitive {p.primitive}, actions say {a['primitive']}")
    if p.name != expected:
        problems.append(f"{label}: object {p.name!r}, actions say {expected!r}")
    for what, got, want in (("pick", p.pick, a["pick_xy"]), ("place", p.place, a["place_xy"])):
        if not (same(got[0], want[0]) and same(got[1], want[1])):
            problems.append(f"{label}: {what} ({num(got[0])}, {num(got[1])}), actions say ({num(want[0])}, {num(want[1])})")
    if p.rotation_deg != a["rotation_deg"]:
        problems.append(f"{label}: rotation {p.rotation_deg}, actions say {a['rotation_deg']}")
    return problems


def check_plan(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    """A plan answer (inbc, dinbc, dinbc_l): the remaining steps (only the next one for
    single-step), numbered from the sample's step, each the actions row it names."""
    t = row["step"]
    steps = parse_steps(row["gpt"])
    last = t + 1 if SINGLE_STEP in row["variant"].split(",") else len(ep.actions)
    if [k for k, _ in steps] != list(range(t + 1, last + 1)):
        return [f"steps {[k for k, _ in steps]}, expected {list(range(t + 1, last + 1))}"]
    return [p for k, parsed in steps for p in action_problems(parsed, ep.actions[k - 1], ep, f"step {k}")]
