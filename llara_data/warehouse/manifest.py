"""Run-level atomicity: a run's files become visible together, by one rename.

A run writes its Parquet files as `part-<shard>.<attempt>.parquet`, which no reader looks
at (`warehouse.attempt.Attempt`). When the run ends it commits: `_manifest.json` (written
to a temporary name, then renamed) lists, for every table, the one file per (directory,
shard) that is current, the new attempt's where it wrote one; the DuckDB views are rebuilt
from that list, and files no longer listed are deleted. A run killed at any point
therefore leaves the previous state readable and unchanged, and its stray files are
removed by the next commit. Files named `part-<shard>.parquet` (no attempt) are direct
writes, current until a commit supersedes them. One run writes to a warehouse at a time
(`writer_lock`).

The warehouse is a `warehouse.layout.Warehouse`: a local directory or an fsspec URL,
normalised once; every function returns file locations as strings.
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
from typing import TYPE_CHECKING

from llara_data import storage
from llara_data.processes import is_running

if TYPE_CHECKING:
    from llara_data.warehouse.layout import Warehouse

MANIFEST = "_manifest.json"
LOCK = ".writer.lock"


# The warehouse layout this code writes (warehouse/README.md: "Format version"): 2 added
# `info.json`, the warehouse's description of itself (`warehouse.info`).
FORMAT_VERSION = 2


class WarehouseBusy(RuntimeError):
    """Another run holds the warehouse's writer lock."""


class WarehouseFormatError(RuntimeError):
    """The warehouse's layout is not the one this llara-data writes: newer (it must not write
    there: what it wrote could break the newer layout) or older (`llara-data migrate`
    upgrades it first); it reads what it can either way."""


def format_version(warehouse: Warehouse) -> int | None:
    """The layout version the manifest records (1 for a manifest older than the field); None
    before the first commit."""
    data = read_manifest(warehouse)
    return None if data is None else int(data.get("format_version", 1))


def check_format(warehouse: Warehouse, older_ok: bool = False) -> None:
    """Raise WarehouseFormatError, in one line, unless the warehouse's layout is ours (or it
    has none yet); `older_ok` lets an older one through, for its migration."""
    found = format_version(warehouse)
    if found is not None and found > FORMAT_VERSION:
        raise WarehouseFormatError(
            f"warehouse {warehouse} has layout format {found}, newer than the {FORMAT_VERSION} "
            "this llara-data writes; upgrade llara-data to write to it (reading still works)"
        )
    if found is not None and found < FORMAT_VERSION and not older_ok:
        raise WarehouseFormatError(
            f"warehouse {warehouse} has layout format {found}, older than the {FORMAT_VERSION} this llara-data "
            f"writes; upgrade it in place with `llara-data migrate --warehouse {warehouse}` (reading still works)"
        )


def split_name(path: str) -> tuple[str, str | None]:
    """(shard, attempt) of a part file; attempt None for a direct write."""
    stem = storage.basename(str(path)).removeprefix("part-").removesuffix(".parquet")
    shard, _, attempt = stem.partition(".")
    return shard, attempt or None


def is_part(loc: str) -> bool:
    name = storage.basename(loc)
    return name.startswith("part-") and name.endswith(".parquet")


def part_files(warehouse: Warehouse, table: str) -> list[str]:
    """Every part file stored under a table, in location order (hidden temporaries excluded)."""
    return [loc for loc in storage.find(warehouse.path(table)) if is_part(loc)]


def read_manifest(warehouse: Warehouse) -> dict | None:
    """The manifest document, or None before the first commit."""
    try:
        return json.loads(storage.read_text(warehouse.path(MANIFEST)))
    except FileNotFoundError:
        return None


def write_manifest(warehouse: Warehouse, document: dict) -> None:
    """Replace the manifest, atomically: the moment a commit happens."""
    storage.write_bytes(warehouse.path(MANIFEST), json.dumps(document, indent=1, sort_keys=True).encode())


def load_manifest(warehouse: Warehouse) -> dict[str, list[str]] | None:
    """table -> current files (relative to the warehouse), or None before the first commit."""
    data = read_manifest(warehouse)
    return None if data is None else {name: list(files) for name, files in data["tables"].items()}


def load_units(warehouse: Warehouse) -> dict[str, dict]:
    """The units of work behind the current files: name -> {"key": content key, ...}."""
    data = read_manifest(warehouse)
    return {} if data is None else data.get("units", {})


def current_files(warehouse: Warehouse, table: str) -> list[str]:
    """The files a reader should read for `table`: the manifest's, else the direct writes."""
    manifest = load_manifest(warehouse)
    if manifest is None:
        return [p for p in part_files(warehouse, table) if split_name(p)[1] is None]
    return [warehouse.path(f) for f in manifest.get(table, [])]


_held: dict[str, int] = {}  # warehouses whose lock this process holds, with their nesting depth
LOCK_POLL_SECONDS = 0.5
LOCK_VANISHED_RETRIES = 3


@contextmanager
def writer_lock(warehouse: Warehouse, wait: bool = False, migrating: bool = False) -> Iterator[None]:
    """Hold the warehouse's single-writer lock for the duration of a run.

    Re-entrant within a process: the CLI takes the lock before Prefect starts (so a busy
    warehouse is refused in one line, before any server or flow), and the flow it then runs
    takes it again without blocking itself. With `wait`, wait for the holder to finish
    instead of raising WarehouseBusy. The warehouse's format must be this code's
    (`check_format`), or older when `migrating`.

    Locally an flock, which the system releases when its holder dies. An object store has
    no such lock: there the lock is an object naming its holder (host, pid, start time),
    created only if absent in one conditional request (`storage.create_exclusive`), so of
    two writers started at once exactly one proceeds; it is removed at the end. A run
    killed outright leaves it: the error names the holder and its age, and `break_lock`
    (`--break-lock`) removes it.
    """
    root = warehouse.root
    if root in _held:
        _held[root] += 1
        try:
            yield
        finally:
            _held[root] -= 1
        return
    with _acquire(warehouse, wait):
        check_format(warehouse, older_ok=migrating)  # under the lock: no other writer can change it meanwhile
        _held[root] = 1
        try:
            yield
        finally:
            del _held[root]


def held_remote_locks() -> list[str]:
    """The lock objects this process holds on object stores: what a hard exit must delete."""
    return [storage.join(root, LOCK) for root in _held if storage.is_remote(root)]


@contextmanager
def _acquire(warehouse: Warehouse, wait: bool) -> Iterator[None]:
    root, lock = warehouse.root, warehouse.path(LOCK)
    if warehouse.remote:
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


def break_lock(warehouse: Warehouse) -> str | None:
    """Remove a lock that a run killed outright left on an object store; says whose it was
    (None when there was none, or for a local warehouse, whose lock dies with its holder).
    Refuses (WarehouseBusy) a lock whose holder is a process still running on this host."""
    root = warehouse.root
    if not warehouse.remote:
        return None
    lock = warehouse.path(LOCK)
    holder = _read_lock(lock)
    if not holder:
        return None
    if holder.get("host") == socket.gethostname() and "pid" in holder and is_running(int(holder["pid"])):
        raise WarehouseBusy(f"warehouse {root} is in use by {_describe(holder)}, which is still running; not breaking it")
    description = _describe(holder)
    storage.remove(lock)
    return description
