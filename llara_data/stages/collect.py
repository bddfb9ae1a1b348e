"""Collect: simulate episodes, record each to its own MCAP file, and keep the first N the
oracle solved for each task.

Which episodes a run keeps depends only on the seed sequence: for each task, seeds are
tried in order from the configured seed, and the run keeps the first `episodes_per_task`
solved ones plus the failed attempts before the last of them (so `episodes` records every
attempt). Work is planned in waves of shards, each wave asking for what is still missing,
so the same rows come out whatever the number of workers.

An episode already recorded is reused only if the key in its MCAP (`stages.units.
episode_recorded`: the simulator, task and recorder code, seed, partition and library
versions) is the key this code would write; otherwise it is simulated again and replaced.

A run also has each shard annotated here, as it is simulated (`AnnotateAs`), while its
episodes are still in memory; the flow keeps that annotation if the shard's seeds turn out
final, and otherwise has the annotate stage redo the shard from its files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from llara_data import storage
from llara_data.config import SHARD_SIZE, RunConfig, Shard, shards_of
from llara_data.ids import episode_id
from llara_data.record.mcap_reader import McapEpisodeError, read_episode_meta
from llara_data.record.mcap_writer import encoded_episode, write_episode
from llara_data.stages.annotate import PartRows, annotated_unit
from llara_data.stages.units import Work, episode_code, episode_recorded
from llara_data.tasks import TASKS
from llara_data.tasks.episode_loop import simulate_episode
from llara_data.warehouse.layout import mcap_path

MAX_ATTEMPTS_FACTOR = 4  # give up on a task after this many seeds per episode asked for


class CollectError(RuntimeError):
    """The oracle solved too few seeds of a task to reach the episode count."""


@dataclass(frozen=True)
class Attempt:
    """One simulated seed: where it was recorded and whether the oracle solved it."""

    task: str
    seed: int
    path: str
    success: bool
    simulated: bool  # False when an earlier run had already recorded it


@dataclass(frozen=True)
class AnnotateAs:
    """Where the collect stage writes its early annotation of a shard: the run and its box
    convention, as files of the run's attempt."""

    run_id: str
    convention: str
    attempt: str


@dataclass(frozen=True)
class Collected:
    """A shard's attempts and, when it was asked for and the shard simulated anything, its
    annotation, made as it went (`stages.annotate.PartRows`) and written as the shard's
    part: the row counts and the unit, as `annotate_unit` returns them."""

    attempts: list[Attempt]
    annotated: tuple[dict[str, int], Work] | None = None


def collect_shard(shard: Shard, warehouse: str | Path, annotate_as: AnnotateAs | None = None) -> Collected:
    """Simulate and record the shard's seeds; a seed already recorded with this code and
    these libraries (the key in its MCAP) is read back instead of simulated again.

    With `annotate_as`, each simulated episode is also annotated while still in memory
    (the files are read back only for seeds not simulated), unless nothing was simulated:
    the annotate stage then checks whether the shard's annotation is unchanged."""
    attempts = []
    code = episode_code(TASKS[shard.task].__module__)
    rows = PartRows(warehouse, annotate_as.run_id, annotate_as.convention) if annotate_as else None
    for seed in shard.seeds:
        path = mcap_path(warehouse, shard.task, episode_id("sim", shard.task, shard.partition, seed))
        recorded = episode_recorded(code, shard.task, shard.partition, seed)
        meta = _recorded_meta(path)
        if meta is not None and meta["recorded"].get("key") == recorded["key"]:
            success, simulated = bool(meta["success"]), False
            if rows:
                rows.add_file(path)
        else:
            episode = encoded_episode(simulate_episode(shard.task, seed, shard.partition))  # images encoded once
            write_episode(episode, path, recorded, durable=False)  # the run's commit syncs it
            success, simulated = episode.success, True
            if rows:
                rows.add(path, episode)
        attempts.append(Attempt(shard.task, seed, path, success, simulated))
    if rows is None or not any(a.simulated for a in attempts):
        return Collected(attempts)
    return Collected(attempts, annotated_unit(rows, [a.path for a in attempts], shard.key, annotate_as.attempt))


def _recorded_meta(path: str) -> dict | None:
    """The episode fields of an MCAP already at `path`, or None when there is none or it
    cannot be read (it is then simulated again and replaced)."""
    if not storage.is_file(path):
        return None
    try:
        return read_episode_meta(path)
    except McapEpisodeError:
        return None


@dataclass
class Collection:
    """The attempts so far, by task, and what each task still needs."""

    config: RunConfig
    attempts: dict[str, dict[int, Attempt]]

    @classmethod
    def start(cls, config: RunConfig) -> Collection:
        return cls(config, {task: {} for task in config.tasks})

    def add(self, attempts: list[Attempt]) -> None:
        for a in attempts:
            self.attempts[a.task][a.seed] = a

    def kept(self, task: str) -> list[Attempt]:
        """Attempts in seed order up to the N-th solved one."""
        out, solved = [], 0
        for seed in sorted(self.attempts[task]):
            if solved == self.config.episodes_per_task:
                break
            a = self.attempts[task][seed]
            out.append(a)
            solved += a.success
        return out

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
