"""dinbc_l: inbc with every reference image described in plain language, no coordinates.

Each placeholder becomes `<ref>DESCRIPTION</ref>`, written by a `Describer` (default: the
deterministic `BoxDescriber`, from boxes and object metadata; a VLM describer plugs in
through the same protocol). As in the paper, the model also learns to write these
descriptions itself, so it can describe reference images at inference: every reference
image also yields a "describe" sample (variant "describe": the reference image and a
request, answered by the description).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from llara_data.datasets.bc import PolicyState, action_text, build_query, check_plan, generate_bc, option_variant, state_at
from llara_data.datasets.inbc import INSTRUCTION_POOL
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context, conversation, sid_of
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.describe import BoxDescriber, Describer, ReferenceImage

NAME = "dinbc_l"
DESCRIBE_POOL = "dinbc_l"
DESCRIBE = "describe"
DEFAULT_DESCRIBER = BoxDescriber()


def reference_image(state: PolicyState, placeholder: str, asset: Row) -> ReferenceImage:
    """The reference image behind a placeholder, as a describer sees it."""
    return ReferenceImage(
        name=placeholder,
        kind=asset["kind"],
        boxes=state.reference_boxes.get(placeholder, ()),
        objects=state.objects,
    )


def query(state: PolicyState, instruction: str, describer: Describer = DEFAULT_DESCRIBER, history: bool = True) -> str:
    """The dinbc_l query for `state` (the text after the image token)."""

    def reference(s: PolicyState, placeholder: str, asset: Row) -> str:
        return f"<ref>{describer.describe(reference_image(s, placeholder, asset))}</ref>"

    return build_query(state, reference, action_text, instruction, history)


def generate(
    episodes: Iterable[EpisodeTables],
    ctx: Context,
    describer: Describer = DEFAULT_DESCRIBER,
    history: bool = True,
    multi_step: bool = True,
) -> Iterator[Row]:
    """Per episode: one sample per action step, then (in the default form only, so that an
    ablation run adds no duplicates) one "describe" sample per reference image."""
    variant = option_variant(history, multi_step)
    for ep in episodes:
        yield from generate_bc(
            [ep],
            ctx,
            NAME,
            lambda state, text: query(state, text or "", describer, history),
            action_text,
            INSTRUCTION_POOL,
            variant,
            multi_step,
        )
        if variant:
            continue
        state = state_at(ep, 0)
        for placeholder, asset in sorted(ep.prompt_assets.items()):
            sid = sid_of(NAME, ep, DESCRIBE, placeholder)
            template_id, request = ctx.template(DESCRIBE_POOL, ctx.draw(sid))
            answer = describer.describe(reference_image(state, placeholder, asset))
            yield conversation(ctx, NAME, ep, placeholder, sid, request, answer, DESCRIBE, template_id)


def check(row: Row, ep: EpisodeTables, describer: Describer) -> list[str]:
    """A describe sample must hold the description the run's describer gives its
    reference image; a plan, the actions (`bc.check_plan`)."""
    if row["variant"] != DESCRIBE:
        return check_plan(row, ep, describer)
    asset = ep.prompt_assets.get(row["frame"])
    if asset is None:
        return [f"no prompt asset {row['frame']!r}"]
    expected = describer.describe(reference_image(state_at(ep, 0), row["frame"], asset))
    return [] if row["gpt"] == expected else ["description differs from the one the boxes give"]


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check,
    summary="inbc with each reference image described in words, and describe samples",
    role="main",
    rank=30,
    audit_rank=30,
    pools=(INSTRUCTION_POOL, DESCRIBE_POOL),
    needs=("actions",),
)
