"""Collect's schedule: seeds grouped into shards, simulated in waves until every task has
its solved episodes, each shard annotated as soon as its kept seeds are settled.

Which episodes a run keeps depends only on the seed sequence: for each task, seeds are
tried in order from the configured seed, and the run keeps the first `episodes_per_task`
solved ones plus the failed attempts before the last of them (so `episodes` records every
attempt). Each wave asks for what is still missing, so the same rows come out whatever the
number of workers or the order shards finish in.

The scheduler (`collect_in_waves`) knows nothing of how work runs: a `WaveRunner` starts a
shard's collection or a part's annotation and says which running shard finished first (the
flow's runner submits Prefect tasks; a test's can run them in place).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Generic, Protocol, TypeVar

from llara_data.config import RunConfig
from llara_data.stages.annotate import discard_annotated
from llara_data.stages.results import Found
from llara_data.stages.units import Work

if TYPE_CHECKING:
    from llara_data.stages.collect import ShardCollected
    from llara_data.warehouse.attempt import Attempt

SHARD_SIZE = 64  # episodes per unit of work and per Parquet part file: fewer, larger files write faster
MAX_ATTEMPTS_FACTOR = 4  # give up on a task after this many seeds per episode asked for

T = TypeVar("T", covariant=True)
PartAnnotation = tuple[dict[str, int], Work]  # a part's annotation: rows per table, and its unit


class CollectError(RuntimeError):
    """The oracle solved too few seeds of a task to reach the episode count."""


@dataclass(frozen=True)
class Shard:
    """A unit of work: seeds of one task, named by position, not by content.

    Seeds are grouped by `seed // SHARD_SIZE`, so a later run that asks for more episodes
    rewrites the same part files with a superset instead of adding overlapping ones.
    """

    task: str
    partition: str
    index: int
    seeds: tuple[int, ...]

    @property
    def key(self) -> str:
        """The part-file name every table of this shard is written under."""
        return f"{self.task}-{self.partition}-{self.index:06d}"


def shards_of(task: str, partition: str, seeds: Iterable[int]) -> list[Shard]:
    """The seeds of one task grouped into their shards, in seed order."""
    by_index: dict[int, list[int]] = {}
    for seed in sorted(seeds):
        by_index.setdefault(seed // SHARD_SIZE, []).append(seed)
    return [Shard(task, partition, i, tuple(v)) for i, v in sorted(by_index.items())]


@dataclass(frozen=True)
class Tried:
    """One simulated seed: where it was recorded and whether the oracle solved it."""

    task: str
    seed: int
    path: str
    success: bool
    simulated: bool  # False when an earlier run had already recorded it


@dataclass
class Collection:
    """The seeds tried so far, by task, and what each task still needs."""

    config: RunConfig
    attempts: dict[str, dict[int, Tried]]

    @classmethod
    def start(cls, config: RunConfig) -> Collection:
        return cls(config, {task: {} for task in config.tasks})

    def add(self, attempts: list[Tried]) -> None:
        for a in attempts:
            self.attempts[a.task][a.seed] = a

    def kept(self, task: str) -> list[Tried]:
        """Attempts in seed order up to the N-th solved one."""
        out, solved = [], 0
        for seed in sorted(self.attempts[task]):
            if solved == self.config.episodes_per_task:
                break
            a = self.attempts[task][seed]
            out.append(a)
            solved += a.success
        return out

    def solved(self) -> int:
        """Solved episodes kept so far, over every task."""
        return sum(a.success for task in self.config.tasks for a in self.kept(task))

    def simulated(self) -> int:
        """Seeds simulated (not read back from an earlier run's recording)."""
        return sum(a.simulated for tried in self.attempts.values() for a in tried.values())

    def next_wave(self) -> list[Shard]:
        """Shards for the seeds each task still needs tried; empty when every task has enough."""
        shards = []
        for task, tried in self.attempts.items():
            missing = self.config.episodes_per_task - sum(a.success for a in self.kept(task))
            if missing <= 0:
                continue
            start = self.config.seed + len(tried)
            limit = self.config.seed + MAX_ATTEMPTS_FACTOR * self.config.episodes_per_task + 16
            if start >= limit:
                raise CollectError(
                    f"the {task} oracle solved only {self.config.episodes_per_task - missing} of "
                    f"{len(tried)} seeds from {self.config.seed}; it needs {self.config.episodes_per_task}"
                )
            shards += shards_of(task, self.config.partition, range(start, min(limit, start + missing)))
        return shards

    def settled(self, task: str) -> list[tuple[Shard, list[str]]]:
        """The task's shards whose kept attempts can no longer change, with their MCAP paths,
        so they can be annotated while collection goes on. Seeds are tried upwards from the
        configured one; once every seed up to p has been tried, the kept seeds below p are
        final (if they hold N solved ones, later seeds are not kept; if not, they all are),
        so a shard is settled when its seed range ends at or below p, or when the seeds
        below p already hold the task's N solved episodes."""
        tried, seed, solved, kept = self.attempts[task], self.config.seed, 0, []
        while seed in tried and solved < self.config.episodes_per_task:
            kept.append(tried[seed])
            solved += tried[seed].success
            seed += 1
        done = solved >= self.config.episodes_per_task
        paths = {a.seed: a.path for a in kept}
        return [
            (s, [paths[k] for k in s.seeds])
            for s in shards_of(task, self.config.partition, paths)
            if done or (s.index + 1) * SHARD_SIZE <= seed
        ]

    def shards(self) -> list[tuple[Shard, list[str]]]:
        """The kept attempts grouped into shards, with their MCAP paths, for annotation."""
        out = []
        for task in self.config.tasks:
            kept = {a.seed: a.path for a in self.kept(task)}
            out += [(s, [kept[seed] for seed in s.seeds]) for s in shards_of(task, self.config.partition, kept)]
        return out


class Handle(Protocol[T]):
    """Work under way (a Prefect future, say), or done (`Ready`)."""

    def result(self) -> T: ...

    def wait(self) -> None: ...


@dataclass(frozen=True)
class Ready(Generic[T]):
    """A result already in hand, held like work under way."""

    value: T

    def result(self) -> T:
        return self.value

    def wait(self) -> None:
        return None


class WaveRunner(Protocol):
    """How the scheduler's work runs."""

    def collect(self, shard: Shard) -> Handle[ShardCollected]:
        """Start simulating (and annotating early) one shard."""
        ...

    def annotate(self, part: str, paths: list[str]) -> Handle[PartAnnotation]:
        """Start annotating a settled shard from its files."""
        ...

    def first_done(self, running: list[Handle[ShardCollected]]) -> Handle[ShardCollected]:
        """The first of `running` to finish."""
        ...

    def progress(self, solved: int) -> None:
        """Solved episodes kept so far."""
        ...


def collect_in_waves(config: RunConfig, attempt: Attempt, runner: WaveRunner) -> Found:
    """Simulate in waves until each task has its solved episodes: the kept MCAP files by
    shard key, each shard's annotation (made or under way) and the seeds simulated. A shard is annotated as
    soon as its kept seeds are settled (`Collection.settled`), while later shards are still
    simulated.

    The collect task annotates what it simulates as it goes (`ShardCollected.annotated`).
    That annotation stands when it covers the shard's settled seeds; otherwise (the shard got
    more seeds in a later wave, or nothing was simulated) it is discarded and the runner
    annotates the shard from its files.

    A wave's shards are handed out one per worker at a time, not all at once: tasks start
    in the order they are submitted, so an annotation waits behind at most one shard per
    worker rather than behind the whole wave."""
    collection = Collection.start(config)
    early: dict[str, tuple[list[str], PartAnnotation]] = {}  # shard key -> the paths a collect task annotated
    submitted: dict[str, tuple[list[str], Handle[PartAnnotation]]] = {}
    running: dict[Handle, Shard] = {}
    try:
        while wave := collection.next_wave():
            queued = list(wave)
            while queued or running:
                while queued and len(running) < max(config.workers, 1):
                    shard = queued.pop(0)
                    running[runner.collect(shard)] = shard
                finished = runner.first_done(list(running))
                done = running.pop(finished)
                collected = finished.result()
                collection.add(collected.attempts)
                runner.progress(collection.solved())
                if collected.annotated is not None:
                    early[done.key] = [a.path for a in collected.attempts], collected.annotated
                for shard, paths in collection.settled(done.task):
                    if shard.key not in submitted:
                        submitted[shard.key] = paths, _annotation(shard.key, paths, early, attempt, runner)
    except BaseException:
        # the failed run discards its files: none may still be written after
        for handle in [*running, *(made for _, made in submitted.values())]:
            handle.wait()
        raise
    parts = {shard.key: paths for shard, paths in collection.shards()}
    for key, (paths, _) in submitted.items():
        if parts.get(key) != paths:  # settled means final: anything else is a bug, not a retry
            raise RuntimeError(f"shard {key} changed after it was annotated")
    return Found(parts, {key: made for key, (_, made) in submitted.items()}, collection.simulated())


def _annotation(
    part: str, paths: list[str], early: dict[str, tuple[list[str], PartAnnotation]], attempt: Attempt, runner: WaveRunner
) -> Handle[PartAnnotation]:
    """A settled shard's annotation: the one its collect task made, if that covers exactly
    the shard's kept seeds, else one from its files."""
    made = early.pop(part, None)
    if made is not None and made[0] == paths:
        return Ready(made[1])
    if made is not None:
        discard_annotated(attempt, part)
    return runner.annotate(part, paths)
