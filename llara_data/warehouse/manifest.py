"""Run-level atomicity: a run's files become visible together, by one rename.

A run writes its Parquet files as `part-<shard>.<attempt>.parquet`, which no reader looks
at. When the run ends it commits: `_manifest.json` (written to a temporary name, then
renamed) lists, for every table, the one file per (directory, shard) that is current,
the new attempt's where it wrote one; the DuckDB views are rebuilt from that list, and
files no longer listed are deleted. A run killed at any point therefore leaves the
previous state readable and unchanged, and its stray files are removed by the next commit.
Files named `part-<shard>.parquet` (no attempt) are direct writes, current until a commit
supersedes them. One run writes to a warehouse at a time (`writer_lock`).

The warehouse is a location (`llara_data.storage`): a local directory or an fsspec URL.
Every function takes either and returns file locations as strings.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from llara_data import storage
from llara_data.warehouse.tables import SCHEMAS

MANIFEST = "_manifest.json"
LOCK = ".writer.lock"


class WarehouseBusy(RuntimeError):
    """Another run holds the warehouse's writer lock."""


def new_attempt() -> str:
    """A name for this run attempt's files: unique, sortable, free of dots."""
    return f"{datetime.now(UTC):%Y%m%dT%H%M%S%f}x{os.getpid()}"


def split_name(path: str | Path) -> tuple[str, str | None]:
    """(shard, attempt) of a part file; attempt None for a direct write."""
    stem = storage.basename(str(path)).removeprefix("part-").removesuffix(".parquet")
    shard, _, attempt = stem.partition(".")
    return shard, attempt or None


def _is_part(loc: str) -> bool:
    name = storage.basename(loc)
    return name.startswith("part-") and name.endswith(".parquet")


def part_files(warehouse: str | Path, table: str) -> list[str]:
    """Every part file stored under a table, in location order (hidden temporaries excluded)."""
    return [loc for loc in storage.find(storage.join(storage.location(warehouse), table)) if _is_part(loc)]


def _read_manifest(warehouse: str | Path) -> dict | None:
    try:
        return json.loads(storage.read_text(storage.join(storage.location(warehouse), MANIFEST)))
    except FileNotFoundError:
        return None


def load_manifest(warehouse: str | Path) -> dict[str, list[str]] | None:
    """table -> current files (relative to the warehouse), or None before the first commit."""
    data = _read_manifest(warehouse)
    return None if data is None else {name: list(files) for name, files in data["tables"].items()}


def load_units(warehouse: str | Path) -> dict[str, dict]:
    """The units of work behind the current files: name -> {"key": content key, ...}."""
    data = _read_manifest(warehouse)
    return {} if data is None else data.get("units", {})


def current_files(warehouse: str | Path, table: str) -> list[str]:
    """The files a reader should read for `table`: the manifest's, else the direct writes."""
    root = storage.location(warehouse)
    manifest = load_manifest(root)
    if manifest is None:
        return [p for p in part_files(root, table) if split_name(p)[1] is None]
    return [storage.join(root, f) for f in manifest.get(table, [])]


def attempt_files(warehouse: str | Path, table: str, attempt: str) -> list[str]:
    """The files one attempt wrote for `table` (not yet committed)."""
    return [p for p in part_files(warehouse, table) if split_name(p)[1] == attempt]


def _key(root: str, loc: str) -> tuple[str, str]:
    return storage.relative(storage.parent(loc), root), split_name(loc)[0]


def files_as_of(warehouse: str | Path, table: str, attempt: str | None) -> list[str]:
    """The files of `table` as they will be once `attempt` commits: the current ones, each
    superseded by the attempt's file of the same directory and shard. Stages of a running
    attempt read through this, so a unit it did not redo reads as it was."""
    root = storage.location(warehouse)
    entries = {_key(root, p): p for p in current_files(root, table)}
    if attempt is not None:
        for loc in attempt_files(root, table, attempt):
            entries[_key(root, loc)] = loc
    return sorted(entries.values())


def commit(
    warehouse: str | Path, attempt: str, tables: tuple[str, ...] | None = None, units: dict[str, dict] | None = None
) -> dict[str, list[str]]:
    """Make the attempt's files of `tables` (default: all) current, atomically, with the
    work `units` it recorded; delete the files that are no longer current, including other
    attempts' leftovers. Returns the new table manifest."""
    root = storage.location(warehouse)
    chosen = tables or tuple(SCHEMAS)
    manifest = {
        name: [storage.relative(p, root) for p in files_as_of(root, name, attempt if name in chosen else None)]
        for name in SCHEMAS
    }
    known_units = {**load_units(root), **(units or {})}
    storage.sync(root)  # every file the manifest is about to name is on disk before it names them
    document = {"attempt": attempt, "tables": manifest, "units": known_units}
    storage.write_bytes(storage.join(root, MANIFEST), json.dumps(document, indent=1, sort_keys=True).encode())
    for name in SCHEMAS:
        keep = {storage.join(root, f) for f in manifest[name]}
        for loc in storage.find(storage.join(root, name)):
            hidden_temporary = storage.basename(loc).startswith(".") and loc.endswith(".tmp")
            if (_is_part(loc) and loc not in keep) or hidden_temporary:
                storage.remove(loc)
    return manifest


@contextmanager
def writer_lock(warehouse: str | Path) -> Iterator[None]:
    """Hold the warehouse's single-writer lock for the duration of a run.

    Locally an flock, which the system releases when its holder dies. An object store has
    no such lock: there the lock is an object naming its holder, made when absent and
    removed at the end; a run killed outright leaves it, and the error says to delete it.
    """
    root = storage.location(warehouse)
    lock = storage.join(root, LOCK)
    if storage.is_remote(root):
        if storage.exists(lock):
            holder = storage.read_text(lock).strip()
            raise WarehouseBusy(f"warehouse {root} is in use by {holder} (delete {lock} if that run is gone)")
        storage.write_bytes(
            lock, f"{socket.gethostname()} pid {os.getpid()} since {datetime.now(UTC):%Y-%m-%dT%H:%M:%SZ}".encode()
        )
        try:
            yield
        finally:
            storage.remove(lock)
        return
    os.makedirs(root, exist_ok=True)
    with open(lock, "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise WarehouseBusy(f"warehouse {root} is in use by another run") from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
