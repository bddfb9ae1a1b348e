"""dinbc: inbc with every reference image described by its boxes (oracle detection).

An object reference image becomes `<p>texture shape</p> at <b>(cx, cy), {w, h}</b>`, its
object's box in that image; a scene becomes `<scene>...</scene>`, the boxes of its
reference image (front view). Everything else, the answer included, is inbc's. At
inference a detector's boxes go into `PolicyState.reference_boxes` and `query` writes
the same text.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from functools import partial

from llara_data.datasets.bc import NO_HISTORY, SINGLE_STEP, PolicyState, action_text, build_query, check_plan, single_object
from llara_data.datasets.inbc import INSTRUCTION_POOL, generate_steps, text_evaluation
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context
from llara_data.datasets.spec import DatasetSpec
from llara_data.text.formats import located, obj, scene

NAME = "dinbc"


def scene_of(boxes: Iterable[Row]) -> str:
    """`<scene>...</scene>` of one image's boxes, in their order."""
    return scene((b["name"], b["cx"], b["cy"], b["w"], b["h"]) for b in boxes)


def box_reference(state: PolicyState, placeholder: str, asset: Row) -> str:
    """An object asset as its object with its box (the name alone if it is not visible),
    anything else as the scene of its reference image."""
    boxes = state.reference_boxes.get(placeholder, ())
    oid = single_object(asset)
    if oid is None:
        return scene_of(boxes)
    b = next((b for b in boxes if b["object_id"] == oid), None)
    name = state.objects[oid]["name"]
    return obj(name) if b is None else located(name, b["cx"], b["cy"], b["w"], b["h"])


def query(state: PolicyState, instruction: str, history: bool = True) -> str:
    """The dinbc query for `state` (the text after the image token)."""
    return build_query(state, box_reference, action_text, instruction, history)


def generate(episodes: Iterable[EpisodeTables], ctx: Context, history: bool = True, multi_step: bool = True) -> Iterator[Row]:
    """One sample per action step of every episode."""
    return generate_steps(NAME, query, episodes, ctx, history, multi_step)


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check_plan,
    summary="inbc with each reference image as its object's box (oracle detection)",
    role="main",
    rank=20,
    audit_rank=20,
    pools=(INSTRUCTION_POOL,),
    variants={NO_HISTORY: partial(generate, history=False), SINGLE_STEP: partial(generate, multi_step=False)},
    evaluation=text_evaluation(query, "boxes"),
    needs=("actions",),
)
