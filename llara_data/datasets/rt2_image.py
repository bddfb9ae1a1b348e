"""rt2_image: rt2 with the pick and place points in normalised front-image coordinates
(`pick_xy`, `place_xy`) instead of the table frame: the same action meaning as inbc,
written as token ids (the paper's D-inBC-RT-2 with `references="boxes"`)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from functools import partial

from llara_data.datasets.bc import PolicyState, build_query
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.rt2 import DESCRIBED, REFERENCES, check_tokens, generate_tokens, token_reader, writer
from llara_data.datasets.samples import Context
from llara_data.datasets.spec import DatasetSpec, Evaluation, Move
from llara_data.text.coordinates import front_norm_to_table
from llara_data.text.rt2 import decode, encode_image

NAME = "rt2_image"


def tokens(a: Row) -> list[int]:
    """The five token ids of one action, positions from the front image."""
    return encode_image(a["pick_xy"], a["place_xy"], a["rotation_deg"])


def image_move(ids: Sequence[int]) -> Move:
    """One step's ids as a move: their front-image points back on the table."""
    pick, place, rotation = decode(ids)
    return front_norm_to_table(*pick), front_norm_to_table(*place), rotation


def query(state: PolicyState, references: str = "names", history: bool = True) -> str:
    """The rt2_image query for `state` (the text after the image token)."""
    return build_query(state, REFERENCES[references], writer(tokens), None, history)


def generate(episodes: Iterable[EpisodeTables], ctx: Context, references: str = "names") -> Iterator[Row]:
    """One sample per action step of every episode."""
    return generate_tokens(episodes, ctx, NAME, tokens, lambda state: query(state, references), references)


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check_tokens(tokens),
    summary="rt2 with pick and place in front-image coordinates",
    role="baseline",
    rank=110,
    audit_rank=50,
    variants={DESCRIBED: partial(generate, references="boxes")},
    evaluation=Evaluation(
        query=lambda state, describe, _instruction: query(state, describe),
        read=token_reader(image_move),
        write=writer(tokens),
    ),
    needs=("actions",),
)
