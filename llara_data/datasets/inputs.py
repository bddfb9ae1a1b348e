"""What every dataset generator reads: the warehouse tables, grouped by episode.

Generators see only these tables, never the simulator, so simulated and imported
episodes yield the same datasets by the same code. Work goes one shard at a time
(`ShardReader`), so memory stays that of one shard however large the warehouse.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from llara_data import storage
from llara_data.warehouse.manifest import files_as_of, split_name
from llara_data.warehouse.parquet import read_table
from llara_data.warehouse.tables import SCHEMAS

Row = dict[str, Any]
INPUT_TABLES = ("episodes", "objects", "prompt_assets", "boxes", "actions")


@dataclass
class EpisodeTables:
    """One episode's rows; boxes keyed by (frame, view) in object-id order."""

    episode: Row
    objects: dict[int, Row]
    actions: list[Row]
    prompt_assets: dict[str, Row]
    boxes: dict[tuple[str, str], list[Row]] = field(default_factory=dict)

    def boxes_in(self, frame: str, view: str = "front") -> list[Row]:
        """The visible objects' boxes in one image (empty if none is visible)."""
        return self.boxes.get((frame, view), [])

    def image_frames(self) -> list[str]:
        """Frames with at least one visible object: trajectory steps first, then references."""
        frames = {frame for frame, _ in self.boxes}
        steps = sorted((f for f in frames if f.isdigit()), key=int)
        return steps + sorted(frames - set(steps))

    def object_name(self, object_id: int) -> str:
        """The object's "texture shape" name."""
        return self.objects[object_id]["name"]


def group_episodes(tables: dict[str, list[Row]]) -> list[EpisodeTables]:
    """Rows of the input tables, grouped into episodes in episode-id order."""
    objects: dict[str, dict[int, Row]] = defaultdict(dict)
    for r in tables["objects"]:
        objects[r["episode_id"]][r["object_id"]] = r
    actions: dict[str, list[Row]] = defaultdict(list)
    for r in tables["actions"]:
        actions[r["episode_id"]].append(r)
    assets: dict[str, dict[str, Row]] = defaultdict(dict)
    for r in tables["prompt_assets"]:
        assets[r["episode_id"]][r["name"]] = r
    boxes: dict[str, dict[tuple[str, str], list[Row]]] = defaultdict(lambda: defaultdict(list))
    for r in tables["boxes"]:
        boxes[r["episode_id"]][(r["frame"], r["view"])].append(r)
    out = []
    for episode in sorted(tables["episodes"], key=lambda r: r["episode_id"]):
        eid = episode["episode_id"]
        out.append(
            EpisodeTables(
                episode=episode,
                objects=objects[eid],
                actions=sorted(actions[eid], key=lambda r: r["step"]),
                prompt_assets=assets[eid],
                boxes={k: sorted(v, key=lambda r: r["object_id"]) for k, v in boxes[eid].items()},
            )
        )
    return out


def load_episodes(warehouse: str | Path, part: str | None = None, attempt: str | None = None) -> list[EpisodeTables]:
    """The episodes (all, or one part's) in episode-id order, with their rows; with
    `attempt`, those a running attempt wrote and has not committed yet."""
    return group_episodes({name: read_table(warehouse, name, part, attempt).to_pylist() for name in INPUT_TABLES})


class ShardReader:
    """One shard's episodes at a time, for a pass over many shards: each table's files
    are listed once (current files, or one attempt's), not once per shard."""

    def __init__(self, warehouse: str | Path, attempt: str | None = None) -> None:
        self.files: dict[str, dict[str, list[str]]] = {}
        for name in INPUT_TABLES:
            files = files_as_of(warehouse, name, attempt)
            by_shard: dict[str, list[str]] = defaultdict(list)
            for f in files:
                by_shard[split_name(f)[0]].append(f)
            self.files[name] = by_shard

    def rows(self, name: str, part: str, columns: list[str] | None = None) -> list[Row]:
        """One input table's rows of the shard (of `columns`, or all)."""
        files = self.files[name].get(part, [])
        parts = [storage.read_parquet(f, schema=SCHEMAS[name], columns=columns, partitioning=None) for f in files]
        return pa.concat_tables(parts).to_pylist() if parts else []

    def episodes(self, part: str) -> list[EpisodeTables]:
        """The shard's episodes in episode-id order (none if it has no files)."""
        return group_episodes({name: self.rows(name, part) for name in INPUT_TABLES})
