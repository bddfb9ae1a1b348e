"""Generate: one dataset (or `dataset:variant` option set) over the run's shards, from the
warehouse tables alone, shard by shard, so memory is one shard's whatever the number of
episodes. The flow runs one `generate_unit` per dataset.

With a subset (`datasets.subsets`, e.g. "8k") only the subset's episodes feed the
datasets. The subset is drawn over every shard of the run at once, from the run seed, so
it is the same whatever the number of workers, and each shard's key holds the subset's
episodes in that shard: changing the subset regenerates exactly the shards it changes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from llara_data.datasets import registry
from llara_data.datasets.inputs import ShardReader
from llara_data.datasets.samples import Context
from llara_data.datasets.subsets import subset_by_part
from llara_data.stages.units import Work, content_key, dataset_code
from llara_data.text.templates import Templates
from llara_data.warehouse.attempt import Tables
from llara_data.warehouse.manifest import load_units
from llara_data.warehouse.parquet import write_rows


def _key(inputs: tuple[object, ...], templates: Templates, pools: Sequence[str], selection: tuple[object, ...]) -> str:
    """A shard's key: (code, dataset, seed, annotation key), the pools' content, the subset's episodes."""
    digest = content_key("pools", "", *((n, templates.pool(n).templates) for n in sorted(pools)))
    return content_key("generate", *inputs, digest, *selection)


def generate_unit(
    dataset: str,
    into: Tables,
    annotate_keys: dict[str, str],
    seed: int,
    run_id: str,
    templates_dir: str | None = None,
    subset: str | None = None,
) -> tuple[int, Work]:
    """Write one dataset's `conversations` part file per shard (`annotate_keys`: shard ->
    its annotation's key) from the solved episodes, as of the attempt it writes into, skipping
    each shard whose annotation, seed, subset episodes, the dataset's code
    (`dataset_code`) and template pools (the ones the dataset used last time) are
    unchanged; returns the samples it holds and the units for the next run."""
    spec = registry.spec(dataset)
    code = dataset_code(spec.module)
    generate = registry.generator(dataset)
    templates = Templates(Path(templates_dir) if templates_dir else None)
    ctx = Context(seed, run_id, templates)
    reader = ShardReader(into)
    chosen = subset_by_part(reader, annotate_keys, subset, seed) if subset else None
    previous = load_units(into.warehouse)
    samples, work = 0, Work()
    for part, upstream in annotate_keys.items():
        name = f"generate/{dataset}/{part}"
        inputs = (code, dataset, seed, upstream)
        selection = () if chosen is None else ("subset", *sorted(chosen[part]))  # no subset: keys as before subsets
        before = previous.get(name)
        if before is not None and before["key"] == _key(inputs, templates, before["pools"], selection):
            samples += before["samples"]
            work.skipped += 1
            work.units[name] = before
            continue
        episodes = [e for e in reader.episodes(part) if e.episode["success"]]  # only solved episodes teach
        if chosen is not None:
            episodes = [e for e in episodes if e.episode["episode_id"] in chosen[part]]
        rows = list(generate(episodes, ctx))
        if rows or (before is not None and before["samples"]):  # no rows now: an empty file replaces the old ones
            write_rows(into, "conversations", rows, registry.part_name(dataset, part), (spec.name,))
        pools = templates.loaded()  # this dataset's pools: the Templates object is its own
        work.units[name] = {"key": _key(inputs, templates, pools, selection), "code": code, "pools": pools, "samples": len(rows)}
        work.done += 1
        samples += len(rows)
    return samples, work
