"""Units of work and their content keys: what lets a re-run skip what it already did.

A unit (one simulated episode, one shard's annotation, one dataset over one shard, the
mixtures) is skipped when its key, computed from the content of its inputs and from the
source files of the code that makes it (never from file paths, times or the git commit),
equals the key recorded for it. Each stage names that code by its root modules
(`llara_data.version.source_digest` follows their imports), so editing a task module
changes that task's episodes' keys only, and editing a dataset module that dataset's.

Where keys live: an episode's key (with its parts) in its own MCAP file's `llara-data`
metadata record, so the key always describes the bytes beside it, whichever run wrote
them and even if that run never committed; every other unit's key, with its code digest,
in the warehouse manifest (`units`) next to the files it describes.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from llara_data import storage
from llara_data.ids import stable_id
from llara_data.version import library_version, source_digest

Unit = dict[str, Any]  # {"key": str, "code": str, ...what the unit produced, for a skipped re-run}

# Libraries whose version changes what an episode holds: random streams (numpy), geometry
# and rendering (pybullet), the letters' built-in font and image encoding (Pillow).
SIM_LIBRARIES = ("numpy", "pybullet", "Pillow")
RECORD_DATA = ("record/schemas/*.json",)  # the MCAP JSON schemas written and checked
ANNOTATE_ROOTS = ("llara_data.stages.annotate",)
MIX_ROOTS = ("llara_data.stages.mix",)
DATASET_BARRIERS = ("llara_data.datasets.registry",)  # imports every dataset: not followed


def file_digest(path: str | Path) -> str:
    """sha-256 of a file's bytes."""
    digest = hashlib.sha256()
    with storage.open_read(storage.location(path)) as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def content_key(kind: str, code: str, *parts: object) -> str:
    """A unit's key: its kind, the digest of the code that makes it and its inputs' content."""
    return stable_id("unit", kind, code, *parts, length=32)


def episode_code(task_module: str) -> str:
    """Digest of the code that makes one task's episodes: the episode loop (`tasks.episode_loop` and
    what it imports), the task's own module and what it imports, and the MCAP writer."""
    return source_digest(("llara_data.tasks.episode_loop", "llara_data.record.mcap_writer", task_module), data=RECORD_DATA)


def episode_recorded(code: str, task: str, partition: str, seed: int) -> dict[str, str]:
    """What a simulated episode's MCAP records about how it was made, "key" included: the
    `episode_code` digest, the task, partition and seed, and the versions of SIM_LIBRARIES."""
    libraries = {name: library_version(name) for name in SIM_LIBRARIES}
    key = content_key("collect", code, task, partition, seed, *sorted(libraries.items()))
    return {"key": key, "code": code, "task": task, "partition": partition, "seed": str(seed), **libraries}


def annotate_code() -> str:
    """Digest of the annotation stage's code (boxes, rows, MCAP reading, Parquet writing)."""
    return source_digest(ANNOTATE_ROOTS, data=RECORD_DATA)


def annotate_key(mcap_paths: Iterable[str], convention: str, code: str) -> str:
    """An annotation unit depends on its code, the box convention and its MCAP files' bytes."""
    return content_key("annotate", code, convention, *(file_digest(p) for p in mcap_paths))


def dataset_code(dataset_module: str) -> str:
    """Digest of one dataset's code: its module and what it imports, the generate stage and
    the shared dataset and text code it runs (not the other datasets' modules)."""
    return source_digest(("llara_data.stages.generate", dataset_module), barriers=DATASET_BARRIERS)


def mix_code() -> str:
    """Digest of the mixing stage's code."""
    return source_digest(MIX_ROOTS, barriers=DATASET_BARRIERS)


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
