"""Where things live inside a warehouse (the on-disk contract), at a local path or a URL.

A `Warehouse` is its root, normalised once (`Warehouse.at`): every location under it is
joined from that root as a string, so locations compare and join without being normalised
again. It reads as the committed state: `files_as_of` lists a table's current files, and
rows written `into` it (`warehouse.parquet.write_rows`) are direct writes, current until a
commit supersedes them; a run's `warehouse.attempt.Attempt` reads and writes the same way,
as of its own uncommitted files.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path

import fsspec

from llara_data import storage
from llara_data.warehouse.manifest import current_files

MCAP_DIR = "mcap"
AUDIT_DIR = "audit"


@dataclass(frozen=True)
class Warehouse:
    """A warehouse's root (an absolute local path or a URL, as `storage.location` writes it)
    and where everything lives under it."""

    root: str

    @classmethod
    def at(cls, where: str | Path) -> Warehouse:
        """The warehouse at a path or URL; ValueError names a scheme no filesystem serves."""
        return cls(storage.location(where))

    def __str__(self) -> str:
        return self.root

    @property
    def warehouse(self) -> Warehouse:
        """Itself: what an `Attempt` names as the warehouse it writes into."""
        return self

    @property
    def remote(self) -> bool:
        return storage.is_remote(self.root)

    @property
    def store(self) -> fsspec.AbstractFileSystem:
        """The filesystem the warehouse lives on."""
        return storage.filesystem(self.root)

    def path(self, *parts: str) -> str:
        """A location under the root."""
        return storage.join(self.root, *parts)

    def mcap_path(self, task: str, episode_id: str) -> str:
        """One MCAP file per episode, grouped by task."""
        return self.path(MCAP_DIR, task, f"{episode_id}.mcap")

    def audit_path(self, name: str) -> str:
        """One Rerun recording per run (or per audit)."""
        return self.path(AUDIT_DIR, f"{name}.rrd")

    def stored(self, location: str) -> str:
        """A location as tables keep it: relative to the root when inside it, so the warehouse
        can move (a file elsewhere keeps its full location)."""
        location = storage.location(location)
        inside = location.startswith(self.root.rstrip("/") + ("/" if self.remote else os.sep))
        return storage.relative(location, self.root) if inside else location

    def resolve(self, stored: str) -> str:
        """A stored path as a location: relative ones are under the root (older warehouses
        stored absolute ones)."""
        return stored if os.path.isabs(stored) or storage.is_remote(stored) else self.path(stored)

    # A warehouse reads and writes as its committed state (an Attempt as of its own files).
    durable = True  # a direct write is fsynced: no commit will sync it

    def part_file(self, part: str) -> str:
        """A direct write's file name: current until a commit supersedes it."""
        return f"part-{part}.parquet"

    def files_as_of(self, table: str) -> list[str]:
        """The table's current files."""
        return current_files(self, table)

    def check_writable(self) -> None:
        """Fail early, before any work, if the warehouse cannot be created or written.

        Raises OSError with the operating system's (or the store's) reason; removes the
        directories or probe it made.
        """
        if self.remote:
            probe = self.path(f".probe-{uuid.uuid4().hex}")
            storage.write_bytes(probe, b"")
            storage.remove(probe)
            return
        local = Path(self.root)
        if local.exists() and not local.is_dir():
            raise NotADirectoryError(f"{local} exists and is not a directory")
        missing = []
        for parent in [local, *local.parents]:
            if parent.exists():
                break
            missing.append(parent)
        try:
            local.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(prefix=".probe-", dir=local)
            os.close(fd)
            os.unlink(probe)
        except OSError:
            for directory in missing:
                if directory.exists():
                    directory.rmdir()
            raise
