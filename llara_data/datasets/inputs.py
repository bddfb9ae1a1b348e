"""What every dataset generator reads: the warehouse tables, grouped by episode.

Generators see only these tables, never the simulator, so simulated and imported
episodes yield the same datasets by the same code. Work goes one shard at a time
(`ShardReader`), so memory stays that of one shard however large the warehouse.

Every dataset shows the front camera's image (as LLaRA's policy sees it), so of the boxes
only the front view's are read, and only the columns a dataset uses: every dataset reads
every shard, and turning box rows into Python objects is most of that reading's cost.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.compute as pc

from llara_data import storage
from llara_data.warehouse.manifest import split_name
from llara_data.warehouse.parquet import read_table
from llara_data.warehouse.tables import SCHEMAS

if TYPE_CHECKING:
    from llara_data.warehouse.attempt import Tables

Row = dict[str, Any]
INPUT_TABLES = ("episodes", "objects", "prompt_assets", "boxes", "actions")
VIEW = "front"  # the camera whose images the datasets show
BOX_COLUMNS = ["episode_id", "frame", "object_id", "name", "cx", "cy", "w", "h"]  # what datasets read of a box


@dataclass
class EpisodeTables:
    """One episode's rows; the front view's boxes (`BOX_COLUMNS`) keyed by frame, in
    object-id order."""

    episode: Row
    objects: dict[int, Row]
    actions: list[Row]
    prompt_assets: dict[str, Row]
    boxes: dict[str, list[Row]] = field(default_factory=dict)

    def boxes_in(self, frame: str) -> list[Row]:
        """The visible objects' boxes in one front image (empty if none is visible)."""
        return self.boxes.get(frame, [])

    def image_frames(self) -> list[str]:
        """Frames whose front image shows an object: trajectory steps first, then references."""
        frames = set(self.boxes)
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
    boxes: dict[str, dict[str, list[Row]]] = defaultdict(lambda: defaultdict(list))
    for r in tables["boxes"]:
        boxes[r["episode_id"]][r["frame"]].append(r)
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


def load_episodes(of: Tables, part: str | None = None) -> list[EpisodeTables]:
    """The episodes (all, or one part's) in episode-id order, with their rows, as committed
    or as of a running attempt."""
    tables = {name: read_table(of, name, part) for name in INPUT_TABLES}
    return group_episodes({name: _rows(name, table) for name, table in tables.items()})


def _rows(name: str, table: pa.Table) -> list[Row]:
    """A table's rows as the generators read them: of the boxes, the front view's `BOX_COLUMNS`."""
    if name == "boxes":
        table = table.filter(pc.equal(table["view"], VIEW)).select(BOX_COLUMNS)
    return table.to_pylist()


class ShardReader:
    """One shard's episodes at a time, for a pass over many shards: each table's files
    are listed once (as committed, or as of an attempt), not once per shard."""

    def __init__(self, of: Tables) -> None:
        self.files: dict[str, dict[str, list[str]]] = {}
        for name in INPUT_TABLES:
            files = of.files_as_of(name)
            by_shard: dict[str, list[str]] = defaultdict(list)
            for f in files:
                by_shard[split_name(f)[0]].append(f)
            self.files[name] = by_shard

    def rows(self, name: str, part: str, columns: list[str] | None = None) -> list[Row]:
        """One input table's rows of the shard (of `columns`, or all)."""
        return self.table(name, part, columns).to_pylist()

    def table(self, name: str, part: str, columns: list[str] | None = None) -> pa.Table:
        """One input table's shard (of `columns`, or all)."""
        files = self.files[name].get(part, [])
        parts = [storage.read_parquet(f, schema=SCHEMAS[name], columns=columns, partitioning=None) for f in files]
        return pa.concat_tables(parts) if parts else SCHEMAS[name].empty_table().select(columns or SCHEMAS[name].names)

    def episodes(self, part: str) -> list[EpisodeTables]:
        """The shard's episodes in episode-id order (none if it has no files)."""
        columns = {"boxes": ["view", *BOX_COLUMNS]}
        return group_episodes({name: _rows(name, self.table(name, part, columns.get(name))) for name in INPUT_TABLES})
