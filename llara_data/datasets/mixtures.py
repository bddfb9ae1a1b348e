"""Training mixtures: a main dataset plus auxiliary datasets, as the paper's configurations.

    A  = loc, det        B = A + act, fut        C = B + spa        D = C + temp
    A* = A and D* = D built from trajectory frames only (variant "*": no reference images)

Which auxiliary datasets a configuration holds is written in their specs (`spec.mixtures`,
e.g. spa's ("C", "D", "D*")), so a new auxiliary dataset joins the configurations it names
with no change here; `configurations` reads them, in the registry's order.

For each main dataset (inbc, dinbc, dinbc_l) present, every configuration becomes one
`mixtures` config, e.g. "inbc+A" or "dinbc+D*": all of the main dataset's default samples
(dinbc_l's "describe" samples included), and from each auxiliary dataset at most
`ratio * (main samples)` samples (ratio 1 by default, as in the paper), a seeded subsample.
An auxiliary dataset's samples are taken in one seeded permutation of its sorted ids per
(seed, dataset, trajectory-only), so a smaller ratio or a smaller main dataset takes a
prefix of what a larger one takes: configurations nest, and the same seed gives the same
rows whatever order the conversations are read in. Only one dataset's ids are held at a
time, and of an auxiliary dataset only the prefix some mixture can use.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from llara_data import storage
from llara_data.datasets import registry
from llara_data.datasets.samples import TRAJECTORY
from llara_data.datasets.spec import MIXTURES, TRAJECTORY_ONLY
from llara_data.ids import stable_seed
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.tables import SCHEMAS

if TYPE_CHECKING:
    from llara_data.warehouse.attempt import Tables

Configurations = Mapping[str, tuple[tuple[str, ...], bool]]  # config -> (its auxiliary datasets, trajectory-only)
MAIN_VARIANTS = ("", "describe")  # a main dataset's samples that go into its mixtures
INDEX_COLUMNS = ["sample_id", "variant"]

Index = Callable[[str], pa.Table]  # dataset -> its samples' sample_id and variant


def configurations() -> dict[str, tuple[tuple[str, ...], bool]]:
    """Every configuration of `spec.MIXTURES`: the auxiliary datasets whose specs name it
    (in rank order), and whether it is built from trajectory frames only."""
    specs = registry.specs()
    return {c: (tuple(s.name for s in specs if c in s.mixtures), c.endswith(TRAJECTORY_ONLY)) for c in MIXTURES}


def warehouse_index(tables: Tables) -> Index:
    """An index reading one dataset's files at a time (the committed files, or as of an attempt)."""
    files = tables.files_as_of("conversations")

    def read(dataset: str) -> pa.Table:
        mine = [f for f in files if storage.basename(storage.parent(f)) == f"dataset={dataset}"]
        tables = [storage.read_parquet(f, columns=INDEX_COLUMNS, partitioning=None) for f in mine]
        return pa.concat_tables(tables) if tables else pa.table({c: pa.array([], pa.string()) for c in INDEX_COLUMNS})

    return read


def _ids(index: Index, dataset: str, variants: tuple[str, ...] | None) -> pa.Array:
    """Sorted sample ids of one dataset, optionally of some variants only."""
    table = index(dataset)
    if variants is not None:
        table = table.filter(pc.is_in(table["variant"], value_set=pa.array(variants, pa.string())))
    return _sorted(table["sample_id"].combine_chunks())


def _sorted(ids: pa.Array) -> pa.Array:
    return ids.take(pc.sort_indices(ids))


def mixtures(
    index: Index,
    seed: int,
    run_id: str,
    ratios: Mapping[str, float] | None = None,
    configs: Configurations | None = None,
) -> Iterator[pa.Table]:
    """`mixtures` rows (config, sample_id, dataset, run_id), one table per (main dataset,
    configuration) with the main samples first, then each auxiliary dataset's, each sorted.
    `configs` defaults to the specs' `configurations`."""
    ratios, configs = ratios or {}, configurations() if configs is None else configs
    main_datasets = [s.name for s in registry.specs() if s.role == "main"]
    mains = {m: ids for m in main_datasets if len(ids := _ids(index, m, MAIN_VARIANTS))}
    largest = max((len(ids) for ids in mains.values()), default=0)
    prefixes: dict[tuple[str, bool], np.ndarray] = {}
    for aux, trajectory_only in configs.values():
        for dataset in aux:
            if (dataset, trajectory_only) not in prefixes:
                ids = _ids(index, dataset, (TRAJECTORY,) if trajectory_only else None)
                order = np.random.default_rng(stable_seed(seed, "mixture", dataset, trajectory_only)).permutation(len(ids))
                prefixes[dataset, trajectory_only] = ids.take(pa.array(order[: int(ratios.get(dataset, 1.0) * largest)]))
    for main, main_ids in mains.items():
        for config, (aux, trajectory_only) in configs.items():
            parts = [main_ids] + [_sorted(prefixes[d, trajectory_only][: int(ratios.get(d, 1.0) * len(main_ids))]) for d in aux]
            yield _table(f"{main}+{config}", dict(zip([main, *aux], parts, strict=True)), run_id)


def _table(config: str, parts: Mapping[str, pa.Array], run_id: str) -> pa.Table:
    """One config's rows built column by column in Arrow: no Python object per row, so a
    mixture costs a few bytes per sample rather than a dict of strings."""
    n = sum(len(ids) for ids in parts.values())
    columns = {
        "config": pa.repeat(pa.scalar(config, pa.string()), n),
        "sample_id": pa.concat_arrays(list(parts.values())),
        "dataset": pa.concat_arrays([pa.repeat(pa.scalar(d, pa.string()), len(ids)) for d, ids in parts.items()]),
        "run_id": pa.repeat(pa.scalar(run_id, pa.string()), n),
    }
    return pa.Table.from_arrays(list(columns.values()), schema=SCHEMAS["mixtures"])


def part_of(config: str) -> str:
    """A file-safe part name for one config ("dinbc+D*" -> "mix-dinbc-Dstar")."""
    return "mix-" + config.replace("+", "-").replace("*", "star")


def write_mixtures(into: Tables, seed: int, run_id: str, ratios: Mapping[str, float] | None = None) -> dict[str, int]:
    """Build every mixture from the conversations (as of the attempt it writes into) and
    write the `mixtures` table, one part per config; returns rows per config."""
    counts: dict[str, int] = {}
    for table in mixtures(warehouse_index(into), seed, run_id, ratios):
        config = table["config"][0].as_py()
        write_rows(into, "mixtures", table, part_of(config))
        counts[config] = table.num_rows
    return counts
