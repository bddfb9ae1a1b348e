"""rt2: the RT-2-style baseline. inbc's query without the action-format instruction, and
every action (answer and history alike) as five token ids: pick x, y and place x, y from
the table frame, and the rotation (`llara_data.text.rt2`). The answer's ids are also kept
in `action_tokens`, step after step. `references="boxes"` describes the reference images
as dinbc does (the paper's D-RT-2; variant "d").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from functools import partial

from llara_data.datasets.bc import PolicyState, Reference, build_query, generate_bc, name_reference
from llara_data.datasets.dinbc import box_reference
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context
from llara_data.datasets.spec import Checker, DatasetSpec, Evaluation, Move
from llara_data.text.describe import Describer
from llara_data.text.parse import ParseError
from llara_data.text.rt2 import decode_table, encode_table, parse_steps, tokens_text

NAME = "rt2"
DESCRIBED = "d"
REFERENCES: dict[str, Reference] = {"names": name_reference, "boxes": box_reference}


def tokens(a: Row) -> list[int]:
    """The five token ids of one action, positions from the table frame."""
    return encode_table(a["pick_pos"], a["place_pos"], a["rotation_deg"])


def writer(encode: Callable[[Row], list[int]]) -> Callable[[Row, str | None], str]:
    """An action writer that writes token ids (names play no part)."""
    return lambda a, _name: tokens_text(encode(a))


def token_reader(decode_step: Callable[[Sequence[int]], Move]) -> Callable[[str], Move]:
    """An answer reader for token answers: the first step's ids, through `decode_step`;
    it raises ParseError for an answer without steps, a wrong count or an id out of range."""

    def read(answer: str) -> Move:
        steps = parse_steps(answer)
        if not steps:
            raise ParseError(f"no 'Step k: t1 t2 t3 t4 t5' in {answer[:80]!r}")
        try:
            return decode_step(steps[0][1])
        except ValueError as exc:
            raise ParseError(str(exc)) from None

    return read


def query(state: PolicyState, references: str = "names", history: bool = True) -> str:
    """The rt2 query for `state` (the text after the image token)."""
    return build_query(state, REFERENCES[references], writer(tokens), None, history)


def generate_tokens(
    episodes: Iterable[EpisodeTables],
    ctx: Context,
    dataset: str,
    encode: Callable[[Row], list[int]],
    query: Callable[[PolicyState], str],
    references: str,
) -> Iterator[Row]:
    """rt2 and rt2_image: one sample per action step, every remaining step as token ids."""
    variant = DESCRIBED if references == "boxes" else ""
    return generate_bc(episodes, ctx, dataset, lambda state, _: query(state), writer(encode), None, variant, True, encode)


def generate(episodes: Iterable[EpisodeTables], ctx: Context, references: str = "names") -> Iterator[Row]:
    """One sample per action step of every episode."""
    return generate_tokens(episodes, ctx, NAME, tokens, lambda state: query(state, references), references)


def check_tokens(encode: Callable[[Row], list[int]]) -> Checker:
    """A checker for token answers: every remaining step's ids as `encode` writes its
    actions row, and the `action_tokens` column the same ids."""

    def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
        t = row["step"]
        steps = parse_steps(row["gpt"])
        expected = [(k, encode(a)) for k, a in enumerate(ep.actions[t:], start=t + 1)]
        problems = [] if steps == expected else [f"tokens {steps}, actions give {expected}"]
        stored = row.get("action_tokens")
        if stored is not None and list(stored) != [i for _, ids in expected for i in ids]:
            problems.append("action_tokens column differs from the actions")
        return problems

    return check


SPEC = DatasetSpec(
    name=NAME,
    generate=generate,
    check=check_tokens(tokens),
    summary="RT-2-style baseline: inbc's query, actions as token ids in the table frame",
    role="baseline",
    rank=100,
    audit_rank=40,
    variants={DESCRIBED: partial(generate, references="boxes")},
    evaluation=Evaluation(
        query=lambda state, describe, _instruction: query(state, describe),
        read=token_reader(decode_table),
        write=writer(tokens),
    ),
    needs=("actions", "workspace"),
)
