"""Annotate: read a shard's MCAP files and write its episode, object, frame, box and action
rows. It reads only MCAP, so simulated and imported episodes take the same path.

The one exception is a run's own simulation: the collect stage annotates the episodes it
has just recorded while they are still in memory, with the image bytes it wrote
(`PartRows.add`), which gives the rows reading the files back would, without decoding
them again; the annotate stage then redoes a shard from its files only when that early
annotation does not cover the shard's final episodes."""

from __future__ import annotations

from llara_data.annotate.rows import Rows, episode_rows
from llara_data.episode import Episode
from llara_data.ids import episode_id
from llara_data.record.mcap_reader import McapEpisodeError, read_episode
from llara_data.stages.units import Work, annotate_code, annotate_key
from llara_data.warehouse.attempt import Attempt, Tables
from llara_data.warehouse.manifest import load_units
from llara_data.warehouse.parquet import write_rows

TABLES = ("episodes", "objects", "prompt_assets", "frames", "boxes", "actions")


class PartRows:
    """The annotation rows of one part, gathered episode by episode: from its MCAP file
    (`add_file`) or, for an episode the collect stage has just recorded, from memory
    (`add`), where its views must hold the file's own image bytes
    (`record.mcap_writer.encoded_episode`) so that both give the same rows. They are written
    `into` a warehouse or a run's attempt."""

    def __init__(self, into: Tables, run_id: str, convention: str) -> None:
        self.into, self.run_id, self.convention = into, run_id, convention
        self.rows: Rows = {name: [] for name in (*TABLES, "rejects")}

    def add_file(self, path: str) -> None:
        """The episode in `path`; an unreadable file becomes a `rejects` row."""
        try:
            episode = read_episode(path, keep_encoded=True)  # frames store the file's image bytes as they are
        except McapEpisodeError as exc:
            reject = {"source_path": self.into.warehouse.stored(path), "stage": "annotate", "reason": str(exc)}
            self.rows["rejects"].append({**reject, "run_id": self.run_id})
            return
        self.add(path, episode)

    def add(self, path: str, episode: Episode) -> None:
        """`episode`, recorded at `path`."""
        key = episode.source_path if episode.source != "sim" else episode.seed
        eid = episode_id(episode.source, episode.task, episode.partition, key)
        for table, new in episode_rows(episode, eid, self.into.warehouse.stored(path), self.convention).items():
            self.rows[table].extend(new)

    def write(self, part: str) -> dict[str, int]:
        """Write the rows as part `part`; rows per table."""
        for table in TABLES:
            if self.rows[table]:
                write_rows(self.into, table, self.rows[table], part)
        write_rows(self.into, "rejects", self.rows["rejects"], _rejects_part(part))
        return {table: len(r) for table, r in self.rows.items()}


def _from_files(mcap_paths: list[str], into: Tables, run_id: str, convention: str) -> PartRows:
    rows = PartRows(into, run_id, convention)
    for path in mcap_paths:
        rows.add_file(path)
    return rows


def annotated_unit(rows: PartRows, mcap_paths: list[str], part: str) -> tuple[dict[str, int], Work]:
    """Write rows gathered for the shard of `mcap_paths` and return what `annotate_unit`
    would for it: the row counts and the unit, keyed by the files' bytes as written."""
    code = annotate_code()
    return _written(rows, part, annotate_key(mcap_paths, rows.convention, code), code)


def _written(rows: PartRows, part: str, key: str, code: str) -> tuple[dict[str, int], Work]:
    counts = rows.write(part)
    return counts, Work(done=1, units={f"annotate/{part}": {"key": key, "code": code, "counts": counts}})


def discard_annotated(attempt: Attempt, part: str) -> None:
    """Remove the files `attempt` wrote for part `part`: an annotation made ahead of time
    that turned out not to cover the part's final episodes."""
    for table, name in [*((t, part) for t in TABLES), ("rejects", _rejects_part(part))]:
        attempt.remove_part(table, name)


def _rejects_part(part: str) -> str:
    return f"annotate-{part}"


def annotate_unit(mcap_paths: list[str], into: Tables, part: str, run_id: str, convention: str) -> tuple[dict[str, int], Work]:
    """Write the shard's rows from its MCAP files (unreadable ones become `rejects` rows), into
    the run's attempt for its commit; skipped when the shard's MCAP files and the annotation
    code are unchanged since the last commit. Returns the row counts and the unit's key for
    the next run."""
    name = f"annotate/{part}"
    code = annotate_code()
    key = annotate_key(mcap_paths, convention, code)
    previous = load_units(into.warehouse).get(name)
    if previous is not None and previous["key"] == key:
        return previous["counts"], Work(skipped=1, units={name: previous})
    return _written(_from_files(mcap_paths, into, run_id, convention), part, key, code)
