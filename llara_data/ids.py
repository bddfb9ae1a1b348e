"""Content-derived ids: the same inputs give the same ids in every run and every worker."""

from __future__ import annotations

import hashlib


def stable_id(*parts: object, length: int = 16) -> str:
    """A hex digest of the parts, joined unambiguously."""
    text = "\x1f".join(map(str, parts))
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def episode_id(source: str, task: str, partition: str, seed_or_path: int | str) -> str:
    """An episode's id from where it came from, never from when it was made."""
    return stable_id("episode", source, task, partition, seed_or_path)


def sample_id(dataset: str, *parts: object) -> str:
    """A training sample's id from its dataset and what it was built from."""
    return stable_id("sample", dataset, *parts)


def stable_seed(*parts: object) -> int:
    """A 63-bit seed from the parts, for numpy generators (never Python's salted hash())."""
    return int(stable_id("seed", *parts), 16) & ((1 << 63) - 1)
