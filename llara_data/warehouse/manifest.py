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
import logging
import os
import socket
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from pathlib import Path

from llara_data import storage
from llara_data.processes import is_running
from llara_data.warehouse.tables import SCHEMAS

MANIFEST = "_manifest.json"
LOCK = ".writer.lock"


FORMAT_VERSION = 1  # the warehouse layout this code writes (README.md: "Format version")


class WarehouseBusy(RuntimeError):
    """Another run holds the warehouse's writer lock."""


class WarehouseFormatError(RuntimeError):
    """The warehouse's layout is newer than this llara-data writes: it must not write there
    (what it wrote could break the newer layout), though it reads what it can."""


def format_version(warehouse: str | Path) -> int:
    """The layout version the manifest records; 1 for a manifest older than the field, or none."""
    data = _read_manifest(warehouse)
    return 1 if data is None else int(data.get("format_version", 1))


def check_format(warehouse: str | Path) -> None:
    """Raise WarehouseFormatError, in one line, if the warehouse's layout is newer than ours."""
    found = format_version(warehouse)
    if found > FORMAT_VERSION:
        raise WarehouseFormatError(
            f"warehouse {storage.location(warehouse)} has layout format {found}, newer than the {FORMAT_VERSION} "
            "this llara-data writes; upgrade llara-data to write to it (reading still works)"
        )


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
    check_format(root)
    chosen = tables or tuple(SCHEMAS)
    manifest = {
        name: [storage.relative(p, root) for p in files_as_of(root, name, attempt if name in chosen else None)]
        for name in SCHEMAS
    }
    known_units = {**load_units(root), **(units or {})}
    storage.sync(root)  # every file the manifest is about to name is on disk before it names them
    document = {"format_version": FORMAT_VERSION, "attempt": attempt, "tables": manifest, "units": known_units}
    storage.write_bytes(storage.join(root, MANIFEST), json.dumps(document, indent=1, sort_keys=True).encode())
    for name in SCHEMAS:
        keep = {storage.join(root, f) for f in manifest[name]}
        for loc in storage.find(storage.join(root, name)):
            hidden_temporary = storage.basename(loc).startswith(".") and loc.endswith(".tmp")
            if (_is_part(loc) and loc not in keep) or hidden_temporary:
                storage.remove(loc)
    return manifest


_held: dict[str, int] = {}  # warehouses whose lock this process holds, with their nesting depth
LOCK_POLL_SECONDS = 0.5
LOCK_VANISHED_RETRIES = 3


@contextmanager
def writer_lock(warehouse: str | Path, wait: bool = False) -> Iterator[None]:
    """Hold the warehouse's single-writer lock for the duration of a run.

    Re-entrant within a process: the CLI takes the lock before Prefect starts (so a busy
    warehouse is refused in one line, before any server or flow), and the flow it then runs
    takes it again without blocking itself. With `wait`, wait for the holder to finish
    instead of raising WarehouseBusy.

    Locally an flock, which the system releases when its holder dies. An object store has
    no such lock: there the lock is an object naming its holder (host, pid, start time),
    created only if absent in one conditional request (`storage.create_exclusive`), so of
    two writers started at once exactly one proceeds; it is removed at the end. A run
    killed outright leaves it: the error names the holder and its age, and `break_lock`
    (`--break-lock`) removes it.
    """
    root = storage.location(warehouse)
    if root in _held:
        _held[root] += 1
        try:
            yield
        finally:
            _held[root] -= 1
        return
    with _acquire(root, wait):
        check_format(root)  # under the lock: no newer writer can change it meanwhile
        _held[root] = 1
        try:
            yield
        finally:
            del _held[root]


def held_remote_locks() -> list[str]:
    """The lock objects this process holds on object stores: what a hard exit must delete."""
    return [storage.join(root, LOCK) for root in _held if storage.is_remote(root)]


@contextmanager
def _acquire(root: str, wait: bool) -> Iterator[None]:
    lock = storage.join(root, LOCK)
    if storage.is_remote(root):
        if not storage.exclusive_create_is_atomic(lock):
            _log.warning(
                "warehouse lock at %s is check-then-write: this filesystem has no atomic create, "
                "so two writers started at the same moment may both proceed",
                lock,
            )
        mine = _lock_document()
        vanished = 0  # looks that found no lock after a create that found one
        while not storage.create_exclusive(lock, json.dumps(mine).encode()):
            holder = _read_lock(lock)
            if not holder and vanished < LOCK_VANISHED_RETRIES:
                vanished += 1  # released (or broken) between our create and our look: try again
                continue
            if not wait:
                raise WarehouseBusy(f"warehouse {root} is in use by {_describe(holder)}; {_BREAK_HINT} (or delete {lock})")
            time.sleep(LOCK_POLL_SECONDS)
        try:
            yield
        finally:
            if _read_lock(lock).get("token") == mine["token"]:  # not ours once broken and retaken
                storage.remove(lock)
        return
    os.makedirs(root, exist_ok=True)
    with open(lock, "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            raise WarehouseBusy(f"warehouse {root} is in use by another run (wait for it with --wait)") from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


_log = logging.getLogger(__name__)
_BREAK_HINT = "if that run is gone, run again with --break-lock"


def _lock_document() -> dict[str, object]:
    """What a remote lock says about its holder; the token tells this holder's lock from a later one."""
    return {
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "since": f"{datetime.now(UTC):%Y-%m-%dT%H:%M:%SZ}",
        "token": uuid.uuid4().hex,
    }


def _read_lock(lock: str) -> dict[str, object]:
    """The lock's document; {} when there is none, {"text": ...} for a lock that is not ours to parse."""
    try:
        text = storage.read_text(lock)
    except FileNotFoundError:
        return {}
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        return {"text": text.strip()}
    return data if isinstance(data, dict) else {"text": text.strip()}


def _describe(holder: dict[str, object]) -> str:
    """e.g. "pid 4242 on host1 since 2026-12-17T10:02:11Z (3 min ago; that process has exited)"."""
    if "pid" not in holder:
        return holder.get("text") or "another run"
    since = str(holder.get("since", "?"))
    try:
        age = f"{_age(datetime.now(UTC) - datetime.fromisoformat(since.replace('Z', '+00:00')))} ago"
    except ValueError:
        age = "age unknown"
    if holder.get("host") == socket.gethostname() and not is_running(int(holder["pid"])):
        age += "; that process has exited"
    return f"pid {holder['pid']} on {holder.get('host', '?')} since {since} ({age})"


def _age(delta: timedelta) -> str:
    seconds = max(0, int(delta.total_seconds()))
    if seconds < 120:
        return f"{seconds} s"
    if seconds < 7200:
        return f"{seconds // 60} min"
    return f"{seconds // 3600} h" if seconds < 172800 else f"{seconds // 86400} days"


def break_lock(warehouse: str | Path) -> str | None:
    """Remove a lock that a run killed outright left on an object store; says whose it was
    (None when there was none, or for a local warehouse, whose lock dies with its holder).
    Refuses (WarehouseBusy) a lock whose holder is a process still running on this host."""
    root = storage.location(warehouse)
    if not storage.is_remote(root):
        return None
    lock = storage.join(root, LOCK)
    holder = _read_lock(lock)
    if not holder:
        return None
    if holder.get("host") == socket.gethostname() and "pid" in holder and is_running(int(holder["pid"])):
        raise WarehouseBusy(f"warehouse {root} is in use by {_describe(holder)}, which is still running; not breaking it")
    description = _describe(holder)
    storage.remove(lock)
    return description
