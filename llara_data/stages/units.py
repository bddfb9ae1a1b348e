"""Units of work and their content keys: what lets a re-run skip what it already did.

A unit (one shard's annotation, one dataset over one shard, the mixtures) is skipped when
its key, computed from the content of its inputs and the code version (never from file
paths or times), equals the key the last commit recorded for it. Keys live in the
warehouse manifest next to the files they describe, so they are only ever as current as
those files.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from llara_data import storage
from llara_data.ids import stable_id

Unit = dict[str, Any]  # {"key": str, ...what the unit produced, for a skipped re-run}


def file_digest(path: str | Path) -> str:
    """sha-256 of a file's bytes."""
    digest = hashlib.sha256()
    with storage.open_read(storage.location(path)) as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def content_key(kind: str, code_version: str, *parts: object) -> str:
    """A unit's key: its kind, the code version and its inputs' content."""
    return stable_id("unit", kind, code_version, *parts, length=32)


def annotate_key(mcap_paths: Iterable[str], convention: str, code_version: str) -> str:
    """An annotation unit depends on its MCAP files' bytes and the box convention."""
    return content_key("annotate", code_version, convention, *(file_digest(p) for p in mcap_paths))


@dataclass
class Work:
    """Units done and units skipped by one stage of a run, with the units to record."""

    done: int = 0
    skipped: int = 0
    units: dict[str, Unit] = field(default_factory=dict)

    def add(self, other: Work) -> None:
        self.done += other.done
        self.skipped += other.skipped
        self.units.update(other.units)
