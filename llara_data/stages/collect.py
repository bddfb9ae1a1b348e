"""Collect: simulate episodes, record each to its own MCAP file, and keep the first N the
oracle solved for each task.

Which seeds a run tries, and which episodes it keeps, is the schedule's (`stages.waves`);
this module collects one shard of seeds.

An episode already recorded is reused only if the key in its MCAP (`stages.units.
episode_recorded`: the simulator, task and recorder code, seed, partition and library
versions) is the key this code would write; otherwise it is simulated again and replaced.

A run also has each shard annotated here, as it is simulated (`AnnotateAs`), while its
episodes are still in memory; the flow keeps that annotation if the shard's seeds turn out
final, and otherwise has the annotate stage redo the shard from its files.
"""

from __future__ import annotations

from dataclasses import dataclass

from llara_data import storage
from llara_data.ids import episode_id
from llara_data.record.mcap_reader import McapEpisodeError, read_episode_meta
from llara_data.record.mcap_writer import encoded_episode, write_episode
from llara_data.stages.annotate import PartRows, annotated_unit
from llara_data.stages.units import Work, episode_code, episode_recorded
from llara_data.stages.waves import Shard, Tried
from llara_data.tasks import TASKS
from llara_data.tasks.episode_loop import simulate_episode
from llara_data.warehouse.attempt import Tables


@dataclass(frozen=True)
class AnnotateAs:
    """How the collect stage annotates a shard early: for the run and its box convention."""

    run_id: str
    convention: str


@dataclass(frozen=True)
class ShardCollected:
    """A shard's attempts and, when it was asked for and the shard simulated anything, its
    annotation, made as it went (`stages.annotate.PartRows`) and written as the shard's
    part: the row counts and the unit, as `annotate_unit` returns them."""

    attempts: list[Tried]
    annotated: tuple[dict[str, int], Work] | None = None


def collect_shard(shard: Shard, into: Tables, annotate_as: AnnotateAs | None = None) -> ShardCollected:
    """Simulate and record the shard's seeds in the warehouse; a seed already recorded with
    this code and these libraries (the key in its MCAP) is read back instead of simulated again.

    With `annotate_as`, each simulated episode is also annotated while still in memory
    (the files are read back only for seeds not simulated), its rows written `into` the
    run's attempt, unless nothing was simulated: the annotate stage then checks whether the
    shard's annotation is unchanged."""
    attempts = []
    code = episode_code(TASKS[shard.task].__module__)
    rows = PartRows(into, annotate_as.run_id, annotate_as.convention) if annotate_as else None
    for seed in shard.seeds:
        path = into.warehouse.mcap_path(shard.task, episode_id("sim", shard.task, shard.partition, seed))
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
        attempts.append(Tried(shard.task, seed, path, success, simulated))
    if rows is None or not any(a.simulated for a in attempts):
        return ShardCollected(attempts)
    return ShardCollected(attempts, annotated_unit(rows, [a.path for a in attempts], shard.key))


def _recorded_meta(path: str) -> dict | None:
    """The episode fields of an MCAP already at `path`, or None when there is none or it
    cannot be read (it is then simulated again and replaced)."""
    if not storage.is_file(path):
        return None
    try:
        return read_episode_meta(path)
    except McapEpisodeError:
        return None
