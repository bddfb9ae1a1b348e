"""What the paper's two real-world action datasets (xArm-Action: `coco_rotation`,
`coco_put_on_top`) share: single-step samples on imported images with detector boxes.

Only episodes imported from COCO files feed them: they teach acting on real images, and
the simulated and VIMA episodes have datasets of their own. The query is D-inBC's
(`dinbc.query`, each object written with its box, then the inbc action-format
instruction), with the task sentence from the dataset's template pool and the objects as
VIMA placeholders ({dragged_obj}, {base_obj}); a policy given the same task sentence and a
detector's boxes at inference builds the identical query. The answer is inbc's single
step. The random choices are seeded with the sample's draw (the run seed and the sample
id, `Context.draw`), so a run is reproducible and workers agree.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence

from llara_data.datasets import dinbc
from llara_data.datasets.answers import centred
from llara_data.datasets.bc import PolicyState
from llara_data.datasets.inbc import INSTRUCTION_POOL
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.datasets.samples import Context, conversation, sid_of
from llara_data.text.formats import num
from llara_data.text.parse import ParsedAction, parse_steps

COCO_SOURCE = "coco"  # `episodes.source` of the images the COCO importer wrote (DESIGN.md)
FRAME = "0"  # an imported image is its episode's only observation
DRAGGED, BASE = "dragged_obj", "base_obj"
# (the parsed step, the image's boxes, those of the named object centred at the pick, the frame) -> problems
PlaceCheck = Callable[[ParsedAction, Sequence[Row], list[Row], str], list[str]]


def images(episodes: Iterable[EpisodeTables], dataset: str, min_objects: int) -> Iterator[tuple[EpisodeTables, list[Row], str]]:
    """(episode, its image's boxes, sample id) for every imported image with enough boxes."""
    for ep in episodes:
        boxes = ep.boxes_in(FRAME)
        if ep.episode["source"] == COCO_SOURCE and len(boxes) >= min_objects:
            yield ep, boxes, sid_of(dataset, ep, FRAME)


def sample(
    ctx: Context,
    dataset: str,
    ep: EpisodeTables,
    sid: str,
    draw: int,
    task: str,
    named: dict[str, Row],
    answer: str,
    template_id: int,
) -> Row:
    """A sample whose task names the boxes in `named` by their placeholders."""
    state = PolicyState(
        prompt=task,
        objects=ep.objects,
        prompt_assets={p: {"name": p, "kind": "object", "object_ids": [b["object_id"]]} for p, b in named.items()},
        reference_boxes={p: [b] for p, b in named.items()},
        history=[],
    )
    _, instruction = ctx.template(INSTRUCTION_POOL, draw)
    return conversation(ctx, dataset, ep, FRAME, sid, dinbc.query(state, instruction), answer, "", template_id)


def check_step(row: Row, ep: EpisodeTables, placed: PlaceCheck) -> list[str]:
    """COCO images have boxes but no actions: the answer's one step must pick at the centre
    of a box of the object it names, and place where `placed` accepts."""
    steps = parse_steps(row["gpt"])
    if [k for k, _ in steps] != [1]:
        return [f"steps {[k for k, _ in steps]}, expected [1]"]
    p, frame = steps[0][1], row["frame"]
    boxes = ep.boxes_in(frame)
    moved = centred(boxes, p.pick, p.name)
    problems = [] if p.primitive == "pick_place" else [f"primitive {p.primitive}, expected pick_place"]
    if not moved:
        problems.append(f"no box of {p.name!r} in frame {frame} is centred at the pick ({num(p.pick[0])}, {num(p.pick[1])})")
    return problems + placed(p, boxes, moved, frame)
