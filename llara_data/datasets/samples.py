"""The `conversations` row every dataset emits, with its content-derived id, and the
deterministic choices (template, exemplar) made for each sample.

Variants (the `variant` column) say what a sample was built from or how:
- `*`   built from a trajectory frame (step image): the only samples A* and D* keep;
- `ref` built from a prompt reference image: used by A, B, C and D, dropped by A* and D*;
- ``    (empty) the main datasets' default form;
- an option name (`no-history`, `single-step`, `d`, `describe`) for generator options.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from llara_data.annotate.rows import frame_ref
from llara_data.datasets.inputs import EpisodeTables, Row
from llara_data.ids import sample_id, stable_seed
from llara_data.text.templates import Templates

IMAGE_TOKEN = "<image>"
TRAJECTORY = "*"
REFERENCE = "ref"


@dataclass(frozen=True)
class Context:
    """What a generator needs besides the episodes: the run seed, the run id and the pools."""

    seed: int
    run_id: str
    templates: Templates = field(default_factory=Templates)

    @cached_property
    def _seed_key(self) -> int:
        return stable_seed("draw", self.seed)

    def draw(self, sid: str) -> int:
        """The sample's one 63-bit draw, from the seed and the sample id (hex, from
        `ids.sample_id`) alone: every choice made for the sample (template, exemplar) reads
        its own bits of it. The id is already a hash, so mixing in the seed needs no second one."""
        return mix64(int(sid, 16) ^ self._seed_key)

    def template(self, pool: str, draw: int) -> tuple[int, str]:
        """The (index, template) of pool `pool` the draw selects (its low bits)."""
        return self.templates.pool(pool).pick(draw)


MASK64 = (1 << 64) - 1


def mix64(x: int) -> int:
    """A 64-bit integer scrambled (the splitmix64 finaliser), as a non-negative 63-bit int."""
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & MASK64
    return (x ^ (x >> 31)) >> 1


def variant_of(frame: str) -> str:
    """Trajectory frames are named by step number, reference images by placeholder."""
    return TRAJECTORY if frame.isdigit() else REFERENCE


def human(query: str) -> str:
    """The `human` text of a single-image sample: the image token, a newline, the query."""
    return f"{IMAGE_TOKEN}\n{query}"


def conversation(
    ctx: Context,
    dataset: str,
    ep: EpisodeTables,
    frame: str,
    sid: str,
    query: str,
    answer: str,
    variant: str,
    template_id: int | None,
    **extra: Any,
) -> Row:
    """One single-image, single-turn sample on the front view of `frame`."""
    eid = ep.episode["episode_id"]
    return {
        "sample_id": sid,
        "dataset": dataset,
        "variant": variant,
        "episode_id": eid,
        "task": ep.episode["task"],
        "step": int(frame) if frame.isdigit() else None,
        "frame": frame,
        "images": [frame_ref(eid, "front", frame, ep.episode.get("image_format"))],
        "human": human(query),
        "gpt": answer,
        "template_id": template_id,
        "run_id": ctx.run_id,
        **extra,
    }


def sid_of(dataset: str, ep: EpisodeTables, *key: object) -> str:
    """The sample id: the dataset, the episode and what in it the sample was built from."""
    return sample_id(dataset, ep.episode["episode_id"], *key)
