"""Generate: datasets over the run's shards, from the warehouse tables alone.

`generate_dataset` is one dataset (one flow task per dataset); `generate_datasets` is
several in one pass, reading each shard's tables once for all of them, which is what makes
generating every dataset fast (reading a shard costs more than most datasets' samples).
Either way memory is one shard's, whatever the number of episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from llara_data.datasets.inputs import ShardReader
from llara_data.datasets.registry import GENERATORS, part_name
from llara_data.datasets.samples import Context
from llara_data.stages.units import Work, content_key, dataset_code
from llara_data.text.templates import Templates
from llara_data.warehouse.manifest import load_units
from llara_data.warehouse.parquet import write_rows


def generate_datasets(
    names: Sequence[str],
    warehouse: str | Path,
    parts: list[str],
    seed: int,
    run_id: str,
    templates_dir: str | None,
    attempt: str | None = None,
) -> dict[str, int]:
    """Samples written per generator name, one `conversations` part file per shard and
    name, from the rows the same attempt annotated."""
    ctx = Context(seed, run_id, Templates(Path(templates_dir) if templates_dir else None))
    reader = ShardReader(warehouse, attempt)
    totals = dict.fromkeys(names, 0)
    for part in parts:
        episodes = [e for e in reader.episodes(part) if e.episode["success"]]  # only solved episodes teach
        for name in names:
            rows = list(GENERATORS[name](episodes, ctx))
            if rows:
                write_rows(warehouse, "conversations", rows, part_name(name, part), attempt)
            totals[name] += len(rows)
    return totals


def generate_dataset(
    dataset: str,
    warehouse: str | Path,
    parts: list[str],
    seed: int,
    run_id: str,
    templates_dir: str | None,
    attempt: str | None = None,
) -> int:
    """Samples written for one dataset (or `dataset:variant` option set)."""
    return generate_datasets([dataset], warehouse, parts, seed, run_id, templates_dir, attempt)[dataset]


def generator_module(dataset: str) -> str:
    """The module that defines a dataset's generator (`rt2:d` -> llara_data.datasets.rt2)."""
    generator = GENERATORS[dataset]
    return getattr(generator, "func", generator).__module__


def _pools_digest(templates: Templates, names: Sequence[str]) -> str:
    return content_key("pools", "", *((n, templates.pool(n).templates) for n in sorted(names)))


def generate_unit(
    dataset: str,
    warehouse: str | Path,
    annotate_keys: dict[str, str],
    seed: int,
    run_id: str,
    templates_dir: str | None,
    attempt: str,
) -> tuple[int, Work]:
    """`generate_dataset` shard by shard, skipping each shard whose annotation, seed, the
    dataset's code (`dataset_code`) and template pools (the ones the dataset used last
    time) are unchanged; returns the samples it holds and the units for the next run."""
    code = dataset_code(generator_module(dataset))
    templates = Templates(Path(templates_dir) if templates_dir else None)
    ctx = Context(seed, run_id, templates)
    reader = ShardReader(warehouse, attempt)
    previous = load_units(warehouse)
    samples, work = 0, Work()
    for part, upstream in annotate_keys.items():
        name = f"generate/{dataset}/{part}"
        before = previous.get(name)
        if before is not None:
            key = content_key("generate", code, dataset, seed, upstream, _pools_digest(templates, before["pools"]))
            if before["key"] == key:
                samples += before["samples"]
                work.skipped += 1
                work.units[name] = before
                continue
        episodes = [e for e in reader.episodes(part) if e.episode["success"]]
        rows = list(GENERATORS[dataset](episodes, ctx))
        if rows:
            write_rows(warehouse, "conversations", rows, part_name(dataset, part), attempt)
        pools = templates.loaded()  # this dataset's pools: the Templates object is its own
        key = content_key("generate", code, dataset, seed, upstream, _pools_digest(templates, pools))
        work.units[name] = {"key": key, "code": code, "pools": pools, "samples": len(rows)}
        work.done += 1
        samples += len(rows)
    return samples, work
