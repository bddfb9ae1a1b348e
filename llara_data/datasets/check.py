"""`llara-data check`: every stored answer, parsed back, must say what the tables say.

Each `conversations` row goes to its dataset's checker (`DatasetSpec.check`, found in
the registry), which parses the answer with `llara_data.text.parse` (or `text.rt2`) and
compares it, at the three decimals the text carries, with the `boxes` and `actions` rows
it was made from: actions for the behaviour-cloning answers and act, the boxes of the
sample's frame for loc, det and spa, and of the next frame for fut and temp, relations
recomputed from the boxes (`text.relations`); COCO's action samples, whose images have no
actions rows, against the boxes alone. Work goes shard by shard, so memory does not grow
with the warehouse.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import pyarrow as pa

from llara_data import storage
from llara_data.datasets import registry
from llara_data.datasets.dinbc_l import DEFAULT_DESCRIBER
from llara_data.datasets.inputs import EpisodeTables, Row, load_episodes
from llara_data.text.describe import Describer
from llara_data.text.parse import ParseError
from llara_data.warehouse.manifest import split_name

if TYPE_CHECKING:
    from llara_data.warehouse.attempt import Tables


@dataclass(frozen=True)
class Mismatch:
    """One sample whose answer disagrees with the tables."""

    sample_id: str
    dataset: str
    episode_id: str
    frame: str
    problem: str


def check_rows(
    rows: Sequence[Row], episodes: Sequence[EpisodeTables], describer: Describer = DEFAULT_DESCRIBER
) -> Iterator[Mismatch]:
    """Mismatches among `rows`, against the episodes they were made from."""
    by_id = {ep.episode["episode_id"]: ep for ep in episodes}
    checks = {s.name: s.check for s in registry.specs()}
    for row in rows:
        ep = by_id.get(row["episode_id"])
        check = checks.get(row["dataset"])
        if ep is None:
            problems = ["episode not in the warehouse"]
        elif check is None:
            problems = [f"unknown dataset {row['dataset']!r}"]
        else:
            try:
                problems = check(row, ep, describer)
            except (ParseError, IndexError, KeyError, TypeError) as exc:
                problems = [f"answer does not parse or refers to nothing: {exc}"]
        for problem in problems:
            yield Mismatch(row["sample_id"], row["dataset"], row["episode_id"], row["frame"], problem)


def check_warehouse(of: Tables, describer: Describer = DEFAULT_DESCRIBER) -> list[Mismatch]:
    """Every mismatch between the stored conversations and the boxes and actions tables
    (as committed, or as of a run's attempt); empty when all agree. `describer` must be the
    one the run used for dinbc_l's descriptions."""
    files = of.files_as_of("conversations")
    by_shard: dict[str, list[str]] = defaultdict(list)
    for f in files:
        by_shard[registry.shard_of(split_name(f)[0])].append(f)
    mismatches: list[Mismatch] = []
    for shard, shard_files in sorted(by_shard.items()):
        episodes = load_episodes(of, shard)
        rows = pa.concat_tables([storage.read_parquet(f, partitioning=None) for f in shard_files], promote_options="default")
        mismatches.extend(check_rows(rows.to_pylist(), episodes, describer))
    return mismatches
