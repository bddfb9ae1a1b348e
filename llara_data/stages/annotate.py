"""Annotate: read a shard's MCAP files and write its episode, object, frame, box and action
rows. It reads only MCAP, so simulated and imported episodes take the same path."""

from __future__ import annotations

import os
from pathlib import Path

from llara_data import storage
from llara_data.annotate.rows import Rows, episode_rows
from llara_data.ids import episode_id
from llara_data.record.mcap_reader import McapEpisodeError, read_episode
from llara_data.stages.units import Work, annotate_code, annotate_key
from llara_data.warehouse.manifest import load_units
from llara_data.warehouse.parquet import write_rows

TABLES = ("episodes", "objects", "prompt_assets", "frames", "boxes", "actions")


def annotate_shard(
    mcap_paths: list[str], warehouse: str | Path, part: str, run_id: str, convention: str = "llara", attempt: str | None = None
) -> dict[str, int]:
    """Rows per table written for the shard (as files of `attempt`, for its commit);
    unreadable files become `rejects` rows."""
    rows: Rows = {name: [] for name in (*TABLES, "rejects")}
    root = storage.location(warehouse)
    for path in mcap_paths:
        stored = _stored_path(path, root)
        try:
            episode = read_episode(path, keep_encoded=True)  # frames store the file's image bytes as they are
        except McapEpisodeError as exc:
            rows["rejects"].append({"source_path": stored, "stage": "annotate", "reason": str(exc), "run_id": run_id})
            continue
        key = episode.source_path if episode.source != "sim" else episode.seed
        eid = episode_id(episode.source, episode.task, episode.partition, key)
        for table, new in episode_rows(episode, eid, stored, convention).items():
            rows[table].extend(new)
    for table in TABLES:
        if rows[table]:
            write_rows(warehouse, table, rows[table], part, attempt)
    write_rows(warehouse, "rejects", rows["rejects"], f"annotate-{part}", attempt)
    return {table: len(r) for table, r in rows.items()}


def _stored_path(path: str, root: str) -> str:
    """An MCAP location as tables keep it: relative to the warehouse root when inside it,
    so the warehouse can move (a file elsewhere keeps its full location)."""
    location = storage.location(path)
    inside = location.startswith(root.rstrip("/") + ("/" if storage.is_remote(root) else os.sep))
    return storage.relative(location, root) if inside else location


def annotate_unit(
    mcap_paths: list[str], warehouse: str | Path, part: str, run_id: str, convention: str, attempt: str
) -> tuple[dict[str, int], Work]:
    """`annotate_shard`, skipped when the shard's MCAP files and the annotation code are
    unchanged since the last commit; returns the row counts and the unit's key for the next run."""
    name = f"annotate/{part}"
    code = annotate_code()
    key = annotate_key(mcap_paths, convention, code)
    previous = load_units(warehouse).get(name)
    if previous is not None and previous["key"] == key:
        return previous["counts"], Work(skipped=1, units={name: previous})
    counts = annotate_shard(mcap_paths, warehouse, part, run_id, convention, attempt)
    return counts, Work(done=1, units={name: {"key": key, "code": code, "counts": counts}})
